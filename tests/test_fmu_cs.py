"""The FMU as Co-Simulation: twin of the native RK4 stepper, FMI parameters, FMU states."""

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave

from ptlum.errors import SimulationError, UsageError
from ptlum.experiments.paper import case_names, paper_case
from ptlum.fmu import FMUPlantCS, FMUPlantME, build_fmu, make_plant
from ptlum.plant import NativePlant, PlantParams, System

H = 1e-3
STEPS = 5000  # 5 s at 1 ms


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory):
    # Every FMU test module asks for the same path: the first builds, the rest find it current.
    return build_fmu(tmp_path_factory.getbasetemp() / "fmu" / "PlanarTwoLink.fmu")


def torque_sequence(bound, steps=STEPS, h=H):
    """Commands with the passive entry nonzero (to be ignored), steps and chirps, and a
    disturbance on both joints: everything the stepper does with torques is exercised."""
    t = np.arange(steps) * h
    tau = 0.3 * bound * np.stack([np.sin(2 * np.pi * 0.7 * t) + (t > 2.0),
                                  np.cos(2 * np.pi * 1.3 * t * (1 + t / 5))], -1)
    dist = 0.02 * bound * np.stack([np.sin(5.0 * t), np.sign(np.sin(2.0 * t))], -1)
    return tau, dist


def run(plant, q0, tau, dist, h=H, dq0=(0.0, 0.0)):
    plant.reset(q0, dq0)
    return np.array([plant.step(h, u, d) for u, d in zip(tau, dist, strict=True)])


@pytest.mark.parametrize("name", list(case_names()))
def test_cs_equals_native_stepper_on_every_preset(fmu_path, name):
    case = paper_case(name)
    tau, dist = torque_sequence(case.tau_bound)
    native = run(NativePlant(case.system, case.params), case.q0, tau, dist)
    with FMUPlantCS(case.system, case.params, fmu_path=fmu_path) as arm:
        fmu_states = run(arm, case.q0, tau, dist)
        assert arm.time == pytest.approx(STEPS * H, abs=1e-12)
    # Same arithmetic in the same order (and no fused multiply-add): equal to rounding.
    assert np.max(np.abs(fmu_states - native)) <= 1e-12
    assert np.ptp(native[:, 1]) > 0.5  # the arm really moved


@pytest.mark.parametrize("h, max_step", [(2.5e-3, 1e-3), (3e-3, 1e-3), (1e-2, 3e-3),
                                         (7e-4, 1e-3)])
def test_cs_substeps_follow_the_native_rule(fmu_path, h, max_step):
    # 3e-3 / 1e-3 = 3.0000000000000004: the whole-number tolerance gives 3, not 4.
    case = paper_case("sim2_pa")
    tau, dist = torque_sequence(case.tau_bound, steps=400, h=h)
    native = run(NativePlant(case.system, case.params, max_step), case.q0, tau, dist, h)
    with FMUPlantCS(case.system, case.params, max_step, fmu_path=fmu_path) as arm:
        assert np.max(np.abs(run(arm, case.q0, tau, dist, h) - native)) <= 1e-12


def test_cs_fully_actuated_uses_both_torques(fmu_path):
    case = paper_case("sim1_pp")
    tau, dist = torque_sequence(case.tau_bound, steps=1000)
    native = run(NativePlant(None, case.params), case.q0, tau, dist, dq0=(0.5, -1.0))
    pendubot = run(NativePlant(System.PENDUBOT, case.params), case.q0, tau, dist,
                   dq0=(0.5, -1.0))
    with FMUPlantCS(None, case.params, fmu_path=fmu_path) as arm:
        states = run(arm, case.q0, tau, dist, dq0=(0.5, -1.0))
    assert np.max(np.abs(states - native)) <= 1e-12
    assert np.max(np.abs(states - pendubot)) > 1e-3


