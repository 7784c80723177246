"""Metaheuristic search for the nine trajectory parameters (``docs/basis.md``), one interface.

Methods (the ``method`` of a config):

``pso``
    The paper's particle swarm exactly: positions uniform in the bounds, zero initial
    velocities, ``v <- w v + c1 r1 (pbest - p) + c2 r2 (gbest - p)``, ``p <- p + v``
    clipped to the bounds, N particles, G iterations, stop once the best h < h_min.
``cmaes``
    CMA-ES from the :mod:`cma` package, on coordinates scaled to the unit box; the
    whole population is evaluated in one kernel call.
``de``
    scipy's differential evolution, vectorised over the population.
``polish``
    scipy ``least_squares`` (dogbox trust region, within the bounds) on the three
    residuals, from random starting points (and any warm starts first); the Jacobian is
    a forward difference whose ten evaluations go to the kernel as one swarm, or, asked
    for, the kernel's forward sensitivities.
``pso+polish``, ``cmaes+polish``, ``de+polish``
    The global method, then the polish from its best points.
``projection``
    The Acrobot only, whose passive joint lands wherever the active one does when the
    target is on its reachable curve (``docs/constraint.md``): random points projected
    onto the active joint's landing condition, linear in the betas
    (:func:`basis.with_displacement`), evaluated in batches of 64 (one kernel call
    each) until a batch has a landing point within the limits, at most ``pool``: its
    landing point of least effort (the integral of tau_a^2). When none keeps the limits,
    the polish from the projected points of least excess.
``default``
    The combination measured best (benchmarks/bench_planner.py): see :data:`DEFAULT_METHOD`.

Limits (peak |tau_a|, peak |dq|) enter every method as a penalty on the relative excess
(the kernel measures the peaks along its grid at no extra cost), and the polish sees the
same excess as extra residuals. Every method is deterministic for a given seed: its
randomness comes from one ``numpy.random.Generator`` seeded by the seed.

Why the module is long (about 830 lines): every method searches the same problem through
one interface (bounds, limits, the kernel's swarm evaluation, the polish that lands,
progress and the result), and the landed starts of the optimal objectives and the
projection's fallback are that polish too; apart, each method would carry its own copy.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ptlum.plant import System

from . import basis, kernel
from .task import Task

__all__ = [
    "METHODS",
    "JACOBIANS",
    "DEFAULT_METHOD",
    "DEFAULT_SETTINGS",
    "INTEGER_SETTINGS",
    "Limits",
    "SearchResult",
    "Objective",
    "Progress",
    "optimize",
    "landed_starts",
    "resolve_method",
    "check_settings",
    "check_jacobian",
    "check_method_system",
    "default_tolerance",
    "DEFAULT_TOLERANCE",
]

#: The combination ``default`` stands for (measured in benchmarks/bench_planner.py).
DEFAULT_METHOD = "polish"

#: Every method's settings and their defaults. ``pso`` defaults are the paper's.
DEFAULT_SETTINGS: dict[str, dict[str, object]] = {
    "pso": {"particles": 100, "iterations": 100, "w": 0.8, "c1": 1.5, "c2": 1.5,
            "h_min": 5e-4},
    "cmaes": {"popsize": 16, "iterations": 300, "sigma0": 0.3, "h_min": 1e-3},
    "de": {"popsize": 10, "iterations": 300, "mutation": 0.7, "recombination": 0.9,
           "h_min": 1e-3},
    "polish": {"starts": 40, "max_nfev": 20, "h_tol": 1e-9, "candidates": 8},
    "projection": {"pool": 256},
    # Not a method: the search of the optimal objectives (ptlum.planner.optimal), which
    # lands its starts with the polish.
    "optimal": {"landed_starts": 8, "screen_iterations": 25, "refine": 2,
                "local_iterations": 200},
}
#: Settings shared by every method. ``tolerance`` is the h a plan must reach to count as
#: landed (None: the method's default, see :func:`default_tolerance`).
COMMON_SETTINGS: dict[str, object] = {"search_max_step": 0.03, "tolerance": None}
#: The landing tolerance of a search that ends with the least-squares polish.
DEFAULT_TOLERANCE = 1e-6

METHODS = ("default", "pso", "cmaes", "de", "polish", "pso+polish", "cmaes+polish",
           "de+polish", "projection")
#: How the polish may get its Jacobian (:func:`optimize`).
JACOBIANS = ("differences", "sensitivities")

#: The settings that are integers (the rest are floats).
INTEGER_SETTINGS = frozenset({"particles", "iterations", "popsize", "starts", "max_nfev",
                              "candidates", "landed_starts", "screen_iterations", "refine",
                              "local_iterations", "pool"})
#: Ranges the libraries behind a method require: (method part, setting) -> (low, high).
_RANGES = {("cmaes", "popsize"): (2, math.inf), ("de", "mutation"): (0.0, 2.0),
           ("de", "recombination"): (0.0, 1.0)}

ProgressCallback = Callable[[int, float, int], None]


def resolve_method(method: str) -> tuple[str | None, bool]:
    """Split a method name into its global part and whether a polish follows.

    Parameters
    ----------
    method : str
        One of :data:`METHODS`.

    Returns
    -------
    global_method : str or None
        "pso", "cmaes", "de", "projection" or None (polish only).
    polish : bool

    Examples
    --------
    >>> resolve_method("cmaes+polish")
    ('cmaes', True)
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    if method == "default":
        method = DEFAULT_METHOD
    if method == "polish":
        return None, True
    if method == "projection":  # its fallback is the polish
        return method, True
    head, _, tail = method.partition("+")
    return head, tail == "polish"


