"""A model-based state observer: the arm's state from noisy measurements of q and dq.

Why it exists: the sliding-mode law differentiates nothing, but its boundary layer turns
every 0.01 rad/s of velocity noise into a large torque, and a re-plan starts from the
measured state, so that noise on the start becomes an error at the landing. A filter that
only smooths lags, which the controller pays for (``docs/replanning.md``). This one
predicts with the arm's own model and the torque actually applied, so it does not lag,
and it learns the rest (model error, friction, a pushed arm) as an acceleration bias
per joint, a disturbance observer.

Per joint i the filter's state is z = (q_i, dq_i, b_i), with ddq_i = a_i(x, tau) + b_i
where a is the model's forward dynamics (:func:`ptlum.plant.dynamics.model_entries`).
Between steps z is predicted with a constant acceleration over the step; each
measurement corrects it with a steady-state Kalman gain (the discrete Riccati equation
of ``control.dlqe``, solved by scipy) for white acceleration noise, a random-walk bias
and the sensors' noise. The sensors' noise is not configured but measured: the second
difference of a measured signal over three 1 ms samples is almost only noise (6 sigma^2
of variance), so a running mean of its square gives sigma to about 10 %. A velocity's
second difference also holds whatever kicks the arm between samples (torque noise, a
pulse), so for the velocities a second bound is taken beside it, the trapezoid residual
dq_k + dq_k-1 - 2 (q_k - q_k-1) / dt: a torque held over the step cancels from it, and
what stays is the velocity noise (2 sigma^2) and the angle noise over dt; the smaller of
the two bounds is the estimate. With noise-free sensors the gain is close to one and
the estimate is the measurement.

With an identified model the process noise is much smaller (a long memory), which is
right while the model is all that drives the arm and wrong when something it lacks does
(torque noise, a push): the estimate then lags the arm. So the process noise adapts per
joint to the innovations (covariance matching): when their normalized square runs above
what the filter predicts, it goes up a factor of 10, back down when it runs below, between
the identified floor and the default.

The observer is a pure function of a flat state vector (:meth:`KalmanObserver.advanced`,
:meth:`KalmanObserver.estimate_of`) so that a discrete-time python-control system can
hold it (:func:`ptlum.smc.replan.supervisor_system`). ``advanced`` is two stages that also
work in place on a copy the caller made, for a compiled caller's step: the rare one in
Python (:meth:`KalmanObserver.refresh`, the gains) and the compiled rest (:func:`observe`).

Why one long module (about 600 lines): it is one concept, the filter. Its flat state's
layout, the gains' schedule and Riccati solve, and the compiled correction, prediction
and delay line all read the same offsets; split, each would restate the layout.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import scipy.linalg

from .friction import Friction
from .stepper import _friction_array, single_acceleration

__all__ = ["KalmanObserver", "OBSERVER_ACCEL_NOISE", "OBSERVER_BIAS_NOISE", "IDENTIFIED_SCALE",
           "SECOND_DIFFERENCE_VARIANCE", "TRAPEZOID_VARIANCE"]

#: Unmodelled acceleration, white (rad/s^2 per step): what the bias cannot follow.
OBSERVER_ACCEL_NOISE = 2.0
#: How fast the acceleration bias may move (rad/s^2 per step, a random walk): a torque
#: pulse of 1.5 N m over 0.05 s on the elbow of sim1_pp moves it 0.3 per step.
OBSERVER_BIAS_NOISE = 0.1
#: The process noise's variance with an identified model, relative to the defaults':
#: sigma about 316 times smaller (6e-3 rad/s^2 white, 3e-4 rad/s^2 per step on the
#: bias). With the identifier's noise bias taken out (:mod:`ptlum.plant.identification`)
#: the identified model's accelerations are off by about 0.05 %, and the filter can trust
#: it that long (docs/replanning.md, "What sets the floor under noise").
IDENTIFIED_SCALE = 1.0 / 100000.0
#: The variance of a second difference y_k - 2 y_k-1 + y_k-2 of white noise, in units of
#: the noise's own (1 + 4 + 1): what turns a mean square of second differences into
#: sigma^2 (here and in :mod:`ptlum.plant.identification`).
SECOND_DIFFERENCE_VARIANCE = 6.0
#: The variance of the trapezoid residual dq_k + dq_k-1 - 2 (q_k - q_k-1) / dt of white
#: velocity noise, in units of the noise's own (1 + 1).
TRAPEZOID_VARIANCE = 2.0
#: Time constant of the running noise estimate (s).
_NOISE_WINDOW = 0.2
#: Noise floors (rad, rad/s): a noise-free sensor still has a resolution; below these the
#: gain is within 1e-3 of one.
_NOISE_FLOOR = (1e-7, 1e-6)
#: Steps between gain updates: the noise estimate moves slowly, and dlqe costs 0.7 ms
#: (every 100 steps it would double the observer's cost per step). The first ones
#: sooner, as the noise estimate settles.
_GAIN_EVERY = 500
_EARLY_GAINS = (2, 20, 50, 100, 200)
#: The identified model's process noise adapts to what the innovations show, per joint,
#: by levels of _ADAPT_FACTOR between IDENTIFIED_SCALE and the default's. A long memory
#: is right for the identified arm alone, and wrong when something the model lacks drives
#: the arm (torque noise, a push, an unidentified friction): the estimate then lags the
#: arm. The test (covariance matching): the running mean of the normalized innovation
#: squared over _NIS_WINDOW s, 1 when the filter's model is right; above _NIS_HIGH the
#: level goes up, below _NIS_LOW down, at most once per _NIS_WINDOW. A second test, of
#: the innovations' mean (their correlation, which a lag shows under sensor noise that
#: hides the first), cost the noisy Monte Carlo more than it gained: sim1_pp 30 of 40
#: draws against 37, sim2_pp 35 against 39.
_NIS_WINDOW = 0.1
_NIS_HIGH, _NIS_LOW = 1.6, 1.2
_ADAPT_FACTOR = 10.0
#: Steps between checks of the levels: checked every step, the observer cost 30 us per
#: step against 21.6 without adaptation; every 10 steps, 20.7.
_ADAPT_EVERY = 10
_ADAPT_LEVELS = round(math.log(1.0 / IDENTIFIED_SCALE, _ADAPT_FACTOR))


class _LAYOUT:
    """Where each part of the observer's flat state lies."""

    estimate = slice(0, 4)     # prior of [q1, q2, dq1, dq2] at the next step
    bias = slice(4, 6)         # acceleration bias per joint (rad/s^2)
    variance = slice(6, 10)    # running mean square of the second differences
    history = slice(10, 18)    # the two previous measurements
    gains = slice(18, 30)      # per joint the 3 x 2 gain, row-major
    posterior = slice(30, 34)  # [q1, q2, dq1, dq2] at the last measurement
    spread = slice(34, 38)     # the posterior's standard deviations
    identified = 38            # 1 when the gains are those for an identified model
    count = 39                 # measurements seen
    nis = slice(40, 42)        # per joint, running mean normalized innovation squared
    level = slice(42, 44)      # per joint, the identified process noise's level
    changed = slice(44, 46)    # per joint, the count at its last level change
    inverse = slice(46, 52)    # per joint the innovation covariance's inverse (3 entries)
    trapezoid = slice(52, 54)  # per joint, running mean square of the trapezoid residual
    size = 54
    # With a measurement delay (``max_delay`` > 0) the filter runs on the measurements'
    # own, late time; these follow it, and the torque applied since.
    delay = 54                 # the delay in steps the filter and the prediction use
    now = slice(55, 59)        # [q1, q2, dq1, dq2] now, predicted from the late posterior
    ahead = slice(59, 63)      # ... and at the next sample
    pushed = 63                # torques pushed into the ring
    ring = 64                  # the torques of the last max_delay steps and this one


