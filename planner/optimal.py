"""Optimal plans: the least peak torque, effort or time among the plans that land.

Objectives (the ``objective`` of a config's ``[planner]``):

``land``
    Any plan that lands (:func:`ptlum.planner.optimize.optimize`); not searched here.
``peak_torque``
    The least peak |tau_a| over the motion.
``effort``
    The least integral of tau_a^2 over the motion.
``time``
    The least motion time within the torque bound ``tau_max``; the config's tf is the
    longest allowed.

Each optimum lands (h within the tolerance) and keeps to ``tau_max`` and ``dq_max``. The
family is multimodal (measured: landed plans of sim1_pp fall into at least five local
optima of effort between 0.30 and 3.3), so the search is a multistart
(``docs/optimal.md``): landed plans of the family's first orders (at most three, where
landing is cheap) from the least-squares polish (:func:`ptlum.planner.optimize.landed_starts`),
each improved by scipy's SLSQP; the best ``refine`` of them are then carried into the
whole family, with the same motion (the new betas zero), and improved again there. The
gradients of the objective and of every constraint come from the kernel's forward
sensitivities (:func:`ptlum.planner.kernel.evaluate_sensitivities`).

The least time uses no search of its own over tf: without gravity, running a motion
``w`` times faster multiplies its torque by ``w^2`` and its velocities by ``w``
(``docs/optimal.md``), so a motion planned at the config's tf, sped up by the largest
``w`` its torque, ramps, betas and velocities allow, is the fastest of its shape. SLSQP
then searches the shape and ``w`` together.

Why the module is long (about 700 lines): it is one concept, the search for an optimum.
The three objectives share one SLSQP problem (:class:`_Local`: the unit box, the landing
equalities, the sampled torque and speed bounds, each with its Jacobian from the
sensitivities) and one multistart and finish, which split would each be written thrice.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize

from ptlum.plant import System

from . import basis, kernel
from .optimize import (
    DEFAULT_SETTINGS,
    Limits,
    Progress,
    ProgressCallback,
    check_settings,
    landed_starts,
    optimize,
)
from .task import Task

__all__ = [
    "OBJECTIVES",
    "OPTIMAL_SETTINGS",
    "Optimum",
    "optimal_search",
    "improve",
    "speed_up",
    "embed",
]

#: The planner's objectives; "land" is the search of :mod:`ptlum.planner.optimize`.
OBJECTIVES = ("land", "peak_torque", "effort", "time")
#: Settings of the search for an optimum (besides the polish's, which land its starts).
OPTIMAL_SETTINGS = DEFAULT_SETTINGS["optimal"]
#: Step of the sample grid on which the torques and velocities are held (s), at most;
#: a quarter of the shortest ramp when that is shorter, so that no torque spike of a
#: ramp falls between samples. The reference grid (1 ms) then measures the plan.
_SAMPLE_STEP = kernel.DEFAULT_MAX_STEP
#: The orders of the cheap first stage.
_FIRST_ORDERS = 3
#: SLSQP's tolerance on the (scaled) objective.
_FTOL = 1e-8
#: A local search that ends with h above this has not found the landing: it ranks last.
_NEAR_LANDED = 1e-4
#: Residual evaluations of the final landing, and slow-downs onto the torque bound.
_LANDING_NFEV, _SLOW_DOWNS = 100, 4


@dataclass(frozen=True)
class Optimum:
    """What :func:`optimal_search` returns.

    Attributes
    ----------
    p : ndarray, shape (family.n_params,)
        The best vector, for motion time ``tf``.
    tf : float
        Its motion time (s): the task's, except for the least time.
    value : float
        The objective at ``p`` on the search's grid: peak |tau_a| (N m), effort
        (N^2 m^2 s) or tf (s).
    converged : bool
        SLSQP reported success on the best vector's last local search.
    message : str
        SLSQP's message for it.
    starts : int
        Landed starts searched from.
    evaluations : int
        Kernel evaluations spent (one with sensitivities counts as one).
    history : list of (iteration, best value, evaluations)
    """

    p: np.ndarray
    tf: float
    value: float
    converged: bool
    message: str
    starts: int
    evaluations: int
    history: list


def embed(p, orders: int, tf: float, family: basis.Family) -> np.ndarray:
    """The same motion as vector ``p`` in a family of more orders.

    The new orders' betas are zero, so the motion is unchanged; their plateaus start at
    the family's smallest (the longest ramps, the smoothest bases).

    Parameters
    ----------
    p : array_like, shape (n,)
    orders : int
        K of the result, at least that of ``p``.
    tf : float
    family : basis.Family
        The target family (its bounds place the new plateaus).

    Returns
    -------
    ndarray, shape (K + K(K+1)/2,)

    Examples
    --------
    >>> family = basis.Family(orders=4, min_ramp=0.1)
    >>> table3 = [1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804]
    >>> embed(table3, 4, 3.0, family).size
    14
    """
    p = basis.check_parameters(p, tf)
    have = basis.orders_of(p.size)
    if orders < have:
        raise ValueError(f"cannot embed {have} orders into {orders}")
    lower, _ = family.bounds(tf)
    n_beta = orders * (orders + 1) // 2 - have * (have + 1) // 2
    return np.concatenate([p[:have], lower[have:orders], p[have:], np.zeros(n_beta)])


def speed_up(p, w: float, tf: float) -> tuple[np.ndarray, float]:
    """The motion of ``p`` run ``w`` times faster: the vector and its motion time.

    The segments, ramps and plateaus shrink by ``w`` and the velocities grow by ``w``;
    without gravity the torque grows by ``w^2`` (``docs/optimal.md``).

    Parameters
    ----------
    p : array_like, shape (n,)
    w : float
        Speed-up factor, > 0.
    tf : float
        Motion time of ``p`` (s).

    Returns
    -------
    p_fast : ndarray, shape (n,)
    tf_fast : float
        ``tf / w``.

    Examples
    --------
    >>> table3 = [1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804]
    >>> fast, tf_fast = speed_up(table3, 2.0, 3.0)
    >>> round(float(fast[0]), 3), round(float(fast[3]), 3), tf_fast
    (0.714, 2.412, 1.5)
    """
    p = np.array(p, dtype=float)
    if not (math.isfinite(w) and w > 0.0):
        raise ValueError(f"w must be finite and > 0, got {w!r}")
    orders = basis.orders_of(p.size)
    p[:orders] /= w
    p[orders:] *= w
    return p, tf / w


class _Local:
    """SLSQP on one objective in one family, from landed vectors (unit-box coordinates).

    The variables are u in [0, 1]^n (the vector, scaled to the family's box) and, for
    the least peak, the bound s on |tau_a|; for the least time, the speed-up w >= 1.
    """

    def __init__(self, task: Task, family: basis.Family, objective: str, limits: Limits,
                 progress: Progress):
        self.task, self.family, self.objective = task, family, objective
        self.limits, self.progress = limits, progress
        # The search holds the bounds a margin inside, because it sees the torques and
        # velocities on its sample grid only; the plan is checked on the reference grid.
        inset = 1.0 - limits.margin
        self.tau_bound = None if limits.tau_max is None else limits.tau_max * inset
        self.dq_bound = None if limits.dq_max is None else limits.dq_max * inset
        self.lower, self.upper = family.bounds(task.tf)
        self.span = self.upper - self.lower
        self.n = self.lower.size
        step = min(_SAMPLE_STEP, 0.25 * family.min_ramp)
        self.t = np.linspace(0.0, task.tf, int(math.ceil(task.tf / step)) + 1)
        # Trapezoid weights of the sample grid, for the effort.
        self._weights = np.full(self.t.size, self.t[1] - self.t[0])
        self._weights[[0, -1]] *= 0.5
        order, _ = basis.basis_layout(family.orders)
        self._k = np.arange(1, family.orders + 1, dtype=float)
        self._order = order
        self._landing_rows = _landing_rows(task)
        self._key: bytes | None = None
        self._at: kernel.Sensitivities | None = None

    # -- the kernel, one evaluation per point SLSQP visits ---------------------------
    def at(self, z: np.ndarray) -> kernel.Sensitivities:
        u = z[:self.n]
        key = u.tobytes()
        if key != self._key:
            x = self.lower + self.span * np.clip(u, 0.0, 1.0)
            self._at = kernel.evaluate_sensitivities(self.task, x, self.t)
            self._key = key
            self.progress.evaluations += 1
        return self._at

    def vector(self, z: np.ndarray) -> np.ndarray:
        return self.lower + self.span * np.clip(z[:self.n], 0.0, 1.0)

    # -- objectives -------------------------------------------------------------------
    def start(self, p: np.ndarray) -> np.ndarray:
        """The SLSQP variables for a landed vector ``p`` (its own s or w)."""
        u = np.clip((p - self.lower) / self.span, 0.0, 1.0)
        if self.objective == "effort":
            return u
        at = self.at(u)
        if self.objective == "peak_torque":
            return np.append(u, float(np.abs(at.tau_a).max()))
        return np.append(u, max(1.0, self._fastest(u, at)))

    def start_from(self, smaller: _Local, z: np.ndarray) -> np.ndarray:
        """These variables for the motion of ``smaller``'s variables ``z`` (same s or w)."""
        p = embed(smaller.vector(z), self.family.orders, self.task.tf, self.family)
        u = np.clip((p - self.lower) / self.span, 0.0, 1.0)
        return np.append(u, z[smaller.n:])

    def _fastest(self, u: np.ndarray, at: kernel.Sensitivities) -> float:
        """The largest speed-up of the vector at ``u`` within the bounds (the time
        objective's start)."""
        x = self.lower + self.span * u
        orders = self.family.orders
        rho, beta = x[:orders], x[orders:]
        ramps = 0.5 * (self.task.tf / self._k - rho)
        allowed = [math.sqrt(self.tau_bound / max(float(np.abs(at.tau_a).max()), 1e-12)),
                   float(np.min(ramps)) / self.family.min_ramp,
                   float(np.min(rho)) / basis.RHO_MIN,
                   self.family.beta_max / max(float(np.abs(beta).max()), 1e-12)]
        if self.dq_bound is not None:
            top = max(float(np.abs(at.dq_a).max()), float(np.abs(at.dq_p).max()), 1e-12)
            allowed.append(self.dq_bound / top)
        return min(allowed)

    def _fun_jac(self):
        n = self.n
        if self.objective == "effort":
            # The effort by the trapezoid rule on the fixed sample grid: smooth in u, and
            # its gradient is exactly that of the value SLSQP sees.
            scale = [None]

            def fun(z):
                value = float(self._weights @ self.at(z).tau_a ** 2)
                if scale[0] is None:
                    scale[0] = max(value, 1e-12)
                return value / scale[0]

            def jac(z):
                at = self.at(z)
                gradient = 2.0 * (self._weights * at.tau_a) @ at.tau_a_jacobian
                return gradient * self.span / scale[0]
            return fun, jac
        if self.objective == "peak_torque":
            unit = np.zeros(n + 1)
            unit[n] = 1.0
            return (lambda z: z[n]), (lambda z: unit)

        def time_jac(z):
            grad = np.zeros(n + 1)
            grad[n] = -1.0 / z[n] ** 2
            return grad
        return (lambda z: 1.0 / z[n]), time_jac

    # -- constraints ------------------------------------------------------------------
    def _extra(self) -> int:
        return 0 if self.objective == "effort" else 1

    def _landing(self):
        rows = self._landing_rows
        pad = np.zeros((rows.size, self._extra()))

        def fun(z):
            return self.at(z).residuals[rows]

        def jac(z):
            return np.hstack([self.at(z).residuals_jacobian[rows] * self.span, pad])
        return {"type": "eq", "fun": fun, "jac": jac}

    def _bounded(self, values, jacobian, z, bound, speed_power):
        """Rows bound - w^k v >= 0 and bound + w^k v >= 0 for samples v (k = speed_power;
        w = 1 except for the time objective), with their Jacobian in (u, extra)."""
        w = z[self.n] if self.objective == "time" else 1.0
        factor = w ** speed_power
        rows = np.concatenate([bound - factor * values, bound + factor * values])
        if jacobian is None:
            return rows, None
        ju = factor * jacobian * self.span
        blocks = [np.vstack([-ju, ju])]
        if self._extra():
            if self.objective == "time":
                dw = speed_power * w ** (speed_power - 1) * values
                blocks.append(np.concatenate([-dw, dw])[:, None])
            else:
                blocks.append(np.zeros((rows.size, 1)))
        return rows, np.hstack(blocks)

    def _inequalities(self):
        n, objective = self.n, self.objective
        parts = []  # (fun, jac) pairs, each returning rows >= 0
        if objective == "peak_torque":
            def peak_rows(z, jacobian):
                at = self.at(z)
                s = z[n]
                rows = np.concatenate([s - at.tau_a, s + at.tau_a])
                if not jacobian:
                    return rows
                ju = at.tau_a_jacobian * self.span
                ones = np.ones((at.tau_a.size, 1))
                return np.vstack([np.hstack([-ju, ones]), np.hstack([ju, ones])])
            parts.append(peak_rows)
        elif self.tau_bound is not None:
            power = 2 if objective == "time" else 0

            def torque_rows(z, jacobian):
                at = self.at(z)
                rows, jac = self._bounded(at.tau_a, at.tau_a_jacobian if jacobian else None,
                                          z, self.tau_bound, power)
                return jac if jacobian else rows
            parts.append(torque_rows)
        if self.dq_bound is not None:
            power = 1 if objective == "time" else 0

            def speed_rows(z, jacobian):
                at = self.at(z)
                values = np.concatenate([at.dq_a, at.dq_p])
                jac_in = np.vstack([at.dq_a_jacobian, at.dq_p_jacobian]) if jacobian else None
                rows, jac = self._bounded(values, jac_in, z, self.dq_bound, power)
                return jac if jacobian else rows
            parts.append(speed_rows)
        if objective == "time":
            parts.append(self._family_rows)
        return [{"type": "ineq", "fun": (lambda z, f=f: f(z, False)),
                 "jac": (lambda z, f=f: f(z, True))} for f in parts]

    def _family_rows(self, z, jacobian):
        """The family's bounds at the sped-up time tf / w: ramps >= min_ramp, plateaus >=
        RHO_MIN and |beta| <= beta_max after the speed-up (linear in u for each w)."""
        n, orders = self.n, self.family.orders
        w = z[n]
        x = self.vector(z)
        rho, beta = x[:orders], x[orders:]
        tf = self.task.tf
        rows = np.concatenate([0.5 * (tf / self._k - rho) - self.family.min_ramp * w,
                               rho - basis.RHO_MIN * w,
                               self.family.beta_max - w * beta,
                               self.family.beta_max + w * beta])
        if not jacobian:
            return rows
        n_beta = n - orders
        jac = np.zeros((rows.size, n + 1))
        r = np.arange(orders)
        jac[r, r] = -0.5 * self.span[:orders]
        jac[r, n] = -self.family.min_ramp
        jac[orders + r, r] = self.span[:orders]
        jac[orders + r, n] = -basis.RHO_MIN
        b = np.arange(n_beta)
        jac[2 * orders + b, orders + b] = -w * self.span[orders:]
        jac[2 * orders + b, n] = -beta
        jac[2 * orders + n_beta + b, orders + b] = w * self.span[orders:]
        jac[2 * orders + n_beta + b, n] = beta
        return jac

    def _bounds(self):
        unit = [(0.0, 1.0)] * self.n
        if self.objective == "peak_torque":
            return unit + [(0.0, self.tau_bound)]
        if self.objective == "time":
            return unit + [(1.0, None)]
        return unit

    # -- one local search ------------------------------------------------------------
    def solve(self, z0: np.ndarray, iterations: int):
        """SLSQP from the variables ``z0`` (see :meth:`start`): (vector, value, success,
        message, variables, h)."""
        fun, jac = self._fun_jac()
        result = minimize(fun, z0, jac=jac, method="SLSQP", bounds=self._bounds(),
                          constraints=[self._landing(), *self._inequalities()],
                          options={"maxiter": iterations, "ftol": _FTOL})
        z = result.x
        h = float(np.abs(self.at(z).residuals).sum())
        return self.vector(z), self.value(z), bool(result.success), str(result.message), z, h

    def value(self, z: np.ndarray) -> float:
        """The objective in its unit: N m, N^2 m^2 s or s."""
        at = self.at(z)
        if self.objective == "effort":
            return float(self._weights @ at.tau_a ** 2)
        if self.objective == "peak_torque":
            return float(np.abs(at.tau_a).max())
        return self.task.tf / z[self.n]


def optimal_search(task: Task, objective: str, family: basis.Family = basis.PAPER_FAMILY,
                   limits: Limits | None = None, seed: int = 0,
                   settings: Mapping[str, object] | None = None,
                   callback: ProgressCallback | None = None) -> Optimum:
    """Search the best plan of ``family`` for one objective.

    Parameters
    ----------
    task : Task
    objective : {"peak_torque", "effort", "time"}
    family : basis.Family, default the paper's
    limits : Limits, optional
        ``tau_max`` is required for "time".
    seed : int, default 0
        Seeds the landed starts; the same seed gives the same optimum, bit for bit.
    settings : mapping, optional
        :data:`OPTIMAL_SETTINGS` and the polish's settings
        (:data:`ptlum.planner.optimize.DEFAULT_SETTINGS`); unnamed ones take defaults.
    callback : callable, optional
        ``callback(iteration, best value, evaluations)`` after every local search.

    Returns
    -------
    Optimum
        The best vector found; landed within the polish's ``h_tol`` on the accurate
        grid unless no start landed within the bounds (then ``starts`` is 0 and ``p`` the
        polish's best point, for the caller to report).

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> task = Task("pendubot", arm, (2.8, 1.9), (2.01, 0.94), 3.0)
    >>> best = optimal_search(task, "peak_torque")

    No motion stops the arm with less than the bang-bang 0.339 N m (collocation); the
    paper's family comes within 50 % of it (0.49 N m):

    >>> best.starts, 0.339 < best.value < 0.339 * 1.5
    (8, True)
    """
    limits = _checked_objective(task, objective, limits)
    merged = check_settings("default", settings or {}, objective)
    polish_settings = {k: v for k, v in merged.items() if k not in OPTIMAL_SETTINGS}
    progress = Progress(callback)
    first = _first_family(family, objective, task.tf)
    starts = landed_starts(task, int(merged["landed_starts"]), seed, polish_settings, limits,
                           first, progress)
    if not starts:
        # Nothing landed within the bounds: the polish's best point, for the caller to
        # report how near it came.
        nearest = optimize(task, "polish", seed, polish_settings, limits, family=first)
        return Optimum(embed(nearest.p, family.orders, task.tf, family), task.tf, math.inf,
                       False, "no start landed within the bounds", 0,
                       progress.evaluations + nearest.evaluations, progress.history)
    first_stage = _Local(task, first, objective, limits, progress)
    # Screen every start with a short search (the bad basins are far apart: effort 0.3
    # against 0.6, 2.4, 3.3 on sim1_pp), then search the best few to the end.
    screened = []
    for p in starts:
        screened.append(first_stage.solve(first_stage.start(p),
                                          int(merged["screen_iterations"])))
        _report(progress, screened[-1][1])
    screened.sort(key=lambda entry: (entry[5] > _NEAR_LANDED, entry[1]))
    full = int(merged["local_iterations"])
    if family.orders > first.orders:
        stage = _Local(task, family, objective, limits, progress)
        seeds = [stage.start_from(first_stage, entry[4])
                 for entry in screened[:int(merged["refine"])]]
    else:
        stage = first_stage
        seeds = [entry[4] for entry in screened[:int(merged["refine"])]]
    finished = []
    for z0 in seeds:
        finished.append(stage.solve(z0, full))
        _report(progress, finished[-1][1])
    # The best that landed, or failing that the nearest to landing.
    x, value, success, message, z = min(finished, key=lambda e: (e[5] > _NEAR_LANDED, e[1]))[:5]
    x, tf, value = _finish(task, family, objective, limits, x, z, value,
                           float(merged["h_tol"]), progress)
    return Optimum(x, tf, float(value), success, message, len(starts), progress.evaluations,
                   progress.history)


def improve(task: Task, objective: str, p, family: basis.Family = basis.PAPER_FAMILY,
            limits: Limits | None = None, iterations: int = OPTIMAL_SETTINGS["local_iterations"],
            h_tol: float | None = None) -> Optimum:
    """One local search for the optimum from a given vector: :func:`optimal_search` without
    its multistart.

    SLSQP on the objective with the landing as equalities, from ``p``, then the landing
    made exact on the accurate grid. ``p`` need not land: a vector that landed a nearby
    task (a start moved a little, a slightly other tf) is the intended start, which is how
    a family of tasks is followed by continuation (``benchmarks/study_recovery_library.py``
    follows the least-peak recovery from rest as the passive joint's start velocity grows).

    Parameters
    ----------
    task : Task
    objective : {"peak_torque", "effort", "time"}
    p : array_like, shape (family.n_params,)
        The start.
    family : basis.Family, default the paper's
    limits : Limits, optional
        ``tau_max`` is required for "time".
    iterations : int, default OPTIMAL_SETTINGS["local_iterations"]
        SLSQP's iteration cap.
    h_tol : float, optional
        The landing's tolerance (default the polish's, ``DEFAULT_SETTINGS``).

    Returns
    -------
    Optimum
        ``starts`` is 1. When the search ends away from a landing (h above 1e-4 on its
        grid, or above ``h_tol`` once landed) ``value`` is inf, ``converged`` False and
        ``message`` says how far it came; ``p`` is then the nearest point.

    Raises
    ------
    ValueError
        An unknown objective, "time" without ``tau_max`` or from a moving start, or a
        ``p`` not of the family's size.

    Examples
    --------
    The least peak near the paper's own plan of sim1_pp, from its Table 3 vector (whose
    peak is 2.45 N m): a local optimum, above the multistart's 0.49 N m (:func:`optimal_search`):

    >>> from ptlum.plant import PlantParams
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> task = Task("pendubot", arm, (2.8, 1.9), (2.01, 0.94), 3.0)
    >>> table3 = [1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804]
    >>> best = improve(task, "peak_torque", table3)
    >>> best.converged, round(best.value, 2)
    (True, 0.75)
    """
    limits = _checked_objective(task, objective, limits)
    p = np.asarray(p, dtype=float)
    if p.shape != (family.n_params,):
        raise ValueError(f"p must have the family's {family.n_params} parameters, got shape "
                         f"{p.shape}")
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
        raise ValueError(f"iterations must be an integer >= 1, got {iterations!r}")
    progress = Progress(None)
    local = _Local(task, family, objective, limits, progress)
    x, value, success, message, z, h = local.solve(local.start(p), iterations)
    if h > _NEAR_LANDED:
        return Optimum(x, task.tf, math.inf, False, f"did not land: h = {h:.3g} ({message})",
                       1, progress.evaluations, progress.history)
    h_tol = float(DEFAULT_SETTINGS["polish"]["h_tol"] if h_tol is None else h_tol)
    x, tf, value = _finish(task, family, objective, limits, x, z, value, h_tol, progress)
    # h as the landing measures it (the residuals at tf, the sensitivities' grid).
    timed = replace(task, tf=tf)
    landed = float(np.abs(kernel.evaluate_sensitivities(timed, x, np.array([tf])).residuals).sum())
    if not landed <= h_tol:
        return Optimum(x, tf, math.inf, False, f"did not land: h = {landed:.3g} after the "
                       f"landing ({message})", 1, progress.evaluations, progress.history)
    return Optimum(x, tf, float(value), success, message, 1, progress.evaluations,
                   progress.history)


def _checked_objective(task: Task, objective: str, limits: Limits | None) -> Limits:
    """The limits (default none), or ValueError for an objective the task cannot have."""
    if objective not in OBJECTIVES[1:]:
        raise ValueError(f"unknown objective {objective!r}; expected one of "
                         f"{', '.join(OBJECTIVES[1:])}")
    limits = limits or Limits()
    if objective == "time" and limits.tau_max is None:
        raise ValueError('objective "time" needs tau_max, the torque it is timed against')
    if objective == "time" and task.moving:
        # The speed-up that times a motion scales the bases, not the measured start.
        raise ValueError('objective "time" plans from rest; this task starts moving')
    return limits


def _first_family(family: basis.Family, objective: str, tf: float) -> basis.Family:
    """The family of the landed starts and their screening: the first three orders, and,
    but for the least time, ramps of at least the paper's 0.25 s where tf allows.

    Short ramps make the first stage's landed plans spiky and their basins worse: on
    sim1_pp with K = 5 and 0.05 s ramps, the 8 starts of seed 8 all screened at effort
    3.3 or more, and that seed's optimum was 2.29 against 0.27 for the others. Every
    motion of the longer ramps is one of the whole family's. The least time is ranked by
    how far the ramps let a motion speed up, so its first stage keeps the family's ramps.
    """
    first = replace(family, orders=min(family.orders, _FIRST_ORDERS))
    gentle = replace(first, min_ramp=max(first.min_ramp, basis.PAPER_FAMILY.min_ramp))
    if objective != "time" and tf > gentle.min_tf:
        return gentle
    return first


def _finish(task: Task, family: basis.Family, objective: str, limits: Limits, x, z,
            value: float, h_tol: float, progress: Progress):
    """The optimum of a local search (its vector ``x`` and search point ``z``) as a
    motion: for the least time sped up to the time ``z`` found, then landed within the
    polish's h_tol (SLSQP stops near it, not on it) and, for the least time, slowed down
    to keep the torque bound on the reference grid. Returns (x, tf, value)."""
    tf = task.tf
    if objective == "time":
        x, tf = speed_up(x, z[-1], task.tf)
    timed = replace(task, tf=tf)
    x = _land(timed, family, x, h_tol, progress)
    if objective == "time":
        # Slowing a motion by w divides its torque by w^2 (docs/optimal.md) and only
        # loosens the family's bounds, so it keeps the landing. The peak is sampled on
        # the reference grid and at every breakpoint, where the torque has a kink and
        # often its peak; a sample moves with the grid, hence a few rounds.
        for _ in range(_SLOW_DOWNS):
            samples = kernel.reference_times(x, tf, timed)
            peak = float(np.abs(kernel.passive_trajectory(timed, x, samples).tau_a).max())
            if peak <= limits.tau_max:
                break
            x, tf = speed_up(x, math.sqrt(limits.tau_max / peak) * (1.0 - 1e-6), tf)
            x = np.clip(x, *family.bounds(tf))
            timed = replace(task, tf=tf)
        value = tf
    return x, tf, value


def _land(task: Task, family: basis.Family, x, h_tol: float, progress: Progress):
    """Gauss-Newton on the three residuals alone, the Jacobian from the sensitivities."""
    from scipy.optimize import least_squares

    lower, upper = family.bounds(task.tf)
    x = np.clip(x, lower, upper)
    end = np.array([task.tf])
    cache: dict[bytes, kernel.Sensitivities] = {}

    def at(p):
        key = p.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = kernel.evaluate_sensitivities(task, p, end)
            progress.evaluations += 1
        return cache[key]

    if float(np.abs(at(x).residuals).sum()) <= h_tol:
        return x
    # At the family's shortest tf the last plateau has a range of one point: held.
    free = upper - lower > 1e-12

    def full(y):
        p = x.copy()
        p[free] = y
        return p

    # dogbox scaled by the Jacobian lands most optima in a few evaluations (sim1_pp, K = 8:
    # 5, to 1e-14) but from some, with betas on their bounds, its first step is projected
    # to nothing and it stops at once (K = 6: h stays 6.6e-5); trf then gets there, more
    # slowly (to 5e-10 in 100).
    for method, scale in (("dogbox", "jac"), ("trf", 1.0)):
        fit = least_squares(lambda y: at(full(y)).residuals, x[free],
                            jac=lambda y: at(full(y)).residuals_jacobian[:, free],
                            bounds=(lower[free], upper[free]), method=method, x_scale=scale,
                            max_nfev=_LANDING_NFEV, ftol=1e-15, xtol=1e-15, gtol=1e-15)
        x = np.clip(full(fit.x), lower, upper)
        if float(np.abs(at(x).residuals).sum()) <= h_tol:
            break
    return x


def _landing_rows(task: Task) -> np.ndarray:
    """The residuals SLSQP holds to zero as equalities: independent ones only.

    The Acrobot's landing is its active joint's alone. From rest its momentum stays zero,
    so ``dq1 = -(m12(q2) / m11(q2)) dq2`` (docs/constraint.md): q1(tf) is a function of
    q2(tf) whatever the path, and dq1(tf) a multiple of dq2(tf), which every vector of the
    family brings to zero. Those two rows are a copy of the first and rounding noise, and
    SLSQP, handed rank-deficient equalities, takes steps too short to move (measured on
    sim2_pa: least peak stuck at its starts, 29.2 N m, above the landed plan's 27.2). The
    target is on the reachable curve (planning checks it), and the final landing fits all
    three.
    """
    return np.arange(1 if task.system is System.ACROBOT else 3)


def _report(progress: Progress, value: float) -> None:
    progress.best_score = min(progress.best_score, value)
    progress.report()
