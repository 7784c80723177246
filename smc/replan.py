"""Closing the loop on the passive joint: identify the arm online and re-plan the rest of
the motion from the measured, moving state (``docs/replanning.md``).

The paper's method is open loop on the passive joint: the plan is computed once from the
model, and the passive joint goes wherever the true dynamics take it. The supervisor here
is one discrete-time python-control system whose state holds everything the closed loop
learns: the identifier's memory (:mod:`ptlum.plant.identification`) and the motion being
tracked (its parameter vector, start time and start state). At each configured time it
re-plans from the measured state with the identified model
(:func:`ptlum.planner.plan_task` on a moving :class:`~ptlum.planner.Task`), torque-aware:
the plan must keep ``tau_max`` as predicted by the identified model, or the current motion
is kept (or, with the passive joint far off it, the active joint stopped). Its outputs
are the active joint's reference, the planned passive motion (for logs) and the model the
controller is to use (the estimate once identified).

It is long because the supervisor is one system: its state layout, the scheduled
re-plans, the sensors' delay it takes, the recovery check at rest (a line fitted to the
passive joint's coasting), the hold's oscillation test, the stop or brake of a lost
motion and the re-plan itself all read and write the same state vector, so they live in
one closure.
What it does at every step (the identifier's sample, the observer's step, the line's
sums, the oscillation test, the outputs) is compiled, in :mod:`ptlum.smc.routine`, which
this closure tells where each part of the vector lies.
"""

from __future__ import annotations

import math
import time as wallclock
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from ptlum.errors import UsageError
from ptlum.planner import Family, Limits, PlanningError, Task, basis, kernel, plan_task
from ptlum.planner.brake import plan_brake
from ptlum.plant import STATE_NAMES, TORQUE_NAMES, System
from ptlum.plant.dynamics import inertia_coefficients, mass_matrix
from ptlum.plant.friction import NO_FRICTION, Friction
from ptlum.plant.identification import MomentumIdentifier, equivalent_params
from ptlum.plant.observer import KalmanObserver

from . import routine
from .iosys import FRICTION_INPUT_NAMES, HOLD_INPUT_NAMES, MODEL_INPUT_NAMES, REFERENCE_NAMES
from .law import SMCGains
from .reference import PLANNED_PASSIVE_NAMES

if TYPE_CHECKING:
    import control

__all__ = ["ReplanSettings", "ReplanEvent", "supervisor_system", "replan_gains",
           "SUPERVISOR_OUTPUTS",
           "CONTROLLER_FEED_OUTPUTS",
           "REPLAN_FAMILY", "ESTIMATE_NAMES", "DEFAULT_REPLAN_FRACTIONS",
           "REPLAN_SEARCH_STARTS", "ACROBOT_SEARCH_STARTS", "DEFAULT_MAX_DELAY",
           "RECOVERY_TOLERANCE", "RECOVERY_REPLANS", "HOLD_MU"]