# The offsets the compiled step reads (numba takes module globals as constants).
_ESTIMATE, _BIAS, _VARIANCE = _LAYOUT.estimate.start, _LAYOUT.bias.start, _LAYOUT.variance.start
_HISTORY, _GAINS, _POSTERIOR = _LAYOUT.history.start, _LAYOUT.gains.start, \
    _LAYOUT.posterior.start
_COUNT, _NIS, _INVERSE = _LAYOUT.count, _LAYOUT.nis.start, _LAYOUT.inverse.start
_TRAPEZOID = _LAYOUT.trapezoid.start
_NOW, _AHEAD, _PUSHED, _RING = _LAYOUT.now.start, _LAYOUT.ahead.start, _LAYOUT.pushed, \
    _LAYOUT.ring
_IDENTIFIED, _CHANGED, _LEVEL, _DELAY = _LAYOUT.identified, _LAYOUT.changed.start, \
    _LAYOUT.level.start, _LAYOUT.delay


class KalmanObserver:
    """The arm's state from measured q, dq and the applied torque (module docstring).

    Parameters
    ----------
    dt : float
        The sample time (s).
    accel_noise, bias_noise : float
        The filter's process noise (:data:`OBSERVER_ACCEL_NOISE`,
        :data:`OBSERVER_BIAS_NOISE`).
    adaptive : bool, default True
        With an identified model, raise the process noise per joint when the innovations
        are larger than the filter predicts (and lower it again when they are not), by
        factors of 10 between :data:`IDENTIFIED_SCALE` and the default; False keeps
        :data:`IDENTIFIED_SCALE`.
    max_delay : float, default 0
        The longest measurement delay (s) :meth:`advanced` may be given: the state then
        also holds the torque applied over that long, so that the filter can correct
        with each late measurement at its own time and predict the state to now with
        the torque applied since (``docs/replanning.md``, "A late sensor").

    Examples
    --------
    >>> import numpy as np
    >>> from ptlum.plant import PlantParams
    >>> from ptlum.plant.dynamics import inertia_coefficients
    >>> theta = inertia_coefficients(PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267))
    >>> obs = KalmanObserver(1e-3)
    >>> s = obs.advanced(obs.initial(), theta, [1.0, 2.0, 0.0, 0.0], [0.0, 0.0])
    >>> [float(round(v, 9)) for v in obs.estimate_of(s)]   # at rest, no torque: it stays
    [1.0, 2.0, 0.0, 0.0]
    """

    def __init__(self, dt: float, accel_noise: float = OBSERVER_ACCEL_NOISE,
                 bias_noise: float = OBSERVER_BIAS_NOISE, adaptive: bool = True,
                 max_delay: float = 0.0):
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"KalmanObserver: dt must be finite and > 0, got {dt!r}")
        if not (math.isfinite(max_delay) and max_delay >= 0):
            raise ValueError(f"KalmanObserver: max_delay must be finite and >= 0, got "
                             f"{max_delay!r}")
        #: The longest delay in steps :meth:`advanced` takes; 0: no delay part.
        self.max_delay_steps = round(max_delay / dt)
        #: The flat state's length.
        self.state_size = _LAYOUT.size if self.max_delay_steps == 0 else \
            _LAYOUT.ring + 2 * (self.max_delay_steps + 1)
        for label, value in (("accel_noise", accel_noise), ("bias_noise", bias_noise)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"KalmanObserver: {label} must be finite and > 0, got "
                                 f"{value!r}")
        self.dt = float(dt)
        self._transition = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt],
                                     [0.0, 0.0, 1.0]])
        self._noise_input = np.array([[0.5 * dt * dt, 0.0], [dt, 0.0], [0.0, 1.0]])
        self._process = np.diag([accel_noise ** 2, bias_noise ** 2])
        self._measured = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        self._alpha = min(1.0, dt / _NOISE_WINDOW)
        self.adaptive = bool(adaptive)
        self._nis_alpha = min(1.0, dt / _NIS_WINDOW)
        self._nis_steps = max(1, round(_NIS_WINDOW / dt))

    def initial(self) -> np.ndarray:
        """The state before any measurement."""
        state = np.zeros(self.state_size)
        state[_LAYOUT.spread] = [floor for floor in _NOISE_FLOOR for _ in (0, 1)]
        state[_LAYOUT.nis] = 1.0
        return state

    def estimate_of(self, state) -> np.ndarray:
        """[q1, q2, dq1, dq2] at the next sample, from the measurements so far."""
        if self.delay_of(state):
            return np.asarray(state[_LAYOUT.ahead], dtype=float)
        return np.asarray(state[_LAYOUT.estimate], dtype=float)

    def current_of(self, state, theta, measured, friction: Friction | None = None
                   ) -> np.ndarray:
        """[q1, q2, dq1, dq2] now, corrected by this step's ``measured`` (q1, q2, dq1, dq2)
        before :meth:`advanced` takes it: what the controller acts on. Under a delay, the
        late posterior predicted to now with ``theta`` and ``friction`` (those
        :meth:`advanced` will be given) and the torque applied since.

        :meth:`estimate_of`, the prediction from the measurements before this one, misses
        the last step's disturbance: under torque noise on clean sensors a controller on
        it acts one step late (sim1_pp at rest, 0.3 N m: 4.6e-3 rad/s of jitter against
        3.5e-3 on this; ``docs/replanning.md``, "The observer")."""
        return current(np.asarray(state, dtype=float), np.asarray(measured, dtype=float),
                       np.asarray(theta, dtype=float), _friction_array(friction), self.dt,
                       self.max_delay_steps)

    def posterior_of(self, state) -> np.ndarray:
        """[q1, q2, dq1, dq2] at the last measurement, corrected by it; under a delay,
        at the time of the last step (the late posterior predicted to it)."""
        if self.delay_of(state):
            return np.asarray(state[_LAYOUT.now], dtype=float)
        return np.asarray(state[_LAYOUT.posterior], dtype=float)

    def delay_of(self, state) -> int:
        """The measurement delay (steps) the last :meth:`advanced` used."""
        return int(state[_LAYOUT.delay]) if self.max_delay_steps else 0

    def spread_of(self, state) -> np.ndarray:
        """The standard deviations of :meth:`posterior_of` in the filter's own model:
        q1, q2 (rad), dq1, dq2 (rad/s); before any gain, the noise floors."""
        return np.asarray(state[_LAYOUT.spread], dtype=float)

    def process_scale_of(self, state) -> np.ndarray:
        """Per joint, the process noise's variance relative to the default's: 1 with an
        unidentified model, :data:`IDENTIFIED_SCALE` raised by the adapted level with an
        identified one."""
        identified = bool(state[_LAYOUT.identified])
        return np.array([self._scale(state, joint, identified) for joint in (0, 1)])

    def velocity_gain_of(self, state, joint: int) -> float:
        """The share of a velocity change of ``joint`` (0, 1) between two samples that the
        corrected estimate takes at once: a change of the arm's velocity by 1 over a step
        moves its angle by dt / 2, so the share is k_dq,dq + k_dq,q dt / 2 of the joint's
        gain. Near 1 on clean sensors, the smaller the more the filter trusts its model
        over the sensor; 1 before any gain."""
        return velocity_gain(np.asarray(state, dtype=float), joint, self.dt)

    def noise_of(self, state) -> np.ndarray:
        """The sensors' measured noise: sigma of q1, q2 (rad), dq1, dq2 (rad/s).

        Each is an upper bound. The angles' from their second differences; the
        velocities' the smaller of that and the trapezoid residual's (module docstring):
        under torque noise on clean sensors the first reads the kicks as noise
        (sim1_pp at rest, 0.3 N m: 6e-4 to 3e-3 rad/s), the second does not; under
        sensor noise on both channels the second holds the angles' noise over dt and the
        first is the smaller."""
        variance = np.asarray(state[_LAYOUT.variance], dtype=float) / SECOND_DIFFERENCE_VARIANCE
        trapezoid = np.asarray(state[_LAYOUT.trapezoid], dtype=float) / TRAPEZOID_VARIANCE
        variance[2:] = np.minimum(variance[2:], trapezoid)
        return np.sqrt(variance)

    def gain(self, sigma_q: float, sigma_dq: float, identified: bool = False):
        """The steady-state correction gain (3 x 2) of one joint for these sensors, and
        the standard deviations of the corrected angle and velocity. With an
        ``identified`` model the process noise is :data:`IDENTIFIED_SCALE` times smaller."""
        gain, spread, _ = self._solved(sigma_q, sigma_dq,
                                       IDENTIFIED_SCALE if identified else 1.0)
        return gain, spread

    def _solved(self, sigma_q: float, sigma_dq: float, scale: float):
        """The gain, the posterior's spread and the innovation covariance's inverse for
        the process noise ``scale`` times the default's."""
        noise = np.diag([max(sigma_q, _NOISE_FLOOR[0]) ** 2,
                         max(sigma_dq, _NOISE_FLOOR[1]) ** 2])
        # The prior covariance of control.dlqe (which hands this same equation to scipy
        # when slycot is absent), from scipy directly: dlqe's checks and the gain and
        # eigenvalues it computes besides cost a sixth of a solve, re-solved 40-190 times
        # in an 8 s replan run.
        prior = scipy.linalg.solve_discrete_are(
            np.array(self._transition.T), np.array(self._measured.T),
            self._noise_input @ (self._process * scale) @ self._noise_input.T, noise)
        innovation = self._measured @ prior @ self._measured.T + noise
        inverse = np.linalg.inv(innovation)
        gain = prior @ self._measured.T @ inverse
        posterior = prior - gain @ self._measured @ prior
        return gain, np.sqrt(np.diag(posterior)[:2]), inverse

    def _scale(self, state, joint: int, identified: bool) -> float:
        """The process noise's scale of one joint: the default's unidentified, else
        IDENTIFIED_SCALE raised by the joint's adapted level."""
        if not identified:
            return 1.0
        return IDENTIFIED_SCALE * _ADAPT_FACTOR ** state[_LAYOUT.level][joint]

    @property
    def step_constants(self) -> tuple[float, float, float, int]:
        """What :func:`observe` takes after the friction: dt, the innovations' and the
        noise's running-mean weights, and :attr:`max_delay_steps`."""
        return self.dt, self._nis_alpha, self._alpha, self.max_delay_steps

    def refreshes(self, state, identified: bool) -> bool:
        """Whether :meth:`advanced` solves a gain or changes a process noise level at this
        step (:meth:`refresh`): at the scheduled counts, when ``identified`` changes, and
        when an identified model's innovations ask for another level. Most steps do
        neither, and go straight to the compiled step."""
        return _refreshes(state, bool(identified), self.adaptive, self._nis_steps)

    def refresh(self, state, measured, identified: bool) -> bool:
        """In place: the process noise levels and the gains due at this step
        (:meth:`refreshes`; nothing otherwise), by the measurement ``measured``. Returns
        whether the noise's running means took it (a gain needs them first), which
        :func:`observe` is then told."""
        if not self.refreshes(state, identified):
            return False
        s, L = state, _LAYOUT
        count = int(s[L.count])
        was_identified = bool(s[L.identified])
        scheduled, adapting = _schedule(s, bool(identified), self.adaptive)
        refresh = [scheduled] * 2
        if was_identified != identified:
            s[L.level], s[L.nis], s[L.changed] = 0.0, 1.0, count
        if adapting:
            for joint in (0, 1):
                step = _level_step(s, joint, count, self._nis_steps)
                if step:
                    s[L.level][joint] += step
                    s[L.nis][joint], s[L.changed][joint] = 1.0, count
                    refresh[joint] = True
        s[L.identified] = float(identified)
        if not any(refresh):
            return False
        variance_taken = count >= 2
        if variance_taken:
            _update_variance(s, np.asarray(measured, dtype=float), self._alpha, self.dt)
        sigma = self.noise_of(s)
        for joint in (0, 1):
            if not refresh[joint]:
                continue
            gain, spread, inverse = self._solved(
                sigma[joint], sigma[2 + joint], self._scale(s, joint, identified))
            s[L.gains][6 * joint: 6 * joint + 6] = gain.ravel()
            s[L.spread][[joint, 2 + joint]] = spread
            s[L.inverse][3 * joint: 3 * joint + 3] = (inverse[0, 0], inverse[0, 1],
                                                      inverse[1, 1])
        return variance_taken

    def advanced(self, state, theta, measured, torque, identified: bool = False,
                 friction: Friction | None = None, delay: int = 0) -> np.ndarray:
        """The state after the measurement at this step (``measured`` = q1, q2, dq1, dq2)
        and the torque applied from it on, with the model ``theta`` (a, b, d),
        ``identified`` or not (:meth:`gain`), and its joint ``friction`` (none if None).

        ``delay`` (steps, at most ``max_delay``): the measurement is of the state that
        many steps ago. The filter then corrects and predicts on that late time, with the
        torque applied then, and :meth:`posterior_of` and :meth:`estimate_of` are its
        posterior predicted to now and to the next sample with the torque applied since.
        When the delay changes, the late prior restarts from the measurement.

        The friction belongs in the prediction, not only in the bias: an identified
        model's gain has a long memory, and the bias cannot follow a Coulomb torque that
        turns with the velocity (sim1_pp with cf1 = 0.03 N m identified, 8 s: 2.6e-2 rad
        off at the end without it in the prediction, 1.3e-4 rad with it)."""
        s = np.array(state, dtype=float)
        y = np.array(measured, dtype=float)
        if delay and not 0 < delay <= self.max_delay_steps:
            raise ValueError(f"KalmanObserver: delay must be in [0, {self.max_delay_steps}] "
                             f"steps (max_delay), got {delay!r}")
        variance_taken = self.refresh(s, y, identified)
        observe(s, y, float(torque[0]), float(torque[1]), np.asarray(theta, dtype=float),
                _friction_array(friction), *self.step_constants, variance_taken, delay)
        return s


