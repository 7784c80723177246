"""The model-based observer: the measurement itself when the sensors are clean, a tenth of
the angle noise and under half the velocity noise when they are not, with the sensors'
noise measured, not configured (plant/observer.py)."""

from dataclasses import replace

import numpy as np
import pytest

from ptlum.experiments.config.experiment import SimulationSpec
from ptlum.experiments.paper import paper_case
from ptlum.experiments.planning import plan_experiment
from ptlum.experiments.run import simulate
from ptlum.plant.dynamics import inertia_coefficients
from ptlum.plant.imperfect import Imperfections
from ptlum.plant.observer import IDENTIFIED_SCALE, KalmanObserver
from ptlum.smc.replan import ESTIMATE_NAMES, ReplanSettings, supervisor_system

SIGMA_Q, SIGMA_DQ = 1e-3, 1e-2


@pytest.fixture(scope="module")
def motion():
    """sim1_pp's first 3 s (its whole motion) open loop: true states and torques."""
    config = paper_case("sim1_pp").config
    run = simulate(replace(config, simulation=SimulationSpec(3.0, 1e-3)),
                   plan_experiment(config))
    return config, run.state, run.tau


def _with_sensor_noise(states, rng):
    """``states`` as sensors of SIGMA_Q and SIGMA_DQ measure them."""
    return states + rng.normal(size=states.shape) * [SIGMA_Q, SIGMA_Q, SIGMA_DQ, SIGMA_DQ]


def _observe(theta, measured, torque, identified_from=None, adaptive=True):
    observer = KalmanObserver(1e-3, adaptive=adaptive)
    state, posterior = observer.initial(), []
    for k, (y, tau) in enumerate(zip(measured, torque, strict=True)):
        identified = identified_from is not None and k >= identified_from
        state = observer.advanced(state, theta, y, tau, identified)
        posterior.append(observer.posterior_of(state))
    return observer, state, np.array(posterior)


def test_clean_sensors_give_the_measurement(motion):
    config, states, torque = motion
    _, _, posterior = _observe(inertia_coefficients(config.params), states, torque)
    error = np.abs(posterior - states)[200:]
    # The gain stays within 1e-3 of one (the noise floors): measured 8e-6 rad, 2.5e-7 rad/s
    # on a motion of 2 rad at up to 4 rad/s.
    assert error[:, :2].max() < 2e-5 and error[:, 2:].max() < 1e-6


@pytest.mark.parametrize("model_scale", [1.0, 1.2])
def test_noise_is_measured_and_filtered(motion, model_scale):
    config, states, torque = motion
    rng = np.random.default_rng(1)
    measured = _with_sensor_noise(states, rng)
    theta = [model_scale * v for v in inertia_coefficients(config.params)]
    observer, state, posterior = _observe(theta, measured, torque)
    # The noise from second differences: within 10 % (measured 3 %).
    noise = observer.noise_of(state)
    assert noise[:2] == pytest.approx([SIGMA_Q] * 2, rel=0.1)
    assert noise[2:] == pytest.approx([SIGMA_DQ] * 2, rel=0.1)
    error = (posterior - states)[200:]
    rms_q = np.sqrt((error[:, :2] ** 2).mean())
    rms_dq = np.sqrt((error[:, 2:] ** 2).mean())
    # Measured: 0.10 sigma_q and 0.38 sigma_dq with the true model, 0.47 sigma_dq with
    # every inertia 20 % high (the bias state takes the difference).
    assert rms_q < 0.15 * SIGMA_Q
    assert rms_dq < (0.45 if model_scale == 1.0 else 0.6) * SIGMA_DQ
    # The filter's own spread is what it achieves, within a factor 1.5.
    spread = observer.spread_of(state)
    assert 1 / 1.5 < spread[:2].mean() / rms_q < 1.5
    assert 1 / 1.5 < spread[2:].mean() / rms_dq < 1.5 * (1.0 if model_scale == 1.0 else 1.4)


