"""The FMU as Model Exchange: derivatives, fmpy's CVODE against scipy, the ME plant adapter."""

import numpy as np
import pytest
from fmpy import simulate_fmu
from scipy.integrate import solve_ivp

from ptlum.experiments.paper import paper_case
from ptlum.fmu import FMUPlantCS, FMUPlantME, build_fmu
from ptlum.plant import NativePlant, PlantParams, System, dynamics
from ptlum.plant.stepper import actuated_torque, state_derivative

H = 1e-3


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory):
    # Every FMU test module asks for the same path: the first builds, the rest find it current.
    return build_fmu(tmp_path_factory.getbasetemp() / "fmu" / "PlanarTwoLink.fmu")


def scipy_reference(params, system, x0, tau, dist, t_eval):
    applied = actuated_torque(system, tau, dist)
    solution = solve_ivp(lambda t, x: state_derivative(params, x, applied),
                         (0.0, t_eval[-1]), x0, method="DOP853", rtol=1e-12, atol=1e-12,
                         t_eval=t_eval)
    return solution.y.T


@pytest.mark.parametrize("name", ["sim1_pp", "sim2_pa", "sim3_pp"])
def test_cvode_on_the_fmu_matches_scipy(fmu_path, name):
    # fmpy's own master and solver integrate the FMU's derivatives: 5 s, constant torque.
    case = paper_case(name)
    inputs = {"tau1": 0.2 * case.tau_bound, "tau2": -0.15 * case.tau_bound,
              "tau1_dist": 0.01 * case.tau_bound, "tau2_dist": 0.02 * case.tau_bound}
    start = {**case.params.as_dict(), "passive_joint": case.system.passive_joint,
             "q1": case.q0[0], "q2": case.q0[1], "dq1": 0.4, "dq2": -0.3, **inputs}
    result = simulate_fmu(str(fmu_path), fmi_type="ModelExchange", solver="CVode",
                          relative_tolerance=1e-12, output_interval=0.01, stop_time=5.0,
                          start_values=start)
    got = np.array([result[n] for n in ("q1", "q2", "dq1", "dq2")]).T
    expected = scipy_reference(case.params, case.system, [*case.q0, 0.4, -0.3],
                               [inputs["tau1"], inputs["tau2"]],
                               [inputs["tau1_dist"], inputs["tau2_dist"]], result["time"])
    assert np.max(np.abs(got - expected)) <= 1e-6
    assert np.ptp(expected[:, 1]) > 0.5  # a real motion, not rest


def test_simulate_fmu_model_exchange_runs_default_experiment(fmu_path):
    result = simulate_fmu(str(fmu_path), fmi_type="ModelExchange")
    assert result["time"][-1] == pytest.approx(3.0)
    assert result["q1"][-1] == pytest.approx(2.8) and result["q2"][-1] == pytest.approx(1.9)


def test_derivatives_equal_native_forward_dynamics(fmu_path):
    # der(dq1), der(dq2) read through FMI at random states and torques.
    rng = np.random.default_rng(4)
    params = PlantParams(m1=0.8, m2=1.7, L1=1.2, L2=0.6, J1=0.1, J2=0.05)
    start = {**params.as_dict(), "passive_joint": 0}
    for _ in range(5):
        x0 = rng.uniform(-3, 3, 4)
        tau = rng.uniform(-2, 2, 2)
        values = {**start, "q1": x0[0], "q2": x0[1], "dq1": x0[2], "dq2": x0[3],
                  "tau1": tau[0], "tau2": tau[1]}
        result = simulate_fmu(str(fmu_path), fmi_type="ModelExchange", stop_time=1e-6,
                              output_interval=1e-6, start_values=values,
                              output=["der(dq1)", "der(dq2)", "der(q1)"])
        ddq = dynamics.forward_dynamics(params, x0[:2], x0[2:], tau)
        assert result["der(dq1)"][0] == pytest.approx(ddq[0], rel=1e-13, abs=1e-13)
        assert result["der(dq2)"][0] == pytest.approx(ddq[1], rel=1e-13, abs=1e-13)
        assert result["der(q1)"][0] == x0[2]


def _pd_closed_loop(plant, case, steps):
    """A PD controller on the active joint, tau recomputed every step from the state:
    what the co-simulation does, with a disturbance on the passive joint."""
    a = case.system.active
    target = np.array(case.qd)
    plant.reset(case.q0)
    x = plant.state
    states = []
    for k in range(steps):
        tau = np.zeros(2)
        tau[a] = np.clip(20.0 * (target[a] - x[a]) - 4.0 * x[2 + a], -case.tau_bound,
                         case.tau_bound)
        x = plant.step(H, tau, (0.0, 0.05 * np.sin(3.0 * k * H)))
        states.append(x)
    return np.array(states)


@pytest.mark.parametrize("name", ["sim1_pp", "sim1_pa"])
def test_me_plant_matches_native_in_closed_loop(fmu_path, name):
    # The co-simulation's fmu-me runs must match native runs within 1e-4 over 5 s.
    case = paper_case(name)
    native = _pd_closed_loop(NativePlant(case.system, case.params), case, 5000)
    with FMUPlantME(case.system, case.params, fmu_path=fmu_path) as arm:
        assert arm.implementation == "fmu-me"
        me = _pd_closed_loop(arm, case, 5000)
        assert arm.time == pytest.approx(5.0, abs=1e-9)
    assert np.max(np.abs(me - native)) <= 1e-4
    assert np.ptp(native[:, case.system.active]) > 0.3


def test_me_plant_matches_scipy_with_held_inputs(fmu_path):
    # Piecewise-constant torque: scipy integrates each interval from the last state.
    case = paper_case("sim2_pp")
    steps = 400
    t = np.arange(steps) * 5e-3
    tau = np.stack([2.0 * np.sin(4 * t), 3.0 * np.ones_like(t)], -1)  # tau2 ignored
    with FMUPlantME(case.system, case.params, fmu_path=fmu_path) as arm:
        arm.reset(case.q0, (0.2, 0.0))
        x = np.array([*case.q0, 0.2, 0.0])
        worst = 0.0
        for u in tau:
            applied = actuated_torque(case.system, u)
            x = solve_ivp(lambda _t, y, a=applied: state_derivative(case.params, y, a),
                          (0.0, 5e-3), x, method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
            worst = max(worst, np.max(np.abs(arm.step(5e-3, u) - x)))
    assert worst <= 1e-6


def test_me_and_cs_reset_the_same_way(fmu_path):
    case = paper_case("sim3_pa")
    with FMUPlantME(System.ACROBOT, case.params, fmu_path=fmu_path) as me, \
            FMUPlantCS(System.ACROBOT, case.params, fmu_path=fmu_path) as cs:
        for arm in (me, cs):
            arm.reset(case.q0, (0.5, -0.5), t0=1.0)
            for _ in range(200):
                arm.step(H, (9.0, 0.4))   # 9.0 on the passive joint is ignored
        assert me.time == pytest.approx(cs.time) == pytest.approx(1.2)
        assert np.max(np.abs(me.state - cs.state)) <= 1e-8
        # the Acrobot's shoulder momentum is conserved: tau1 really was ignored
        p0 = dynamics.momentum(case.params, case.q0, (0.5, -0.5))[0]
        assert dynamics.momentum(case.params, me.state[:2], me.state[2:])[0] == \
            pytest.approx(p0, abs=1e-8)