# Compiled (numba), because the closed loop corrects and predicts at every control step:
# on Python floats the step cost about 8 times as much (30 us against 4, measured side by
# side), in the same arithmetic, which this keeps bit for bit. The model's acceleration is
# the native stepper's compiled one, not a second copy of the formulas.


@numba.njit(cache=True)
def observe(s, y, tau1, tau2, theta, friction, dt, nis_alpha, alpha_floor, max_steps,
            variance_taken, delay):
    """In place, the compiled part of :meth:`KalmanObserver.advanced` (all of a step
    :meth:`KalmanObserver.refreshes` says nothing of): the torque pushed into the ring, the
    correction by the measurement ``y`` and the prediction, across a ``delay`` too.
    ``variance_taken``: :meth:`KalmanObserver.refresh` took the noise's running means at
    this step (what it returned). A compiled caller (the supervisor's step) takes it with
    :attr:`KalmanObserver.step_constants`."""
    if max_steps:
        tau1, tau2 = _pushed(s, tau1, tau2, max_steps, delay, y)
    _correct_and_predict(s, y, tau1, tau2, theta, friction, dt, nis_alpha, alpha_floor,
                         int(s[_COUNT]) >= 2 and not variance_taken)
    if delay:
        _predict_to_now(s, theta, friction, dt, max_steps, delay)


