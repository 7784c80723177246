"""The sliding-mode law, its python-control system and the reference signal."""

import math
import warnings

import numpy as np
import pytest

from ptlum.experiments.cosim import cosimulate
from ptlum.experiments.paper import case_names, paper_case
from ptlum.plant import NativePlant, System, dynamics
from ptlum.smc import Reference, SMCGains, controller_system, sliding_mode_control


def _hand_computed_torque(params, system, gains, state, reference):
    """docs/controller.md written out term by term, independently of smc.law."""
    q1, q2, dq1, dq2 = state
    l2 = params.L2 / 2
    m11 = (params.J1 + params.J2 + params.m1 * (params.L1 / 2) ** 2
           + params.m2 * (params.L1**2 + l2**2) + 2 * params.m2 * params.L1 * l2 * math.cos(q2))
    m12 = params.J2 + params.m2 * (l2**2 + params.L1 * l2 * math.cos(q2))
    m22 = params.J2 + params.m2 * l2**2
    h1 = -params.m2 * params.L1 * l2 * math.sin(q2) * (dq2**2 + 2 * dq1 * dq2)
    h2 = params.m2 * params.L1 * l2 * math.sin(q2) * dq1**2
    lam = 1.0 / (m11 * m22 - m12 * m12)
    f1, f2 = -m22 * h1 + m12 * h2, m12 * h1 - m11 * h2
    q_ref, dq_ref, ddq_ref = reference
    if system is System.PENDUBOT:
        e, de, f_a, m_pp = q1 - q_ref, dq1 - dq_ref, f1, m22
    else:
        e, de, f_a, m_pp = q2 - q_ref, dq2 - dq_ref, f2, m11
    s = gains.mu * e + de
    reaching = -gains.phi * s - gains.eps * s / (abs(s) + gains.zeta)
    return ((reaching - gains.mu * de + ddq_ref) / lam - f_a) / m_pp, s


@pytest.mark.parametrize("name", ["sim1_pp", "sim2_pa"])
def test_law_matches_hand_computation(name):
    case = paper_case(name)
    state = np.array([0.7, -1.1, 0.9, -2.3])
    reference = np.array([0.65, 1.2, -3.0])
    expected_tau, expected_s = _hand_computed_torque(case.params, case.system, case.gains,
                                                     state, reference)
    out = sliding_mode_control(case.system, case.params, case.gains, state, reference)
    assert out.tau[case.system.active] == pytest.approx(expected_tau, rel=1e-13)
    assert out.tau[case.system.passive] == 0.0
    assert float(out.S) == pytest.approx(expected_s, rel=1e-14)


@pytest.mark.parametrize("name", list(case_names()))
def test_law_imposes_the_reaching_law(name):
    # Applying tau to the controller's own model must give dS/dt = -phi S - eps S/(|S|+zeta).
    case = paper_case(name)
    rng = np.random.default_rng(5)
    state = rng.uniform(-3, 3, size=(200, 4))
    reference = rng.uniform(-3, 3, size=(200, 3))
    out = sliding_mode_control(case.system, case.params, case.gains, state, reference)
    ddq = dynamics.forward_dynamics(case.params, state[:, :2], state[:, 2:], out.tau)
    a = case.system.active
    s_rate = case.gains.mu * out.de + ddq[:, a] - reference[:, 2]
    g = case.gains
    expected = -g.phi * out.S - g.eps * out.S / (np.abs(out.S) + g.zeta)
    assert np.max(np.abs(s_rate - expected)) <= 1e-9 * (1 + np.max(np.abs(expected)))