def test_parameters_and_start_values_through_fmi_act_like_plant_params(fmu_path):
    # Plain FMI (fmpy's own master), no ptlum adapter: start values set m, L, J,
    # passive_joint and the initial state exactly as PlantParams and reset() do.
    params = PlantParams(m1=1.3, m2=0.7, L1=0.9, L2=1.1, J1=0.09, J2=0.07)
    q0, dq0 = (0.4, -1.2), (0.3, 0.8)
    inputs = {"tau1": 0.9, "tau2": -0.4, "tau1_dist": 0.05, "tau2_dist": -0.02}
    start = {**params.as_dict(), "passive_joint": 1, "max_step": 5e-4,
             "q1": q0[0], "q2": q0[1], "dq1": dq0[0], "dq2": dq0[1], **inputs}
    result = simulate_fmu(str(fmu_path), fmi_type="CoSimulation", start_values=start,
                          stop_time=1.0, step_size=H, output_interval=H)
    got = np.array([result[n] for n in ("q1", "q2", "dq1", "dq2")]).T

    arm = NativePlant(System.ACROBOT, params, max_step=5e-4)
    arm.reset(q0, dq0)
    tau, dist = (inputs["tau1"], inputs["tau2"]), (inputs["tau1_dist"], inputs["tau2_dist"])
    expected = np.array([arm.state] + [arm.step(H, tau, dist) for _ in range(len(got) - 1)])
    assert np.max(np.abs(got - expected)) <= 1e-12
    # ... and they matter: the default parameters give another motion.
    default = simulate_fmu(str(fmu_path), fmi_type="CoSimulation", stop_time=1.0,
                           start_values={**inputs, "q1": q0[0], "q2": q0[1]},
                           step_size=H, output_interval=H)
    assert abs(default["q2"][-1] - result["q2"][-1]) > 1e-2


def test_simulate_fmu_cosimulation_runs_default_experiment(fmu_path):
    result = simulate_fmu(str(fmu_path), fmi_type="CoSimulation")
    assert result["time"][-1] == pytest.approx(3.0)
    # No torque, at rest: the arm stays where its start values put it.
    assert result["q1"][-1] == 2.8 and result["q2"][-1] == 1.9


def _slave(fmu_path, tmp_path, name="state"):
    from fmpy import extract

    description = read_model_description(str(fmu_path))
    unzipped = extract(str(fmu_path), unzipdir=tmp_path / name)
    slave = FMU2Slave(guid=description.guid, unzipDirectory=unzipped,
                      modelIdentifier="PlanarTwoLink", instanceName=name)
    slave.instantiate()
    vr = {v.name: v.valueReference for v in description.modelVariables}
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([vr["dq2"]], [1.5])
    slave.exitInitializationMode()
    return slave, vr


def _advance(slave, vr, t, steps):
    for k in range(steps):
        slave.setReal([vr["tau1"]], [np.sin(t + k * H)])
        slave.doStep(t + k * H, H)
    return slave.getReal([vr[n] for n in ("q1", "q2", "dq1", "dq2")])


def test_fmu_state_get_set_and_serialise_round_trip(fmu_path, tmp_path):
    slave, vr = _slave(fmu_path, tmp_path)
    try:
        _advance(slave, vr, 0.0, 300)
        saved = slave.getFMUstate()
        first = _advance(slave, vr, 0.3, 500)
        slave.setFMUstate(saved)
        again = _advance(slave, vr, 0.3, 500)
        assert again == first  # bit for bit

        data = slave.serializeFMUstate(saved)
        assert isinstance(data, bytes) and len(data) > 100
        restored = slave.deSerializeFMUstate(data)
        assert slave.serializeFMUstate(restored) == data
        slave.setFMUstate(restored)
        assert _advance(slave, vr, 0.3, 500) == first

        # A second instance restores a state serialised by the first: rollouts in parallel.
        other, _ = _slave(fmu_path, tmp_path, "other")
        try:
            state = other.deSerializeFMUstate(data)
            other.setFMUstate(state)
            assert _advance(other, vr, 0.3, 500) == first
            other.freeFMUstate(state)
        finally:
            other.terminate()
            other.freeInstance()
        slave.freeFMUstate(restored)
        slave.freeFMUstate(saved)
    finally:
        slave.terminate()
        slave.freeInstance()


