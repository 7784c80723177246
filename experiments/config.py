"""Experiment configs: TOML files validated in full before any work starts.

A config names the arm, its parameters, the task, the planner, the controller and the
simulation::

    name = "sim1_pp"
    system = "pendubot"            # "pendubot" (joint 2 passive) | "acrobot" (joint 1 passive)
    [plant]
    m1 = 0.2; m2 = 0.5; L1 = 0.5; L2 = 0.8; J1 = 0.0042; J2 = 0.0267
    implementation = "native"      # optional: "native" | "fmu-cs" | "fmu-me"
    max_step = 1e-3                # optional: largest internal integration step (s)
    [task]
    q0 = [2.80, 1.90]; qd = [2.010, 0.940]; tf = 3.0
    snap_to_reachable = false      # optional, acrobot only
    [planner]
    method = "default"; seed = 0   # plus the method's own settings, tau_max, dq_max
    [controller]
    mu = 0.20; phi = 1.00; eps = 1.30; zeta = 0.01
    [simulation]                   # optional
    duration = 5.0; step = 0.001

Every problem (unknown or missing key, wrong type, out-of-range value, NaN, unknown
system or method) raises :class:`~ptlum.errors.UsageError` naming the key.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

from ptlum.errors import UsageError
from ptlum.fmu import IMPLEMENTATIONS
from ptlum.planner.optimize import METHODS, check_settings
from ptlum.planner.task import Task
from ptlum.plant import PlantParams, SMCGains, System

from .cosim import communication_points

__all__ = [
    "ExperimentConfig",
    "PlannerSpec",
    "SimulationSpec",
    "IMPLEMENTATIONS",
    "load_config",
    "config_from_dict",
    "config_from_text",
]

#: Largest |angle| accepted in q0 and qd (rad): ~160 turns; beyond it a number is a typo.
ANGLE_LIMIT = 1e3
#: Most RK4 substeps per communication step (simulation.step / plant.max_step) accepted.
SUBSTEP_LIMIT = 100_000
_PLANT_KEYS = ("m1", "m2", "L1", "L2", "J1", "J2")


@dataclass(frozen=True)
class PlannerSpec:
    """The ``[planner]`` section.

    Attributes
    ----------
    method : str
    seed : int
    settings : Mapping
        The optimiser's own settings as given (defaults filled in by the planner).
    tau_max, dq_max : float or None
        Limits on the planned motion (N m on the active joint; rad/s on both joints).
    """

    method: str
    seed: int
    settings: Mapping[str, object]
    tau_max: float | None = None
    dq_max: float | None = None


@dataclass(frozen=True)
class SimulationSpec:
    """The ``[simulation]`` section: duration (s) and communication step (s)."""

    duration: float = 5.0
    step: float = 0.001


@dataclass(frozen=True)
class ExperimentConfig:
    """A validated experiment config.

    Attributes
    ----------
    name : str
    system : System
    params : PlantParams
    implementation : str
        "native", "fmu-cs" or "fmu-me".
    max_step : float
        Largest internal integration step of the plant (s).
    task : Task
    snap_to_reachable : bool
    planner : PlannerSpec
    gains : SMCGains
    simulation : SimulationSpec
    source : str
        The TOML text as read (empty when built from a dict).
    path : Path or None
    """

    name: str
    system: System
    params: PlantParams
    implementation: str
    max_step: float
    task: Task
    snap_to_reachable: bool
    planner: PlannerSpec
    gains: SMCGains
    simulation: SimulationSpec
    source: str = ""
    path: Path | None = None

    @property
    def q0(self) -> tuple[float, float]:
        return self.task.q0

    @property
    def qd(self) -> tuple[float, float]:
        return self.task.qd

    @property
    def tf(self) -> float:
        return self.task.tf


_CORE_SECTIONS = ("plant", "task", "planner", "controller", "simulation")
_TOP_KEYS = ("name", "system")


def _reject_unknown(table: dict, allowed, where: str) -> None:
    unknown = [k for k in table if k not in allowed]
    if unknown:
        raise UsageError(f"unknown key {where}{unknown[0]}; expected one of "
                         f"{', '.join(allowed)}")


def _require(table: dict, keys, where: str) -> None:
    missing = [k for k in keys if k not in table]
    if missing:
        raise UsageError(f"missing key {where}{missing[0]}")


def _number(table: dict, key: str, where: str, *, positive=True, allow_zero=False) -> float:
    value = table[key]
    name = f"{where}{key}"
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise UsageError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise UsageError(f"{name} must be finite, got {value!r}")
    if positive and (value < 0 or (value == 0 and not allow_zero)):
        raise UsageError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {value!r}")
    return float(value)


def _pair(table: dict, key: str, where: str) -> tuple[float, float]:
    value = table[key]
    name = f"{where}{key}"
    if not isinstance(value, list) or len(value) != 2:
        raise UsageError(f"{name} must be a list of 2 angles (rad), got {value!r}")
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise UsageError(f"{name} must hold 2 finite numbers, got {value!r}")
        if abs(v) > ANGLE_LIMIT:
            raise UsageError(f"{name} must hold angles within +-{ANGLE_LIMIT:g} rad, "
                             f"got {value!r}")
    return float(value[0]), float(value[1])


def _table(data: dict, name: str, required: bool) -> dict:
    if name not in data:
        if required:
            raise UsageError(f"missing section [{name}]")
        return {}
    table = data[name]
    if not isinstance(table, dict):
        raise UsageError(f"{name} must be a table [{name}], got {table!r}")
    return table


def _plant(table: dict):
    where = "plant."
    _reject_unknown(table, _PLANT_KEYS + ("implementation", "max_step"), where)
    _require(table, _PLANT_KEYS, where)
    values = {k: _number(table, k, where) for k in _PLANT_KEYS}
    implementation = table.get("implementation", "native")
    if implementation not in IMPLEMENTATIONS:
        raise UsageError(f"plant.implementation must be one of "
                         f"{', '.join(map(repr, IMPLEMENTATIONS))}, got {implementation!r}")
    max_step = _number(table, "max_step", where) if "max_step" in table else 1e-3
    return PlantParams(**values), implementation, max_step


def _task_values(table: dict):
    where = "task."
    _reject_unknown(table, ("q0", "qd", "tf", "snap_to_reachable"), where)
    _require(table, ("q0", "qd", "tf"), where)
    q0, qd = _pair(table, "q0", where), _pair(table, "qd", where)
    tf = _number(table, "tf", where)
    if tf / 3.0 - 0.5 <= 0.01:
        raise UsageError(f"task.tf must exceed 1.53 s so that every plateau range of the "
                         f"basis is non-empty, got {tf!r}")
    snap = table.get("snap_to_reachable", False)
    if not isinstance(snap, bool):
        raise UsageError(f"task.snap_to_reachable must be true or false, got {snap!r}")
    return q0, qd, tf, snap


def _planner(table: dict) -> PlannerSpec:
    where = "planner."
    _require(table, ("method", "seed"), where)
    method = table["method"]
    if not isinstance(method, str) or method not in METHODS:
        raise UsageError(f"planner.method must be one of {', '.join(METHODS)}, "
                         f"got {method!r}")
    seed = table["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise UsageError(f"planner.seed must be an integer >= 0, got {seed!r}")
    limits = {k: _number(table, k, where) for k in ("tau_max", "dq_max") if k in table}
    settings = {k: v for k, v in table.items() if k not in ("method", "seed", "tau_max",
                                                             "dq_max")}
    try:
        check_settings(method, settings)
    except ValueError as exc:
        raise UsageError(f"planner: {exc}") from None
    return PlannerSpec(method, seed, MappingProxyType(dict(settings)),
                       limits.get("tau_max"), limits.get("dq_max"))


def _controller(table: dict) -> SMCGains:
    where = "controller."
    keys = ("mu", "phi", "eps", "zeta")
    _reject_unknown(table, keys, where)
    _require(table, keys, where)
    return SMCGains(mu=_number(table, "mu", where), phi=_number(table, "phi", where),
                    eps=_number(table, "eps", where, allow_zero=True),
                    zeta=_number(table, "zeta", where))


def _simulation(table: dict) -> SimulationSpec:
    where = "simulation."
    _reject_unknown(table, ("duration", "step"), where)
    duration = _number(table, "duration", where) if "duration" in table else 5.0
    step = _number(table, "step", where) if "step" in table else 0.001
    if step > duration:
        raise UsageError(f"simulation.step ({step}) must not exceed simulation.duration "
                         f"({duration})")
    communication_points(step, duration)  # a whole number of steps, or UsageError
    return SimulationSpec(duration, step)


def config_from_dict(data: Mapping, source: str = "",
                     path: str | os.PathLike | None = None) -> ExperimentConfig:
    """Validate a config given as nested mappings (as :mod:`tomllib` returns them).

    Parameters
    ----------
    data : mapping
    source : str, optional
        The text it came from, kept for logs.
    path : path-like, optional

    Returns
    -------
    ExperimentConfig

    Raises
    ------
    UsageError
        Naming the first bad key.

    Examples
    --------
    >>> import copy, tomllib, pathlib
    >>> from ptlum.experiments.paper import paper_config
    >>> data = tomllib.loads(paper_config("sim1_pp").read_text())
    >>> data["planner"]["seed"] = 7
    >>> config_from_dict(data).planner.seed
    7
    """
    if not isinstance(data, Mapping):
        raise UsageError(f"a config must be a table, got {type(data).__name__}")
    data = dict(data)
    allowed = _TOP_KEYS + _CORE_SECTIONS
    _reject_unknown(data, allowed, "")
    _require(data, _TOP_KEYS, "")
    name = data["name"]
    if not isinstance(name, str) or not name.strip():
        raise UsageError(f"name must be a non-empty string, got {name!r}")
    try:
        system = System.parse(data["system"]) if isinstance(data["system"], str) else None
    except ValueError:
        system = None
    if system is None:
        raise UsageError(f"system must be 'pendubot' or 'acrobot', got {data['system']!r}")
    params, implementation, max_step = _plant(_table(data, "plant", True))
    q0, qd, tf, snap = _task_values(_table(data, "task", True))
    if snap and system is not System.ACROBOT:
        raise UsageError("task.snap_to_reachable applies to the acrobot only")
    planner = _planner(_table(data, "planner", True))
    gains = _controller(_table(data, "controller", True))
    simulation = _simulation(_table(data, "simulation", False))
    if simulation.duration < tf:
        raise UsageError(f"simulation.duration ({simulation.duration}) must be at least "
                         f"task.tf ({tf}): the run is checked at tf")
    if simulation.step / max_step > SUBSTEP_LIMIT:
        raise UsageError(f"plant.max_step ({max_step}) would take "
                         f"{simulation.step / max_step:.3g} RK4 substeps per communication "
                         f"step; at most {SUBSTEP_LIMIT} are allowed")
    return ExperimentConfig(
        name=name, system=system, params=params, implementation=implementation,
        max_step=max_step, task=Task(system, params, q0, qd, tf), snap_to_reachable=snap,
        planner=planner, gains=gains, simulation=simulation,
        source=source,
        path=Path(path) if path is not None else None,
    )


def config_from_text(text: str, path: str | os.PathLike | None = None) -> ExperimentConfig:
    """Parse and validate TOML text; see :func:`config_from_dict`.

    Examples
    --------
    >>> config_from_text('name = "x"')
    Traceback (most recent call last):
    ...
    ptlum.errors.UsageError: missing key system
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        where = f"{path}: " if path is not None else ""
        raise UsageError(f"{where}not valid TOML ({exc})") from None
    return config_from_dict(data, source=text, path=path)


def load_config(path: str | os.PathLike) -> ExperimentConfig:
    """Read and validate an experiment config file.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    ExperimentConfig
        With the file's text in ``source``.

    Raises
    ------
    UsageError
        Unreadable file, invalid TOML, or a bad key (the message names file and key).

    Examples
    --------
    >>> from ptlum.experiments.paper import paper_config
    >>> config = load_config(paper_config("sim1_pp"))
    >>> config.system.value, config.planner.tau_max
    ('pendubot', 3.0)
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise UsageError(f"config {path}: cannot read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise UsageError(f"config {path}: not UTF-8 text") from None
    try:
        return config_from_text(text, path)
    except UsageError as exc:
        message = str(exc)
        if message.startswith(f"{path}: "):
            message = message[len(f"{path}: "):]
        raise UsageError(f"config {path}: {message}") from None
