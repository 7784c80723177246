"""Plans: the planner's result, its file format, its limits and the Acrobot's reachable set.

A plan is the nine trajectory parameters found for a task plus what the co-simulation
and the reader need to trust them: the fitness and residuals (measured on the reference
grid of :data:`planner.kernel.REFERENCE_MAX_STEP`), the predicted peak |tau_a| and
peak |dq| by inverse dynamics of the planned motion, and how the search went.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import quad

from ptlum.atomic import write_text_atomic
from ptlum.errors import SimulationError, UsageError
from ptlum.plant import PlantParams, System
from ptlum.plant.dynamics import inertia_coefficients

from . import basis, kernel
from .optimize import METHODS, Limits, check_settings, optimize
from .task import Task

__all__ = [
    "PLAN_FORMAT",
    "PLAN_VERSION",
    "REACH_TOL",
    "Plan",
    "PlanningError",
    "UnreachableTargetError",
    "acrobot_passive_at_rest",
    "check_reachable",
    "reachable_task",
    "plan_task",
    "plan",
    "save_plan",
    "load_plan",
    "plan_from_dict",
]

PLAN_FORMAT = "ptlum-plan"
PLAN_VERSION = 1
#: An Acrobot target within this distance (rad) of the reachable curve counts as on it.
REACH_TOL = 1e-7


class PlanningError(SimulationError):
    """The search ran but found no plan within the limits (the CLI exits 1)."""


class UnreachableTargetError(UsageError):
    """An Acrobot target off the curve reachable from rest (the CLI exits 2)."""


@dataclass(frozen=True)
class Plan:
    """One planned trajectory and its provenance; see the README for the file format.

    Attributes
    ----------
    system : str
        "pendubot" or "acrobot".
    plant : dict
        m1, m2, L1, L2, J1, J2.
    tf : float
    q0, qd : list of float
        Start and target [q1, q2] (rad); ``qd`` is the target planned for.
    rho : list of float, length 3
    beta : list of float, length 6
        [b11, b21, b22, b31, b32, b33].
    fitness : float
        h = sum of the absolute residuals.
    residuals : list of float, length 3
        [q_a(tf) - q_ad, q_p(tf) - q_pd, dq_p(tf)].
    method : str
    seed : int
    evaluations : int
        Fitness evaluations spent (one per parameter vector integrated).
    wall_s : float
        Seconds spent planning.
    peak_abs_tau_a : float
        Peak |tau_a| of the planned motion by inverse dynamics (N m).
    peak_abs_dq : list of float, length 2
        Peak |dq1|, |dq2| (rad/s).
    tau_max, dq_max : float or None
        Limits the plan was held to.
    qd_requested : list of float or None
        The target as configured, when it was moved onto the Acrobot's reachable curve.
    settings : dict
        Optimiser settings used.
    history : list of [iteration, best score, evaluations]
    """

    system: str
    plant: dict
    tf: float
    q0: list
    qd: list
    rho: list
    beta: list
    fitness: float
    residuals: list
    method: str
    seed: int
    evaluations: int
    wall_s: float
    peak_abs_tau_a: float
    peak_abs_dq: list
    tau_max: float | None = None
    dq_max: float | None = None
    qd_requested: list | None = None
    settings: dict = field(default_factory=dict)
    history: list = field(default_factory=list)

    @property
    def p(self) -> np.ndarray:
        """The parameter vector [rho1..3, b11..b33], shape (9,)."""
        return np.array(list(self.rho) + list(self.beta), dtype=float)

    @property
    def task(self) -> Task:
        """The task this plan solves (with the planned target)."""
        return Task(System(self.system), PlantParams(**self.plant), tuple(self.q0),
                    tuple(self.qd), self.tf)

    def trajectory(self, t=None) -> kernel.Trajectory:
        """The planned motion of both joints (see :func:`planner.kernel.passive_trajectory`)."""
        return kernel.passive_trajectory(self.task, self.p, t)

    def to_dict(self) -> dict:
        """The plan as the JSON object of the file, keys in file order."""
        return {"format": PLAN_FORMAT, "version": PLAN_VERSION, **asdict(self)}


def _reference(task: Task, p: np.ndarray):
    """Residuals, h and peaks of one vector on the reference grid."""
    motion = kernel.passive_trajectory(task, p)
    a, pj = task.system.active, task.system.passive
    residuals = np.array([motion.q[-1, a] - task.q_ad, motion.q[-1, pj] - task.q_pd,
                          motion.dq[-1, pj]])
    return (residuals, float(np.abs(residuals).sum()), float(np.abs(motion.tau_a).max()),
            np.abs(motion.dq).max(axis=0))


def _within(limits: Limits, peak_tau: float, peak_dq: np.ndarray) -> bool:
    if limits.tau_max is not None and peak_tau > limits.tau_max:
        return False
    return not (limits.dq_max is not None and np.any(peak_dq > limits.dq_max))


def acrobot_passive_at_rest(params: PlantParams, q0, q2) -> float:
    """The Acrobot's q1 when q2 has moved from rest at q0 to q2 and stopped (NOTES 2).

    With no gravity q1 is cyclic and p1 = m11 dq1 + m12 dq2 stays zero, so
    q1 = q10 - integral_{q20}^{q2} m12(s) / m11(s) ds.

    Parameters
    ----------
    params : PlantParams
    q0 : sequence of float
        Initial [q1, q2] (rad).
    q2 : float
        Final active angle (rad).

    Returns
    -------
    float

    Examples
    --------
    >>> from ptlum.plant import presets
    >>> case = presets["sim3_pa"]
    >>> round(acrobot_passive_at_rest(case.params, case.q0, case.qd[1]), 4)
    0.7987
    """
    a, b, d = inertia_coefficients(params)

    def ratio(s):
        c = math.cos(s)
        return (d + b * c) / (a + 2.0 * b * c)

    # Split at whole turns so that quad sees a smooth integrand on each piece.
    start, end = float(q0[1]), float(q2)
    edges = np.linspace(start, end, max(2, int(abs(end - start) / math.pi) + 2))
    total = sum(quad(ratio, lo, hi, epsabs=1e-13, epsrel=1e-13, limit=200)[0]
                for lo, hi in zip(edges[:-1], edges[1:], strict=True))
    return float(q0[0]) - total


def check_reachable(task: Task, tol: float = REACH_TOL) -> None:
    """Refuse an Acrobot target that no rest-to-rest motion reaches (issue 3 item 8).

    Parameters
    ----------
    task : Task
        Checked only if the system is the Acrobot.
    tol : float, default REACH_TOL
        Largest accepted distance (rad) between q1d and the reachable q1.

    Raises
    ------
    UnreachableTargetError
        Naming the reachable q1d for the requested q2d and, allowing whole turns of
        q2, the reachable pose nearest to the request.

    Examples
    --------
    >>> from ptlum.plant import presets
    >>> check_reachable(Task.from_preset(presets["sim1_pp"]))   # Pendubot: nothing to check
    """
    if task.system is not System.ACROBOT:
        return
    q1d, q2d = task.qd
    reachable = acrobot_passive_at_rest(task.params, task.q0, q2d)
    if abs(reachable - q1d) <= tol:
        return
    # Whole turns of q2 shift the reachable q1 by the integral over one period.
    per_turn = acrobot_passive_at_rest(task.params, (0.0, 0.0), 2.0 * math.pi)
    turns = round((q1d - reachable) / per_turn) if per_turn else 0
    alt_q2 = q2d + 2.0 * math.pi * turns
    alt_q1 = acrobot_passive_at_rest(task.params, task.q0, alt_q2)
    hint = (f"; with {turns:+d} whole turn(s) of q2, q2d = {alt_q2:.9f} reaches "
            f"q1d = {alt_q1:.9f}") if turns else ""
    raise UnreachableTargetError(
        f"task.qd = [{q1d}, {q2d}] is unreachable for the acrobot from rest: its q1 is fixed "
        f"by q2 (momentum conservation); for q2d = {q2d} the nearest reachable q1d is "
        f"{reachable:.9f} ({abs(reachable - q1d):.2e} rad away){hint}. Set that q1d, or "
        f"task.snap_to_reachable = true to plan for it.")


def reachable_task(task: Task) -> Task:
    """The task with the Acrobot's q1d moved onto the reachable curve for its q2d.

    Examples
    --------
    >>> from ptlum.plant import presets
    >>> round(reachable_task(Task.from_preset(presets["sim3_pa"])).qd[0], 4)
    0.7987
    """
    if task.system is not System.ACROBOT:
        raise UsageError("task.snap_to_reachable applies to the acrobot only")
    q1 = acrobot_passive_at_rest(task.params, task.q0, task.qd[1])
    return Task(task.system, task.params, task.q0, (q1, task.qd[1]), task.tf)


def plan_task(task: Task, method: str = "default", seed: int = 0,
              settings: Mapping[str, object] | None = None, tau_max: float | None = None,
              dq_max: float | None = None, snap_to_reachable: bool = False,
              callback: Callable[[int, float, int], None] | None = None) -> Plan:
    """Plan a task: check it, search, verify the limits on the reference grid.

    Parameters
    ----------
    task : Task
    method : str, default "default"
        One of :data:`planner.optimize.METHODS`.
    seed : int, default 0
    settings : mapping, optional
        Optimiser settings (:data:`planner.optimize.DEFAULT_SETTINGS`).
    tau_max : float, optional
        Bound on the peak |tau_a| (N m).
    dq_max : float, optional
        Bound on the peak |dq| of both joints (rad/s).
    snap_to_reachable : bool, default False
        Acrobot only: plan for the reachable q1d of the requested q2d instead of
        refusing an off-curve target.
    callback : callable, optional
        ``callback(iteration, best_score, evaluations)``.

    Returns
    -------
    Plan

    Raises
    ------
    UsageError
        Bad method, settings or limits; an unreachable Acrobot target.
    PlanningError
        No plan found within the limits.

    Examples
    --------
    >>> from ptlum.plant import presets
    >>> case = presets["sim1_pp"]
    >>> result = plan_task(Task.from_preset(case), tau_max=case.tau_bound)
    >>> result.fitness < 1e-6 and result.peak_abs_tau_a <= 3.0
    True
    """
    kernel.warm_up()  # compile or cache load: a one-time cost, not part of wall_s
    started = time.perf_counter()
    if method not in METHODS:
        raise UsageError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    try:
        checked = check_settings(method, settings or {})
        limits = Limits(tau_max=tau_max, dq_max=dq_max)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    requested = task.qd
    if snap_to_reachable:
        task = reachable_task(task)
    check_reachable(task)

    def accept(p: np.ndarray) -> bool:
        _, _, peak_tau, peak_dq = _reference(task, p)
        return _within(limits, peak_tau, peak_dq)

    found = optimize(task, method, int(seed), checked, limits, callback, accept)
    p = np.clip(found.p, *basis.bounds(task.tf))
    residuals, h, peak_tau, peak_dq = _reference(task, p)
    if not _within(limits, peak_tau, peak_dq):
        wanted = []
        if tau_max is not None:
            wanted.append(f"tau_max = {tau_max} N m (best plan needs {peak_tau:.4g})")
        if dq_max is not None:
            wanted.append(f"dq_max = {dq_max} rad/s (best plan reaches "
                          f"{float(np.max(peak_dq)):.4g})")
        raise PlanningError(f"no plan within {' and '.join(wanted)}; best h = {h:.3g} "
                            f"after {found.evaluations} evaluations with method {method!r}")
    return Plan(
        system=task.system.value, plant=task.params.as_dict(), tf=task.tf,
        q0=list(task.q0), qd=list(task.qd), rho=p[:3].tolist(), beta=p[3:].tolist(),
        fitness=h, residuals=residuals.tolist(), method=method, seed=int(seed),
        evaluations=int(found.evaluations), wall_s=time.perf_counter() - started,
        peak_abs_tau_a=peak_tau, peak_abs_dq=peak_dq.tolist(), tau_max=tau_max,
        dq_max=dq_max, qd_requested=list(requested) if snap_to_reachable else None,
        settings=dict(checked), history=[list(entry) for entry in found.history],
    )


def plan(config, seed: int | None = None, method: str | None = None,
         callback: Callable[[int, float, int], None] | None = None) -> Plan:
    """Plan the task of an :class:`experiments.config.ExperimentConfig`.

    Parameters
    ----------
    config : ExperimentConfig
    seed, method : optional
        Override the config's ``[planner] seed`` and ``method``; a different method
        keeps only the settings it accepts.
    callback : callable, optional

    Returns
    -------
    Plan

    Examples
    --------
    >>> from ptlum.experiments.config import load_config
    >>> from ptlum.experiments.paper import paper_config
    >>> result = plan(load_config(paper_config("sim3_pa")))
    >>> result.fitness < 1e-6
    True
    """
    spec = config.planner
    chosen = spec.method if method is None else method
    settings = dict(spec.settings) if chosen == spec.method else {}
    return plan_task(config.task, chosen, spec.seed if seed is None else seed, settings,
                     spec.tau_max, spec.dq_max, config.snap_to_reachable, callback)


def save_plan(plan_: Plan, path: str | os.PathLike) -> Path:
    """Write a plan as JSON, atomically (no partial file under the final name).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from ptlum.plant import presets
    >>> case = presets["sim3_pa"]
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "plan.json"
    >>> saved = save_plan(plan_task(Task.from_preset(case), snap_to_reachable=True), out)
    >>> load_plan(out).system
    'acrobot'
    """
    return write_text_atomic(path, plan_text(plan_))


def plan_text(plan_: Plan) -> str:
    """The plan file's content: the JSON that :func:`save_plan` writes."""
    return json.dumps(plan_.to_dict(), indent=2) + "\n"