@numba.njit(cache=True)
def _pushed(s, tau1, tau2, max_steps, delay, y):
    """Push this step's torque into the ring; return the torque applied when the
    measurement ``y`` was taken, ``delay`` steps ago (zero before the start: at rest).
    A changed delay restarts the late prior from the measurement: it was the state at
    another time."""
    size = max_steps + 1
    pushed = int(s[_PUSHED])
    s[_RING + 2 * (pushed % size)] = tau1
    s[_RING + 2 * (pushed % size) + 1] = tau2
    s[_PUSHED] = pushed + 1
    if delay != int(s[_DELAY]):
        s[_DELAY] = delay
        if int(s[_COUNT]) > 0:
            s[_ESTIMATE: _ESTIMATE + 4] = y
    if delay > pushed:
        return 0.0, 0.0
    late = _RING + 2 * ((pushed - delay) % size)
    return s[late], s[late + 1]


@numba.njit(cache=True)
def _level_step(s, joint, count, nis_steps):
    """+1, -1 or 0: the change of one joint's process noise level the innovations ask
    for, once a window has passed since its last change."""
    if count - s[_CHANGED + joint] < nis_steps:
        return 0
    nis, level = s[_NIS + joint], s[_LEVEL + joint]
    if nis > _NIS_HIGH and level < _ADAPT_LEVELS:
        return 1
    if nis < _NIS_LOW and level > 0:
        return -1
    return 0