def test_reset_replays_exactly(fmu_path):
    case = paper_case("sim3_pp")
    tau, dist = torque_sequence(case.tau_bound, steps=500)
    with FMUPlantCS(case.system, case.params, fmu_path=fmu_path) as arm:
        first = run(arm, case.q0, tau, dist)
        second = run(arm, case.q0, tau, dist)
        assert np.array_equal(first, second)
        arm.reset(case.q0, (0.1, 0.2), t0=4.0)
        assert arm.time == 4.0
        assert np.array_equal(arm.state, [*case.q0, 0.1, 0.2])
        arm.step(H, [0.0, 0.0])
        assert arm.time == pytest.approx(4.0 + H)


def test_interface_matches_native_plant(fmu_path):
    case = paper_case("sim1_pa")
    for cls in (FMUPlantCS, FMUPlantME):
        for attribute in ("reset", "step", "state", "time", "close", "__enter__", "__exit__"):
            assert hasattr(cls, attribute) and hasattr(NativePlant, attribute)
    with FMUPlantCS(case.system, case.params, fmu_path=fmu_path) as arm:
        assert arm.implementation == "fmu-cs"
        assert arm.time == 0.0 and np.array_equal(arm.state, np.zeros(4))
        out = arm.step(H, np.array([1.0, 2.0]))
        assert out.shape == (4,) and out.dtype == float
        out[:] = 99.0  # the returned array is the caller's: the plant's state is untouched
        assert not np.any(arm.state == 99.0)


def test_make_plant_picks_by_name(fmu_path):
    case = paper_case("sim1_pp")
    for name in ("native", "fmu-cs", "fmu-me"):
        with make_plant(case.system, case.params, name, fmu_path=fmu_path) as arm:
            assert arm.implementation == name
    with pytest.raises(UsageError, match=r"'fmu-xx'.*'native', 'fmu-cs', 'fmu-me'"):
        make_plant(case.system, case.params, "fmu-xx")


def test_closed_plant_raises_instead_of_crashing(fmu_path):
    case = paper_case("sim1_pp")
    arm = FMUPlantCS(case.system, case.params, fmu_path=fmu_path)
    unpacked = arm._resources.unzipdir
    arm.close()
    arm.close()  # twice is fine
    with pytest.raises(SimulationError, match="closed"):
        arm.step(H, [0.0, 0.0])
    with pytest.raises(SimulationError, match="closed"):
        arm.reset(case.q0)
    import os

    assert not os.path.exists(unpacked)


def test_instances_are_freed_when_construction_fails(fmu_path, monkeypatch):
    # Make initialisation fail after the instance exists: everything must still go.
    import ptlum.fmu.plants as plants

    created = []
    original = plants._Resources.release

    def spy(self):
        created.append(self.unzipdir)
        original(self)

    monkeypatch.setattr(plants._Resources, "release", spy)
    case = paper_case("sim1_pp")
    with pytest.raises(ValueError, match="finite"):
        FMUPlantCS(case.system, case.params, max_step=float("nan"), fmu_path=fmu_path)
    monkeypatch.setattr(plants._FMUPlant, "_after_initialization",
                        lambda self, t0: (_ for _ in ()).throw(SimulationError("boom")))
    with pytest.raises(SimulationError, match="boom"):
        FMUPlantCS(case.system, case.params, fmu_path=fmu_path)
    import os

    assert created and created[-1] is not None and not os.path.exists(created[-1])


def test_missing_fmu_file_is_a_usage_error(tmp_path):
    case = paper_case("sim1_pp")
    with pytest.raises(UsageError, match="FMU not found"):
        FMUPlantCS(case.system, case.params, fmu_path=tmp_path / "nope.fmu")


def test_no_allocation_grows_per_step(fmu_path):
    # The per-step path reuses its ctypes buffers: the instance holds no more
    # objects after 10 000 steps than after 10.
    import gc

    case = paper_case("sim1_pp")
    with FMUPlantCS(case.system, case.params, fmu_path=fmu_path) as arm:
        for _ in range(10):
            arm.step(H, (0.1, 0.0))
        gc.collect()
        before = len(gc.get_objects())
        for _ in range(10_000):
            arm.step(H, (0.1, 0.0))
        gc.collect()
        assert len(gc.get_objects()) - before < 50