def load_plan(path: str | os.PathLike) -> Plan:
    """Read and validate a plan file.

    Raises
    ------
    UsageError
        Unreadable, not JSON, or a field missing, unknown, of the wrong type or out of
        range; the message names the file and the field.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise UsageError(f"plan file {path}: cannot read ({exc.strerror})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise UsageError(f"plan file {path}: not valid JSON ({exc})") from None
    try:
        return plan_from_dict(data)
    except UsageError as exc:
        raise UsageError(f"plan file {path}: {exc}") from None


def _number(data, key, *, positive=False, optional=False, integer=False):
    value = data.get(key)
    if value is None and optional:
        return None
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, int if integer else int | float):
        raise UsageError(f"field {key!r} must be {kind}, got {value!r}")
    if not math.isfinite(value):
        raise UsageError(f"field {key!r} must be finite, got {value!r}")
    if positive and value <= 0:
        raise UsageError(f"field {key!r} must be > 0, got {value!r}")
    if integer and value < 0:
        raise UsageError(f"field {key!r} must be >= 0, got {value!r}")
    return value if integer else float(value)


def _numbers(data, key, length, *, optional=False):
    value = data.get(key)
    if value is None and optional:
        return None
    if not isinstance(value, list) or len(value) != length or any(
            isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v)
            for v in value):
        raise UsageError(f"field {key!r} must be a list of {length} finite numbers, "
                         f"got {value!r}")
    return [float(v) for v in value]


_REQUIRED = ("system", "plant", "tf", "q0", "qd", "rho", "beta", "fitness", "residuals",
             "method", "seed", "evaluations", "wall_s", "peak_abs_tau_a", "peak_abs_dq")
_OPTIONAL = ("format", "version", "tau_max", "dq_max", "qd_requested", "settings",
             "history")


def plan_from_dict(data) -> Plan:
    """Validate the JSON object of a plan file and build the :class:`Plan`.

    Raises
    ------
    UsageError
        Naming the first bad field.

    Examples
    --------
    >>> plan_from_dict({"system": "robot"})
    Traceback (most recent call last):
    ...
    ptlum.errors.UsageError: missing field(s) 'plant', 'tf', 'q0', 'qd', 'rho', \