@numba.njit(cache=True)
def _schedule(s, identified, adaptive):
    """(scheduled, adapting): a gain is due at this count (the early ones, then every
    _GAIN_EVERY, and when the model's being identified changes), and the identified
    model's levels are checked (every _ADAPT_EVERY)."""
    count = int(s[_COUNT])
    scheduled = identified != (s[_IDENTIFIED] != 0.0) or count % _GAIN_EVERY == 2
    for early in _EARLY_GAINS:
        if count == early:
            scheduled = True
    return scheduled, identified and adaptive and count % _ADAPT_EVERY == 0


@numba.njit(cache=True)
def _refreshes(s, identified, adaptive, nis_steps):
    """:meth:`KalmanObserver.refreshes`."""
    count = int(s[_COUNT])
    if count == 0:
        return False
    scheduled, adapting = _schedule(s, identified, adaptive)
    if scheduled:
        return True
    if adapting:
        for joint in range(2):
            if _level_step(s, joint, count, nis_steps) != 0:
                return True
    return False


@numba.njit(cache=True)
def _update_variance(s, y, alpha_floor, dt):
    """The running mean squares of the measurements' second differences and of the
    velocities' trapezoid residuals, in place (from the third measurement on: the mean of
    all the squares so far, then a running mean)."""
    count = int(s[_COUNT])
    alpha = max(alpha_floor, 1.0 / (count - 1))
    for i in range(4):
        second = y[i] - 2.0 * s[_HISTORY + 4 + i] + s[_HISTORY + i]
        s[_VARIANCE + i] += alpha * (second * second - s[_VARIANCE + i])
    for joint in range(2):
        residual = (y[2 + joint] + s[_HISTORY + 6 + joint]
                    - 2.0 * (y[joint] - s[_HISTORY + 4 + joint]) / dt)
        s[_TRAPEZOID + joint] += alpha * (residual * residual - s[_TRAPEZOID + joint])


