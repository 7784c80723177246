"""Online identification: the momentum identities hold on the true arm, and the recursive
estimator recovers its base parameters (and friction) from measured q, dq and torque."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ptlum.plant import NativePlant, PlantParams, dynamics
from ptlum.plant.dynamics import inertia_coefficients
from ptlum.plant.friction import coulomb_shape, friction_torque
from ptlum.plant.identification import MomentumIdentifier, equivalent_params, momentum_regressor

NOMINAL = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
# Every parameter off by 4-10 %: the arm the model does not know.
TRUE = PlantParams(0.22, 0.46, 0.52, 0.78, 0.0046, 0.0250)
THETA = np.array(inertia_coefficients(TRUE))
Q0 = (2.8, 1.9)
FRICTION = {"b": (0.02, 0.01), "cf": (0.01, 0.005)}
STEP = 1e-3


def _torque(active: int, t: float) -> np.ndarray:
    tau = np.zeros(2)
    tau[active] = 0.3 * np.sin(4.0 * t) + 0.2 * np.sin(9.0 * t)
    return tau


def _rk4_with_friction(x, tau, b, cf):
    """One 1 ms RK4 step of the true arm with friction (the native plant has none yet)."""
    def f(x):
        dq = x[2:]
        return np.concatenate([dq, dynamics.forward_dynamics(
            TRUE, x[:2], dq, tau + friction_torque(dq, b, cf))])
    k1 = f(x)
    k2 = f(x + 0.5 * STEP * k1)
    k3 = f(x + 0.5 * STEP * k2)
    k4 = f(x + STEP * k3)
    return x + STEP / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _identify(system, friction=False, noise=None, seconds=3.0, seed=0, rough=None,
              bias_compensated=True, window=0.0, unseen_torque=0.0, passive=None, delay=0,
              lags=0, snapshots=None):
    """Drive the true arm with a two-tone torque on its active joint, feeding the
    identifier each 1 ms sample; return the identifier. ``rough``: whether the true arm has
    FRICTION (default: when friction is identified); ``unseen_torque``: the sigma (N m) of
    white noise the actuator adds to the torque the identifier is told of; ``delay``: the
    steps the measurement is late (the start state until then); ``snapshots``, a list:
    receives a copy of the memory every 50 samples."""
    rough = friction if rough is None else rough
    active = 0 if system == "pendubot" else 1
    rng = np.random.default_rng(seed)
    identifier = MomentumIdentifier(NOMINAL, Q0, friction=friction,
                                    bias_compensated=bias_compensated, window=window,
                                    passive=passive, lags=lags)
    arm = NativePlant(system, TRUE)
    arm.reset(Q0)
    x = np.array([*Q0, 0.0, 0.0])
    late = [x] * delay
    for k in range(int(round(seconds / STEP))):
        tau = _torque(active, k * STEP)
        applied = tau.copy()
        if unseen_torque:
            applied[active] += unseen_torque * rng.standard_normal()
        x = _rk4_with_friction(x, applied, **FRICTION) if rough else arm.step(STEP, applied)
        late.append(x)
        q, dq = late[-1 - delay][:2], late[-1 - delay][2:]
        del late[:-1 - delay]
        if noise is not None:
            q = q + noise[0] * rng.standard_normal(2)
            dq = dq + noise[1] * rng.standard_normal(2)
        identifier.update(STEP, q, dq, tau)
        if snapshots is not None and k % 50 == 0:
            snapshots.append(identifier.state.copy())
    return identifier


def _estimate(system, **kwargs):
    return _identify(system, **kwargs).estimate()


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
def test_the_momentum_identities_hold_on_the_true_arm(system):
    # The integrals ride along as extra states of one DOP853 solution, so what is left is
    # the identities' own error: none, up to the integrator's 1e-12.
    active = 0 if system == "pendubot" else 1

    def f(t, y):
        q, dq = y[:2], y[2:4]
        tau = _torque(active, t)
        ddq = dynamics.forward_dynamics(TRUE, q, dq, tau + friction_torque(dq, **FRICTION))
        g = np.sin(q[1]) * (dq[0] ** 2 + dq[0] * dq[1])
        return np.concatenate([dq, ddq, tau, [g], coulomb_shape(dq)])

    t = np.linspace(0.0, 3.0, 301)
    y = solve_ivp(f, (0.0, 3.0), np.concatenate([Q0, np.zeros(7)]), t_eval=t,
                  method="DOP853", rtol=1e-12, atol=1e-12).y.T
    rows = momentum_regressor(y[:, :2], y[:, 2:4], y[:, 6], Q0, coulomb=y[:, 7:9])
    unknowns = np.concatenate([THETA, FRICTION["b"], FRICTION["cf"]])
    torque_integral = y[:, 4:6]
    assert np.abs(torque_integral[:, active]).max() > 0.05          # the arm did move
    assert np.abs(rows @ unknowns - torque_integral).max() < 1e-9


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
def test_without_noise_the_estimate_is_the_true_arm(system):
    # The only error is the trapezoid rule's on S at 1 ms (measured 2e-7 to 9e-7).
    estimate = _estimate(system)
    assert estimate.identified
    assert estimate.theta == pytest.approx(THETA, rel=2e-6)
    arm = estimate.params(NOMINAL)
    assert np.allclose(inertia_coefficients(arm), THETA, rtol=2e-6)


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
def test_friction_is_identified_with_the_arm(system):
    # The Coulomb shape turns over within about 10 ms of a velocity reversal, where the
    # trapezoid rule at 1 ms is least accurate: measured error 1.3e-7 (N m s/rad, N m).
    estimate = _estimate(system, friction=True)
    assert estimate.identified
    assert estimate.theta == pytest.approx(THETA, rel=2e-6)
    assert estimate.friction == pytest.approx([*FRICTION["b"], *FRICTION["cf"]], abs=1e-6)


@pytest.mark.parametrize(("system", "bound"), [("pendubot", 0.01), ("acrobot", 0.001)])
def test_with_measurement_noise_the_estimate_stays_within_its_bound(system, bound):
    # sigma 1 mrad on q and 0.01 rad/s on dq. Measured over 8 seeds, worst parameter:
    # 0.02-0.65 % (Pendubot), 0.015-0.057 % (Acrobot).
    estimate = _estimate(system, noise=(1e-3, 1e-2), seed=3)
    assert estimate.identified
    assert np.abs(estimate.theta / THETA - 1.0).max() < bound


def test_the_velocity_noise_bias_is_taken_out():
    # Noise on dq in the rows biases plain least squares towards zero: on the Pendubot,
    # whose passive identity is homogeneous, by -0.9, -1.8, -1.7 % (mean of 8 seeds, a, b,
    # d; 1.2-2.2 % worst). Bias-compensated, the mean is within 0.12 %.
    plain = _estimate("pendubot", noise=(1e-3, 1e-2), seed=3, bias_compensated=False)
    compensated = _estimate("pendubot", noise=(1e-3, 1e-2), seed=3)
    assert np.all(plain.theta / THETA - 1.0 < -0.008)
    assert np.abs(compensated.theta / THETA - 1.0).max() < 0.004


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
def test_with_noise_friction_asked_for_but_undetermined_falls_back_to_the_arm_alone(system):
    # Under noise the seven parameters stay undetermined for the whole 3 s, but (a, b, d)
    # are: the identifier then fits them alone (the normal equations' leading block),
    # exactly as without friction, instead of keeping the nominal model.
    estimate = _estimate(system, friction=False, noise=(1e-3, 1e-2), seed=3)
    alone = _estimate(system, friction=True, noise=(1e-3, 1e-2), seed=3, rough=False)
    assert alone.identified and not alone.friction_identified
    assert alone.friction.tolist() == [0.0, 0.0, 0.0, 0.0]
    assert alone.theta == pytest.approx(estimate.theta, rel=1e-12)
    assert np.isinf(alone.covariance[3:, :]).all()
    # Without noise the friction is determined, and says so.
    assert _estimate(system, friction=True, rough=False).friction_identified


@pytest.mark.parametrize("friction", [False, True])
def test_the_compiled_memory_is_the_regressors_normal_equations(friction):
    # The identifier accumulates compiled; here the same sums from momentum_regressor
    # with numpy, sample by sample (the trapezoid integrals as the identifier takes them:
    # S with the measured noise taken out). On this machine the two agree bit for bit; the
    # tolerance leaves room for a BLAS that rounds the 2-row product otherwise (a few
    # ulps over 2000 samples).
    rng = np.random.default_rng(5)
    lags = 4
    identifier = MomentumIdentifier(NOMINAL, Q0, friction=friction, lags=lags)
    arm = NativePlant("pendubot", TRUE)
    arm.reset(Q0)
    scale = np.array([*inertia_coefficients(NOMINAL), *([1e-2] * 4 if friction else [])])
    n = scale.size
    normal, moment, square = np.zeros((n, n)), np.zeros(n), 0.0
    # With lags, the same right-hand sides with the torque integrals 1 .. lags steps older.
    lag_moment, lag_square, integrals = np.zeros((lags, n)), np.zeros(lags), []
    torque, s, coulomb = np.zeros(2), 0.0, np.zeros(2)
    last_g, last_shape, seconds, history = 0.0, np.zeros(2), np.zeros(2), []
    state = identifier.initial_state()
    for k in range(2000):
        tau = _torque(0, k * STEP)
        x = arm.step(STEP, tau)
        q, dq = x[:2] + 1e-3 * rng.standard_normal(2), x[2:] + 1e-2 * rng.standard_normal(2)
        state = identifier.advanced(state, STEP, q, dq, tau)
        torque = torque + STEP * tau
        if len(history) == 2:
            seconds = seconds + (dq - 2.0 * history[1] + history[0]) ** 2
        history = (history + [dq])[-2:]
        noise = seconds[0] / (6.0 * (k - 2)) if k >= 3 else 0.0
        g = np.sin(q[1]) * (dq[0] * dq[0] - noise + dq[0] * dq[1])
        s, last_g = s + 0.5 * STEP * (last_g + g), g
        shape = coulomb_shape(dq)
        coulomb, last_shape = coulomb + 0.5 * STEP * (last_shape + shape), shape
        rows = momentum_regressor(q, dq, s, Q0, coulomb if friction else None) * scale
        normal += rows.T @ rows
        moment += rows.T @ torque
        square += torque @ torque
        integrals.append(torque)
        for lag in range(1, min(lags, k) + 1):
            lag_moment[lag - 1] += rows.T @ integrals[-1 - lag]
            lag_square[lag - 1] += integrals[-1 - lag] @ integrals[-1 - lag]
    at = identifier._slices                 # the memory's layout
    assert identifier.estimate_of(state).samples == 2000
    for name, expected in (("normal", normal.ravel()), ("moment", moment),
                           ("square", [square]), ("lag_moment", lag_moment.ravel()),
                           ("lag_square", lag_square)):
        error = np.abs(state[at[name]] - expected).max()
        assert error <= 1e-12 * np.abs(expected).max(), name


def test_no_motion_keeps_the_nominal_model():
    identifier = MomentumIdentifier(NOMINAL, Q0)
    for _ in range(200):
        identifier.update(STEP, Q0, (0.0, 0.0), (0.0, 0.0))
    estimate = identifier.estimate()
    assert not estimate.identified and estimate.condition == np.inf
    assert estimate.theta.tolist() == list(inertia_coefficients(NOMINAL))
    assert estimate.params(NOMINAL) is NOMINAL


def test_a_short_motion_is_not_yet_enough():
    # 20 ms of motion: the scale is there, the ratios are not yet told apart.
    estimate = _estimate("pendubot", seconds=0.02)
    assert not estimate.identified
    assert estimate.theta.tolist() == list(inertia_coefficients(NOMINAL))


def test_an_impossible_theta_is_refused():
    a, b, d = inertia_coefficients(NOMINAL)
    with pytest.raises(ValueError, match="not the inertia of an arm"):
        equivalent_params(NOMINAL, (0.1 * a, b, d))


@pytest.mark.parametrize("spread", [0.1, 0.2, 0.25])
def test_every_plausible_theta_has_an_equivalent_arm(spread):
    # A longer or heavier link changes a by more than the small J1 the nominal m1, L1, L2
    # leave room for: then the arm is built from theta alone, and still has that theta.
    rng = np.random.default_rng(int(spread * 100))
    nominal = np.array([NOMINAL.m1, NOMINAL.m2, NOMINAL.L1, NOMINAL.L2, NOMINAL.J1,
                        NOMINAL.J2])
    for _ in range(100):
        theta = inertia_coefficients(PlantParams(*nominal * rng.uniform(1 - spread,
                                                                         1 + spread, 6)))
        arm = equivalent_params(NOMINAL, theta)
        assert np.allclose(inertia_coefficients(arm), theta, rtol=1e-12)


@pytest.mark.parametrize(("kwargs", "culprit"), [
    ({"q0": (0.0,)}, "q0"), ({"q0": (np.nan, 0.0)}, "q0"),
    ({"q0": Q0, "max_relative_error": 0.0}, "max_relative_error"),
    ({"q0": Q0, "max_condition": np.inf}, "max_condition"),
    ({"q0": Q0, "passive": 2}, "passive"), ({"q0": Q0, "passive": True}, "passive"),
    ({"q0": Q0, "lags": -1}, "lags"), ({"q0": Q0, "lags": 2.0}, "lags")])
def test_bad_settings_name_the_culprit(kwargs, culprit):
    with pytest.raises(ValueError, match=culprit):
        MomentumIdentifier(NOMINAL, **kwargs)


def test_the_windowed_fit_is_the_identities_with_an_offset_per_window():
    # The same rows as the fit from the start, each window's mean taken out of every
    # identity's rows and right-hand side (fixed effects), with numpy from the regressor;
    # the last window half full, as an estimate may find it. Sums of up to 250 shifted
    # samples: agreement to 1e-9 of the largest entry, measured 5e-13.
    identifier = MomentumIdentifier(NOMINAL, Q0, window=0.25)
    arm = NativePlant("pendubot", TRUE)
    arm.reset(Q0)
    scale = np.array(inertia_coefficients(NOMINAL))
    qs, dqs, torques = [], [], []
    state = identifier.initial_state()
    for k in range(1125):
        tau = _torque(0, k * STEP)
        x = arm.step(STEP, tau)
        state = identifier.advanced(state, STEP, x[:2], x[2:], tau)
        qs.append(x[:2])
        dqs.append(x[2:])
        torques.append(tau)
    q, dq, tau = np.array(qs), np.array(dqs), np.array(torques)
    g = np.sin(q[:, 1]) * (dq[:, 0] ** 2 + dq[:, 0] * dq[:, 1])
    s = np.cumsum(0.5 * STEP * (g + np.concatenate([[0.0], g[:-1]])))
    rows = momentum_regressor(q, dq, s, Q0) * scale
    rhs = np.cumsum(STEP * tau, axis=0)
    normal, moment = np.zeros((3, 3)), np.zeros(3)
    for start in range(0, len(q), 250):
        block = slice(start, start + 250)
        a = (rows[block] - rows[block].mean(axis=0)).reshape(-1, 3)
        b = (rhs[block] - rhs[block].mean(axis=0)).reshape(-1)
        normal += a.T @ a
        moment += a.T @ b
    from ptlum.plant.identification import _window_block

    got_normal, got_moment, _, got_rows, _ = _window_block(state, identifier._starts, 3)
    got_normal = got_normal + state[identifier._slices["fe_normal"]].reshape(3, 3)
    got_moment = got_moment + state[identifier._slices["fe_moment"]]
    got_rows += state[identifier._slices["fe_rows"]][0]
    assert np.abs(got_normal - normal).max() <= 1e-9 * np.abs(normal).max()
    assert np.abs(got_moment - moment).max() <= 1e-9 * np.abs(moment).max()
    assert got_rows == 2 * 1125 - 2 * 5           # two offsets per window, five windows
    start, windowed = identifier.fits_of(state)
    # Without unmeasured torque both fits find the arm, and agree.
    assert windowed.identified and windowed.theta == pytest.approx(THETA, rel=1e-5)
    chosen = identifier.estimate_of(state)
    assert not chosen.windowed and np.array_equal(chosen.theta, start.theta)


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
def test_under_torque_the_identities_do_not_see_the_windowed_fit_is_taken(system):
    # The actuator adds white noise of 0.1 N m to the torque the identifier is told of:
    # its integral, a random walk, is in every row from the start. Measured on seeds 0-2
    # (start / windows of 0.25 s, worst of a, b, d): Pendubot 1.5-8.3 % / 1.2-2.0 %,
    # Acrobot 2.7-6.2 % / 0.5-1.6 %; seed 2 here, 5.4 / 2.0 % and 6.2 / 0.7 %.
    identifier = _identify(system, window=0.25, unseen_torque=0.1, seed=2)
    start, windowed = identifier.fits_of(identifier.state)
    estimate = identifier.estimate()
    assert start.identified and windowed.identified
    assert np.abs(start.theta / THETA - 1.0).max() > 0.04
    assert estimate.windowed and np.array_equal(estimate.theta, windowed.theta)
    assert np.abs(estimate.theta / THETA - 1.0).max() < 0.025


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
def test_under_sensor_noise_the_fit_from_the_start_is_kept(system):
    # Sensor noise leaves both fits unbiased, and the start's exact reference (the arm at
    # rest) the more precise: they agree within the 2 % consistency (measured on seeds
    # 3-5: 0.8-1.1 % on the Pendubot, 0.2-0.3 % on the Acrobot), and the estimate is the
    # one without a window.
    noisy = {"noise": (1e-3, 1e-2), "seed": 3}
    estimate = _estimate(system, window=0.25, **noisy)
    assert estimate.identified and not estimate.windowed
    assert np.array_equal(estimate.theta, _estimate(system, **noisy).theta)


PASSIVE = {"pendubot": 1, "acrobot": 0}


def _ratios(theta) -> np.ndarray:
    """b / d and a / d: all the passive joint's motion depends on (without friction)."""
    return np.array([theta[1] / theta[2], theta[0] / theta[2]])


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
def test_the_passive_identity_gives_the_ratios_that_unseen_torque_leaves_alone(system):
    # 0.1 N m of white noise the actuator adds unseen. The fit of both identities mixes
    # its random walk into the ratios (measured on seeds 0-2: b / d 0.32-0.96 % off on
    # the Pendubot, 0.07-1.7 % on the Acrobot); the passive identity has no actuator in
    # it, and its ratios are exact to the trapezoid rule's 1e-6. The scale still carries
    # the noise (1.5-8 % off), on the Acrobot a / d is exact too (its passive identity
    # has all three columns).
    both = _estimate(system, unseen_torque=0.1, seed=2)
    alone = _estimate(system, unseen_torque=0.1, seed=2, passive=PASSIVE[system])
    true = _ratios(THETA)
    assert abs(_ratios(both.theta)[0] / true[0] - 1.0) > 3e-3
    assert alone.identified
    assert _ratios(alone.theta)[0] == pytest.approx(true[0], rel=1e-5)
    if system == "acrobot":
        assert _ratios(alone.theta)[1] == pytest.approx(true[1], rel=1e-5)