def test_iosys_output_equals_vectorised_law_and_params_are_prefixed():
    case = paper_case("sim3_pa")
    smc = controller_system(case.system, case.params, case.gains)
    assert smc.input_labels == ["q_a_ref", "dq_a_ref", "ddq_a_ref", "q1", "q2", "dq1", "dq2"]
    assert smc.output_labels == ["tau1", "tau2", "S", "e", "de"]
    assert all(key.startswith("smc_") for key in smc.params)
    rng = np.random.default_rng(6)
    for _ in range(20):
        state, reference = rng.normal(size=4), rng.normal(size=3)
        y = smc.output(0.0, [], np.concatenate([reference, state]))
        out = sliding_mode_control(case.system, case.params, case.gains, state, reference)
        assert np.allclose(y[:2], out.tau, rtol=1e-13, atol=1e-13)
        assert y[case.system.passive] == 0.0
    # The controller's model is a parameter: a heavier model changes the torque.
    u = np.array([0.3, 0.1, 1.0, 0.36, 0.92, 0.0, 0.0])
    heavier = smc.output(0.0, [], u, params={"smc_m2": 2.0})
    assert heavier[1] != smc.output(0.0, [], u)[1]


@pytest.mark.parametrize("name", list(case_names()))
def test_sliding_variable_starts_at_zero_on_the_reference(name):
    case = paper_case(name)
    ref = Reference(case.system, case.table3, case.tf, case.q0)
    q, dq, ddq = ref.active([0.0])
    out = sliding_mode_control(case.system, case.params, case.gains, [*case.q0, 0.0, 0.0],
                               [q[0], dq[0], ddq[0]])
    assert float(out.S) == 0.0 and float(out.e) == 0.0


def test_reference_holds_after_tf_and_continues_passive_plan():
    case = paper_case("sim1_pp")
    ref = Reference(case.system, case.table3, case.tf, case.q0,
                    passive=lambda t: (np.full_like(t, 0.9), np.full_like(t, 0.01)))
    q, dq, ddq = ref.active([2.999999, 3.0, 4.0])
    assert q[1] == q[2] and dq[1] == dq[2] == 0.0 and ddq[2] == 0.0
    assert abs(q[0] - q[1]) < 1e-9
    q_p, dq_p = ref.passive([3.0, 4.0])
    assert q_p[1] == pytest.approx(0.9 + 0.01) and dq_p[1] == 0.01


def _perturbed_run(gains):
    case = paper_case("sim1_pp")
    ref = Reference(case.system, case.table3, case.tf, case.q0)
    smc = controller_system(case.system, case.params, gains)
    q0 = np.array(case.q0) + [0.05, 0.0]
    return cosimulate(NativePlant(case.system, case.params), smc, ref, q0, duration=2.0)


def test_perturbed_start_reaches_the_surface_then_slides_at_rate_mu():
    # With the paper's gains the reaching law drives S into its boundary layer in
    # a few hundredths of a second; on the surface S = 0 means de = -mu e, so the
    # error then decays as exp(-mu t) with mu = 0.2 (time constant 5 s). That is
    # the paper's design, and it is slow: 0.05 rad needs ln(50)/mu = 20 s to fall
    # below 1e-3.
    gains = paper_case("sim1_pp").gains
    run = _perturbed_run(gains)
    t, s, e = run.time, run.control["S"], run.control["e"]
    assert abs(s[0]) == pytest.approx(gains.mu * 0.05)
    # Reaching is over by 0.1 s: what is left of S (<= 1e-3) is the residue of
    # holding the torque over 1 ms while the reference accelerates.
    assert np.all(np.abs(s[t >= 0.1]) < 0.1 * abs(s[0]))
    late = t >= 0.5
    slide = e[late][0] * np.exp(-gains.mu * (t[late] - t[late][0]))
    assert np.max(np.abs(e[late] - slide)) < 2e-3 * 0.05


def test_perturbed_start_is_driven_back_with_a_steeper_surface():
    # The same law with mu = 4 (time constant 0.25 s) recovers 0.05 rad to 1e-3
    # well before t = 2 s: |e| < 1e-3 from t = 1.5 s on.
    paper = paper_case("sim1_pp").gains
    run = _perturbed_run(SMCGains(mu=4.0, phi=paper.phi, eps=paper.eps, zeta=paper.zeta))
    e = run.control["e"]
    assert abs(e[0]) == pytest.approx(0.05)
    assert np.all(np.abs(e[run.time >= 1.5]) < 1e-3)


