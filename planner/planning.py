"""Planning a task: check it, search, verify the plan on the reference grid.

:func:`plan_task` is the planner's front door. It refuses a task that cannot be
planned (an unreachable Acrobot target, bad settings, a tf too short for the family),
runs the chosen search (any landing plan, or the best for an objective), and holds its
best vector to the landing tolerance and to the torque and speed limits on the 1 ms
reference grid (:data:`ptlum.planner.kernel.REFERENCE_MAX_STEP`), which is where a
plan's reported h, peaks and objective value are measured.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace

import numpy as np

from ptlum.errors import SimulationError, UsageError

from . import basis, kernel
from .optimal import OBJECTIVES, optimal_search
from .optimize import (
    METHODS,
    Limits,
    check_jacobian,
    check_method_system,
    check_settings,
    optimize,
)
from .plans import Plan
from .reachable import SNAP_TOLERANCE, check_reachable, reachable_task
from .task import Task

__all__ = ["PlanningError", "plan_task"]


class PlanningError(SimulationError):
    """The search ran but found no plan that lands within the limits (the CLI exits 1).

    Attributes
    ----------
    plan : Plan or None
        When the search found nothing within the limits: its best plan (``converged``
        says whether it lands, its peaks by how much it exceeds them), for a caller with
        a looser bound of its own to take or to start from; else None.
    """

    def __init__(self, message: str, plan: Plan | None = None):
        super().__init__(message)
        self.plan = plan


def _reference(task: Task, p: np.ndarray):
    """Residuals, h, peaks and effort of one vector on the reference grid and at its
    breakpoints (the torque has a kink there, and often its peak)."""
    motion = kernel.passive_trajectory(task, p, kernel.reference_times(p, task.tf, task))
    a, pj = task.system.active, task.system.passive
    residuals = np.array([motion.q[-1, a] - task.q_ad, motion.q[-1, pj] - task.q_pd,
                          motion.dq[-1, pj]])
    return (residuals, float(np.abs(residuals).sum()), float(np.abs(motion.tau_a).max()),
            np.abs(motion.dq).max(axis=0), float(np.trapezoid(motion.tau_a ** 2, motion.t)))


def plan_task(task: Task, method: str = "default", seed: int = 0,
              settings: Mapping[str, object] | None = None, tau_max: float | None = None,
              dq_max: float | None = None, *, objective: str = "land",
              family: basis.Family = basis.PAPER_FAMILY, snap_to_reachable: bool = False,
              snap_tolerance: float = SNAP_TOLERANCE, allow_unconverged: bool = False,
              callback: Callable[[int, float, int], None] | None = None,
              initial: Sequence[np.ndarray] = (), jacobian: str = "differences") -> Plan:
    """Plan a task: check it, search, verify the landing and the limits.

    Parameters
    ----------
    task : Task
    method : str, default "default"
        One of :data:`ptlum.planner.optimize.METHODS`.
    seed : int, default 0
    settings : mapping, optional
        Optimiser settings (:data:`ptlum.planner.optimize.DEFAULT_SETTINGS`), including
        ``tolerance``: the h the plan must reach (default
        :func:`ptlum.planner.optimize.default_tolerance`).
    tau_max : float, optional
        Bound on the peak |tau_a| (N m).
    dq_max : float, optional
        Bound on the peak |dq| of both joints (rad/s).
    objective : str, default "land"
        One of :data:`ptlum.planner.optimal.OBJECTIVES`: any plan that lands, or the one
        of least peak torque, effort or time (which needs ``tau_max``; the task's tf is
        then the longest allowed, and the plan's tf may be shorter).
    family : basis.Family, default the paper's
        The basis family searched (orders, shortest ramp).
    snap_to_reachable : bool, default False
        Acrobot only: plan for the reachable q1d of the requested q2d instead of
        refusing an off-curve target (the plan records both).
    snap_tolerance : float, default SNAP_TOLERANCE
        The largest move of q1d (rad) that snapping may make.
    allow_unconverged : bool, default False
        Return the best plan even when its h stays above the tolerance (for studying a
        method); the plan then says ``converged = False``.
    callback : callable, optional
        ``callback(iteration, best_score, evaluations)``.
    initial : sequence of array_like, optional
        Warm starts for the ``land`` objective's polish, tried before its random pool
        (:func:`ptlum.planner.optimize.optimize`); each of the family's size.
    jacobian : {"differences", "sensitivities"}, default "differences"
        The polish's Jacobian (:func:`ptlum.planner.optimize.optimize`).

    Returns
    -------
    Plan

    Raises
    ------
    UsageError
        Bad method, objective, settings or limits; a tf too short for the family; an
        unreachable Acrobot target, or a snap that would move it more than
        ``snap_tolerance``.
    PlanningError
        No plan within the limits, or (unless ``allow_unconverged``) none that lands.

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> result = plan_task(Task("pendubot", arm, (2.8, 1.9), (2.01, 0.94), 3.0), tau_max=3.0)
    >>> result.converged and result.fitness < 1e-6 and result.peak_abs_tau_a <= 3.0
    True
    """
    kernel.warm_up()  # compile or cache load: a one-time cost, not part of wall_s
    started = time.perf_counter()
    if method not in METHODS:
        raise UsageError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    if objective not in OBJECTIVES:
        raise UsageError(f"unknown objective {objective!r}; expected one of "
                         f"{', '.join(OBJECTIVES)}")
    if objective == "time" and tau_max is None:
        raise UsageError('objective "time" needs tau_max, the torque bound the motion is '
                         'timed against')
    try:
        check_jacobian(jacobian)
        check_method_system(method, task.system)
        checked = check_settings(method, settings or {}, objective)
        limits = Limits(tau_max=tau_max, dq_max=dq_max)
        family.check_tf(task.tf)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    requested = task.qd
    if snap_to_reachable:
        task, _ = reachable_task(task, snap_tolerance)
    check_reachable(task)
    optimum = None
    if objective == "land":
        def accept(p: np.ndarray) -> bool:
            _, _, peak_tau, peak_dq, _ = _reference(task, p)
            return limits.within(peak_tau, peak_dq)

        found = optimize(task, method, int(seed), checked, limits, callback, accept, family,
                         initial, jacobian)
        p, evaluations, history = found.p, found.evaluations, found.history
        if p is None:
            # The projection without its polish, when no point of its pool can move the
            # active joint to its target in tf: there is no plan to report.
            raise PlanningError(f"no motion of the family takes the active joint to its "
                                f"target in tf = {task.tf:g} s (method {method!r}, "
                                f"{evaluations} evaluations)")
    else:
        optimum = optimal_search(task, objective, family, limits, int(seed), checked, callback)
        p, evaluations, history = optimum.p, optimum.evaluations, optimum.history
        task = replace(task, tf=optimum.tf)
    p = np.clip(p, *family.bounds(task.tf))
    residuals, h, peak_tau, peak_dq, effort = _reference(task, p)
    searched = (f"method {method!r}" if objective == "land"
                else f"objective {objective!r}")
    tolerance = float(checked["tolerance"])
    converged = h <= tolerance
    within = limits.within(peak_tau, peak_dq)
    value = {"land": None, "peak_torque": peak_tau, "effort": effort, "time": task.tf}
    orders = family.orders
    result = Plan(
        system=task.system.value, plant=task.params.as_dict(), tf=task.tf,
        q0=list(task.q0), qd=list(task.qd), rho=p[:orders].tolist(),
        beta=p[orders:].tolist(), fitness=h, residuals=residuals.tolist(), method=method,
        seed=int(seed), evaluations=int(evaluations),
        wall_s=time.perf_counter() - started, peak_abs_tau_a=peak_tau,
        peak_abs_dq=peak_dq.tolist(), tau_max=tau_max, dq_max=dq_max,
        qd_requested=list(requested) if snap_to_reachable else None,
        settings=dict(checked), history=[list(entry) for entry in history],
        converged=bool(converged), tolerance=tolerance, objective=objective,
        objective_value=value[objective], orders=orders, min_ramp=family.min_ramp,
        beta_max=family.beta_max,
        optimum_converged=None if optimum is None else optimum.converged,
        optimum_message=None if optimum is None else optimum.message,
    )
    if not within:
        wanted = []
        if tau_max is not None:
            wanted.append(f"tau_max = {tau_max} N m (best plan needs {peak_tau:.4g})")
        if dq_max is not None:
            wanted.append(f"dq_max = {dq_max} rad/s (best plan reaches "
                          f"{float(np.max(peak_dq)):.4g})")
        raise PlanningError(f"no plan within {' and '.join(wanted)}; best h = {h:.3g} "
                            f"after {evaluations} evaluations with {searched}",
                            plan=result)
    if not converged and not allow_unconverged:
        raise PlanningError(
            f"the search did not land: best h = {h:.3g} > tolerance {tolerance:g} after "
            f"{evaluations} evaluations with {searched} (peak |tau_a| {peak_tau:.4g} N m); "
            f"try another seed or method, or keep it for study with --allow-unconverged")
    return result