@pytest.mark.parametrize(("system", "bound"), [("pendubot", 0.01), ("acrobot", 0.001)])
def test_under_sensor_noise_the_fit_of_both_identities_is_kept(system, bound):
    # Noise-free, the arm exactly; at 1 mrad and 0.01 rad/s the bound of the fit of both.
    # (The passive identity's ratios alone would be about as good, measured worst
    # parameter on seeds 0-2: 0.05-0.53 % against 0.01-0.56 % on the Pendubot, 0.01-0.09 %
    # against 0.02-0.07 % on the Acrobot, but a little noisier in closed loop: sim1_pp's
    # and sim3_pp's measurement-noise categories lost 1-2 levels with them.)
    exact = _estimate(system, passive=PASSIVE[system])
    assert exact.identified and exact.theta == pytest.approx(THETA, rel=2e-6)
    noisy = _estimate(system, noise=(1e-3, 1e-2), seed=3, passive=PASSIVE[system])
    assert noisy.identified and np.abs(noisy.theta / THETA - 1.0).max() < bound
    # There the two fits' ratios agree within the 0.15 % consistency, and the estimate
    # is the fit of both, the less noisy under sensor noise.
    both = _estimate(system, noise=(1e-3, 1e-2), seed=3)
    assert np.array_equal(noisy.theta, both.theta)