def test_a_failed_step_keeps_the_rows_before_it_and_stops_the_loop():
    from ptlum.errors import SimulationError
    from ptlum.experiments.cosim import CoSimulation

    case = paper_case("sim1_pp")
    controller = controller_system(case.system, case.params, case.gains)

    class Diverging(NativePlant):   # the plant's state turns inf at t = 6 ms
        def step(self, h, tau, tau_dist=None):
            x = super().step(h, tau, tau_dist)
            return x * np.inf if self.time > 0.0055 else x

    loop = CoSimulation(Diverging(case.system, case.params), controller,
                        Reference(case.system, case.table3, case.tf, case.q0), case.q0,
                        duration=0.02)
    with warnings.catch_warnings():
        warnings.simplefilter("error")         # no numpy warning on the way
        with pytest.raises(SimulationError, match=r"non-finite plant state at t = 0.006 s"):
            loop.advance(20)
    assert loop.done == 6 and loop.result().state.shape == (6, 4)
    with pytest.raises(SimulationError, match="stopped at step 6"):
        loop.advance(20)


def test_the_hold_gain_acts_only_at_rest_after_the_start_and_saturates():
    from dataclasses import replace

    from ptlum.smc import switching_gain

    case = paper_case("sim1_pp")
    gains = replace(case.gains, hold=1000.0)
    state = np.array([2.0, 0.9, 0.003, -0.004])
    rest, moving = [2.01, 0.0, 0.0], [2.01, 0.2, 0.0]
    # The system and the vectorised law agree, with the surface's slope at rest too.
    for held in (gains, replace(gains, hold_mu=2.0)):
        smc = controller_system(case.system, case.params, held)
        for t, reference, holding in ((1.0, rest, True), (0.0, rest, False),
                                      (1.0, moving, False)):
            y = smc.output(t, [], np.concatenate([reference, state]))
            out = sliding_mode_control(case.system, case.params, held, state, reference, t=t)
            plain = sliding_mode_control(case.system, case.params, case.gains, state,
                                         reference)
            assert np.allclose(y[:2], out.tau, rtol=1e-13, atol=1e-13)
            assert (out.tau[0] != plain.tau[0]) == holding
    # Near S = 0 the slope is the hold gain; for a large S the switching term saturates
    # at (hold - phi) zeta, so the end of a motion left far off gives no spike.
    eps = switching_gain(gains, 1.0, 0.0, 0.0)
    assert case.gains.phi + eps / case.gains.zeta == pytest.approx(1000.0)
    assert eps == pytest.approx((1000.0 - case.gains.phi) * case.gains.zeta)
    assert switching_gain(gains, np.array([0.0, 1.0, 1.0]), np.array([0.0, 0.0, 0.1]),
                          0.0).tolist() == [case.gains.eps, eps, case.gains.eps]
    with pytest.raises(ValueError, match="hold must be above phi"):
        SMCGains(0.2, 1.0, 1.3, 0.01, hold=0.5)


@pytest.mark.parametrize("hold_mu", [None, 2.0, 4.0])
def test_held_on_a_steeper_surface_the_error_decays_at_its_slope(hold_mu):
    """sim1_pp held at rest 0.05 rad off its active target: the deadbeat hold puts S on
    the surface within a few steps, and there de = -slope e, so e decays like
    exp(-slope t), with slope hold_mu where given (surface_slope), else the paper's mu =
    0.2. The passive joint moves with the active one (its momentum stays 0); its torque is
    exactly 0."""
    from dataclasses import replace

    from ptlum.smc import surface_slope

    case = paper_case("sim1_pp")
    gains = replace(case.gains, hold=1000.0, hold_mu=hold_mu)
    smc = controller_system(case.system, case.params, gains)
    arm = NativePlant(case.system, case.params)
    target = np.array(case.qd)
    x = np.concatenate([target + [0.05, 0.0], [0.0, 0.0]])
    arm.reset(x[:2])
    reference = [target[0], 0.0, 0.0]
    errors = []
    for k in range(1500):
        t = (k + 1) * 1e-3
        tau = np.array(smc.output(t, [], np.concatenate([reference, x]))[:2])
        assert tau[1] == 0.0
        x = arm.step(1e-3, tau)
        errors.append(x[0] - target[0])
    slope = surface_slope(gains, 1.0, 0.0, 0.0)
    assert slope == (case.gains.mu if hold_mu is None else hold_mu)
    t = (np.arange(1500) + 1) * 1e-3
    late = t >= 0.05
    expected = errors[49] * np.exp(-slope * (t[late] - t[late][0]))
    assert np.max(np.abs(np.array(errors)[late] - expected)) < 1e-3 * 0.05