#: The re-plans' default family: the paper's orders, ramps down to 0.1 s, so that a
#: motion as short as 0.63 s can still be planned (the paper's family needs 1.53 s).
REPLAN_FAMILY = Family(orders=3, min_ramp=0.1)
#: The default re-plan times, as fractions of tf (README, "Choosing the re-plan times").
DEFAULT_REPLAN_FRACTIONS = (1 / 6, 1 / 3, 1 / 2, 2 / 3)
#: The re-plans' search: at most this many random starts after the warm ones. Measured
#: on 40 noisy Pendubot draws per case (+-10 %, 1 mrad, 0.01 rad/s): with the planner's
#: 40, 4-8 of the 160 re-plans took over 200 ms (up to 0.4-0.7 s, drawing the pool of 320
#: when no warm start landed); with 8 none did (worst 166-180 ms on sim2_pp and sim3_pp,
#: 174-265 ms on sim1_pp across runs), success unchanged (37, 39, 39 of 40); with 4
#: sim1_pp fell to 28 of 40.
REPLAN_SEARCH_STARTS = 8
#: The Acrobot's re-plans polish none of the projected motions when none of them keeps
#: the torque margin: they take the one of least excess, if it keeps tau_max. sim2_pa's
#: own plan peaks at 39.6 of 40 N m, above the margin (34 N m), so most of its re-plans
#: fell back on the polish of 8 starts: 205 ms median and up to 671 ms per re-plan (200
#: draws at +-10 %), against the issue's 50 and 200 ms. Without it, the same rows and
#: the robustness grids: docs/replanning.md ("A re-plan").
ACROBOT_SEARCH_STARTS = 0
#: At rest the passive joint's momentum p_p = M_pp dq_p + M_pa dq_a stays what it was
#: (no torque on it; its change is of second order in the small velocities), so
#: z = q_p + (M_pa / M_pp) q_a moves at the constant rate p_p / M_pp however the held
#: active joint jitters, and a straight line fitted to z measured gives the passive joint's
#: angle and drift far better than the observer's estimate. The fit forgets with this
#: time constant (s), so that a push at rest shows within about it.
_REST_MEMORY = 1.0
#: The check at rest starts once the line has this long of rest behind it (s).
_REST_SPAN = 0.5
#: A recovery none of whose motions lands in recovery_time is given this many times it:
#: sim2_pp's recoveries from rest found nothing within 0.85 tau_max in 1.5 s, and landed
#: in 2 s; sim1_pp's land in 1.5 s, where 2 s left less time for a second one.
_LONGER_RECOVERY = 4.0 / 3.0
#: How far off (rad), or how fast drifting (rad/s), the passive joint at rest must be
#: for a recovery. A recovery from rest is a swing of about a radian whatever the
#: correction (docs/replanning.md, "Recovery re-plans"), and under torque noise such a
#: swing lands a few 1e-3 rad off: from sim1_pp at rest 2.4e-3 rad off, drifting 1.1e-3
#: rad/s (torque noise 0.24 N m), one landed 5e-2 rad off. Measured on sim1_pp's
#: robustness grid (success within 1e-2 rad and rad/s): torque noise 0.76 at 2e-3, 0.90
#: at 5e-3, 0.81 at 1e-2 and 0.62 without recovery; measurement noise 0.90 at 2e-3, 0.95
#: at 5e-3 (with the paper's mu at rest). Held at HOLD_MU, torque noise 0.71 at 2e-3
#: and 0.81 at 5e-3, sim2_pp's 0.62 and 0.95 (docs/replanning.md, "How far off is worth
#: a swing").
RECOVERY_TOLERANCE = (5e-3, 5e-3)
#: When a recovery motion is planned again from the measured, moving state, to the same
#: end, as fractions of its time: the swing a recovery is (about a radian, whatever the
#: correction) carries the torque noise it meets into its landing, which no later check
#: sees until the arm is at rest again; a motion the passive joint still follows is kept.
#: Measured on sim1_pp's torque-noise levels 0.42, 0.51 and 0.6 N m (10 repeats each): 5,
#: 7 and 3 of 10 land without, 8, 6 and 6 with a re-plan at half the recovery, 6, 5 and 4
#: with two at 1/3 and 2/3 (docs/replanning.md, "A recovery's mid-course re-plan").
RECOVERY_REPLANS = (0.5,)
#: The sliding surface's slope while the controller holds the target (1/s;
#: :func:`ptlum.smc.law.surface_slope`): what a motion leaves of the active joint's error
#: decays like exp(-2 t) at rest, not exp(-0.2 t) (the paper's mu). Measured on the
#: robustness grids: torque noise sim1_pa 0.71 -> 1.00, sim2_pa 0.71 -> 1.00 and sim2_pp
#: 0.90 -> 0.95, measurement noise sim1_pp and sim2_pp 0.95 -> 1.00 (the Acrobots' and
#: sim1_pp's the same at 5 1/s); sim1_pp's torque noise 0.90 -> 0.81, 4 runs of 210
#: (docs/controller.md).
HOLD_MU = 2.0
#: How far the passive joint's velocity must be off its planned motion's (rad/s), at a
#: scheduled re-plan that finds no motion, for the supervisor to stop the active joint
#: instead of tracking the motion on (ReplanSettings.stop_when_lost). Tracked from a state
#: it was not planned for, a motion can drive the passive joint faster and faster:
#: sim1_pp under the robustness benchmark's pulses, profile 4, an elbow push at 0.16 s,
#: the re-plans at 0.5-2 s finding nothing within the bound: the elbow at 19 rad/s by 2 s
#: and 12-33 N m of torque, against tau_max = 3 N m. The velocity, not the angle: a push
#: shows at once as a velocity off the motion's (there, 1.2 rad/s at 0.5 s; 0.37-0.65
#: rad/s or more at 90 % of the pulse profiles' stops), while an angle off a fast motion
#: can be a small lag that the next re-plan takes up (sim3_pp, Coulomb friction on the
#: elbow the model lacks: 0.2 rad but 0.036 rad/s off at 1.5 s, moving at 8.9 rad/s; a
#: stop there, with an angle limit of 0.05 rad, left it 3.2 rad off where it had landed).
#: By the velocity alone that run is still stopped, at 2 s and 1.1 rad/s off, and ends 3.1
#: rad off: the one outcome of the Pendubot's robustness grids outside the pulses that
#: the stop loses (one sim1_pp torque-noise repeat it gains; docs/replanning.md).
LOST_VELOCITY = 0.25
#: The stopping motions tried (s), shortest first: the first whose predicted peak torque
#: keeps the margin is taken, else the one of least peak. Its deceleration is that of
#: basis.start_term, pi |dq_a| / (2 D) at most.
_STOP_DURATIONS = (0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0)
#: The shortest recovery after a brake (s), when less than recovery_time is left: from
#: sim1_pp's target at rest with the elbow at 0.1 rad/s, the optimal-control oracle's
#: least time to land within 3 N m was 0.96 s (docs/replanning.md, "What physics allows
#: after a push").
_SHORTEST_RECOVERY = 0.9
#: A brake up to this much longer than the shortest (s) may be taken when it stops
#: nearer the target (planner.brake.plan_brake's slack).
_BRAKE_SLACK = 0.2
#: How many times lost_velocity the passive joint must be off a motion after the
#: scheduled re-plans for it to count as lost there: torque noise alone moves it
#: 0.26-0.67 rad/s off a recovery's swing (sim1_pp at 0.27-0.6 N m, once 1.1), where a
#: re-plan from that noisy state, or a brake, lost landings (torque noise 0.90 -> 0.71 at
#: 0.25 rad/s), and a push that leaves it less off is braked at rest if the recovery
#: finds nothing.
_LOST_IN_MOTION = 4.0
#: After a recovery, no new check for this long (s): a push may still be pushing.
_HOLD_OFF = 0.3
#: After a refused one, this long: the same state would be refused again, and a search
#: that finds nothing costs about 0.6 s.
_HOLD_OFF_REFUSED = 1.0
#: The grid (s) on which a re-plan's warm start is refitted to the motion it replaces.
_FIT_STEP = 0.01
#: Standard deviations of the estimate a deviation must exceed to count.
_SIGNIFICANCE = 4.0
#: Steps between refreshes of the model the controller is given (10 ms at 1 ms steps).
_MODEL_EVERY = 10
#: A lag of the torque integrals is taken as the sensors' delay only when it leaves at
#: most this share of the identities' residual at lag 0. A late sensor's own lag leaves
#: under 1e-3 of it without sensor noise (1-5 % at 20 ms under 1 mrad, 17-70 % at 3-5
#: ms). Torque noise, which the controller answers a few steps later, makes lags of
#: 3-25 steps the least with 31-95 % of it, as noise on the sensors does early in a
#: motion (offline replays of sim1_pp, sim3_pp and sim1_pa, 3 s); Coulomb friction on
#: the active joint that the model lacks, lags of 1-2 steps with 3.4-16 % (sim2_pp,
#: cf1 = 0.195 N m, 0.13-0.38 s), which taken as a delay cost 7 of that category's
#: levels (docs/replanning.md, "A late sensor").
_DELAY_EVIDENCE = 0.01
#: The held loop's oscillation test. Held at the deadbeat slope, the loop at rest is
#: z^2 - (2 - k - k g) z + (1 - k) = 0 behind an actuator that moves k of the way to its
#: command each step (g the slope times dt): stable only for k < 4 / (2 + g), 4/3 at
#: g = 1, so an actuator that overshoots (the benchmark's torque response up to k = 2)
#: turns the hold into a limit cycle at half the sample rate, the commanded torque
#: changing sign every step (sim1_pp at k = 1.81: +-0.87 N m). There the lag-1
#: correlation of the commanded active torque is -1; holding under torque noise it is
#: about 0, under sensor noise at most -0.5. Below _ALTERNATION, over a running window of
#: _ALTERNATION_WINDOW s in which the torque has changed sign at every step, the hold's
#: slope above phi is halved, at most _HOLD_HALVINGS
#: times (1/32: 32 1/s at dt = 1 ms, below the 105 1/s that k = 1.9 allows), and never
#: raised again: an actuator does not change within a run.
_ALTERNATION = -0.8
_ALTERNATION_WINDOW = 0.05
_HOLD_HALVINGS = 5
#: The longest sensor delay the supervisor looks for by default (s).
DEFAULT_MAX_DELAY = 0.05
#: The observer's estimate of the state, as the supervisor's outputs.
ESTIMATE_NAMES = tuple(f"{name}_est" for name in STATE_NAMES)
#: The supervisor's outputs: the active reference, the planned passive motion, the model,
#: the hold's scale and the estimate's velocity gain (the observer's on the active joint;
#: 1 without one), the estimated state (NaN without an observer).
SUPERVISOR_OUTPUTS = REFERENCE_NAMES + PLANNED_PASSIVE_NAMES + MODEL_INPUT_NAMES + \
    FRICTION_INPUT_NAMES + HOLD_INPUT_NAMES + ("identified",) + ESTIMATE_NAMES
#: The supervisor's outputs a ``controller_system`` with ``model_inputs``,
#: ``friction_inputs`` and ``hold_input`` takes after the measurement: the model (a, b, d),
#: the joint friction (zeros unless identified), the hold's scale and the velocity gain.
CONTROLLER_FEED_OUTPUTS = slice(SUPERVISOR_OUTPUTS.index(MODEL_INPUT_NAMES[0]),
                                SUPERVISOR_OUTPUTS.index("identified"))


