"""Experiment configs: TOML files checked against their schema before any work starts.

A config names the arm, its parameters, the task, the planner, the controller and the
simulation (every key: :class:`~ptlum.experiments.config.schema.ExperimentFile`, or
``ptlum config template``)::

    name = "sim1_pp"
    system = "pendubot"            # "pendubot" (joint 2 passive) | "acrobot" (joint 1 passive)
    [plant]
    m1 = 0.2; m2 = 0.5; L1 = 0.5; L2 = 0.8; J1 = 0.0042; J2 = 0.0267
    [task]
    q0 = [2.80, 1.90]; qd = [2.010, 0.940]; tf = 3.0
    [planner]                      # optional: objective "land", method "default", seed 0
    tau_max = 3.0                  # objective = "effort" | "peak_torque" | "time"; orders = 5
    [controller]
    mu = 0.20; phi = 1.00; eps = 1.30; zeta = 0.01

Every problem (unknown or missing key, wrong type, out-of-range value, NaN, unknown
system or method) raises :class:`~ptlum.errors.UsageError` in one line naming the key.
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from types import MappingProxyType

from ptlum.errors import UsageError
from ptlum.fmu.foreign import ForeignFMU
from ptlum.fmu.mapping import parse_mapping
from ptlum.planner import Family, Task
from ptlum.planner.basis import MIN_RAMP
from ptlum.plant import NO_FRICTION, Friction, PlantParams, System
from ptlum.plant.imperfect import Imperfections, Pulse
from ptlum.smc import SMCGains
from ptlum.smc.replan import (
    DEFAULT_REPLAN_FRACTIONS,
    LOST_VELOCITY,
    RECOVERY_REPLANS,
    RECOVERY_TOLERANCE,
    ReplanSettings,
    replan_gains,
)

from .schema import ExperimentFile, PaperSection
from .validation import convert

__all__ = ["ExperimentConfig", "PlannerSpec", "SimulationSpec", "load_config",
           "config_from_dict", "config_from_text", "read_toml"]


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
    allow_unconverged : bool
        Keep a plan whose h stays above its tolerance (marked as such).
    objective : str
        "land", "peak_torque", "effort" or "time".
    orders : int
        K, the basis orders 1..K.
    min_ramp : float
        The shortest ramp (s).
    """

    method: str
    seed: int
    settings: Mapping[str, object]
    tau_max: float | None = None
    dq_max: float | None = None
    allow_unconverged: bool = False
    objective: str = "land"
    orders: int = 3
    min_ramp: float = MIN_RAMP

    @property
    def family(self) -> Family:
        """The basis family to search."""
        return Family(self.orders, self.min_ramp)


@dataclass(frozen=True)
class SimulationSpec:
    """The ``[simulation]`` section: duration (s) and communication step (s)."""

    duration: float
    step: float


@dataclass(frozen=True)
class ExperimentConfig:
    """A validated experiment config, as the domain objects the layers below take.

    Attributes
    ----------
    name : str
    system : System
    params : PlantParams
    implementation : str
        "native", "fmu-cs", "fmu-me" or "fmu" (a foreign FMU, :attr:`foreign`).
    max_step : float
        Largest internal integration step of the plant (s).
    task : Task
    snap_to_reachable : bool
    snap_tolerance : float
        Largest move of q1d (rad) that snapping may make.
    planner : PlannerSpec
    gains : SMCGains
    simulation : SimulationSpec
    paper : PaperSection or None
        The paper's claims, for its six cases.
    model : PlantParams
        What the planner and the controller believe (``[model]``, default ``params``).
    friction : Friction
        ``[plant] b1, b2, cf1, cf2``: the true plant's joint friction (the model has none).
    imperfections : Imperfections or None
        ``[imperfections]``: sensor and actuator imperfections of the plant, or None.
    replan : ReplanSettings or None
        ``[controller] passive = "replan"``: how the supervisor re-plans; None for the
        paper's open loop.
    fmi_version : int
        2 or 3: which build of ptlum's FMU runs as fmu-cs / fmu-me (``[plant] fmi_version``).
    foreign : ForeignFMU or None
        The foreign FMU of ``[plant] fmu`` (its path resolved against the config
        file's folder) and its mapping; None without one.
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
    snap_tolerance: float
    planner: PlannerSpec
    gains: SMCGains
    simulation: SimulationSpec
    paper: PaperSection | None = None
    source: str = ""
    path: Path | None = None
    foreign: ForeignFMU | None = None
    fmi_version: int = 2
    model: PlantParams | None = None
    replan: ReplanSettings | None = None
    imperfections: Imperfections | None = None
    friction: Friction = NO_FRICTION

    def __post_init__(self) -> None:
        if self.model is None:
            object.__setattr__(self, "model", self.params)

    @property
    def q0(self) -> tuple[float, float]:
        return self.task.q0

    @property
    def qd(self) -> tuple[float, float]:
        return self.task.qd

    @property
    def tf(self) -> float:
        return self.task.tf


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
    >>> import tomllib
    >>> from ptlum.experiments.paper import paper_config
    >>> data = tomllib.loads(paper_config("sim1_pp").read_text())
    >>> data["planner"]["seed"] = 7
    >>> config_from_dict(data).planner.seed
    7
    >>> data["plant"]["m2"] = -0.5
    >>> config_from_dict(data)
    Traceback (most recent call last):
    ...
    ptlum.errors.UsageError: plant.m2 must be > 0, got -0.5
    """
    plant = data.get("plant") if isinstance(data, Mapping) else None
    if isinstance(plant, Mapping) and "variables" in plant and "fmu" in plant:
        # The mapping's tables first: their checks name the signal (msgspec's path
        # through a table of free keys would not).
        parse_mapping(plant["variables"], plant.get("start"), plant.get("parameters"))
    spec = convert(dict(data) if isinstance(data, Mapping) else data, ExperimentFile)
    system = System.parse(spec.system)
    plant, task = spec.plant, spec.task
    params = PlantParams(plant.m1, plant.m2, plant.L1, plant.L2, plant.J1, plant.J2)
    belief = spec.model
    model = params if belief is None else PlantParams(belief.m1, belief.m2, belief.L1,
                                                      belief.L2, belief.J1, belief.J2)
    planner = spec.planner
    return ExperimentConfig(
        name=spec.name, system=system, params=params, implementation=plant.implementation,
        max_step=plant.max_step, task=Task(system, model, task.q0, task.qd, task.tf),
        snap_to_reachable=task.snap_to_reachable, snap_tolerance=task.snap_tolerance,
        planner=PlannerSpec(planner.method, planner.seed,
                            MappingProxyType(planner.settings()), planner.tau_max,
                            planner.dq_max, planner.allow_unconverged, planner.objective,
                            planner.orders, planner.min_ramp),
        gains=_gains(spec.controller, spec.simulation.step),
        simulation=SimulationSpec(spec.simulation.duration, spec.simulation.step),
        paper=spec.paper, source=source, path=Path(path) if path is not None else None,
        foreign=_foreign(plant, path), fmi_version=plant.fmi_version, model=model,
        replan=_replan_settings(spec, planner.tau_max, planner.dq_max),
        imperfections=_imperfections(spec.imperfections),
        friction=Friction(plant.b1, plant.b2, plant.cf1, plant.cf2),
    )