def test_a_surface_slope_at_rest_needs_a_hold():
    from ptlum.smc import surface_slope

    with pytest.raises(ValueError, match="hold_mu needs hold"):
        SMCGains(0.2, 1.0, 1.3, 0.01, hold_mu=2.0)
    with pytest.raises(ValueError, match="hold_mu must be a finite number > 0"):
        SMCGains(0.2, 1.0, 1.3, 0.01, hold=1000.0, hold_mu=0.0)
    gains = SMCGains(0.2, 1.0, 1.3, 0.01, hold=1000.0, hold_mu=2.0)
    # Only at rest after the start, as the hold itself (switching_gain).
    assert surface_slope(gains, np.array([0.0, 1.0, 1.0]), np.array([0.0, 0.0, 0.1]),
                         0.0).tolist() == [0.2, 2.0, 0.2]


def test_the_hold_inputs_lower_the_slope_above_phi():
    """A controller with ``hold_input`` takes the share of its hold's slope above phi and
    the estimate's velocity gain K as its last inputs. K sets the share g of the deadbeat
    slope, r g^2 + g - 1 = 0 with r = (1 - K) / K, never below the law's own eps; the
    share (what the supervisor lowers behind an overshooting actuator) scales all of it.
    Without a hold the inputs are taken and do nothing."""
    from dataclasses import replace

    from ptlum.smc import switching_gain
    from ptlum.smc.iosys import HOLD_INPUT_NAMES
    from ptlum.smc.law import holding_share

    for k in (1.0, 0.5, 0.1, 0.01):
        g = holding_share(k)
        assert (1 - k) / k * g * g + g - 1 == pytest.approx(0.0, abs=1e-12) and 0 < g <= 1
    case = paper_case("sim1_pp")
    gains = replace(case.gains, hold=1000.0)
    full = (1000.0 - gains.phi) * gains.zeta
    assert switching_gain(gains, 1.0, 0.0, 0.0, 0.25) == 0.25 * full
    assert switching_gain(gains, 1.0, 0.0, 0.0, 1.0, 0.1) == pytest.approx(
        holding_share(0.1) * full)
    # K = 1e-4 would ask for 1 % of the deadbeat slope, below the law's own 131 1/s.
    assert switching_gain(gains, 1.0, 0.0, 0.0, 0.5, 1e-4) == 0.5 * gains.eps
    state, rest = [2.0, 0.9, 0.003, -0.004], [2.01, 0.0, 0.0]
    for held, scale, k in ((gains, 0.25, 1.0), (gains, 1.0, 0.3), (case.gains, 0.25, 0.3),
                           (gains, 1.0, 1.0)):
        smc = controller_system(case.system, case.params, held, hold_input=True)
        assert tuple(smc.input_labels[-2:]) == HOLD_INPUT_NAMES
        y = smc.output(1.0, [], np.concatenate([rest, state, [scale, k]]))
        plain = controller_system(case.system, case.params, held).output(
            1.0, [], np.concatenate([rest, state]))
        expected = replace(held, hold=None if held.hold is None else
                           held.phi + scale * holding_share(k) * (held.hold - held.phi))
        out = sliding_mode_control(case.system, case.params, expected, state, rest, t=1.0)
        assert np.allclose(y[:2], out.tau, rtol=1e-12, atol=1e-13)
        assert (y[0] == plain[0]) == (held.hold is None or scale == k == 1.0)