@dataclass(frozen=True)
class ReplanSettings:
    """How the supervisor re-plans.

    Parameters
    ----------
    times : tuple of float
        When to re-plan (s), increasing, each inside the first motion (0, tf).
    tau_max, dq_max : float, optional
        Bounds every re-plan must keep, as predicted with the identified model.
    family : Family, default REPLAN_FAMILY
        The re-plans' basis family.
    friction : bool, default True
        Identify joint friction too; the controller, the observer and the re-plans then
        use the identified friction (each coefficient clipped at 0). Friction the model
        lacks is what the robustness benchmark's model category missed: identified,
        every friction level lands on the Pendubot, and the Acrobot's active elbow's on
        sim1_pa (docs/replanning.md, "Joint friction").
    max_relative_error : float, default 0.01
        The identifier's threshold (:class:`MomentumIdentifier`).
    identity_window : float, default 0.0
        The identifier's ``window`` (s): also fit the identities with an offset per
        window, and take that fit when the two disagree (torque the identities do not
        see, :class:`MomentumIdentifier`); 0 fits them from the start only.
    ratio_from_passive : bool, default True
        Where the two differ by more than 0.15 %, take the arm's ratios from the passive
        joint's identity alone and only the scale from the active joint's
        (:class:`MomentumIdentifier`'s ``passive``): torque the actuator adds unseen
        leaves the passive identity exact, and the passive joint's motion depends on
        those ratios alone. False fits both identities together.
    max_delay : float, default DEFAULT_MAX_DELAY
        The longest measurement delay (s) to look for: the identifier also fits its
        identities with the torque integrals of up to this long ago, and once a lag
        explains all but 1 % of the residual at lag 0 it is taken as the sensors'
        delay: the identifier pairs the rows with the torque of then, and the observer
        corrects with each late measurement at its own time and predicts the state to
        now with the torque applied since (docs/replanning.md, "A late sensor"). 0 does
        not look. Needs ``observer`` for the prediction.
    torque_margin : float, default 0.85
        A re-plan's predicted peak torque is held to ``torque_margin x tau_max``: the
        controller needs the rest to reject the error the plan does not know about
        (measured on sim1_pp at +-10 %: with no margin 8 % of runs exceed tau_max in
        closed loop).
    observer : bool, default True
        Estimate the state with :class:`ptlum.plant.observer.KalmanObserver`: the
        controller, the re-plans and the recovery check then use the estimate, not the
        raw measurement (the identifier keeps the raw measurement).
    recovery : bool, optional
        Re-plan also when the passive joint at rest, after the motion, is off the target
        or drifts. None (the default): on for the Pendubot, off for the Acrobot, where it
        changes no measured outcome and costs searches at rest (docs/replanning.md).
        Checked every ``check_every`` s after the last scheduled time, a
        re-plan is triggered when its angle or drift is off by more than
        ``recovery_tolerance``
        (rad, rad/s). The angle and the drift are those of a line fitted to the measured
        z = q_p + (M_pa / M_pp) q_a, which moves at a constant rate at rest (the passive
        joint's momentum keeps its value), and the re-plan starts from that line, unless
        the observer's estimate has left it (a push). It plans to reach the target in
        ``recovery_time`` (in 4/3 of it when no motion lands in it): a push, or a landing
        the true arm missed, gets a new motion from the moving state. Not during a motion
        (a late sensor trips such a check in motions that would land).
    check_every, recovery_time : float, default 0.1, 1.5
        In seconds.
    recovery_tolerance : (float, float), default RECOVERY_TOLERANCE
        (rad, rad/s): how far off, or how fast drifting, the passive joint at rest must be
        for a recovery.
    tolerance : (float, float), default (2e-3, 2e-3)
        (rad, rad/s): how closely the passive joint must follow its motion to be on track
        (``skip_on_track``).
    stop_when_lost : bool, optional
        When a scheduled re-plan finds no motion and the passive joint's velocity is off
        its planned motion's by more than ``lost_velocity`` (rad/s), stop the motion instead
        of tracking one that no longer lands: by a brake (``brake``) where one keeps the
        torque margin, else by bringing the active joint to rest within it (the shortest of
        a few stopping motions whose torque, predicted with the controller's model, keeps
        it), after which the passive joint coasts; the next re-plan, or a recovery at rest,
        starts from there. With ``brake``, a motion after the scheduled re-plans that
        leaves its passive joint as far off is planned again at once, and stopped so when
        that finds nothing. False keeps the motion, whatever it does. None (the
        default): on for the Pendubot, off for the Acrobot. On sim1_pa's robustness grid
        it kept as many perturbation runs within the bound (37 of 50; median peak 8.1
        against 8.2 N m), and with viscous friction on the passive shoulder (b1 = 0.015
        N m s/rad) it stopped the elbow 9.8 rad short of its target, where tracking on
        ended 0.11 rad off (docs/replanning.md, "A lost motion").
    lost_velocity : float, default LOST_VELOCITY
        In rad/s, > 0.
    brake : bool, default True
        A lost motion is stopped by a brake where one keeps the torque margin: the active
        joint swung once so that the passive joint too ends at rest, wherever
        (:func:`ptlum.planner.brake.plan_brake`), else as ``stop_when_lost`` says. A
        recovery at rest that finds no motion while the passive joint drifts faster than
        ``lost_velocity`` brakes it too. Only where lost motions are stopped; the
        Acrobot's passive shoulder keeps its momentum, so no brake stops it
        (docs/replanning.md, "A brake").
    max_recoveries : int, default 3
        At most this many recoveries per run, taken or refused: each costs a search
        (about 60 ms, 0.6 s when it finds nothing), and each new motion starts from a
        noisy state, so that more of them only trade one error for another.
    skip_on_track : bool, default False
        Keep the motion at a scheduled time when the passive joint follows its plan
        within ``tolerance`` (and 4 standard deviations of the estimate): with an arm like
        the model, a re-plan from a noisy state can only add error. Off by default: with
        the arm +-10 % off and noise it kept motions the later, better-identified re-plans
        would have corrected (sim2_pp, 16 draws: 75 % success against 94 %).
    search_starts : int, optional
        The most random starting points a re-plan's search polishes after its warm
        starts (the polish's ``starts``; for the Acrobot the projected points its
        fallback polishes, when none of them keeps the torque margin; 0, the Acrobot's
        only, polishes none and takes the projected motion of least excess if it keeps
        ``tau_max``). None: REPLAN_SEARCH_STARTS for the Pendubot, ACROBOT_SEARCH_STARTS
        (0) for the Acrobot. It bounds a re-plan's compute when no warm start lands (the
        constants' comments).
    settle_by : float, optional
        No recovery starts later than ``settle_by - recovery_time`` (s): a recovery still
        moving when the run ends leaves the arm worse off than the small drift that
        triggered it. None: no such limit; :func:`ptlum.experiments.run.simulate` gives
        the run's duration.
    recovery_replans : tuple of float, default RECOVERY_REPLANS
        When a recovery motion is planned again, from the measured moving state with the
        identified model to the same end, as increasing fractions of its time inside (0,
        1); () for none. The motion is kept when the passive joint follows it within
        ``tolerance`` (and 4 standard deviations of the estimate), and when the re-plan
        fails.
    """

    times: tuple[float, ...]
    tau_max: float | None = None
    dq_max: float | None = None
    family: Family = REPLAN_FAMILY
    friction: bool = True
    max_relative_error: float = 0.01
    identity_window: float = 0.0
    ratio_from_passive: bool = True
    max_delay: float = DEFAULT_MAX_DELAY
    torque_margin: float = 0.85
    observer: bool = True
    recovery: bool | None = None
    check_every: float = 0.1
    recovery_time: float = 1.5
    recovery_tolerance: tuple[float, float] = RECOVERY_TOLERANCE
    tolerance: tuple[float, float] = (2e-3, 2e-3)
    stop_when_lost: bool | None = None
    lost_velocity: float = LOST_VELOCITY
    brake: bool = True
    max_recoveries: int = 3
    skip_on_track: bool = False
    search_starts: int | None = None
    settle_by: float | None = None
    recovery_replans: tuple[float, ...] = RECOVERY_REPLANS

    def __post_init__(self) -> None:
        if not 0 < self.torque_margin <= 1:
            raise ValueError(f"torque_margin must be in (0, 1], got {self.torque_margin!r}")
        times = tuple(float(t) for t in self.times)
        if not times or not increasing_inside(times, 0.0, math.inf):
            raise ValueError(f"re-plan times must be finite, > 0 and increasing, got "
                             f"{list(self.times)}")
        object.__setattr__(self, "times", times)
        if not (math.isfinite(self.max_delay) and self.max_delay >= 0):
            raise ValueError(f"max_delay must be finite and >= 0, got {self.max_delay!r}")
        for label in ("check_every", "recovery_time"):
            value = getattr(self, label)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{label} must be finite and > 0, got {value!r}")
        if isinstance(self.max_recoveries, bool) or not isinstance(self.max_recoveries, int) \
                or self.max_recoveries < 0:
            raise ValueError(f"max_recoveries must be an integer >= 0, got "
                             f"{self.max_recoveries!r}")
        if self.search_starts is not None and (
                isinstance(self.search_starts, bool) or
                not isinstance(self.search_starts, int) or self.search_starts < 0):
            raise ValueError(f"search_starts must be an integer >= 0, got "
                             f"{self.search_starts!r}")
        if self.settle_by is not None and not (math.isfinite(self.settle_by) and
                                               self.settle_by > 0):
            raise ValueError(f"settle_by must be finite and > 0, got {self.settle_by!r}")
        if not (math.isfinite(self.lost_velocity) and self.lost_velocity > 0):
            raise ValueError(f"lost_velocity must be finite and > 0, got "
                             f"{self.lost_velocity!r}")
        for label in ("recovery_tolerance", "tolerance"):
            value = getattr(self, label)
            if len(value) != 2 or not all(math.isfinite(v) and v > 0 for v in value):
                raise ValueError(f"{label} must be two numbers > 0, got {value!r}")
        fractions = tuple(float(f) for f in self.recovery_replans)
        if not increasing_inside(fractions, 0.0, 1.0):
            raise ValueError(f"recovery_replans must be increasing fractions inside (0, 1), "
                             f"got {list(self.recovery_replans)}")
        object.__setattr__(self, "recovery_replans", fractions)

    def search_starts_for(self, system: System) -> int:
        """The polish's ``starts`` of ``system``'s re-plans: ``search_starts``, or by
        default REPLAN_SEARCH_STARTS for the Pendubot and ACROBOT_SEARCH_STARTS for the
        Acrobot.

        Raises
        ------
        ValueError
            0 for the Pendubot, whose search has no projection to fall back on.
        """
        pendubot = System(system) is System.PENDUBOT
        if self.search_starts is None:
            return REPLAN_SEARCH_STARTS if pendubot else ACROBOT_SEARCH_STARTS
        if pendubot and self.search_starts == 0:
            raise ValueError("search_starts = 0 (no polish) is for the Acrobot's "
                             "projection only; the Pendubot's search needs 1 or more")
        return self.search_starts

    def stop_for(self, system: System) -> bool:
        """Whether a lost motion is stopped for ``system``: ``stop_when_lost``, or by
        default for the Pendubot and not for the Acrobot."""
        return _pendubot_default(self.stop_when_lost, system)

    def recovery_for(self, system: System) -> bool:
        """Whether re-plans at rest are on for ``system``: ``recovery``, or by default on
        for the Pendubot and off for the Acrobot."""
        return _pendubot_default(self.recovery, system)


