"""The RK4 stepper: conservation laws, substeps, the passive joint, the nlsys twin."""

import control
import numpy as np
import pytest

from ptlum.experiments.paper import case_names, paper_case
from ptlum.plant import NativePlant, System, dynamics, plant_system, rk4_step, substeps

PRESET_NAMES = list(case_names())


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_zero_torque_conserves_kinetic_energy(name):
    # Horizontal plane, no torque: kinetic energy is the conserved Hamiltonian.
    # RK4's global error at dt = 1 ms over 10 s is O(dt^4) ~ 1e-12 relative for
    # these speeds, so 1e-8 leaves room for rounding and is still 4 orders below
    # what a first-order error in the model (e.g. a wrong m12) would show.
    case = paper_case(name)
    x0 = np.array([[*case.q0, 1.5, -2.0], [*case.q0, -3.0, 4.0]])  # a batch of two
    x = x0.copy()
    for _ in range(10_000):
        x = rk4_step(case.system, case.params, x, np.zeros(2), 1e-3, 1e-3)
    energy = dynamics.kinetic_energy(case.params, x[:, :2], x[:, 2:])
    energy0 = dynamics.kinetic_energy(case.params, x0[:, :2], x0[:, 2:])
    assert np.max(np.abs(energy / energy0 - 1.0)) <= 1e-8


def _momentum_drift(case, max_step):
    arm = NativePlant(case.system, case.params, max_step=max_step)
    arm.reset(case.q0, (0.4, -0.2))
    p1_start = dynamics.momentum(case.params, case.q0, (0.4, -0.2))[0]
    worst = 0.0
    for k in range(3000):
        t = k * 1e-3
        # tau1 = 7 is commanded on purpose: the plant must ignore the passive joint's torque.
        state = arm.step(1e-3, [7.0, 2.0 * np.sin(3.0 * t) + 0.5])
        p1 = dynamics.momentum(case.params, state[:2], state[2:])[0]
        worst = max(worst, abs(p1 - p1_start))
    return worst


@pytest.mark.parametrize("name", ["sim1_pa", "sim2_pa", "sim3_pa"])
def test_acrobot_free_shoulder_conserves_momentum(name):
    # q1 is cyclic and tau1 = 0, so p1 = m11 dq1 + m12 dq2 is constant whatever tau2
    # does. RK4 keeps linear invariants exactly but p1 is nonlinear in q2, so it
    # drifts by the truncation error, O(dt^4): at 1 ms substeps that is ~2e-9 for
    # these speeds, at 0.25 ms ~1e-11. Halving the step must cut the drift ~16x,
    # which shows the drift is truncation, not a modelling error (a wrong m12
    # would drift at first order, whatever the step).
    case = paper_case(name)
    assert _momentum_drift(case, 2.5e-4) <= 1e-9
    coarse, fine = _momentum_drift(case, 1e-3), _momentum_drift(case, 5e-4)
    assert 10.0 < coarse / fine < 20.0


def test_passive_torque_is_ignored_and_disturbance_is_not():
    case = paper_case("sim1_pp")
    x0 = [*case.q0, 0.0, 0.0]
    with_command = rk4_step(System.PENDUBOT, case.params, x0, [0.3, 9.0], 1e-3, 1e-3)
    without = rk4_step(System.PENDUBOT, case.params, x0, [0.3, 0.0], 1e-3, 1e-3)
    assert np.array_equal(with_command, without)
    disturbed = rk4_step(System.PENDUBOT, case.params, x0, [0.3, 0.0], 1e-3, 1e-3,
                         tau_dist=[0.0, 0.1])
    assert disturbed[3] > without[3]