def default_tolerance(method: str, settings: Mapping[str, object]) -> float:
    """The h a plan of ``method`` must reach to count as landed, unless configured.

    A search that ends with the least-squares polish aims at :data:`DEFAULT_TOLERANCE`;
    a global method alone stops at its own ``h_min`` (the paper's PSO: 5e-4), so that
    is what it is held to.

    Examples
    --------
    >>> default_tolerance("pso", {"h_min": 5e-4}), default_tolerance("default", {})
    (0.0005, 1e-06)
    """
    global_method, polish = resolve_method(method)
    if polish:
        return DEFAULT_TOLERANCE
    return float(settings.get("h_min", DEFAULT_SETTINGS[global_method]["h_min"]))


def check_settings(method: str, settings: Mapping[str, object],
                   objective: str = "land") -> dict[str, object]:
    """Validate optimiser settings for a method and fill in the defaults.

    Parameters
    ----------
    method : str
    settings : mapping
        Any subset of the settings of the method's parts (see :data:`DEFAULT_SETTINGS`)
        and of :data:`COMMON_SETTINGS`.
    objective : str, default "land"
        Any other objective searches with its own multistart, whose settings are
        ``DEFAULT_SETTINGS["optimal"]`` and the polish's; its method must be "default".

    Returns
    -------
    dict
        Every setting the method uses, defaults filled in.

    Raises
    ------
    ValueError
        Naming the setting that is unknown, of the wrong type or out of range.

    Examples
    --------
    >>> check_settings("pso", {"particles": 20})["particles"]
    20
    """
    global_method, polish = resolve_method(method)
    parts = ([global_method] if global_method else []) + (["polish"] if polish else [])
    if objective != "land":
        if method != "default":
            raise ValueError(f"method {method!r} searches for objective 'land' only; "
                             f"objective {objective!r} runs its own multistart (method "
                             f"'default')")
        parts = ["polish", "optimal"]
    # The parts' setting names are distinct: no two parts share a name, so the settings
    # stay flat as in the config's [planner] table.
    allowed: dict[str, object] = dict(COMMON_SETTINGS)
    for part in parts:
        allowed.update(DEFAULT_SETTINGS[part])
    unknown = [k for k in settings if k not in allowed]
    if unknown:
        raise ValueError(f"unknown setting {unknown[0]!r} for method {method!r}; "
                         f"allowed: {', '.join(sorted(allowed))}")
    merged = dict(allowed)
    for key, value in settings.items():
        if key == "tolerance" and value is None:
            continue
        if key in INTEGER_SETTINGS:
            # The projection without its polish: starts = 0.
            least = 0 if (key, global_method) == ("starts", "projection") else 1
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ValueError(f"setting {key!r} must be an integer >= {least}, got "
                                 f"{value!r}")
        else:
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value):
                raise ValueError(f"setting {key!r} must be a finite number, got {value!r}")
            if value < 0.0 or (value == 0.0 and key not in ("w", "c1", "c2", "h_min")):
                raise ValueError(f"setting {key!r} must be > 0, got {value!r}")
            value = float(value)
        for part in parts:
            low, high = _RANGES.get((part, key), (-math.inf, math.inf))
            if not low <= value <= high:
                raise ValueError(f"setting {key!r} of {part} must lie in [{low:g}, {high:g}], "
                                 f"got {value!r}")
        merged[key] = value
    if merged["tolerance"] is None:
        merged["tolerance"] = default_tolerance(method, merged)
    if objective != "land" and merged["refine"] > merged["landed_starts"]:
        raise ValueError(f"setting 'refine' ({merged['refine']}) must be at most "
                         f"'landed_starts' ({merged['landed_starts']})")
    return merged


