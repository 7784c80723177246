"""The config files, declared: one msgspec schema per kind (experiment, sweep).

Every key, its type, its range, its default and its meaning is written here once;
loading (:mod:`~ptlum.experiments.config.validation`) checks a file against these
declarations, and ``ptlum config schema`` exports them as JSON Schema for editors.
Rules that tie keys together (a duration that covers tf, settings that belong to
the chosen method) are checked in ``__post_init__``, where a message names both keys.

Why msgspec (not pydantic): it does the same job here (typed structs, ranges,
unknown keys refused, JSON Schema export) and imports in about 2 ms against
pydantic's 90-110 ms measured on this machine, a cost every ``ptlum`` command and
every sweep worker would pay.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from ptlum.errors import UsageError
from ptlum.fmu.foreign import MODES, PLANT_IMPLEMENTATIONS
from ptlum.planner.basis import MIN_RAMP
from ptlum.planner.optimal import OBJECTIVES
from ptlum.planner.optimize import (
    COMMON_SETTINGS,
    DEFAULT_SETTINGS,
    INTEGER_SETTINGS,
    METHODS,
)
from ptlum.planner.reachable import SNAP_TOLERANCE
from ptlum.plant.friction import FRICTION_NAMES
from ptlum.smc.replan import increasing_inside

__all__ = ["ExperimentFile", "MappingEntry", "SweepFile", "ANGLE_LIMIT", "SUBSTEP_LIMIT",
           "VARY_PATHS", "SETTING_NAMES", "PATTERN_RULES", "DEFAULT_THRESHOLD"]

#: Largest |angle| accepted in q0 and qd (rad): ~160 turns; beyond it a number is a typo.
ANGLE_LIMIT = 1e3
#: Most RK4 substeps per communication step (simulation.step / plant.max_step) accepted.
SUBSTEP_LIMIT = 100_000


def _positive(description: str, **extra) -> object:
    return Annotated[float, msgspec.Meta(gt=0, description=description, **extra)]


def _non_negative(description: str, **extra) -> object:
    return Annotated[float, msgspec.Meta(ge=0, description=description, **extra)]


Angle = Annotated[float, msgspec.Meta(ge=-ANGLE_LIMIT, le=ANGLE_LIMIT)]
Angles = Annotated[tuple[Angle, Angle], msgspec.Meta(
    description="[q1, q2] in rad, each within +-1000")]
_NAME_PATTERN = r"^[^/\s.][^/]*$"
#: Plain words for the patterns of the schema, for messages.
PATTERN_RULES = {_NAME_PATTERN: "a name without '/' that starts with neither a space nor '.'"}
Name = Annotated[str, msgspec.Meta(min_length=1, pattern=_NAME_PATTERN,
                                   description=PATTERN_RULES[_NAME_PATTERN])]


class _Section(msgspec.Struct, forbid_unknown_fields=True, frozen=True, kw_only=True):
    """A table of a config file: unknown keys are refused."""


class MappingEntry(_Section):
    """One signal of a foreign FMU: ptlum value = scale * FMU value + offset."""

    name: Annotated[str, msgspec.Meta(min_length=1, description="the FMU variable's name")]
    scale: Annotated[float, msgspec.Meta(description=(
        "ptlum units per FMU unit, not 0 (e.g. 0.017453292519943295 for deg; negative "
        "flips the sign); held to the FMU's declared unit"))] = 1.0
    offset: Annotated[float, msgspec.Meta(description=(
        "added after scaling, in ptlum units (a different zero angle)"))] = 0.0
    check_unit: Annotated[bool, msgspec.Meta(description=(
        "hold scale to the unit the FMU declares (false: map a unit ptlum cannot "
        "interpret)"))] = True


Mapped = Annotated[str | MappingEntry, msgspec.Meta(
    description="an FMU variable's name or { name, scale, offset }")]


class PlantSection(_Section):
    m1: _positive("mass of link 1 (kg)")
    m2: _positive("mass of link 2 (kg)")
    L1: _positive("length of link 1 (m); its centre of mass at L1/2")
    L2: _positive("length of link 2 (m); its centre of mass at L2/2")
    J1: _positive("moment of inertia of link 1 about its centre of mass (kg m^2)")
    J2: _positive("moment of inertia of link 2 about its centre of mass (kg m^2)")
    implementation: Annotated[Literal[PLANT_IMPLEMENTATIONS], msgspec.Meta(
        description="which plant runs: the native RK4, ptlum's FMU (CS or ME), or a "
                    "foreign FMU ('fmu': plant.fmu and [plant.variables])")] = "native"
    max_step: _positive("largest internal integration step of the plant (s)") = 1e-3
    b1: _non_negative("viscous friction of joint 1 (N m s/rad)") = 0.0
    b2: _non_negative("viscous friction of joint 2 (N m s/rad)") = 0.0
    cf1: _non_negative(
        "Coulomb friction of joint 1 (N m), smooth: cf1 tanh(dq1 / 0.01 rad/s)") = 0.0
    cf2: _non_negative(
        "Coulomb friction of joint 2 (N m), smooth: cf2 tanh(dq2 / 0.01 rad/s)") = 0.0
    fmi_version: Annotated[Literal[2, 3], msgspec.Meta(description=(
        "which build of ptlum's own FMU runs as fmu-cs / fmu-me: FMI 2.0 or 3.0"))] = 2
    fmu: Annotated[str, msgspec.Meta(min_length=1, description=(
        "a foreign arm FMU (FMI 2.0 or 3.0), relative to the config file"))] | None = None
    mode: Annotated[Literal[MODES], msgspec.Meta(description=(
        "the foreign FMU's interface: Co-Simulation or Model Exchange (CVODE)"))] = "cs"
    variables: Annotated[dict[str, Mapped], msgspec.Meta(description=(
        "signal -> FMU variable: inputs tau1, tau2 (the passive one may be absent), "
        "tau1_dist, tau2_dist (optional); outputs q1, q2, dq1, dq2"))] | None = None
    start: Annotated[dict[str, Mapped], msgspec.Meta(description=(
        "state (q1, q2, dq1, dq2) -> the FMU variable that sets its initial value; "
        "default: the mapped outputs' start values"))] | None = None
    parameters: Annotated[dict[str, int | float | bool], msgspec.Meta(description=(
        "FMU parameter -> value, in the FMU's own units"))] | None = None

    def check_foreign(self) -> None:
        """The foreign-FMU keys go together (called by the file's own check)."""
        if self.fmu is None:
            if self.implementation == "fmu":
                raise ValueError('plant.implementation = "fmu" needs plant.fmu, the FMU file')
            given = [key for key in ("variables", "start", "parameters")
                     if getattr(self, key) is not None] + (["mode"] if self.mode != "cs" else [])
            if given:
                raise ValueError(f"plant.{given[0]} applies to a foreign FMU: set plant.fmu "
                                 f'(and implementation = "fmu")')
        elif any(getattr(self, key) for key in FRICTION_NAMES):
            key = next(k for k in FRICTION_NAMES if getattr(self, k))
            raise ValueError(f"plant.{key} is the friction of ptlum's own plants; a foreign "
                             f"FMU's is its own ([plant.parameters])")
        elif self.variables is None:
            raise ValueError("plant.fmu needs a [plant.variables] table mapping ptlum's "
                             "signals to the FMU's variables (`ptlum fmu inspect` suggests "
                             "one)")


class TaskSection(_Section):
    q0: Angles
    qd: Angles
    tf: Annotated[float, msgspec.Meta(
        gt=0, description="motion time (s), the longest for objective 'time'; the basis "
                          "needs tf > K (2 min_ramp + 0.01), 1.53 s for the paper's")]
    snap_to_reachable: Annotated[bool, msgspec.Meta(
        description="acrobot only: plan for the reachable q1d of the given q2d")] = False
    snap_tolerance: _positive(
        "largest move of q1d (rad) that snap_to_reachable may make") = SNAP_TOLERANCE


#: Every optimiser setting a [planner] table may hold, whichever method uses it.
SETTING_NAMES = tuple(dict.fromkeys(
    [name for settings in DEFAULT_SETTINGS.values() for name in settings]
    + list(COMMON_SETTINGS)))
_SETTING_HELP = {
    "particles": "PSO swarm size", "iterations": "iterations of the global method",
    "w": "PSO inertia", "c1": "PSO cognitive weight", "c2": "PSO social weight",
    "h_min": "global method's stopping threshold on h",
    "popsize": "population of CMA-ES / DE", "sigma0": "CMA-ES initial step (unit box)",
    "mutation": "DE mutation", "recombination": "DE recombination",
    "starts": "starting points of the polish", "max_nfev": "residual evaluations per polish",
    "h_tol": "the polish stops once h is below this",
    "candidates": "random points drawn per polish start",
    "pool": "projection (the Acrobot): random points moved onto the landing condition",
    "search_max_step": "largest kernel step of the search (s)",
    "landed_starts": "optimal objectives: landed plans the multistart begins from",
    "screen_iterations": "optimal objectives: SLSQP iterations of each start's screening",
    "refine": "optimal objectives: best screened starts searched to the end",
    "local_iterations": "optimal objectives: SLSQP iterations of the final searches",
    "tolerance": "h a plan must reach to count as landed (default: 1e-6 after a polish, "
                 "else the method's h_min)",
}


def _setting_type(name: str):
    kind = int if name in INTEGER_SETTINGS else float
    return Annotated[kind | None, msgspec.Meta(description=_SETTING_HELP[name])]


PlannerSettings = msgspec.defstruct(
    "PlannerSettings", [(name, _setting_type(name), None) for name in SETTING_NAMES],
    bases=(_Section,), kw_only=True, frozen=True, forbid_unknown_fields=True)


class PlannerSection(PlannerSettings):
    objective: Annotated[Literal[OBJECTIVES], msgspec.Meta(
        description="land: any plan that lands; peak_torque, effort, time: the least of "
                    "it (time needs tau_max)")] = "land"
    orders: Annotated[int, msgspec.Meta(
        ge=1, description="K: the basis orders 1..K (the paper's 3)")] = 3
    min_ramp: _positive("shortest ramp of a basis (s); the paper's 0.25") = MIN_RAMP
    method: Annotated[Literal[METHODS], msgspec.Meta(
        description="search method of objective 'land'; 'default' is the measured "
                    "best")] = "default"
    seed: Annotated[int, msgspec.Meta(ge=0, description="random seed of the search")] = 0
    tau_max: _positive("bound on the planned peak |tau_a| (N m)") | None = None
    dq_max: _positive("bound on the planned peak |dq| of both joints (rad/s)") | None = None
    allow_unconverged: Annotated[bool, msgspec.Meta(
        description="keep a plan whose h stays above the tolerance (marked "
                    "converged = false) instead of failing")] = False

    def settings(self) -> dict[str, object]:
        """The optimiser settings given (those left out take the method's defaults)."""
        return {name: getattr(self, name) for name in SETTING_NAMES
                if getattr(self, name) is not None}


#: The [controller] keys that apply to passive = "replan" only.
_REPLAN_KEYS = frozenset({"replan_times", "identify_friction", "estimator_error",
                          "identity_window", "ratio_from_passive", "max_delay", "observer",
                          "recovery", "recovery_time", "recovery_tolerance",
                          "recovery_replans", "skip_on_track", "stop_when_lost",
                          "lost_velocity", "brake"})



class ControllerSection(_Section):
    mu: _positive("slope of the sliding surface S = mu e + de (1/s)")
    phi: _positive("proportional term of the reaching law (1/s)")
    eps: Annotated[float, msgspec.Meta(ge=0, description="switching term (rad/s^2)")]
    zeta: _positive("boundary-layer width of the switching term (rad/s)")
    hold_gain: Annotated[float, msgspec.Meta(gt=0, description=(
        "the law's slope at S = 0 while it holds the target (1/s), above phi: the "
        "switching term's gain becomes (hold_gain - phi) zeta there (docs/controller.md); "
        "default 1 / simulation.step with passive = \"replan\" (one step's disturbance "
        "cancelled in the next; the supervisor lowers it under sensor noise and behind an "
        "actuator that overshoots), none with \"open-loop\" (the paper's law)"))] | None = None
    hold_mu: Annotated[float, msgspec.Meta(gt=0, description=(
        "the sliding surface's slope while the law holds the target (1/s): an error the "
        "motion leaves decays like exp(-hold_mu t) at rest (docs/controller.md); default 2 "
        "with passive = \"replan\" (or mu, if larger), mu with \"open-loop\", where it "
        "needs hold_gain"))] | None = None
    passive: Annotated[Literal["open-loop", "replan"], msgspec.Meta(description=(
        "the passive joint: open-loop (the paper's: the plan once, from the model) or "
        "replan (identify the arm online and re-plan from the measured state)"))] = \
        "open-loop"
    replan_times: Annotated[list[float], msgspec.Meta(description=(
        "replan: when to re-plan (s), increasing, inside (0, task.tf); default tf x (1/6, "
        "1/3, 1/2, 2/3)"))] | None = None
    identify_friction: Annotated[bool, msgspec.Meta(description=(
        "replan: identify joint friction (b1, b2, cf1, cf2) with the inertia, and plan "
        "and control with it"))] = True
    estimator_error: Annotated[float, msgspec.Meta(gt=0, lt=1, description=(
        "replan: the largest relative standard error of an estimate the controller "
        "takes; until then it keeps the model"))] = 0.01
    identity_window: Annotated[float, msgspec.Meta(ge=0, description=(
        "replan: also fit the momentum identities with an offset per window of this "
        "many s, taken when it disagrees with the fit from the start (torque the "
        "identities do not see, docs/identification.md); 0: from the start only"))] = 0.0
    ratio_from_passive: Annotated[bool, msgspec.Meta(description=(
        "replan: where the fits differ by more than 0.15 %, take the arm's ratios from "
        "the passive joint's identity alone, which the actuator's own torque does not "
        "enter, and only the scale from the active joint's (docs/identification.md); "
        "false: both identities together"))] = True
    max_delay: Annotated[float, msgspec.Meta(ge=0, description=(
        "replan: the longest sensor delay to look for (s): a lag of the torque that "
        "explains the momentum identities is taken as the sensors' delay, and the "
        "observer predicts the state across it (docs/replanning.md); 0: none"))] = 0.05
    observer: Annotated[bool, msgspec.Meta(description=(
        "replan: estimate the state with the model-based observer (docs/replanning.md) "
        "instead of using the raw measurement"))] = True
    recovery: Annotated[bool, msgspec.Meta(description=(
        "replan: re-plan also when the passive joint at rest, after the last re-plan "
        "time, is off the target or drifts; default true on the Pendubot, false on the "
        "Acrobot"))] | None = None
    recovery_time: Annotated[float, msgspec.Meta(gt=0, description=(
        "replan: the time a recovery motion is given (s; 4/3 of it when none lands "
        "in it)"))] = 1.5
    recovery_tolerance: Annotated[
        tuple[Annotated[float, msgspec.Meta(gt=0)], Annotated[float, msgspec.Meta(gt=0)]],
        msgspec.Meta(description=(
            "replan: [rad, rad/s], how far off or how fast drifting the passive joint at "
            "rest must be for a recovery; default [5e-3, 5e-3] (a recovery is a swing "
            "that under noise lands a few 1e-3 rad off, docs/replanning.md)"))] | None = None
    recovery_replans: Annotated[list[float], msgspec.Meta(description=(
        "replan: when a recovery motion is planned again from the measured moving state "
        "to the same end (unless the passive joint still follows it), as increasing "
        "fractions of its time inside (0, 1); [] for none; default [0.5] "
        "(docs/replanning.md)"))] | None = None
    skip_on_track: Annotated[bool, msgspec.Meta(description=(
        "replan: keep the motion at a re-plan time when the passive joint follows it "
        "within the tolerance"))] = False
    stop_when_lost: Annotated[bool, msgspec.Meta(description=(
        "replan: when a re-plan finds no motion and the passive joint's velocity is off "
        "its planned motion's by more than lost_velocity, bring the active joint to rest "
        "instead of tracking a motion that no longer lands (docs/replanning.md); default "
        "true on the Pendubot, false on the Acrobot"))] | None = None
    lost_velocity: Annotated[float, msgspec.Meta(gt=0, description=(
        "replan: how far the passive joint's velocity must be off its planned motion's "
        "for stop_when_lost (rad/s); default 0.25"))] | None = None
    brake: Annotated[bool, msgspec.Meta(description=(
        "replan: stop a lost motion by a brake, a swing of the active joint that leaves "
        "the passive joint at rest too, where one keeps the torque margin; a recovery "
        "that finds nothing while the passive joint drifts faster than lost_velocity "
        "brakes it too (docs/replanning.md)"))] = True

    def check_replan(self, tf: float) -> None:
        """The re-plan keys go with passive = "replan" and fit the motion."""
        if self.passive == "open-loop":
            # Each replan key against its default as declared above.
            given = [f.name for f in msgspec.structs.fields(self)
                     if f.name in _REPLAN_KEYS and getattr(self, f.name) != f.default]
            if given:
                raise ValueError(f'controller.{given[0]} applies to controller.passive = '
                                 f'"replan"')
            return
        times = self.replan_times
        if times is not None and (not times or not increasing_inside(times, 0.0, tf)):
            raise ValueError(f"controller.replan_times must be increasing and inside (0, "
                             f"task.tf = {tf:g}) s, got {times}")
        fractions = self.recovery_replans
        if fractions is not None and not increasing_inside(fractions, 0.0, 1.0):
            raise ValueError(f"controller.recovery_replans must be increasing fractions "
                             f"inside (0, 1), got {fractions}")


class ImperfectionsSection(_Section):
    """What a real arm adds: sensor noise and delay, actuator noise and lag, torque pulses
    (``ptlum.plant.ImperfectPlant``, docs/imperfections.md)."""

    q_noise: _non_negative(
        "Gaussian noise on the measured angles, standard deviation (rad)") = 0.0
    dq_noise: _non_negative(
        "Gaussian noise on the measured velocities, standard deviation (rad/s)") = 0.0
    delay: _non_negative(
        "how late the measurement reaches the controller (s), whole steps") = 0.0
    torque_noise: _non_negative(
        "Gaussian noise on the applied active torque, standard deviation (N m)") = 0.0
    torque_response: Annotated[float, msgspec.Meta(gt=0, le=2, description=(
        "actuator: tau_k = tau_k-1 + k (tau_cmd - tau_k-1) each step; 1 is ideal"))] = 1.0
    pulses: Annotated[list[tuple[int, float, float, float]], msgspec.Meta(description=(
        "torque pulses [joint, centre (s), sigma (s), amplitude (N m)], Gaussian in "
        "time"))] = msgspec.field(default_factory=list)
    seed: Annotated[int, msgspec.Meta(ge=0, description="seed of the noise")] = 0


class ModelSection(_Section):
    """What the planner and the controller believe the arm is (default: [plant]'s)."""

    m1: _positive("the model's mass of link 1 (kg)")
    m2: _positive("the model's mass of link 2 (kg)")
    L1: _positive("the model's length of link 1 (m)")
    L2: _positive("the model's length of link 2 (m)")
    J1: _positive("the model's inertia of link 1 about its centre of mass (kg m^2)")
    J2: _positive("the model's inertia of link 2 about its centre of mass (kg m^2)")


class SimulationSection(_Section):
    duration: _positive("simulated time (s), a whole number of steps, at least tf") = 5.0
    step: _positive("communication step (s)") = 1e-3


class PaperSection(_Section):
    """What the paper claims for one of its cases (present in the paper's configs)."""

    simulation: Annotated[int, msgspec.Meta(ge=1, le=3, description="the paper's Simulation "
                                                                    "I, II or III")]
    tau_bound: _positive("the paper's bound on the peak active torque (N m)")
    table3: Annotated[tuple[float, float, float, float, float, float, float, float, float],
                      msgspec.Meta(description="the paper's Table 3 vector [rho1..3, "
                                               "b11, b21, b22, b31, b32, b33]")]


class ExperimentFile(_Section):
    """An experiment config: the arm, the task, the planner, the controller, the run."""

    name: Name
    system: Annotated[Literal["pendubot", "acrobot"], msgspec.Meta(
        description="pendubot: joint 2 passive; acrobot: joint 1 passive")]
    plant: PlantSection
    task: TaskSection
    controller: ControllerSection
    model: ModelSection | None = None
    imperfections: ImperfectionsSection | None = None
    planner: PlannerSection = msgspec.field(default_factory=PlannerSection)
    simulation: SimulationSection = msgspec.field(default_factory=SimulationSection)
    paper: PaperSection | None = None

    def __post_init__(self) -> None:
        self.plant.check_foreign()
        self.controller.check_replan(self.task.tf)
        if self.task.snap_to_reachable and self.system != "acrobot":
            raise ValueError("task.snap_to_reachable applies to the acrobot only")
        duration, step = self.simulation.duration, self.simulation.step
        if duration < self.task.tf:
            raise ValueError(f"simulation.duration ({duration}) must be at least task.tf "
                             f"({self.task.tf}): the run is checked at tf")
        from ..cosim import communication_points

        try:
            communication_points(step, duration)  # whole steps, not too many
        except UsageError as exc:
            raise ValueError(str(exc)) from None
        if step / self.plant.max_step > SUBSTEP_LIMIT:
            raise ValueError(f"plant.max_step ({self.plant.max_step}) would take "
                             f"{step / self.plant.max_step:.3g} RK4 substeps per "
                             f"communication step; at most {SUBSTEP_LIMIT} are allowed")
        self._check_planner()

    def _check_planner(self) -> None:
        from ptlum.planner.basis import RHO_MIN, Family
        from ptlum.planner.optimize import check_method_system, check_settings

        planner, tf = self.planner, self.task.tf
        if planner.objective == "time" and planner.tau_max is None:
            raise ValueError('planner.objective = "time" needs planner.tau_max, the torque '
                             'bound the motion is timed against')
        if planner.min_ramp >= tf / 2:
            raise ValueError(f"planner.min_ramp ({planner.min_ramp}) must be < task.tf / 2 "
                             f"= {tf / 2:g} s")
        family = Family(planner.orders, planner.min_ramp)
        if tf <= family.min_tf:
            most = int((tf - 1e-12) // (2 * planner.min_ramp + RHO_MIN))
            raise ValueError(
                f"planner.orders = {planner.orders} is too large for task.tf = {tf} s with "
                f"planner.min_ramp = {planner.min_ramp} s: K orders need tf > K (2 min_ramp "
                f"+ {RHO_MIN}) = {family.min_tf:.4g} s; use at most {most} orders or a "
                f"shorter min_ramp")
        try:
            check_settings(planner.method, planner.settings(), planner.objective)
            check_method_system(planner.method, self.system)
        except ValueError as exc:
            raise ValueError(f"planner: {exc}") from None


# --------------------------------------------------------------------------- sweeps

#: A sweep's default success criterion: terminal error (h at tf) at most this.
DEFAULT_THRESHOLD = 1e-2
#: The quantities a sweep may draw: the true plant's parameters and initial angles.
VARY_PATHS = ("plant.m1", "plant.m2", "plant.L1", "plant.L2", "plant.J1", "plant.J2",
              "task.q0", "task.q0.q1", "task.q0.q2")


class Spread(_Section):
    """Half-width of a uniform draw around the nominal value: exactly one of the two."""

    relative: Annotated[float, msgspec.Meta(ge=0, lt=1, description=(
        "a fraction of the nominal value (plant parameters only)"))] | None = None
    absolute: Annotated[float, msgspec.Meta(ge=0, description=(
        "in the quantity's unit (rad for angles)"))] | None = None

    def __post_init__(self) -> None:
        if (self.relative is None) == (self.absolute is None):
            raise ValueError("give exactly one of relative = FRACTION or absolute = VALUE")


Vary = msgspec.defstruct(
    "Vary", [(path.replace(".", "_"), Spread | None, msgspec.field(default=None, name=path))
             for path in VARY_PATHS],
    bases=(_Section,), kw_only=True, frozen=True, forbid_unknown_fields=True)


class TorqueNoiseSection(_Section):
    std: Annotated[float, msgspec.Meta(ge=0, description=(
        "standard deviation of the noise torque on the active joint (N m)"))]
    bandwidth_hz: _positive("highest frequency of the noise (Hz), at most the Nyquist "
                            "frequency of the base's step")


class DisturbanceSection(_Section):
    torque: TorqueNoiseSection | None = None


class SweepFile(_Section):
    """A sweep: a base experiment, what varies around it, how many samples."""

    base: Annotated[str, msgspec.Meta(min_length=1, description=(
        "the experiment config to perturb, relative to the sweep file"))]
    samples: Annotated[int, msgspec.Meta(ge=1, description="number of samples")]
    name: Name | None = None
    seed: Annotated[int, msgspec.Meta(ge=0, description=(
        "draws depend on (seed, sample index, column) only"))] = 0
    success_threshold: _positive(
        "a sample succeeds when its terminal error h(tf) is at most this") = DEFAULT_THRESHOLD
    implementation: Literal[PLANT_IMPLEMENTATIONS] | None = None
    vary: Vary = msgspec.field(default_factory=Vary)
    disturbance: DisturbanceSection = msgspec.field(default_factory=DisturbanceSection)

    def __post_init__(self) -> None:
        for path in VARY_PATHS:
            spread = getattr(self.vary, path.replace(".", "_"))
            if spread is not None and path.startswith("task.") and spread.relative is not None:
                raise ValueError(f'vary."{path}" is an angle: give {{ absolute = RAD }}, '
                                 f"not relative")
        if self.vary.task_q0 is not None and (self.vary.task_q0_q1 is not None
                                              or self.vary.task_q0_q2 is not None):
            raise ValueError('vary: "task.q0" already covers "task.q0.q1" and "task.q0.q2"')

