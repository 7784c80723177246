"""Plans: the planner's result and its file format.

A plan is the trajectory parameters found for a task plus what the co-simulation
and the reader need to trust them: the fitness and residuals (measured on the reference
grid of :data:`ptlum.planner.kernel.REFERENCE_MAX_STEP`), whether that fitness reached
the landing tolerance, the predicted peak |tau_a| and peak |dq| by inverse dynamics of
the planned motion, and how the search went.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ptlum.atomic import write_text_atomic
from ptlum.errors import UsageError
from ptlum.plant import PlantParams, System

from . import basis, kernel
from .optimal import OBJECTIVES
from .optimize import METHODS
from .task import Task

__all__ = ["PLAN_FORMAT", "PLAN_VERSION", "Plan", "save_plan", "load_plan", "plan_from_dict",
           "plan_text", "objective_text"]

PLAN_FORMAT = "ptlum-plan"
#: Version 2 added ``converged`` and ``tolerance``; version 3 the family (``orders``,
#: ``min_ramp``, ``beta_max``) and the objective (``objective``, ``objective_value``,
#: ``optimum_converged``, ``optimum_message``). Versions 1 and 2 still load, as the
#: paper's family and objective "land".
PLAN_VERSION = 3
_READABLE_VERSIONS = (1, 2, 3)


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
    rho : list of float, length K
        The plateaus of orders 1..K.
    beta : list of float, length K(K+1)/2
        [b11, b21, b22, b31, b32, b33, ...].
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
    converged : bool
        The fitness reached ``tolerance`` (a plan kept for study may not have).
    tolerance : float or None
        The landing tolerance the plan was held to (None in version-1 files).
    objective : str
        "land", "peak_torque", "effort" or "time" (:mod:`ptlum.planner.optimal`).
    objective_value : float or None
        The objective's value on the reference grid: peak |tau_a| (N m), the integral of
        tau_a^2 (N^2 m^2 s) or tf (s); None for "land".
    orders : int
        K, the orders of the basis family.
    min_ramp : float
        The family's shortest ramp (s).
    beta_max : float
        The family's bound on every beta (rad/s).
    optimum_converged : bool or None
        The optimum's local search reported convergence (None for "land").
    optimum_message : str or None
        Its message.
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
    converged: bool = True
    tolerance: float | None = None
    objective: str = "land"
    objective_value: float | None = None
    orders: int = 3
    min_ramp: float = basis.MIN_RAMP
    beta_max: float = basis.BETA_MAX
    optimum_converged: bool | None = None
    optimum_message: str | None = None

    @property
    def p(self) -> np.ndarray:
        """The parameter vector [rho1..K, b11, ...], shape (K + K(K+1)/2,)."""
        return np.array(list(self.rho) + list(self.beta), dtype=float)

    @property
    def family(self) -> basis.Family:
        """The basis family the plan was searched in."""
        return basis.Family(self.orders, self.min_ramp, self.beta_max)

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


def save_plan(plan_: Plan, path: str | os.PathLike) -> Path:
    """Write a plan as JSON, atomically (no partial file under the final name).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from ptlum.plant import PlantParams
    >>> from ptlum.planner import plan_task
    >>> task = Task("acrobot", PlantParams(1.0, 1.0, 1.0, 1.0, 0.0833, 0.0833), (0.36, 0.92),
    ...             (0.8, -0.52), 3.0)
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "plan.json"
    >>> saved = save_plan(plan_task(task, snap_to_reachable=True), out)
    >>> load_plan(out).system
    'acrobot'
    """
    return write_text_atomic(path, plan_text(plan_))


def objective_text(plan_: Plan) -> str:
    """The plan's objective and its value, in words.

    Examples
    --------
    >>> plan = plan_from_dict({
    ...     "system": "pendubot", "tf": 3.0, "q0": [2.8, 1.9], "qd": [2.01, 0.94],
    ...     "plant": {"m1": 0.2, "m2": 0.5, "L1": 0.5, "L2": 0.8, "J1": 0.0042, "J2": 0.0267},
    ...     "rho": [1.0, 0.5, 0.01], "beta": [0.0] * 6, "fitness": 0.0,
    ...     "residuals": [0.0] * 3, "method": "default", "seed": 0, "evaluations": 1,
    ...     "wall_s": 1.0, "peak_abs_tau_a": 0.55, "peak_abs_dq": [1.0, 1.0],
    ...     "objective": "effort", "objective_value": 0.30564})
    >>> objective_text(plan)
    'least effort 0.3056 N^2 m^2 s'
    """
    value = plan_.objective_value
    if plan_.objective == "peak_torque":
        return f"least peak |tau_a| {value:.4g} N m"
    if plan_.objective == "effort":
        return f"least effort {value:.4g} N^2 m^2 s"
    if plan_.objective == "time":
        return f"least time tf = {value:.4g} s within tau_max = {plan_.tau_max:g} N m"
    return "lands"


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


def _finite(value) -> bool:
    """A finite double: an integer beyond the doubles' range is not (JSON allows it)."""
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _number(data, key, *, positive=False, optional=False, integer=False):
    value = data.get(key)
    if value is None and optional:
        return None
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, int if integer else int | float):
        raise UsageError(f"field {key!r} must be {kind}, got {value!r}")
    if not integer and not _finite(value):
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
            isinstance(v, bool) or not isinstance(v, int | float) or not _finite(v)
            for v in value):
        raise UsageError(f"field {key!r} must be a list of {length} finite numbers, "
                         f"got {value!r}")
    return [float(v) for v in value]