def test_communication_interval_is_split_into_equal_substeps():
    case = paper_case("sim2_pp")
    x0 = np.array([*case.q0, 0.5, -0.5])
    tau = [1.0, 0.0]
    assert substeps(0.0035, 1e-3) == 4
    assert substeps(0.003, 1e-3) == 3       # 0.003/0.001 = 2.9999999999999996
    assert substeps(0.001, 1e-3) == 1
    assert substeps(1e-4, 1e-3) == 1
    one_call = rk4_step(case.system, case.params, x0, tau, 0.0035, 1e-3)
    x = x0
    for _ in range(4):
        x = rk4_step(case.system, case.params, x, tau, 0.0035 / 4, 1.0)
    assert np.array_equal(one_call, x)


def test_native_plant_interface_and_errors():
    case = paper_case("sim1_pp")
    arm = NativePlant(case.system, case.params)
    arm.reset(case.q0)
    assert np.array_equal(arm.state, [*case.q0, 0.0, 0.0])
    for _ in range(10):
        arm.step(1e-3, [0.2, 0.0])
    assert arm.time == pytest.approx(1e-2, abs=1e-15)
    with pytest.raises(ValueError, match="initial state"):
        arm.reset([0.0, float("nan")])
    with pytest.raises(ValueError, match="communication interval"):
        arm.step(0.0, [0.0, 0.0])
    with pytest.raises(ValueError, match="max_step"):
        NativePlant(case.system, case.params, max_step=-1.0)


def test_native_plant_steps_exactly_as_rk4_step_when_its_attributes_change():
    """NativePlant.step derives the model's constants once per (params, friction, h,
    max_step): bit for bit rk4_step's result, and derived anew when any of them changes."""
    from dataclasses import replace

    from ptlum.plant.friction import Friction

    case = paper_case("sim1_pp")
    arm = NativePlant(case.system, case.params)
    arm.reset(case.q0)
    x = np.array([*case.q0, 0.0, 0.0])
    rng = np.random.default_rng(3)
    settings = [(case.params, None, 1e-3), (case.params, Friction(0.02, 0.01, 0.03, 0.0), 1e-3),
                (replace(case.params, m2=0.6), None, 1e-3), (case.params, None, 2.5e-3)]
    for params, friction, h in settings:
        arm.params, arm.friction = params, friction if friction is not None else Friction()
        for _ in range(50):
            tau, push = rng.normal(size=2), rng.normal(size=2) * 0.1
            x = rk4_step(case.system, params, x, tau, h, arm.max_step, push, friction)
            assert np.array_equal(arm.step(h, tau, push), x)
    with pytest.raises(ValueError, match="communication interval"):
        arm.step(float("nan"), [0.0, 0.0])


def test_nlsys_matches_stepper_and_has_prefixed_parameters():
    case = paper_case("sim1_pp")
    arm = plant_system(case.system, case.params)
    assert arm.input_labels == ["tau1", "tau2"]
    assert arm.state_labels == ["q1", "q2", "dq1", "dq2"]
    assert sorted(arm.params) == sorted("plant_" + f for f in ("m1", "m2", "L1", "L2", "J1", "J2"))
    t = np.linspace(0.0, 1.0, 1001)
    u = np.vstack([0.2 * np.ones_like(t), 5.0 * np.ones_like(t)])  # tau2 must be ignored
    x0 = [*case.q0, 0.0, 0.0]
    response = control.input_output_response(arm, t, u, x0, solve_ivp_kwargs=dict(
        method="DOP853", rtol=1e-11, atol=1e-12))
    x = np.array(x0)
    for _ in range(1000):
        x = rk4_step(case.system, case.params, x, [0.2, 0.0], 1e-3, 1e-3)
    # RK4 at 1 ms against a tight adaptive solution: global error far below 1e-8.
    assert np.max(np.abs(response.states[:, -1] - x)) <= 1e-8
    # A parameter passed at simulation time changes the model.
    heavier = control.input_output_response(arm, t, u, x0, params={"plant_m2": 1.0})
    assert abs(heavier.states[1, -1] - response.states[1, -1]) > 1e-3