def test_the_velocity_gain_is_the_share_of_a_change_taken_at_once():
    """At rest after sim1_pp's motion (5 s), on clean sensors, the estimate takes a
    velocity change whole (gain 1, 0.98 with the identified model's long memory); on
    noisy ones the less the more the noise (measured 0.07 and 0.0016 at 0.05 rad/s)."""
    config = paper_case("sim1_pp").config
    run = simulate(replace(config, simulation=SimulationSpec(5.0, 1e-3)),
                   plan_experiment(config))
    states, torque = run.state, run.tau
    theta = inertia_coefficients(config.params)
    observer = KalmanObserver(1e-3)
    assert [observer.velocity_gain_of(observer.initial(), j) for j in (0, 1)] == [1.0, 1.0]
    gains = {}
    for sigma in (0.0, 0.1, 1.0):
        measured = states + np.random.default_rng(1).normal(size=states.shape) * \
            [5e-3 * sigma, 5e-3 * sigma, 0.05 * sigma, 0.05 * sigma]
        for identified in (None, 200):
            observer, state, _ = _observe(theta, measured, torque, identified_from=identified)
            gains[sigma, identified] = np.array([observer.velocity_gain_of(state, joint)
                                                 for joint in (0, 1)])
    assert np.all(gains[0.0, None] > 0.999) and np.all(gains[0.0, 200] > 0.97)
    for identified in (None, 200):
        assert np.all(gains[1.0, identified] < gains[0.1, identified])
        assert np.all(gains[0.1, identified] < 0.5 * gains[0.0, identified])
    assert np.all(gains[1.0, 200] < 0.01)


def test_torque_noise_is_not_read_as_sensor_noise():
    """Clean sensors, 0.3 N m of torque noise: each step's kick is in the velocities'
    second differences, not in their trapezoid residual, so the measured velocity noise
    stays at what a clean run reads, and the estimate stays the measurement."""
    config = paper_case("sim1_pp").config
    run = simulate(replace(config, simulation=SimulationSpec(3.0, 1e-3),
                           imperfections=Imperfections(torque_noise=0.3, seed=3)),
                   plan_experiment(config))
    observer, state, posterior = _observe(inertia_coefficients(config.params), run.state,
                                          run.tau, identified_from=200)
    # Measured 1.4e-5 and 3.1e-5 rad/s (a clean run: 1.3e-5, 3.0e-5, the within-step
    # change of the acceleration); the second differences alone read 2.2e-3 and 3.9e-3.
    assert np.all(observer.noise_of(state)[2:] < 2e-4)
    # Measured 5e-5 rad/s at most from 1 s on, against kicks of 3.1e-3 and 3.9e-3 rad/s
    # (standard deviation) per step: they pass into the estimate whole.
    assert np.abs(posterior - run.state)[1000:, 2:].max() < 5e-4


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="dt"):
        KalmanObserver(0.0)
    with pytest.raises(ValueError, match="bias_noise"):
        KalmanObserver(1e-3, bias_noise=-1.0)


def test_the_supervisor_hands_its_estimate_to_the_controller(motion):
    config, _, _ = motion
    plan = plan_experiment(config)
    settings = ReplanSettings(times=(0.5, 1.0, 1.5, 2.0), tau_max=3.0, observer=False)
    assert ReplanSettings(times=(1.0,)).observer                 # the default
    first = replace(config.task, q0=tuple(plan.q0), qd=tuple(plan.qd), tf=plan.tf)
    with_observer = supervisor_system(first, plan.p, replace(settings, observer=True), 1e-3)
    without = supervisor_system(first, plan.p, settings, 1e-3)
    index = list(with_observer.output_labels).index(ESTIMATE_NAMES[0])
    assert np.isnan(without.output(0.0, without.initial_state, np.zeros(6))[index])
    # Clean sensors: the runs with and without the observer agree (measured 4e-5 rad
    # at most over 5 s, 1.3e-6 at the end).
    a = simulate(replace(config, replan=settings), plan)
    b = simulate(replace(config, replan=replace(settings, observer=True)), plan)
    assert np.abs(a.state - b.state).max() < 5e-4
    assert np.abs(a.state[-1] - b.state[-1]).max() < 1e-4