@numba.njit(cache=True)
def _corrected(s, y):
    """The posterior of [q1, q2, dq1, dq2] and the bias after the measurement ``y``, with
    the gains in ``s`` (the first measurement taken as it is), and the innovations (q, dq
    per joint): the correction of :func:`_correct_and_predict`, also what
    :meth:`KalmanObserver.current_of` gives the controller before the state advances."""
    count = int(s[_COUNT])
    posterior = y.copy()
    bias = np.zeros(2)
    innovations = np.zeros(4)
    if count > 0:
        bias[0], bias[1] = s[_BIAS], s[_BIAS + 1]
        for joint in range(2):
            if count >= 2:
                g = _GAINS + 6 * joint
                k0, k1, k2, k3, k4, k5 = s[g], s[g + 1], s[g + 2], s[g + 3], s[g + 4], s[g + 5]
            else:
                k0, k1, k2, k3, k4, k5 = 1.0, 0.0, 0.0, 1.0, 0.0, 0.0
            prior_q, prior_dq = s[_ESTIMATE + joint], s[_ESTIMATE + 2 + joint]
            r_q, r_dq = y[joint] - prior_q, y[2 + joint] - prior_dq
            innovations[2 * joint], innovations[2 * joint + 1] = r_q, r_dq
            posterior[joint] = prior_q + k0 * r_q + k1 * r_dq
            posterior[2 + joint] = prior_dq + k2 * r_q + k3 * r_dq
            bias[joint] += k4 * r_q + k5 * r_dq
    return posterior, bias, innovations