'beta', 'fitness', 'residuals', 'method', 'seed', 'evaluations', 'wall_s', 'peak_abs_tau_a', \
'peak_abs_dq'
    """
    if not isinstance(data, dict):
        raise UsageError(f"a plan must be a JSON object, got {type(data).__name__}")
    missing = [k for k in _REQUIRED if k not in data]
    if missing:
        raise UsageError(f"missing field(s) {', '.join(map(repr, missing))}")
    unknown = [k for k in data if k not in _REQUIRED + _OPTIONAL]
    if unknown:
        raise UsageError(f"unknown field {unknown[0]!r}")
    if data.get("format", PLAN_FORMAT) != PLAN_FORMAT:
        raise UsageError(f"field 'format' must be {PLAN_FORMAT!r}, got {data['format']!r}")
    if data.get("version", PLAN_VERSION) != PLAN_VERSION:
        raise UsageError(f"field 'version' must be {PLAN_VERSION}, got {data['version']!r}")
    try:
        system = System.parse(data["system"]) if isinstance(data["system"], str) else None
    except ValueError:
        system = None
    if system is None:
        raise UsageError(f"field 'system' must be 'pendubot' or 'acrobot', "
                         f"got {data['system']!r}")
    plant = data["plant"]
    if not isinstance(plant, dict):
        raise UsageError(f"field 'plant' must be an object, got {plant!r}")
    try:
        params = PlantParams.from_dict(plant)
    except ValueError as exc:
        raise UsageError(f"field 'plant': {exc}") from None
    tf = _number(data, "tf", positive=True)
    q0, qd = _numbers(data, "q0", 2), _numbers(data, "qd", 2)
    rho, beta = _numbers(data, "rho", 3), _numbers(data, "beta", 6)
    try:
        lower, upper = basis.bounds(tf)
    except ValueError as exc:
        raise UsageError(f"field 'tf': {exc}") from None
    p = np.array(rho + beta)
    outside = np.flatnonzero((p < lower - 1e-12) | (p > upper + 1e-12))
    if outside.size:
        i = int(outside[0])
        name, j = ("rho", i) if i < 3 else ("beta", i - 3)
        raise UsageError(f"field {name!r}[{j}] = {p[i]} is outside the basis domain "
                         f"[{lower[i]:.4g}, {upper[i]:.4g}] for tf = {tf}")
    method = data["method"]
    if method not in METHODS:
        raise UsageError(f"field 'method' must be one of {', '.join(METHODS)}, got {method!r}")
    settings = data.get("settings", {})
    if not isinstance(settings, dict):
        raise UsageError(f"field 'settings' must be an object, got {settings!r}")
    history = data.get("history", [])
    if not isinstance(history, list) or any(
            not isinstance(h, list) or len(h) != 3 for h in history):
        raise UsageError("field 'history' must be a list of [iteration, best, evaluations]")
    fitness = _number(data, "fitness")
    if fitness < 0:
        raise UsageError(f"field 'fitness' must be >= 0, got {fitness!r}")
    return Plan(
        system=system.value, plant=params.as_dict(), tf=tf, q0=q0, qd=qd, rho=rho, beta=beta,
        fitness=fitness, residuals=_numbers(data, "residuals", 3), method=method,
        seed=_number(data, "seed", integer=True),
        evaluations=_number(data, "evaluations", integer=True),
        wall_s=_number(data, "wall_s"), peak_abs_tau_a=_number(data, "peak_abs_tau_a"),
        peak_abs_dq=_numbers(data, "peak_abs_dq", 2),
        tau_max=_number(data, "tau_max", positive=True, optional=True),
        dq_max=_number(data, "dq_max", positive=True, optional=True),
        qd_requested=_numbers(data, "qd_requested", 2, optional=True),
        settings=settings, history=history,
    )