def _pendubot_default(given: bool | None, system: System) -> bool:
    """A switch as given, or when None on for the Pendubot and off for the Acrobot."""
    return bool(given) if given is not None else System(system) is System.PENDUBOT


@dataclass
class ReplanEvent:
    """One re-plan: when, whether its motion was taken and why, what it cost."""

    t: float
    accepted: bool
    reason: str
    compute_s: float
    predicted_peak: float | None = None
    h: float | None = None
    identified: bool = False
    windowed: bool = False
    delay: float = 0.0
    theta: list = field(default_factory=list)
    target: list | None = None
    friction: list | None = None
    stopped: float | None = None

    def as_dict(self) -> dict:
        return dict(vars(self))


#: Identified friction coefficients at most this large (N m s/rad, N m) are taken as 0.
#: On an arm without friction the fit leaves 1e-8-2e-6 (integration error), and a
#: Coulomb coefficient on the passive joint however small makes the planner's kernel
#: shorten its steps at every velocity reversal: sim1_pp's first re-plan took 288 ms
#: for cf2 = 4.4e-7 N m against 103 ms for none. 1e-5 N m on sim1_pp's elbow moves it by
#: about 5e-4 rad over a 3 s motion; the benchmark's smallest friction levels are
#: 0.0025 N m s/rad and 0.003 N m.
_FRICTION_FLOOR = 1e-5


def replan_gains(gains: SMCGains, dt: float) -> SMCGains:
    """The controller's gains with replan: ``gains``, held at the target with the deadbeat
    slope 1 / dt and on the surface of slope HOLD_MU, unless they give their own
    (:class:`SMCGains`, ``docs/controller.md``, "Holding the target").

    Examples
    --------
    >>> held = replan_gains(SMCGains(mu=0.2, phi=1.0, eps=1.3, zeta=0.01), 1e-3)
    >>> held.hold, held.hold_mu
    (1000.0, 2.0)
    """
    if gains.hold is None:
        gains = replace(gains, hold=1.0 / dt)
    return gains if gains.hold_mu is not None else replace(gains, hold_mu=max(HOLD_MU, gains.mu))


def _friction_of(estimate) -> Friction:
    """The friction a re-plan accounts for: the identified one, each coefficient at most
    _FRICTION_FLOOR (noise can make a small one negative, which no joint has) taken as 0;
    none until the friction is identified, or when it is not asked for."""
    if estimate.friction is None or not estimate.friction_identified:
        return NO_FRICTION
    return Friction(*(float(v) if v > _FRICTION_FLOOR else 0.0 for v in estimate.friction))


def _is_arm(theta) -> bool:
    """(a, b, d) of an arm: b > 0 and M(q2) positive definite for every q2, that is
    d > 0 and d (a - d) > b^2 (:func:`ptlum.plant.dynamics.model_entries`)."""
    a, b, d = (float(v) for v in theta)
    return b > 0 and d > 0 and d * (a - d) > b * b


def increasing_inside(values, low: float, high: float) -> bool:
    """Whether each of ``values`` lies inside (low, high) (so none is NaN) and above the
    one before: a schedule of re-plan times or fractions (the config checks its keys
    with it too)."""
    return all(low < v < high for v in values) and \
        all(a < b for a, b in zip(values, values[1:], strict=False))


def _segment_layout(n_max: int) -> dict[str, slice]:
    names = [("start", 1), ("q_a0", 1), ("dq_a0", 1), ("decay", 1), ("tf", 1), ("q_pd", 1),
             ("n", 1), ("p", n_max)]
    layout, offset = {}, 0
    for name, size in names:
        layout[name] = slice(offset, offset + size)
        offset += size
    return layout