@numba.njit(cache=True)
def _correct_and_predict(s, y, tau1, tau2, theta, friction, dt, nis_alpha, alpha_floor,
                         update_variance):
    """The heart of :func:`observe`, in place: the correction by the measurement ``y``
    (:func:`_corrected`), the innovations' running NIS, then the prediction to the next
    step at the step's midpoint acceleration with the bias."""
    count = int(s[_COUNT])
    if count > 0 and update_variance:
        _update_variance(s, y, alpha_floor, dt)
    posterior, bias, innovations = _corrected(s, y)
    if count > 2:
        for joint in range(2):
            r_q, r_dq = innovations[2 * joint], innovations[2 * joint + 1]
            i = _INVERSE + 3 * joint
            square = 0.5 * (s[i] * r_q * r_q + 2.0 * s[i + 1] * r_q * r_dq +
                            s[i + 2] * r_dq * r_dq)
            s[_NIS + joint] += nis_alpha * (square - s[_NIS + joint])
    for i in range(4):
        s[_HISTORY + i] = s[_HISTORY + 4 + i]
        s[_HISTORY + 4 + i] = y[i]
    s[_COUNT] = count + 1
    s[_ESTIMATE: _ESTIMATE + 4] = _midpoint_step(posterior, tau1, tau2, theta, friction, dt,
                                                  bias[0], bias[1])
    s[_BIAS], s[_BIAS + 1] = bias[0], bias[1]
    for i in range(4):
        s[_POSTERIOR + i] = posterior[i]