def test_an_identified_model_lengthens_the_filters_memory():
    observer = KalmanObserver(1e-3)
    loose, loose_spread = observer.gain(SIGMA_Q, SIGMA_DQ)
    tight, tight_spread = observer.gain(SIGMA_Q, SIGMA_DQ, identified=True)
    # Process noise IDENTIFIED_SCALE times smaller: smaller corrections, a tighter
    # estimate.
    assert tight[1, 1] < 0.5 * loose[1, 1] and tight[0, 0] < loose[0, 0]
    assert tight_spread[1] < 0.6 * loose_spread[1]


def test_an_estimate_no_arm_has_is_not_handed_on():
    from ptlum.smc.replan import _is_arm

    assert _is_arm(inertia_coefficients(paper_case("sim1_pp").params))
    # The Acrobot's early estimate from filtered data (docs/replanning.md): b < 0.
    assert not _is_arm((0.1658, -0.0773, 0.0789))
    assert not _is_arm((0.1, 0.1, 0.09))          # d (a - d) < b^2: M indefinite


@pytest.mark.parametrize("torque_noise", [0.0, 0.09])
def test_the_identified_memory_gives_way_to_what_the_model_lacks(torque_noise):
    """Torque noise the model does not know, clean sensors: with the identified model's
    long memory the estimate lags the arm; the adapted process noise follows it. With
    noisy sensors and nothing unknown the memory stays long."""
    config = paper_case("sim1_pp").config
    imperfections = Imperfections(torque_noise=torque_noise, seed=3) if torque_noise \
        else None
    run = simulate(replace(config, simulation=SimulationSpec(3.0, 1e-3),
                           imperfections=imperfections), plan_experiment(config))
    theta = inertia_coefficients(config.params)
    errors, scales = {}, {}
    for adaptive in (True, False):
        observer, state, posterior = _observe(theta, run.state, run.tau, identified_from=200,
                                              adaptive=adaptive)
        errors[adaptive] = np.abs(posterior - run.state)[1000:, 2:].max()
        scales[adaptive] = observer.process_scale_of(state)
    assert np.all(scales[False] == IDENTIFIED_SCALE)
    if torque_noise:
        # Measured: 1.6e-4 against 7.5e-3 rad/s, the process noise raised 1e4 and 1e5
        # times (the second differences alone, reading the kicks as sensor noise: 6.3e-3
        # against 2.2e-2, 100 times).
        assert errors[True] < 0.5 * errors[False]
        assert np.all(scales[True] >= 10 * IDENTIFIED_SCALE)
        return
    # Measured: 6e-6 against 1.1e-5 rad/s, the scale at its floor.
    assert errors[True] <= errors[False]
    assert np.all(scales[True] == IDENTIFIED_SCALE)
    rng = np.random.default_rng(2)
    measured = _with_sensor_noise(run.state, rng)
    observer, state, _ = _observe(theta, measured, run.tau, identified_from=200)
    assert np.all(observer.process_scale_of(state) == IDENTIFIED_SCALE)