def test_the_velocity_noise_share_is_the_expected_square_of_the_rows_noise():
    # Each sample's rows carry the noise n = (n1, n2) as N1 = A1 n, A1 = [[1, 0], [2c, c],
    # [0, 1]] (the row [n1, c (2 n1 + n2), n2] as a column) and N2 = A2 n, A2 = [[0, 0],
    # [c, 0], [1, 1]]; independent n1, n2 give E[Ni Ni^T] = Ai diag(var) Ai^T. Summed over
    # samples of random cos q2, that is the share, to rounding.
    from ptlum.plant.identification import velocity_noise_normal, velocity_noise_rows

    rng = np.random.default_rng(1)
    for _ in range(10):
        var = rng.uniform(1e-6, 1e-3, 2)
        cosines = np.cos(rng.uniform(-np.pi, np.pi, 500))
        first = second = np.zeros((3, 3))
        for c in cosines:
            a1 = np.array([[1.0, 0.0], [2.0 * c, c], [0.0, 1.0]])
            a2 = np.array([[0.0, 0.0], [c, 0.0], [1.0, 1.0]])
            first = first + a1 @ np.diag(var) @ a1.T
            second = second + a2 @ np.diag(var) @ a2.T
        args = (*var, cosines.size, cosines.sum(), (cosines ** 2).sum())
        rows = velocity_noise_rows(*args)
        scale = np.abs(first + second).max()
        assert np.abs(rows[0] - first).max() <= 1e-12 * scale
        assert np.abs(rows[1] - second).max() <= 1e-12 * scale
        assert np.abs(velocity_noise_normal(*args) - (first + second)).max() <= 1e-12 * scale