_REQUIRED = ("system", "plant", "tf", "q0", "qd", "rho", "beta", "fitness", "residuals",
             "method", "seed", "evaluations", "wall_s", "peak_abs_tau_a", "peak_abs_dq")
_OPTIONAL = ("format", "version", "tau_max", "dq_max", "qd_requested", "settings",
             "history", "converged", "tolerance", "objective", "objective_value", "orders",
             "min_ramp", "beta_max", "optimum_converged", "optimum_message")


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
    if data.get("version", PLAN_VERSION) not in _READABLE_VERSIONS:
        raise UsageError(f"field 'version' must be one of "
                         f"{', '.join(map(str, _READABLE_VERSIONS))}, got {data['version']!r}")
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
    orders = data.get("orders", 3)
    if isinstance(orders, bool) or not isinstance(orders, int) or orders < 1:
        raise UsageError(f"field 'orders' must be an integer >= 1, got {orders!r}")
    family = basis.Family(orders, _number(data, "min_ramp", positive=True, optional=True)
                          or basis.MIN_RAMP,
                          _number(data, "beta_max", positive=True, optional=True)
                          or basis.BETA_MAX)
    rho = _numbers(data, "rho", orders)
    beta = _numbers(data, "beta", family.n_params - orders)
    try:
        lower, upper = family.bounds(tf)
    except ValueError as exc:
        raise UsageError(f"field 'tf': {exc}") from None
    p = np.array(rho + beta)
    outside = np.flatnonzero((p < lower - 1e-12) | (p > upper + 1e-12))
    if outside.size:
        i = int(outside[0])
        name, j = ("rho", i) if i < orders else ("beta", i - orders)
        raise UsageError(f"field {name!r}[{j}] = {p[i]} is outside the basis domain "
                         f"[{lower[i]:.4g}, {upper[i]:.4g}] for tf = {tf}")
    objective = data.get("objective", "land")
    if objective not in OBJECTIVES:
        raise UsageError(f"field 'objective' must be one of {', '.join(OBJECTIVES)}, "
                         f"got {objective!r}")
    optimum_converged = data.get("optimum_converged")
    if optimum_converged is not None and not isinstance(optimum_converged, bool):
        raise UsageError(f"field 'optimum_converged' must be true, false or null, "
                         f"got {optimum_converged!r}")
    optimum_message = data.get("optimum_message")
    if optimum_message is not None and not isinstance(optimum_message, str):
        raise UsageError(f"field 'optimum_message' must be a string or null, "
                         f"got {optimum_message!r}")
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
    converged = data.get("converged", True)
    if not isinstance(converged, bool):
        raise UsageError(f"field 'converged' must be true or false, got {converged!r}")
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
        settings=settings, history=history, converged=converged,
        tolerance=_number(data, "tolerance", positive=True, optional=True),
        objective=objective, objective_value=_number(data, "objective_value", optional=True),
        orders=orders, min_ramp=family.min_ramp, beta_max=family.beta_max,
        optimum_converged=optimum_converged, optimum_message=optimum_message,
    )