@pytest.mark.parametrize("identified", [False, True])
def test_the_gain_is_control_dlqe_s_steady_state_filter(identified):
    """The gains solve dlqe's Riccati equation with scipy directly: the same gain and spread
    as python-control's own dlqe (its scipy method) gives, to the last bit."""
    import control

    observer = KalmanObserver(1e-3)
    for sigma_q, sigma_dq in [(1e-7, 1e-6), (1e-3, 1e-2), (5e-3, 5e-2), (2e-5, 3e-3)]:
        gain, spread = observer.gain(sigma_q, sigma_dq, identified)
        noise = np.diag([sigma_q ** 2, sigma_dq ** 2])
        scale = IDENTIFIED_SCALE if identified else 1.0
        _, prior, _ = control.dlqe(observer._transition, observer._noise_input,
                                   observer._measured, observer._process * scale, noise,
                                   method="scipy")
        c = observer._measured
        expected = prior @ c.T @ np.linalg.inv(c @ prior @ c.T + noise)
        posterior = prior - expected @ c @ prior
        assert np.array_equal(gain, expected)
        assert np.array_equal(spread, np.sqrt(np.diag(posterior)[:2]))


@pytest.mark.parametrize("noisy", [False, True])
def test_a_late_sensor_is_predicted_to_now(motion, noisy):
    # The measurement 10 steps late: told the delay, the observer corrects at the
    # measurement's time and predicts to now with the torque applied since, so its
    # posterior is the arm now, where the late measurement is up to 5e-2 rad and 0.35
    # rad/s off. Clean: within 1e-5 rad and 1e-4 rad/s (measured 8e-6, 3e-5). Noisy: the
    # angle as filtered as without a delay (test above: 0.15 SIGMA_Q; measured 0.11), the
    # velocity a little less, for the 10 steps predicted (0.6 SIGMA_DQ; measured 0.49
    # against 0.38 without a delay).
    config, states, torque = motion
    delay = 10
    rng = np.random.default_rng(3)
    late = np.vstack([np.repeat(states[:1], delay, axis=0), states[:-delay]])
    if noisy:
        late = _with_sensor_noise(late, rng)
    observer = KalmanObserver(1e-3, max_delay=0.02)
    theta = inertia_coefficients(config.params)
    state, now = observer.initial(), []
    for y, tau in zip(late, torque, strict=True):
        state = observer.advanced(state, theta, y, tau, delay=delay)
        now.append(observer.posterior_of(state))
    assert observer.delay_of(state) == delay
    error = (np.array(now) - states)[200:]
    assert np.abs(late - states)[200:, :2].max() > 1e-2
    if noisy:
        rms_q = np.sqrt((error[:, :2] ** 2).mean())
        rms_dq = np.sqrt((error[:, 2:] ** 2).mean())
        assert rms_q < 0.15 * SIGMA_Q and rms_dq < 0.6 * SIGMA_DQ
    else:
        assert np.abs(error[:, :2]).max() < 1e-5 and np.abs(error[:, 2:]).max() < 1e-4
    with pytest.raises(ValueError, match="delay"):
        observer.advanced(state, theta, late[0], torque[0], delay=21)


@pytest.mark.parametrize("delay", [0, 7])
def test_the_current_estimate_is_the_posterior_the_step_then_keeps(motion, delay):
    # What the controller acts on at step k (current_of, before the state takes the
    # measurement) is what advanced() then stores as the posterior at k, bit for bit: the
    # same correction and, under a delay, the same prediction across it; but at the
    # steps where advanced() solves new gains first (the noise estimate's schedule) and
    # where the delay changes. The prior (estimate_of) is what the controller had
    # before, a step behind the measurement.
    config, states, torque = motion
    rng = np.random.default_rng(5)
    measured = _with_sensor_noise(states, rng)
    observer = KalmanObserver(1e-3, max_delay=0.01)
    theta = inertia_coefficients(config.params)
    state, gaps = observer.initial(), []
    for k, (y, tau) in enumerate(zip(measured, torque, strict=True)):
        current = observer.current_of(state, theta, y)
        prior = observer.estimate_of(state)
        state = observer.advanced(state, theta, y, tau, delay=delay if k >= 5 else 0)
        if k > 5 and k not in (20, 50, 100, 200) and k % 500 != 2:
            assert np.array_equal(current, observer.posterior_of(state)), k
            gaps.append(np.abs(current - prior).max())
    assert max(gaps) > 0