def test_the_rows_noise_shares_add_up_to_the_normal_equations_share():
    # velocity_noise_normal is written out for its rounding; its two rows' shares must
    # still be its parts.
    from ptlum.plant.identification import velocity_noise_normal, velocity_noise_rows

    rng = np.random.default_rng(0)
    for _ in range(20):
        args = (*rng.uniform(0.0, 1e-3, 2), 2000.0, *rng.uniform(-2000.0, 2000.0, 1),
                *rng.uniform(0.0, 2000.0, 1))
        first, second = velocity_noise_rows(*args)
        total = velocity_noise_normal(*args)
        assert np.allclose(first + second, total, rtol=1e-14, atol=1e-18)


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
@pytest.mark.parametrize("delay", [0, 7])
def test_a_late_sensor_s_delay_is_the_lag_that_fits_the_identities(system, delay):
    # Rows measured delay steps late are those of the torque integrals of then: at that
    # lag the identities hold to the plant's integration accuracy (a residual at most 1e-6
    # of the next lag's; measured 2e-8-1e-7), and the estimate paired with them is the
    # true arm to 1e-6, as without a delay. At lag 0 a 7 ms delay leaves it 1e-3-7e-3 off.
    identifier = _identify(system, delay=delay, lags=20)
    residuals = identifier.delay_residuals(identifier.state)
    assert residuals.shape == (21,)
    assert int(np.argmin(residuals)) == delay
    others = np.delete(residuals, delay)
    assert residuals[delay] <= 1e-6 * others.min()
    estimate = identifier.estimate_of(identifier.state, lag=delay)
    assert estimate.identified
    assert estimate.theta == pytest.approx(THETA, rel=1e-6)
    if delay:
        off = identifier.estimate_of(identifier.state).theta
        assert np.max(np.abs(off / THETA - 1.0)) > 1e-4


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
def test_a_delay_is_found_before_the_friction_is_determined(system):
    # Identifying friction on a frictionless arm, 0.3 s in: the seven unknowns are not
    # yet determined (no velocity reversal), (a, b, d) are, and so are the residuals of
    # (a, b, d) alone, least at the sensors' 7 steps (measured 0-3e-9 of the next lag's).
    identifier = _identify(system, friction=True, rough=False, delay=7, lags=20,
                           seconds=0.3)
    estimate = identifier.estimate_of(identifier.state, lag=7)
    # Not all seven: at most one joint's friction pair (the Pendubot's elbow's, which
    # has reversed).
    assert estimate.identified and np.isinf(estimate.relative_error[3:]).any()
    residuals = identifier.delay_residuals(identifier.state)
    assert int(np.argmin(residuals)) == 7
    assert residuals[7] <= 1e-6 * np.delete(residuals, 7).min()