def supervisor_system(task: Task, p, settings: ReplanSettings, dt: float, *,
                      events: list | None = None,
                      name: str = "supervisor") -> control.NonlinearIOSystem:
    """Build the supervisor as a discrete-time ``control.nlsys`` of sample time ``dt``.

    At step k it takes the measured state at t_k and the torque applied from t_k on
    (inputs ``q1, q2, dq1, dq2, tau1, tau2``). Its outputs at step k, from its state alone:
    ``q_a_ref, dq_a_ref, ddq_a_ref`` of the motion being tracked, the planned ``q_p, dq_p``
    of that motion, the model ``theta_a, theta_b, theta_d`` for the controller (the
    nominal one until identified) and its joint friction ``b1, b2, cf1, cf2`` (zeros
    unless identified), for the controller's hold ``hold_scale`` (halved where the held
    loop oscillates) and ``velocity_gain`` (the observer's on the active joint, 1 without
    one), ``identified``, and the observer's estimate of the
    state at t_k (``q1_est, q2_est, dq1_est, dq2_est``; NaN without an observer),
    corrected by the measurement at t_k: only these outputs depend on the inputs, and only
    on the measurement, so the loop through the controller's torque has no algebraic
    part.

    Parameters
    ----------
    task : Task
        The motion as first planned (from rest at t = 0), with the nominal model.
    p : array_like
        Its parameter vector.
    settings : ReplanSettings
    dt : float
        The control step (s).
    events : list, optional
        Each re-plan's :class:`ReplanEvent` is appended to it (a record, not state).
    name : str, default "supervisor"

    Returns
    -------
    control.NonlinearIOSystem

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> task = Task("pendubot", arm, (2.8, 1.9), (2.01, 0.94), 3.0)
    >>> table3 = [1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804]
    >>> sup = supervisor_system(task, table3, ReplanSettings(times=(1.0,)), 1e-3)
    >>> y = sup.output(0.0, sup.initial_state, np.zeros(6))
    >>> float(y[0]), float(y[1])            # the first motion starts at rest at q_a0
    (2.8, 0.0)
    """
    if task.moving:
        raise UsageError("the supervisor starts from a plan from rest")
    if max(settings.times) >= task.tf:
        raise UsageError(f"re-plan times must lie inside the motion (0, tf = {task.tf:g}) "
                         f"s, got {list(settings.times)}")
    p = np.asarray(p, dtype=float)
    # The sensors' delay is looked for only where the observer can predict across it.
    lags = round(settings.max_delay / dt) if settings.observer else 0
    identifier = MomentumIdentifier(task.params, task.q0, friction=settings.friction,
                                    max_relative_error=settings.max_relative_error,
                                    window=settings.identity_window,
                                    passive=(task.system.passive if settings.ratio_from_passive
                                             else None), lags=lags)
    n_max = max(p.size, settings.family.n_params)
    segment = _segment_layout(n_max)
    memory = slice(0, identifier.state_size)
    torque = slice(memory.stop, memory.stop + 2)
    primed = torque.stop
    next_replan = primed + 1
    # The controller's model: (a, b, d), the friction and whether identified, refreshed
    # every _MODEL_EVERY steps (solving the estimate at every step would double the loop's
    # cost).
    model = slice(next_replan + 1, next_replan + 9)
    observer = KalmanObserver(dt, max_delay=lags * dt) if settings.observer else None
    estimated = slice(model.stop, model.stop + (observer.state_size if observer else 0))
    # The recovery check: when it may next run, the sums of the line fitted to z at rest
    # (weights, tau, z, tau^2, tau z, z^2; tau from the motion's end, z from its value on
    # target), which forget with _REST_MEMORY, and the coupling M_pa / M_pp z is made with.
    next_check = estimated.stop
    rest = slice(next_check + 1, next_check + 7)
    coupling = rest.stop
    recoveries = coupling + 1
    # The sensors' delay taken (steps; 0 until a lag explains the identities).
    delay = recoveries + 1
    # The hold's oscillation test: running means of the commanded active torque times
    # the one before and of its square, the steps it has changed sign in a row, and the
    # halvings of the hold's slope so far.
    held = slice(delay + 1, delay + 5)
    alternation_alpha = min(1.0, dt / _ALTERNATION_WINDOW)
    alternation_steps = max(1, round(_ALTERNATION_WINDOW / dt))
    forget = math.exp(-dt / _REST_MEMORY)
    # The weight of _REST_SPAN of samples: the line is fitted from that much on.
    enough_rest = (1.0 - math.exp(-_REST_SPAN / _REST_MEMORY)) / (1.0 - forget)
    # A recovery's mid-course re-plans: how many of them are done, and the recovery's
    # start and end (s), which the re-plans keep.
    midcourse = slice(held.stop, held.stop + 3)
    # 1 while the motion tracked is a brake (ReplanSettings.brake), whose end the
    # recovery check takes as rest without waiting for the line.
    braking = midcourse.stop
    # 1 once a lost motion has been stopped with braking on: a push the identities do not
    # know of spoils every later estimate (they integrate from the start), so the
    # controller's model is kept from then on.
    pushed = braking + 1
    base = pushed + 1
    size = base + segment["p"].stop
    system, target = task.system, task.qd
    recovery = settings.recovery_for(system)
    stop_lost = settings.stop_for(system)
    active, passive = system.active, system.passive
    check_steps = max(1, round(settings.check_every / dt))
    # Where the motion's start time and length lie in x, read at every step (seg()
    # builds its slice anew).
    start_at, tf_at = base + segment["start"].start, base + segment["tf"].start
    # Where the compiled routine (ptlum.smc.routine.step) finds each part, and its constants.
    fields = {"recovery": int(recovery), "memory": memory.start, "memory_stop": memory.stop,
              "torque": torque.start, "primed": primed,
              "estimated": estimated.start if observer else -1,
              "estimated_stop": estimated.stop, "model": model.start, "delay": delay,
              "rest": rest.start, "coupling": coupling, "start": start_at, "tf": tf_at,
              "q_pd": base + segment["q_pd"].start, "held": held.start, "passive": passive,
              "active": active, "alternation_steps": alternation_steps,
              "halvings_max": _HOLD_HALVINGS}
    layout = np.array([fields[name] for name in routine.LAYOUT_FIELDS], dtype=np.int64)
    values = {"dt": dt, "forget": forget, "target1": target[0], "target2": target[1],
              "alternation_alpha": alternation_alpha, "alternation": _ALTERNATION}
    constants = np.array([values[name] for name in routine.CONSTANT_FIELDS], dtype=float)
    identifier_constants = identifier.sample_constants
    observer_constants = observer.step_constants if observer else (dt, 0.0, 0.0, 0)

    def seg(x, key):
        return x[base + segment[key].start: base + segment[key].stop]

    initial = np.zeros(size)
    if observer is not None:
        initial[estimated] = observer.initial()
    initial[base + segment["q_a0"].start] = task.q_a0
    initial[base + segment["decay"].start] = task.start_decay
    initial[base + segment["tf"].start] = task.tf
    initial[base + segment["q_pd"].start] = task.qd[task.system.passive]
    initial[base + segment["n"].start] = p.size
    initial[base + segment["p"].start: base + segment["p"].start + p.size] = p
    cache: dict = {}
    nominal_theta = np.array(inertia_coefficients(task.params))
    initial[model] = [*nominal_theta, *NO_FRICTION.as_dict().values(), 0.0]

    def motion(x):
        """The tracked motion on the control grid: its planned passive joint (filled in by
        _plan_passive, for the logs) and its active reference (q_a, dq_a, ddq_a) rows."""
        key = x[base:].tobytes()
        if key not in cache:
            n = int(seg(x, "n")[0])
            vector = seg(x, "p")[:n].copy()
            q0 = list(task.q0)
            q0[active] = float(seg(x, "q_a0")[0])
            dq0 = [0.0, 0.0]
            dq0[active] = float(seg(x, "dq_a0")[0])
            moving = Task(system, task.params, tuple(q0), target, float(x[tf_at]),
                          dq0=tuple(dq0), decay=float(seg(x, "decay")[0]))
            # The reference on the control grid, once per motion: a lookup per step.
            steps = int(math.floor(moving.tf / dt + 1e-9))
            grid = np.minimum(np.arange(steps + 1) * dt, moving.tf)
            active_motion = np.column_stack(moving.active_motion(vector, grid, checked=True))
            active_motion[-1, 1:] = 0.0          # at rest from tf on
            cache.clear()
            cache[key] = ({}, active_motion)
        return cache[key]

    def outfcn(t, x, u, params):
        planned, active_motion = motion(x)
        k = min(max(round((t - float(x[start_at])) / dt), 0), len(active_motion) - 1)
        q_p, dq_p = planned.get(k, (math.nan, math.nan))
        return routine.output(x, np.asarray(u, dtype=float), active_motion[k], q_p, dq_p,
                              layout, observer_constants)

    def updfcn(t, x, u, params):
        x = np.array(x, dtype=float)
        u = np.asarray(u, dtype=float)
        # The routine in one compiled call (ptlum.smc.routine.step), in this order: the
        # line at rest, the identifier, the observer, the hold's oscillation test. The
        # identifier takes the raw measurement: the observer's estimate leans on the
        # model, and fitting a model to it takes some of that model back (measured: the
        # Acrobot then "identifies" an arm with b < 0 by 0.5 s; sim1_pp at 1 mrad lands
        # 83 % of runs against 92 % from the raw measurement). The observer's gains, the
        # rare part of its step, are solved first, here (scipy).
        identified = bool(x[model.stop - 1])
        variance_taken = observer is not None and observer.refresh(x[estimated], u[:4],
                                                                   identified)
        squares = identifier.squares_of(x[memory], float(u[2]), float(u[3])) \
            if x[primed] else (0.0, 0.0)
        routine.step(x, float(t), u, *squares, variance_taken, layout, constants,
                     identifier_constants, observer_constants)
        step = round(t / dt)
        if step % _MODEL_EVERY == 0 and not x[pushed]:
            estimate = identifier.estimate_of(x[memory], int(x[delay]))
            late = _sensor_delay(x) if lags else 0
            if late != int(x[delay]):
                # Taken once the fit paired with it determines the arm: a sensor that late
                # leaves the fit at lag 0 too scattered to count as identified.
                paired = identifier.estimate_of(x[memory], late)
                if paired.identified and _is_arm(paired.theta):
                    x[delay], estimate = late, paired
            # Only an arm's: an estimate no arm has (M not positive definite at some
            # q2) would give the controller, and the observer, infinite accelerations.
            arm = estimate.identified and _is_arm(estimate.theta)
            theta = estimate.theta if arm else nominal_theta
            friction = _friction_of(estimate) if arm else NO_FRICTION
            x[model] = [*theta, *friction.as_dict().values(), float(estimate.identified)]
        k = int(x[next_replan])
        event = None
        if k < len(settings.times) and t >= settings.times[k] - 0.5 * dt:
            x[next_replan] = k + 1
            measured = _measured(x, u)
            on_track = _on_track(x, t, measured) if settings.skip_on_track else None
            event = on_track or _replan(x, t, measured, float(task.tf))
            if on_track is None and not event.accepted and stop_lost:
                _stop_if_lost(x, t, measured, event)
        elif recovery and k == len(settings.times) and _midcourse_due(x, t):
            event = _midcourse(x, t, _measured(x, u))
        elif recovery and k == len(settings.times) and step % check_steps == 0:
            measured = _measured(x, u)
            event = _lost_motion(x, t, measured) if t < _motion_end(x) - 0.5 * dt \
                else _recover(x, t, measured)
        if event is not None and events is not None:
            events.append(event)
        return x

    def _measured(x, u):
        """What a re-plan and the recovery check take as measured: the observer's
        estimate at t_k, else the measurement."""
        if observer is None:
            return u[:4]
        return [*observer.posterior_of(x[estimated])]

    def _sensor_delay(x) -> int:
        """The sensors' delay (steps) the identities point to: the lag whose torque
        integrals leave the least of their residual, if it leaves at most
        _DELAY_EVIDENCE of lag 0's and is not the last; 0 again once lag 0 fits better
        than the delay taken; else the delay taken so far."""
        residuals = identifier.delay_residuals(x[memory])
        taken = int(x[delay])
        if residuals is None:
            return taken
        best = int(np.argmin(residuals))
        # The last lag says only "at least this late": a sensor later than max_delay, or
        # a residual that falls with the lag for another reason; not a delay.
        if best < lags and residuals[best] <= _DELAY_EVIDENCE * residuals[0]:
            return best
        if taken and residuals[0] <= residuals[taken]:
            return 0
        return taken

    def _motion_end(x) -> float:
        """When the tracked motion ends (s): the arm is at rest from then on."""
        return float(x[start_at]) + float(x[tf_at])

    def _z(x, state) -> float:
        """z of a state (angles from the target): where the passive joint stops when the
        active joint is brought to its target at rest."""
        return routine.rest_coordinate(float(state[passive]), float(seg(x, "q_pd")[0]),
                                       float(x[coupling]), float(state[active]),
                                       target[active])

    def _rest_line(x, t) -> tuple[float, float, float, float] | None:
        """The line at rest at t: (z, its drift, and the standard errors of both), or None
        before _REST_SPAN of samples."""
        w, s_t, s_z, s_tt, s_tz, s_zz = (float(v) for v in x[rest])
        if w < enough_rest - 0.5:
            return None
        mean_t, mean_z = s_t / w, s_z / w
        var_t, cov, var_z = s_tt - s_t * mean_t, s_tz - s_t * mean_z, s_zz - s_z * mean_z
        if var_t <= 0.0:
            return None
        slope = cov / var_t
        residual = max(var_z - slope * cov, 0.0) / (w - 2.0)
        now = t - _motion_end(x)
        z = mean_z + slope * (now - mean_t)
        return (z, slope, math.sqrt(residual * (1.0 / w + (now - mean_t) ** 2 / var_t)),
                math.sqrt(residual / var_t))

    def _model_friction(x) -> Friction:
        """The controller's model's friction (zeros unless identified)."""
        return Friction(*x[model.start + 3: model.start + 7].tolist())

    def _spread(x):
        """The estimate's standard deviations (zeros without an observer)."""
        return observer.spread_of(x[estimated]) if observer else np.zeros(4)

    def _off_motion(x, t, measured) -> tuple[float, float]:
        """How far the passive joint is from its planned angle and velocity at t."""
        planned, _ = motion(x)
        q_p, dq_p = planned.get(round((t - float(x[start_at])) / dt),
                                (math.nan, math.nan))
        return abs(float(measured[passive]) - q_p), abs(float(measured[2 + passive]) - dq_p)

    def _significant(off_q, off_dq, tol_q, tol_dq, sigma_q, sigma_dq) -> bool:
        """Off by more than the tolerance and _SIGNIFICANCE standard deviations."""
        return off_q > max(tol_q, _SIGNIFICANCE * sigma_q) or \
            off_dq > max(tol_dq, _SIGNIFICANCE * sigma_dq)

    def _on_track(x, t, measured) -> ReplanEvent | None:
        """A kept motion when the passive joint follows it within the tolerance and
        _SIGNIFICANCE standard deviations of the estimate, else None."""
        off_q, off_dq = _off_motion(x, t, measured)
        spread = _spread(x)
        if _significant(off_q, off_dq, *settings.tolerance, spread[passive],
                        spread[2 + passive]):
            return None
        return ReplanEvent(t, False, f"on track: passive joint off by {off_q:.2g} rad, "
                           f"{off_dq:.2g} rad/s", 0.0)

    def _recover(x, t, measured) -> ReplanEvent | None:
        """A re-plan when the passive joint at rest is off the target or drifts, else None.

        z, where the passive joint stops with the active one on target (not for the
        Acrobot, whose q1 at rest the arm decides), and its drift are those of the line
        fitted at rest, and the re-plan starts from it; when the observer's estimate has
        left the line (a push), from the estimate. A deviation counts only beyond
        _SIGNIFICANCE standard deviations. At a brake's end it starts at once, from the
        estimate, with recovery_time, 4/3 of it, then all the time to ``settle_by``, or
        down to _SHORTEST_RECOVERY when less than recovery_time is left; such a recovery
        does not count against ``max_recoveries``. None during a motion: a check against the
        planned passive motion there tripped on a late sensor in motions that would have
        landed (sim1_pp's robustness delay score 0.24 at ten times the tolerance, against
        0.43 without recovery; at 25 times, a 6 ms delay still trips it). None also before
        _REST_SPAN of rest, and when the recovery could not end by ``settle_by``.
        """
        braked = x[braking] > 0.0 and t >= _motion_end(x) - 0.5 * dt
        # After a brake the arm is far off, however many recoveries came before.
        if t < x[next_check] or (x[recoveries] >= settings.max_recoveries and not braked):
            return None
        duration = settings.recovery_time
        left = math.inf if settings.settle_by is None else settings.settle_by - t
        if duration > left:
            # After a brake the arm is off by more than any drift: a shorter recovery.
            if not (braked and left >= _SHORTEST_RECOVERY):
                return None
            duration = left
        line = _rest_line(x, t)
        if line is None and not braked:
            return None                         # moving, or not yet a line at rest
        k, spread = float(x[coupling]), _spread(x)
        estimate_z = _z(x, measured)
        estimate_drift = float(measured[2 + passive]) + k * float(measured[2 + active])
        spread_z = math.hypot(spread[passive], k * spread[active])
        spread_drift = math.hypot(spread[2 + passive], k * spread[2 + active])
        if line is None:
            # At a brake's end: no line yet, and no time to wait for one; the estimate.
            z, drift, sigma_z, sigma_drift = estimate_z, estimate_drift, spread_z, spread_drift
        elif _significant(abs(estimate_z - line[0]), abs(estimate_drift - line[1]), 0.0, 0.0,
                          math.hypot(line[2], spread_z), math.hypot(line[3], spread_drift)):
            # The joint has left the line (a push): the observer follows it at once, the
            # line only after its memory. Judge by the estimate; fit anew.
            x[rest] = 0.0
            z, drift, sigma_z, sigma_drift = estimate_z, estimate_drift, spread_z, spread_drift
        else:
            z, drift, sigma_z, sigma_drift = line
            # The passive joint where the line puts it, given the active joint's estimate.
            measured = list(measured)
            measured[passive] = float(seg(x, "q_pd")[0]) + z - k * (
                float(measured[active]) - target[active])
            measured[2 + passive] = drift - k * float(measured[2 + active])
        off_q = 0.0 if system is System.ACROBOT else abs(z)
        if not _significant(off_q, abs(drift), *settings.recovery_tolerance, sigma_z,
                            sigma_drift):
            return None
        event = _replan(x, t, measured, t + duration)
        longer = t + _LONGER_RECOVERY * duration
        if not event.accepted and longer - t <= left:
            # At rest the arm can wait for a second search.
            retry = _replan(x, t, measured, longer)
            spent = event.compute_s + retry.compute_s
            event = retry if retry.accepted else event
            event.compute_s = spent
            if not event.accepted and braked and math.isfinite(left) and t + left > longer:
                # After a brake the arm can be far off: all the time there is.
                last = _replan(x, t, measured, settings.settle_by)
                event = last if last.accepted else event
                event.compute_s = spent + last.compute_s
        event.reason = (f"passive joint off by {off_q:.2g} rad, drifting {abs(drift):.2g} "
                        f"rad/s: " + event.reason)
        # A joint that drifts away fast is brought to rest for the next recovery, which
        # from rest lands what this one could not (docs/replanning.md, "A brake"); the
        # brake is not a recovery.
        if not event.accepted and stop_lost and abs(drift) > settings.lost_velocity and \
                _brake(x, t, measured, event, "; "):
            return event
        x[recoveries] += 1
        x[next_check] = t + (_HOLD_OFF if event.accepted else _HOLD_OFF_REFUSED)
        if event.accepted:                      # its mid-course re-plans from now on
            x[midcourse] = [0.0, t, _motion_end(x)]
        return event

    def _midcourse_due(x, t) -> bool:
        """Whether the recovery under way is due its next mid-course re-plan
        (ReplanSettings.recovery_replans)."""
        done, start, end = (float(v) for v in x[midcourse])
        fractions = settings.recovery_replans
        return end > 0.0 and done < len(fractions) and \
            t >= start + fractions[int(done)] * (end - start) - 0.5 * dt

    def _midcourse(x, t, measured) -> ReplanEvent:
        """The recovery's motion planned again from the measured state, to its end,
        unless the passive joint follows it within the tolerance (as _on_track)."""
        x[midcourse.start] += 1
        # Kept when the passive joint still follows it: from a noisy estimate of a fast
        # swing a re-plan can only add error (sim2_pp, sensor noise of 4 mrad and 0.04
        # rad/s: 5 of 10 repeats land re-planning always, 8 keeping a motion on track).
        event = _on_track(x, t, measured) or _replan(x, t, measured,
                                                     float(x[midcourse.stop - 1]))
        event.reason = "a recovery's mid-course re-plan: " + event.reason
        return event

    def _replan(x, t, measured, t_end: float) -> ReplanEvent:
        """Plan from the measured state to arrive at t_end; keep the motion in ``x``."""
        started = wallclock.perf_counter()
        estimate = identifier.estimate_of(x[memory], int(x[delay]))
        late = float(x[delay]) * dt
        theta = [float(v) for v in estimate.theta]

        friction = _friction_of(estimate)
        friction_values = None if estimate.friction is None else list(friction.as_dict().values())

        def refused(reason: str) -> ReplanEvent:
            return ReplanEvent(t, False, reason, wallclock.perf_counter() - started,
                               identified=estimate.identified, windowed=estimate.windowed,
                               delay=late, theta=theta, friction=friction_values)

        remaining = t_end - t
        if remaining < settings.family.min_tf:
            return refused(f"{remaining:.3f} s left, shorter than the family's shortest "
                           f"motion ({settings.family.min_tf:.3f} s)")
        fallback = ""
        try:
            if x[pushed]:
                raise ValueError("a push came since")
            arm = estimate.params(task.params)
        except ValueError as exc:
            # A push the identities do not know of can leave an estimate no arm has
            # (sim1_pp, pulse profile 37: from 1 s on); the controller's model is the
            # last one that was.
            arm, friction = equivalent_params(task.params, x[model][:3]), _model_friction(x)
            fallback = f" with the controller's model (the estimate not taken: {exc})"
        q, dq = (float(measured[0]), float(measured[1])), [float(measured[2]),
                                                             float(measured[3])]
        if system is System.ACROBOT:
            # p1 = 0 from rest (tau1 = 0): a measured state that breaks it by noise or
            # model error is put back on it, else no motion could stop.
            m = mass_matrix(arm, q)
            dq[0] = -m[0, 1] / m[0, 0] * dq[1]
        # The Pendubot's search: warm starts (a landing one saves the random pool) and the
        # sensitivity Jacobian, 31-41 ms median per re-plan (200 draws per case) against
        # 77-103 ms with neither. The Acrobot's: the projection (its passive joint lands
        # with the active one on the identified arm's curve, so any motion that lands q2
        # lands; planner.optimize), the same warm starts in its pool, and by default no
        # fallback polish (ACROBOT_SEARCH_STARTS); one asked for with search_starts uses
        # the differenced Jacobian (with the sensitivities and 1 mrad of noise its
        # polished plans landed 96 % of runs against 100 %: sim1_pa, +-10 %, 100 draws).
        current = seg(x, "p")[:int(seg(x, "n")[0])]
        warm = current.size == settings.family.n_params
        fast = system is System.PENDUBOT and warm
        reason = "planned" + fallback
        try:
            moving = Task(system, arm, q, target, remaining, dq0=tuple(dq),
                          friction=friction)
            # The Acrobot's q1 stops where the identified arm's reachable curve puts it,
            # whatever the motion (docs/constraint.md): plan for that q1d, however far
            # the true arm's curve lies from the model's.
            plan = plan_task(moving, method="projection" if system is System.ACROBOT
                             else "default", tau_max=bound, dq_max=settings.dq_max,
                             family=settings.family, settings=search,
                             snap_to_reachable=system is System.ACROBOT,
                             snap_tolerance=math.inf,
                             initial=[_continuation(x, t, moving), current] if warm else [],
                             jacobian="sensitivities" if fast else "differences")
        except PlanningError as exc:
            if exc.plan is None or not exc.plan.converged or not unmargined.within(
                    exc.plan.peak_abs_tau_a, exc.plan.peak_abs_dq):
                return refused(str(exc).splitlines()[0])
            # It lands within tau_max, only not within the margin (the controller's
            # headroom): better than keeping a motion that misses.
            plan = exc.plan
            reason = (f"planned beyond the torque margin: peak {plan.peak_abs_tau_a:.4g} of "
                      f"tau_max = {settings.tau_max:g} N m{fallback}")
        except (UsageError, ValueError) as exc:
            return refused(str(exc).splitlines()[0])
        _track(x, t, replace(moving, qd=tuple(plan.qd)), plan.p)
        return ReplanEvent(t, True, reason, wallclock.perf_counter() - started,
                           predicted_peak=float(plan.peak_abs_tau_a), h=float(plan.fitness),
                           identified=estimate.identified, windowed=estimate.windowed,
                           delay=late, theta=theta, target=[float(v) for v in plan.qd],
                           friction=friction_values)

    def _track(x, t, moving: Task, vector) -> None:
        """Track ``moving`` with the family's ``vector`` from t on: the new motion in x."""
        n = vector.size
        seg(x, "start")[0] = t
        seg(x, "q_a0")[0] = moving.q_a0
        seg(x, "dq_a0")[0] = moving.dq_a0
        seg(x, "decay")[0] = moving.start_decay
        seg(x, "tf")[0] = moving.tf
        seg(x, "q_pd")[0] = moving.qd[passive]
        seg(x, "n")[0] = n
        seg(x, "p")[:] = 0.0
        seg(x, "p")[:n] = vector
        x[rest] = 0.0                           # a new motion: a new rest to fit
        x[braking] = 0.0
        _plan_passive(x, moving, vector)

    def _stop_if_lost(x, t, measured, event: ReplanEvent) -> bool:
        """After a scheduled re-plan that found no motion: when the passive joint's
        velocity is further off its planned motion's than ``lost_velocity``, stop the
        motion (ReplanSettings.stop_when_lost) and say so in ``event``: by a brake
        (_brake) where one keeps the margin, else by stopping the active joint.

        The active joint's stop is a motion of the re-plans' family with every beta at
        zero: only the start term, which takes the active joint from its measured
        velocity to rest with zero acceleration at both ends. Its torque is predicted with
        the controller's own model (the one it tracks with), not the identifier's latest:
        a push spoils the latter (docs/replanning.md, "A lost motion"). True when
        stopped."""
        off_q, off_dq = _off_motion(x, t, measured)
        if not off_dq > settings.lost_velocity:
            return False
        lost = (f"; the passive joint {off_q:.2g} rad, {off_dq:.2g} rad/s off its "
                f"motion: ")
        x[midcourse] = 0.0                      # a recovery it stops ends there
        if settings.brake:
            x[pushed] = 1.0
        if _brake(x, t, measured, event, lost):
            return True
        started = wallclock.perf_counter()
        arm, friction, q, dq = _controller_start(x, measured)
        # Every beta zero moves nothing; the plateaus at their least keep the vector in
        # the family's bounds for any window, as the next re-plan's warm start.
        still = np.zeros(settings.family.n_params)
        still[:settings.family.orders] = basis.RHO_MIN
        best = None
        for duration in _STOP_DURATIONS:
            stop = Task(system, arm, q, target, duration, dq0=dq, decay=duration,
                        friction=friction)
            peak = float(kernel.evaluate_swarm(stop, still[None, :]).peak_abs_tau_a[0])
            # Shortest first: the first within the margin is also the least so far.
            if best is None or peak < best[1]:
                best = (stop, peak)
            if bound is None or peak <= bound:
                break
        stop, peak = best
        _track(x, t, stop, still)
        event.predicted_peak, event.stopped = peak, stop.tf
        event.compute_s += wallclock.perf_counter() - started
        event.reason += (f"{lost}the active joint stopped in {stop.tf:g} s (peak "
                         f"{peak:.3g} N m predicted)")
        return True

    def _lost_motion(x, t, measured) -> ReplanEvent | None:
        """During a motion after the scheduled re-plans (a recovery, a brake, the first
        motion's rest): the motion stopped as _stop_if_lost does once the passive joint
        is lost, with braking on; else None. A push during a motion tracked open loop
        on the passive joint goes on feeding it (sim1_pp, pulse profile 36: an elbow
        push at 4.0 s during a brake left the elbow at 9.6 rad/s by 5 s)."""
        if not (stop_lost and settings.brake):
            return None
        off_q, off_dq = _off_motion(x, t, measured)
        if not off_dq > _LOST_IN_MOTION * settings.lost_velocity:
            return None
        x[pushed] = 1.0
        if not x[braking]:
            # A motion to the target: planned again from here first, as a scheduled
            # re-plan is, to its end or the shortest recovery's.
            end = max(_motion_end(x), t + _SHORTEST_RECOVERY)
            if settings.settle_by is not None:
                end = min(end, settings.settle_by)
            event = _replan(x, t, measured, end)
            if event.accepted:
                x[midcourse] = 0.0
                event.reason = (f"lost during a motion ({off_q:.2g} rad, {off_dq:.2g} rad/s "
                                f"off): " + event.reason)
                return event
        else:
            event = ReplanEvent(t, False, "lost during a brake", 0.0)
        _stop_if_lost(x, t, measured, event)
        return event

    def _controller_start(x, measured):
        """The controller's model (arm and friction) and the measured angles and
        velocities, as a stop or a brake plans from them."""
        return (equivalent_params(task.params, x[model][:3]), _model_friction(x),
                (float(measured[0]), float(measured[1])),
                (float(measured[2]), float(measured[3])))

    def _brake(x, t, measured, event: ReplanEvent, why: str) -> bool:
        """Track the shortest brake within the margin (ReplanSettings.brake), predicted
        with the controller's model as the active joint's stop is; say so in ``event``.
        False when braking is off or no brake keeps the margin."""
        if not settings.brake:
            return False
        started = wallclock.perf_counter()
        arm, friction, q, dq = _controller_start(x, measured)
        found = plan_brake(Task(system, arm, q, target, 1.0, dq0=dq, friction=friction),
                           settings.family, bound, slack=_BRAKE_SLACK)
        event.compute_s += wallclock.perf_counter() - started
        if found is None:
            event.reason += f"{why}no brake within the margin"
            return False
        _track(x, t, found.task, found.vector)
        x[braking] = 1.0
        x[midcourse] = 0.0
        x[next_check] = _motion_end(x)
        event.predicted_peak, event.stopped = found.peak_abs_tau_a, found.task.tf
        event.reason += (f"{why}braked to rest in {found.task.tf:g} s at q = "
                         f"({found.q_end[0]:.3g}, {found.q_end[1]:.3g}) rad (peak "
                         f"{found.peak_abs_tau_a:.3g} N m predicted)")
        return True

    def _continuation(x, t, moving: Task) -> np.ndarray:
        """The rest of the motion being tracked as a vector of the re-plan's family: its
        active velocity from t on, less the new motion's start term, refitted
        (:func:`ptlum.planner.basis.fit_velocity`). The tracked vector itself describes
        another motion on the new, shorter window: from sim1_pp's own state at 2 s its
        polish fails and the pool costs 978 evaluations, the refitted one lands in 22."""
        _, active_motion = motion(x)
        k = round((t - float(x[start_at])) / dt)
        times = np.arange(0.0, moving.tf, _FIT_STEP)
        # Past its end the tracked motion is at rest: its last row has dq = 0.
        rows = np.minimum(k + np.round(times / dt).astype(int), len(active_motion) - 1)
        velocity = active_motion[rows, 1]
        _, start, _ = basis.start_term(times, moving.dq_a0, moving.start_decay)
        return basis.fit_velocity(times, velocity - start, moving.tf, settings.family)

    def _plan_passive(x, moving, vector) -> None:
        """The planned passive motion on the control grid: for the logs and for the
        recovery check."""
        planned, _ = motion(x)
        steps = np.arange(int(math.floor(moving.tf / dt + 1e-9)) + 1)
        trajectory = kernel.passive_trajectory(moving, vector,
                                               np.minimum(steps * dt, moving.tf))
        planned.update(zip(steps.tolist(), zip(trajectory.q[:, passive].tolist(),
                                               trajectory.dq[:, passive].tolist(),
                                               strict=True), strict=True))

    search = {"starts": settings.search_starts_for(task.system)}
    # What every new motion's predicted peak torque is held to: the margin's share of
    # tau_max (None: no bound).
    bound = None if settings.tau_max is None else settings.torque_margin * settings.tau_max
    # The bounds themselves, which a plan beyond the torque margin must still keep.
    unmargined = Limits(tau_max=settings.tau_max, dq_max=settings.dq_max)
    # The first motion's planned passive joint.
    _plan_passive(initial, task, p)
    import control  # here, not at the top: its import takes 2.4 s (ptlum.plant's docstring)

    sup = control.nlsys(updfcn, outfcn, name=name, dt=dt, states=size,
                        inputs=list(STATE_NAMES + TORQUE_NAMES),
                        outputs=list(SUPERVISOR_OUTPUTS))
    sup.initial_state = initial
    return sup