def test_holding_the_target_leaves_torque_noise_one_step_s_kick():
    # White torque noise on the active joint kicks both velocities each step by
    # sigma dt M^-1[:, a]; no controller acting on the measured state can undo the kick
    # of the step it has not seen, so that kick is the floor of the velocities' jitter at
    # rest. The paper's law (slope 131 1/s at S = 0) leaves them 3-3.5 times as large
    # (measured on two seeds); held at 1 / dt the law cancels each kick in the next step:
    # measured 1.03-1.09 times (the rest: the saturation and the surface's mu e).
    from dataclasses import replace

    from ptlum.experiments.planning import plan_experiment
    from ptlum.experiments.run import simulate
    from ptlum.plant.imperfect import Imperfections

    config = paper_case("sim1_pp").config
    plan = plan_experiment(config)
    sigma = 0.3
    kick = sigma * 1e-3 * np.abs(np.linalg.inv(dynamics.mass_matrix(config.params,
                                                                      plan.qd))[:, 0])
    for hold, low, high in ((None, 2.5, math.inf), (1000.0, 0.95, 1.2)):
        noisy = replace(config, gains=replace(config.gains, hold=hold),
                        imperfections=Imperfections(torque_noise=sigma, seed=1))
        run = simulate(noisy, plan)
        jitter = run.state[run.time >= 4.0, 2:].std(axis=0) / kick
        assert np.all((low < jitter) & (jitter < high)), (hold, jitter)


@pytest.mark.parametrize("name", ["sim1_pp", "sim2_pa"])
def test_the_compiled_law_is_the_law_on_floats_bit_for_bit(name):
    """The controller system evaluates the law compiled (smc.law._controller_output);
    the law written once on Python floats (sliding_mode_terms with math's functions,
    switching_gain and surface_slope) gives the same torque and S, bit for bit, with the
    model, its friction and the hold's inputs taken as inputs, moving and held."""
    from dataclasses import replace

    from ptlum.plant.dynamics import inertia_coefficients
    from ptlum.smc import sliding_mode_terms, surface_slope, switching_gain

    case = paper_case(name)
    gains = replace(case.gains, hold=601.0, hold_mu=2.0)
    smc = controller_system(case.system, case.params, gains, model_inputs=True,
                            friction_inputs=True, hold_input=True)
    rng = np.random.default_rng(11)
    theta = np.array(inertia_coefficients(case.params))
    for k in range(200):
        state = rng.normal(size=4)
        reference = rng.normal(size=3) if k % 2 else np.array([rng.normal(), 0.0, 0.0])
        model = theta * rng.uniform(0.9, 1.1, size=3)
        friction = rng.uniform(0.0, 0.02, size=4) if k % 3 else np.zeros(4)
        hold = rng.uniform(0.1, 1.0, size=2)
        t = float(k % 5) * 0.3
        y = smc.output(t, [], np.concatenate([reference, state, model, friction, hold]))
        q_ref, dq_ref, ddq_ref = (float(v) for v in reference)
        mu = surface_slope(gains, t, dq_ref, ddq_ref)
        eps = switching_gain(gains, t, dq_ref, ddq_ref, float(hold[0]), float(hold[1]))
        tau_a, s, e, de = sliding_mode_terms(
            tuple(float(v) for v in model), case.system.active, *(float(v) for v in state),
            q_ref, dq_ref, ddq_ref, mu, gains.phi, eps, gains.zeta, cos=math.cos,
            sin=math.sin, absolute=abs, friction=tuple(float(v) for v in friction))
        assert y[case.system.active] == tau_a and y[case.system.passive] == 0.0
        assert (y[2], y[3], y[4]) == (s, e, de)