def test_delay_residuals_wait_for_motion_and_lags_are_checked():
    identifier = MomentumIdentifier(NOMINAL, Q0, lags=3)
    assert identifier.delay_residuals(identifier.state) is None
    for lag in (-1, 4, 1.0):
        with pytest.raises(ValueError, match="lag"):
            identifier.estimate_of(identifier.state, lag=lag)


def test_the_active_joints_friction_is_taken_before_the_seven_are_determined():
    """Through sim2_pa's motion the shoulder's viscous and Coulomb columns stay nearly
    collinear (q1 - q10 and the integral of its Coulomb shape), and the seven unknowns
    undetermined (condition above 1e8 until 4.5 s in closed loop, measured); the driven
    elbow's pair with (a, b, d) is determined from about 1.25 s. The identifier takes
    that fit, the shoulder's pair left at 0 with infinite relative errors, so that the
    controller pays the elbow's friction during the motion (docs/identification.md)."""
    from dataclasses import replace

    from ptlum.experiments.paper import paper_case
    from ptlum.experiments.planning import plan_experiment
    from ptlum.experiments.run import simulate
    from ptlum.plant.friction import Friction

    config = paper_case("sim2_pa").config
    run = simulate(replace(config, friction=Friction(cf2=0.4)), plan_experiment(config))
    given, plain = (MomentumIdentifier(config.params, config.q0, friction=True, passive=p)
                    for p in (0, None))
    for k in range(1, 1501):
        for identifier in (given, plain):
            identifier.update(1e-3, run.state[k, :2], run.state[k, 2:], run.tau[k - 1])
    estimate = given.estimate()
    assert estimate.identified and estimate.friction_identified
    assert np.isinf(estimate.relative_error[[3, 5]]).all()
    assert estimate.friction[[0, 2]].tolist() == [0.0, 0.0]
    # Measured: cf2 to 4e-5, b2 -3e-6 N m s/rad, (a, b, d) to 2e-6.
    assert estimate.friction[3] == pytest.approx(0.4, rel=1e-3)
    assert abs(estimate.friction[1]) < 1e-4
    assert estimate.theta == pytest.approx(inertia_coefficients(config.params), rel=1e-5)
    # Without the passive joint it cannot tell whose pair is safe to fit: (a, b, d) alone.
    assert plain.estimate().identified and not plain.estimate().friction_identified