@numba.njit(cache=True)
def _midpoint_step(x, tau1, tau2, theta, friction, dt, bias0, bias1):
    """The state x (q1, q2, dq1, dq2) one step on, at the step's midpoint acceleration
    with the bias: the filter's prediction, and each step of the prediction across a
    delay. The midpoint, a second-order step: at its start the acceleration would lag the
    motion by half a step, which the long memory of an identified model's gain turns
    into a velocity error."""
    a, b, d = theta[0], theta[1], theta[2]
    start1, start2 = single_acceleration(a, b, d, x[1], x[2], x[3], tau1, tau2, friction)
    half1 = x[1] + 0.5 * dt * x[3]
    half2 = x[2] + 0.5 * dt * (start1 + bias0)
    half3 = x[3] + 0.5 * dt * (start2 + bias1)
    acc1, acc2 = single_acceleration(a, b, d, half1, half2, half3, tau1, tau2, friction)
    acc1 += bias0
    acc2 += bias1
    return np.array([x[0] + dt * x[2] + 0.5 * dt * dt * acc1,
                     x[1] + dt * x[3] + 0.5 * dt * dt * acc2,
                     x[2] + dt * acc1, x[3] + dt * acc2])


@numba.njit(cache=True)
def _through_ring(x, s, theta, friction, dt, max_steps, first, last, bias0, bias1):
    """x stepped with the ring's torques from ``first`` steps back to ``last`` (>= 0,
    0 the torque pushed last)."""
    size = max_steps + 1
    pushed = int(s[_PUSHED])
    for back in range(first, last - 1, -1):
        slot = _RING + 2 * ((pushed - 1 - back) % size)
        x = _midpoint_step(x, s[slot], s[slot + 1], theta, friction, dt, bias0, bias1)
    return x


@numba.njit(cache=True)
def _predict_to_now(s, theta, friction, dt, max_steps, delay):
    """The late prior (the state delay - 1 steps ago) predicted to now and to the next
    sample with the torques of the ring, in place."""
    x = s[_ESTIMATE: _ESTIMATE + 4].copy()
    bias0, bias1 = s[_BIAS], s[_BIAS + 1]
    x = _through_ring(x, s, theta, friction, dt, max_steps, delay - 1, 1, bias0, bias1)
    s[_NOW: _NOW + 4] = x
    s[_AHEAD: _AHEAD + 4] = _through_ring(x, s, theta, friction, dt, max_steps, 0, 0,
                                          bias0, bias1)


@numba.njit(cache=True)
def velocity_gain(s, joint, dt):
    """:meth:`KalmanObserver.velocity_gain_of`, compiled (the supervisor's output takes it
    at every step)."""
    row = _GAINS + 6 * joint + 2            # the dq row of the joint's 3 x 2 gain
    k_q, k_dq = s[row], s[row + 1]
    if k_q == 0.0 and k_dq == 0.0:          # no gain yet: the measurement as it is
        return 1.0
    return k_dq + k_q * (0.5 * dt)


@numba.njit(cache=True)
def current(s, y, theta, friction, dt, max_steps):
    """:meth:`KalmanObserver.current_of`, compiled (also for a compiled caller, the
    supervisor's output): the posterior after ``y``; under the state's delay, predicted to
    now with the torques applied since the measured time (the ring holds them: the last
    pushed is the one applied up to now)."""
    delay = int(s[_DELAY]) if max_steps else 0
    posterior, bias, _ = _corrected(s, y)
    if delay == 0:
        return posterior
    return _through_ring(posterior, s, theta, friction, dt, max_steps, delay - 1, 0,
                         bias[0], bias[1])