@dataclass(frozen=True)
class Limits:
    """Bounds on the planned motion, checked by inverse dynamics of the planned motion.

    Parameters
    ----------
    tau_max : float or None
        Bound on the peak |tau_a| of the active joint (N m).
    dq_max : float or None
        Bound on the peak |dq| of both joints (rad/s).
    margin : float, default 0.01
        The search aims this fraction inside each bound, because it sees the peaks
        on its coarser grid only; the final check uses the exact bound.

    Examples
    --------
    >>> Limits(tau_max=3.0).excess(np.array([3.3]), np.zeros((1, 2)))
    array([0.11111111])
    """

    tau_max: float | None = None
    dq_max: float | None = None
    margin: float = 0.01

    def __post_init__(self) -> None:
        for name in ("tau_max", "dq_max"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")

    @property
    def active(self) -> bool:
        return self.tau_max is not None or self.dq_max is not None

    def within(self, peak_tau: float, peak_dq) -> bool:
        """Whether one plan's peaks keep the bounds themselves (not the search's inset)."""
        if self.tau_max is not None and peak_tau > self.tau_max:
            return False
        return not (self.dq_max is not None and np.any(np.asarray(peak_dq) > self.dq_max))

    def _inset(self, bound: float) -> float:
        """The bound the search aims at: ``margin`` inside ``bound``."""
        return bound * (1.0 - self.margin)

    def excess(self, peak_tau: np.ndarray, peak_dq: np.ndarray) -> np.ndarray:
        """Relative excess over the search's (inset) bounds, summed; 0 when within."""
        total = np.zeros(np.shape(peak_tau))
        if self.tau_max is not None:
            total += np.maximum(0.0, peak_tau / self._inset(self.tau_max) - 1.0)
        if self.dq_max is not None:
            total += np.maximum(0.0, peak_dq / self._inset(self.dq_max) - 1.0).sum(axis=-1)
        return total

    def excess_terms(self, peak_tau: np.ndarray, peak_dq: np.ndarray) -> np.ndarray:
        """The excess per bound, shape (N, 3): tau, dq1, dq2 (for the polish residuals)."""
        terms = np.zeros((np.shape(peak_tau)[0], 3))
        if self.tau_max is not None:
            terms[:, 0] = np.maximum(0.0, peak_tau / self._inset(self.tau_max) - 1.0)
        if self.dq_max is not None:
            terms[:, 1:] = np.maximum(0.0, peak_dq / self._inset(self.dq_max) - 1.0)
        return terms

    def excess_terms_jacobian(self, terms: np.ndarray, peaks_jacobian: np.ndarray,
                              active: int) -> np.ndarray:
        """The derivatives of one point's :meth:`excess_terms` ``terms`` (3,), from the
        peaks' derivatives (rows |tau_a|, |dq_a|, |dq_p|, as
        :attr:`ptlum.planner.kernel.Sensitivities.peaks_jacobian`): shape (3, n), zero
        where a bound is met (the term is flat there)."""
        rows = np.zeros((3, peaks_jacobian.shape[1]))
        if self.tau_max is not None and terms[0] > 0.0:
            rows[0] = peaks_jacobian[0] / self._inset(self.tau_max)
        if self.dq_max is not None:
            for joint in (0, 1):
                if terms[1 + joint] > 0.0:
                    peak = 1 if joint == active else 2
                    rows[1 + joint] = peaks_jacobian[peak] / self._inset(self.dq_max)
        return rows


class Progress:
    """Evaluation count and progress history shared by every phase of one search.

    Parameters
    ----------
    callback : callable, optional
        ``callback(iteration, best_score, evaluations)`` at every :meth:`report`.
    """

    def __init__(self, callback: ProgressCallback | None = None):
        self.callback = callback
        self.evaluations = 0
        self.iteration = 0
        self.best_score = math.inf
        self.history: list[tuple[int, float, int]] = []

    def report(self) -> None:
        """One progress step: record (iteration, best score, evaluations), call back."""
        self.iteration += 1
        entry = (self.iteration, self.best_score, self.evaluations)
        self.history.append(entry)
        if self.callback is not None:
            self.callback(*entry)


class Objective:
    """The search's view of the kernel on one grid: counts evaluations, keeps the best.

    Parameters
    ----------
    task : Task
    limits : Limits
    max_step : float
        Largest kernel step for this phase (s).
    progress : Progress, optional
        Shared with the other phases of the same search.

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> task = Task("pendubot", arm, (2.8, 1.9), (2.01, 0.94), 3.0)
    >>> table3 = [1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804]
    >>> objective = Objective(task, Limits(), 0.03)
    >>> score = objective(np.array([table3]))
    >>> objective.progress.evaluations
    1
    """

    def __init__(self, task: Task, limits: Limits, max_step: float,
                 progress: Progress | None = None):
        self.task = task
        self.limits = limits
        self.max_step = max_step
        self.progress = progress or Progress()
        self.best_score = math.inf
        self.best_h = math.inf
        self.best_p: np.ndarray | None = None

    def evaluate(self, P: np.ndarray) -> kernel.SwarmEvaluation:
        """Kernel evaluation of a swarm (counted), best point updated."""
        P = np.atleast_2d(P)
        result = kernel.evaluate_swarm(self.task, P, self.max_step)
        self.progress.evaluations += P.shape[0]
        score = self.score(result)
        best = int(np.argmin(score))
        if score[best] < self.best_score:
            self.best_score = float(score[best])
            self.best_h = float(result.h[best])
            self.best_p = P[best].copy()
            self.progress.best_score = min(self.progress.best_score, self.best_score)
        return result

    def score(self, result: kernel.SwarmEvaluation) -> np.ndarray:
        """Fitness h plus the limits' excess (a violated bound costs its relative excess)."""
        if not self.limits.active:
            return result.h
        return result.h + self.limits.excess(result.peak_abs_tau_a, result.peak_abs_dq)

    def __call__(self, P: np.ndarray) -> np.ndarray:
        return self.score(self.evaluate(P))

    def report(self) -> None:
        """One progress step of the shared :class:`Progress`."""
        self.progress.report()


@dataclass
class SearchResult:
    """What a search returns.

    Attributes
    ----------
    p : ndarray, shape (n,) or None
        Best parameter vector (its score is the lowest seen). None only from the
        projection without its polish when no point of its pool reaches the active
        joint's target (:func:`~ptlum.planner.plan_task` refuses that task).
    score : float
        Its h plus the limits' excess.
    evaluations : int
        Kernel evaluations spent (one per particle per call).
    history : list of (iteration, best score, evaluations)
    """

    p: np.ndarray
    score: float
    evaluations: int
    history: list[tuple[int, float, int]] = field(default_factory=list)


def _pso(objective: Objective, rng: np.random.Generator, lower, upper, settings) -> None:
    n, dim = int(settings["particles"]), lower.size
    position = lower + (upper - lower) * rng.random((n, dim))
    velocity = np.zeros((n, dim))
    score = objective(position)
    best_own, best_own_score = position.copy(), score.copy()
    g = int(np.argmin(best_own_score))
    objective.report()
    for _ in range(int(settings["iterations"])):
        if best_own_score[g] < settings["h_min"]:
            break
        r1 = rng.random((n, dim))
        r2 = rng.random((n, dim))
        velocity = (settings["w"] * velocity + settings["c1"] * r1 * (best_own - position)
                    + settings["c2"] * r2 * (best_own[g] - position))
        position = np.clip(position + velocity, lower, upper)
        score = objective(position)
        better = score < best_own_score
        best_own[better] = position[better]
        best_own_score[better] = score[better]
        g = int(np.argmin(best_own_score))
        objective.report()


def _cmaes(objective: Objective, rng: np.random.Generator, lower, upper, settings) -> None:
    import cma

    span = upper - lower
    options = {
        "bounds": [0.0, 1.0], "popsize": int(settings["popsize"]),
        "maxiter": int(settings["iterations"]), "verbose": -9, "verb_log": 0,
        "verb_disp": 0, "tolfun": 0.0, "tolflatfitness": 10**9,
        # cma draws from numpy's global generator unless given its own; ours keeps the
        # run reproducible and leaves the global state alone ("seed": nan = do not seed).
        "randn": lambda *shape: rng.standard_normal(shape), "seed": np.nan,
    }
    start = rng.random(lower.size)
    strategy = cma.CMAEvolutionStrategy(start, float(settings["sigma0"]), options)
    while not strategy.stop():
        unit = np.asarray(strategy.ask())
        score = objective(lower + span * np.clip(unit, 0.0, 1.0))
        strategy.tell(list(unit), score.tolist())
        objective.report()
        if objective.best_score < settings["h_min"]:
            break


def _de(objective: Objective, rng: np.random.Generator, lower, upper, settings) -> None:
    from scipy.optimize import differential_evolution

    class _Reached(Exception):
        pass

    def population_score(x):  # scipy passes (9, S) when vectorized
        return objective(np.ascontiguousarray(np.asarray(x).T))

    def progress(intermediate_result):
        objective.report()
        return bool(objective.best_score < settings["h_min"])

    differential_evolution(
        population_score, list(zip(lower, upper, strict=True)),
        popsize=int(settings["popsize"]), maxiter=int(settings["iterations"]),
        mutation=float(settings["mutation"]), recombination=float(settings["recombination"]),
        rng=rng, polish=False, vectorized=True, updating="deferred", tol=0.0, atol=0.0,
        callback=progress, init="latinhypercube",
    )


_GLOBAL = {"pso": _pso, "cmaes": _cmaes, "de": _de}


#: A coarse polish that ends below this score is polished again on the accurate grid.
_PROMISING = 1e-4
#: Residual evaluations of the accurate-grid polish (it starts within the grid error).
_FINE_NFEV = 12
#: Relative forward-difference step of the polish's Jacobian.
_FD_STEP = 1e-5


def _polish_from(limits: Limits, x0: np.ndarray, lower, upper, max_nfev: int,
                 objective: Objective, jacobian: str = "differences") -> tuple[np.ndarray, float]:
    """least_squares on [residuals, limit excess] from x0; returns (p, score)."""
    from scipy.optimize import least_squares

    # "dogbox", not "trf": the solutions often sit on or near the bounds (rho at its
    # largest, betas at +-4), where trf's reflective scaling shrinks the steps until it
    # stalls (measured: trf stuck at h ~ 5e-5 where dogbox reached 1e-14 in 5 steps).
    # Forward-difference steps: large enough that the kernel's grid (its step count
    # changes when a breakpoint moves, a jump at the level of the grid's error) adds no
    # visible noise to the derivative; the truncation error, ~1e-5 relative, only slows
    # Gauss-Newton to a linear rate of about 1e-5 per iteration.
    steps = _FD_STEP * np.maximum(1.0, np.abs(upper - lower))

    def residual_rows(result: kernel.SwarmEvaluation) -> np.ndarray:
        if not limits.active:
            return result.residuals
        terms = limits.excess_terms(result.peak_abs_tau_a, result.peak_abs_dq)
        return np.hstack([result.residuals, terms])

    cache: dict[bytes, np.ndarray] = {}

    def fun(x):
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = residual_rows(objective.evaluate(x[None, :]))[0]
        objective.report()
        return cache[key]

    def differences(x):
        # All nine perturbed points in one kernel call; step inward at an upper bound.
        direction = np.where(x + steps > upper, -1.0, 1.0)
        delta = direction * steps
        P = np.vstack([x, x + np.diag(delta)])
        rows = residual_rows(objective.evaluate(P))
        return ((rows[1:] - rows[0]) / delta[:, None]).T

    def sensitivities(x):
        # The derivatives from the kernel's forward sensitivities, on the objective's own
        # grid (about two evaluations' cost, against n + 1): the residuals', and the
        # limits' rows through the peaks' (flat where a bound is met).
        result = kernel.evaluate_sensitivities(objective.task, x, [objective.task.tf],
                                               objective.max_step)
        objective.progress.evaluations += 1
        if not limits.active:
            return result.residuals_jacobian
        rows = limits.excess_terms_jacobian(fun(x)[3:], result.peaks_jacobian,
                                            objective.task.system.active)
        return np.vstack([result.residuals_jacobian, rows])

    jac = sensitivities if jacobian == "sensitivities" else differences

    x0 = np.clip(x0, lower, upper)
    solution = least_squares(fun, x0, jac=jac, bounds=(lower, upper), method="dogbox",
                             ftol=1e-15, xtol=1e-15, gtol=1e-15,
                             max_nfev=max_nfev)
    p = np.clip(solution.x, lower, upper)
    final = objective.evaluate(p[None, :])
    return p, float(objective.score(final)[0])


def _random_starts(rng: np.random.Generator, lower, upper, count: int) -> np.ndarray:
    return lower + (upper - lower) * rng.random((count, lower.size))


def optimize(task: Task, method: str = "default", seed: int = 0,
             settings: Mapping[str, object] | None = None, limits: Limits | None = None,
             callback: ProgressCallback | None = None,
             accept: Callable[[np.ndarray], bool] | None = None,
             family: basis.Family = basis.PAPER_FAMILY,
             initial: Sequence[np.ndarray] = (),
             jacobian: str = "differences") -> SearchResult:
    """Search the parameters that bring the task's passive joint to rest on target.

    Parameters
    ----------
    task : Task
    method : str, default "default"
        One of :data:`METHODS`.
    seed : int, default 0
        Seed of the method's random generator; the same seed gives the same result.
    settings : mapping, optional
        Optimiser settings (see :data:`DEFAULT_SETTINGS`); unnamed ones take defaults.
    limits : Limits, optional
        Peak torque and velocity bounds, priced into the search as a penalty.
    callback : callable, optional
        ``callback(iteration, best_score, evaluations)`` after every iteration (of the
        global method) or residual evaluation (of the polish).
    accept : callable, optional
        ``accept(p) -> bool``: the final check of a polished point (the planner passes the
        reference-grid limits check). The polish tries further starting points until one
        is accepted and reaches ``h_tol``, or its ``starts`` run out.
    initial : sequence of array_like, optional
        Points the polish tries first (clipped into the family's bounds), before any
        random pool is drawn: a warm start, e.g. a re-plan's previous motion. The pool
        is only drawn if none of them lands, so a landing warm start costs one polish.
        The projection adds them to its pool.
    jacobian : {"differences", "sensitivities"}, default "differences"
        How the polish gets its Jacobian: forward differences (n + 1 points in one
        kernel call), or the kernel's forward sensitivities (residuals and peaks, about
        two evaluations' cost; the limits' rows are flat where a bound is met). The two
        converge to different plans from the same start.
    family : basis.Family, default the paper's
        The search domain (orders, shortest ramp, beta bound).

    Returns
    -------
    SearchResult

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> task = Task("pendubot", arm, (2.8, 1.9), (2.01, 0.94), 3.0)
    >>> result = optimize(task, "pso", seed=1, settings={"particles": 10, "iterations": 3})
    >>> result.evaluations
    40
    """
    config = check_settings(method, settings or {})
    check_jacobian(jacobian)
    check_method_system(method, task.system)
    limits = limits or Limits()
    global_method, polish = resolve_method(method)
    lower, upper = family.bounds(task.tf)
    rng = _generator(seed)
    progress = Progress(callback)
    search = Objective(task, limits, float(config["search_max_step"]), progress)
    fine = Objective(task, limits, kernel.DEFAULT_MAX_STEP, progress)
    warm = [np.clip(np.asarray(x, dtype=float), lower, upper) for x in initial]
    if global_method == "projection":
        landed, candidates = _projection(task, fine, rng, lower, upper, config, accept,
                                         family, warm)
        if landed is not None:
            return SearchResult(*landed, progress.evaluations, progress.history)
        if not config["starts"]:  # no polish, and nothing lands: the best seen
            return SearchResult(fine.best_p, fine.best_score, progress.evaluations,
                                progress.history)
    elif global_method is not None:
        _GLOBAL[global_method](search, rng, lower, upper, config)
    if not polish:
        return SearchResult(search.best_p, search.best_score, progress.evaluations,
                            progress.history)

    starts = int(config["starts"])
    if global_method is None:
        candidates = _lazy(lambda: _pool_candidates(search, rng, lower, upper, starts,
                                                    int(config["candidates"])))
    elif global_method != "projection":
        candidates = [search.best_p] + list(_random_starts(rng, lower, upper, starts - 1))
    candidates = itertools.chain(warm, candidates)
    best_p, best_score = None, math.inf
    for p, score in _polished(candidates, limits, lower, upper, config, search, fine,
                              jacobian):
        if score < best_score and (accept is None or accept(p)):
            best_p, best_score = p, score
        if best_score <= config["h_tol"]:
            break
    if best_p is None:  # nothing accepted: return the best seen, the caller reports why
        best_p, best_score = (fine.best_p, fine.best_score) if fine.best_p is not None \
            else (search.best_p, search.best_score)
    return SearchResult(best_p, best_score, progress.evaluations, progress.history)


def _projection(task: Task, fine: Objective, rng, lower, upper, config, accept,
                family: basis.Family, warm: Sequence[np.ndarray] = ()):
    """The ``projection`` method: ``((p, score), [])`` with the landing point of least
    effort within the limits, from the first batch of random points moved onto
    the active joint's landing condition that has one, or ``(None, starts)`` with the
    polish's starts, the projected points of least score. With ``starts = 0`` (no
    polish) it returns the landing point of least excess over the limits in their place,
    for the caller to take or refuse, or ``(None, [])`` when no point lands.

    For the Acrobot with its target on the reachable curve, p1 stays 0 and q1 follows
    q2 along the curve (``docs/constraint.md``): once q2 lands at rest, q1 does, so the
    passive residuals are the kernel's integration error whatever the motion, and only
    the limits are left to search. Of the landing points the least effort (the integral
    of tau_a^2): on sim1_pa's delay levels its re-plans landed 18 of 21 against 6 for
    the least peak |tau_a| (which keeps more torque in hand but moves harder) and 10-11
    for the polish.
    """
    # What the bases must move: the task's displacement less a moving start's term.
    displacement = task.q_ad - task.q_a0
    if task.moving:
        displacement -= float(basis.start_term(np.array([task.tf]), task.dq_a0,
                                               task.start_decay)[0][0])
    # Warm starts (already within the bounds) join the first batch: a re-plan's current
    # motion moved onto the new landing condition may keep the limits where random
    # points do not.
    batch = list(warm)
    seen, scores, residuals = [], [], []
    for drawn in range(0, int(config["pool"]), _PROJECTION_BATCH):
        count = min(_PROJECTION_BATCH, int(config["pool"]) - drawn)
        pool = np.vstack(batch + [_random_starts(rng, lower, upper, count)])
        batch = []
        points, reached = basis.with_displacement(pool, task.tf, displacement, family)
        points = points[reached]
        if not points.size:
            continue
        result = fine.evaluate(points)
        score = fine.score(result)
        # A score above h is a limit's excess.
        landing = np.flatnonzero((result.h <= float(config["tolerance"]))
                                 & (score <= result.h))
        for i in landing[np.argsort(result.effort[landing], kind="stable")]:
            if accept is None or accept(points[i]):
                return (points[i].copy(), float(score[i])), []
        seen.append(points)
        scores.append(score)
        residuals.append(result.h)
    if not seen:
        return None, []
    points, score = np.vstack(seen), np.concatenate(scores)
    if not config["starts"]:
        # No polish: the landing point of least excess over the limits, if any lands.
        landing = np.flatnonzero(np.concatenate(residuals) <= float(config["tolerance"]))
        if not landing.size:
            return None, []
        least = landing[np.argmin(score[landing])]
        return (points[least].copy(), float(score[least])), []
    return None, list(points[np.argsort(score, kind="stable")[:int(config["starts"])]])


#: Points per kernel call of the projection: 64 find a motion within the torque bound
#: for most Acrobot re-plans (sim1_pa, sim3_pa), in 15-20 ms.
_PROJECTION_BATCH = 64


def landed_starts(task: Task, count: int, seed: int = 0,
                  settings: Mapping[str, object] | None = None, limits: Limits | None = None,
                  family: basis.Family = basis.PAPER_FAMILY,
                  progress: Progress | None = None) -> list[np.ndarray]:
    """Up to ``count`` distinct plans that land, from the polish's multistart.

    The starting points of a search for the best plan (:mod:`ptlum.planner.optimal`): the
    polish of :func:`optimize` from the best points of a random pool, every landed result
    kept instead of the first. Fewer than ``count`` when the pool runs out first.

    Parameters
    ----------
    task : Task
    count : int
        How many landed plans to collect.
    seed : int, default 0
    settings : mapping, optional
        Settings of the ``polish`` method; ``starts`` is raised to ``count`` at least.
    limits : Limits, optional
    family : basis.Family, default the paper's
    progress : Progress, optional
        Shared with the caller's later phases.

    Returns
    -------
    list of ndarray, shape (family.n_params,)
        Each within ``h_tol`` of landing on the accurate grid, in the order found.

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> task = Task("pendubot", arm, (2.8, 1.9), (2.01, 0.94), 3.0)
    >>> len(landed_starts(task, 3))
    3
    """
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ValueError(f"count must be an integer >= 1, got {count!r}")
    config = check_settings("polish", settings or {})
    limits = limits or Limits()
    lower, upper = family.bounds(task.tf)
    rng = _generator(seed)
    progress = progress or Progress()
    search = Objective(task, limits, float(config["search_max_step"]), progress)
    fine = Objective(task, limits, kernel.DEFAULT_MAX_STEP, progress)
    # A pool several times the polish's own: most polished points land somewhere, but
    # some not within the limits.
    pool_starts = max(int(config["starts"]), 4 * count)
    candidates = _pool_candidates(search, rng, lower, upper, pool_starts,
                                  int(config["candidates"]))
    found = []
    for p, score in _polished(candidates, limits, lower, upper, config, search, fine):
        if score <= config["h_tol"]:
            found.append(p)
            if len(found) == count:
                break
    return found


def _lazy(make: Callable[[], list]) -> Iterator:
    """The items of ``make()``, made only when the first is asked for."""
    yield from make()


def check_method_system(method: str, system) -> None:
    """Refuse a method for a system it cannot plan (ValueError): the projection is the
    Acrobot's only.

    Examples
    --------
    >>> check_method_system("projection", "acrobot")
    """
    if method == "projection" and System(system) is not System.ACROBOT:
        raise ValueError("method 'projection' plans the Acrobot only (its passive joint "
                         "lands with the active one); use 'default' for the Pendubot")


def check_jacobian(jacobian: str) -> None:
    """Refuse a ``jacobian`` that is not one of :data:`JACOBIANS` (ValueError)."""
    if jacobian not in JACOBIANS:
        raise ValueError(f"unknown jacobian {jacobian!r}; expected one of "
                         f"{', '.join(JACOBIANS)}")


def _generator(seed) -> np.random.Generator:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    return np.random.default_rng(seed)


def _pool_candidates(search: Objective, rng, lower, upper, starts: int, per_start: int):
    """The ``starts`` lowest coarse scores of a random pool of ``starts * per_start``: the
    same seed draws the same pool, and Gauss-Newton converges best where the residuals
    are small."""
    pool = _random_starts(rng, lower, upper, starts * per_start)
    pool_score = search(pool)
    return list(pool[np.argsort(pool_score, kind="stable")[:starts]])


def _polished(candidates, limits: Limits, lower, upper, config, search: Objective,
              fine: Objective, jacobian: str = "differences"):
    """Yield (p, score) of each candidate that polishes to a promising point.

    Each start is polished on the search's coarse grid first (cheap), and only a
    promising result again on the accurate grid, where the reported h is measured.
    """
    for x0 in candidates:
        p, score = _polish_from(limits, x0, lower, upper, int(config["max_nfev"]), search,
                                jacobian)
        if score > _PROMISING:
            continue
        yield _polish_from(limits, p, lower, upper, _FINE_NFEV, fine, jacobian)