def _gains(controller, step: float) -> SMCGains:
    """``[controller]``'s gains; with replan, held by default at 1 / step on a surface of
    slope HOLD_MU (:func:`ptlum.smc.replan.replan_gains`)."""
    try:
        gains = SMCGains(controller.mu, controller.phi, controller.eps, controller.zeta,
                         controller.hold_gain)
        if controller.passive == "replan":
            gains = replan_gains(gains, step)
        if controller.hold_mu is not None:      # checked against the hold, given or not
            gains = replace(gains, hold_mu=controller.hold_mu)
        return gains
    except ValueError as exc:
        raise UsageError(str(exc).replace("SMCGains.hold_mu", "controller.hold_mu")
                         .replace("needs hold:", "needs controller.hold_gain:")
                         .replace("SMCGains.hold", "controller.hold_gain")
                         .replace("phi =", "controller.phi =")) from None


def _imperfections(section) -> Imperfections | None:
    """``[imperfections]`` (its own checks name the key: pulse joints, delay steps)."""
    if section is None:
        return None
    try:
        return Imperfections(section.q_noise, section.dq_noise, section.delay,
                             section.torque_noise, section.torque_response,
                             tuple(Pulse(*pulse) for pulse in section.pulses), section.seed)
    except ValueError as exc:
        raise UsageError(str(exc).replace("Imperfections.", "imperfections.")) from None


def _replan_settings(spec, tau_max, dq_max) -> ReplanSettings | None:
    """``[controller] passive = "replan"`` as the supervisor's settings."""
    controller, tf = spec.controller, spec.task.tf
    if controller.passive != "replan":
        return None
    times = controller.replan_times or [tf * f for f in DEFAULT_REPLAN_FRACTIONS]
    tolerance = controller.recovery_tolerance or RECOVERY_TOLERANCE
    return ReplanSettings(times=tuple(times), tau_max=tau_max, dq_max=dq_max,
                          friction=controller.identify_friction,
                          max_relative_error=controller.estimator_error,
                          identity_window=controller.identity_window,
                          ratio_from_passive=controller.ratio_from_passive,
                          max_delay=controller.max_delay, observer=controller.observer,
                          recovery=controller.recovery,
                          recovery_time=controller.recovery_time,
                          recovery_tolerance=tuple(tolerance),
                          recovery_replans=(RECOVERY_REPLANS if controller.recovery_replans
                                            is None else tuple(controller.recovery_replans)),
                          skip_on_track=controller.skip_on_track,
                          stop_when_lost=controller.stop_when_lost,
                          lost_velocity=controller.lost_velocity or LOST_VELOCITY,
                          brake=controller.brake)


def _foreign(plant, path) -> ForeignFMU | None:
    """The ``[plant] fmu`` and its tables, the file relative to the config's folder."""
    if plant.fmu is None:
        return None
    import msgspec

    tables = [msgspec.to_builtins(table) if table is not None else None
              for table in (plant.variables, plant.start, plant.parameters)]
    mapping = parse_mapping(*tables)
    fmu = Path(plant.fmu).expanduser()
    if not fmu.is_absolute() and path is not None:
        fmu = Path(path).parent / fmu
    return ForeignFMU(fmu, mapping, plant.mode)


def read_toml(path: str | os.PathLike, what: str) -> tuple[str, dict]:
    """The text of a TOML file and what it parses to, or UsageError naming the file.

    Parameters
    ----------
    path : path-like
    what : str
        What the file is ("config", "sweep"), for the message.

    Returns
    -------
    text : str
    data : dict
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise UsageError(f"{what} {path}: cannot read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise UsageError(f"{what} {path}: not UTF-8 text") from None
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"{what} {path}: not valid TOML ({exc})") from None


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
        raise UsageError(f"not valid TOML ({exc})") from None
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
    text, data = read_toml(path, "config")
    try:
        return config_from_dict(data, source=text, path=path)
    except UsageError as exc:
        raise UsageError(f"config {path}: {exc}") from None