def _numpy_fit(raw, noise, moment, square, rows):
    """The fit of both identities as the identifier computed it before it was compiled."""
    normal = raw - noise
    x = np.linalg.solve(normal, moment)
    residual = max(square - 2.0 * x @ moment + x @ raw @ x, 0.0)
    covariance = residual / (rows - moment.size) * np.linalg.inv(normal)
    return x, covariance


@pytest.mark.parametrize("n", [3, 5, 7])
def test_the_compiled_fit_is_the_least_squares_fit(n):
    """The compiled fit against numpy's formulation of it, on random normal equations
    with a noise share taken out: the same LAPACK routines, so any difference beyond
    rounding (1e-12 relative, the systems' condition being below 1e6) would be a changed
    formula. Not identified when the relative errors exceed the bound, and ill-posed
    (NaN values, inf covariance) when the rows do not outnumber the unknowns."""
    from ptlum.plant.identification import _NO_BLOCK, _NO_COLUMNS, _solved_fit

    rng = np.random.default_rng(n)
    for _ in range(20):
        rows = rng.normal(size=(40, n)) * rng.uniform(0.5, 2.0, size=n)
        truth = rng.normal(size=n)
        rhs = rows @ truth + 1e-3 * rng.normal(size=40)
        raw, moment = rows.T @ rows, rows.T @ rhs
        noise = 1e-3 * np.eye(n)
        square = float(rhs @ rhs)
        x, covariance, relative, condition, identified = _solved_fit(
            raw, noise, moment, square, 40, 1e8, 0.01, False, _NO_BLOCK, _NO_BLOCK,
            _NO_COLUMNS, _NO_COLUMNS, _NO_COLUMNS)
        x_ref, covariance_ref = _numpy_fit(raw, noise, moment, square, 40)
        np.testing.assert_allclose(x, x_ref, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(covariance, covariance_ref, rtol=1e-12, atol=1e-20)
        np.testing.assert_allclose(relative, np.sqrt(np.diag(covariance_ref)), rtol=1e-12)
        assert identified == bool(np.all(relative <= 0.01))
        np.testing.assert_allclose(x, truth, atol=1e-2)
    x, covariance, relative, _, identified = _solved_fit(
        raw, noise, moment, square, n, 1e8, 0.01, False, _NO_BLOCK, _NO_BLOCK, _NO_COLUMNS,
        _NO_COLUMNS, _NO_COLUMNS)
    assert not identified and np.all(np.isnan(x)) and np.all(np.isinf(covariance))


def test_a_ratio_fit_with_no_active_rows_keeps_the_fit_of_both():
    """The passive identity's ratios need the active identity for their scale: with all
    rows the passive joint's, its system is singular (numba's LinAlgError), and the fit
    is that of both identities."""
    from ptlum.plant.identification import _solved_fit

    rng = np.random.default_rng(0)
    rows = rng.normal(size=(40, 3))
    rhs = rows @ np.array([0.05, 0.02, 0.03])
    raw, moment = rows.T @ rows, rows.T @ rhs
    zero = np.zeros((3, 3))
    columns = np.array([1, 2], dtype=np.int64)
    fit = _solved_fit(raw, zero, moment, float(rhs @ rhs), 40, 1e8, 1.0, True, raw, zero,
                      columns, np.array([0, 1], dtype=np.int64), np.array([0], dtype=np.int64))
    np.testing.assert_allclose(fit[0], np.linalg.solve(raw, moment), rtol=1e-12)
    assert fit[4]
