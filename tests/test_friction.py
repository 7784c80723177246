"""Joint friction (viscous and smooth Coulomb) in every plant: the one law of
plant/friction.py, the same in native, fmu-cs and fmu-me, FMI 2.0 and 3.0.

Without friction the plants compute exactly what they did before friction existed
(held against the stepper of the last commit without it); with friction the FMU's
Co-Simulation equals the native stepper bit for bit, and Model Exchange is within 1e-4.
"""

import math
import re
import struct
import subprocess
import types
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from test_fmu_me import _pd_closed_loop as pd_closed_loop  # the loop ME is held to there

from ptlum import fmu
from ptlum.experiments.paper import case_names, paper_case
from ptlum.fmu import FMUPlantCS, build_fmu, make_plant
from ptlum.fmu.plants import _binding
from ptlum.plant import NO_FRICTION, Friction, NativePlant, dynamics, rk4_step
from ptlum.plant.friction import (
    COULOMB_VELOCITY,
    FRICTION_NAMES,
    friction_torque,
    joint_friction,
    require_friction,
)

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = Path(fmu.__file__).parent
#: The last commit before friction: its stepper is the frictionless reference.
FRICTIONLESS_COMMIT = "7f0da11"
H = 1e-3
STEPS = 5000  # 5 s at 1 ms
FRICTION = Friction(b1=0.02, b2=0.01, cf1=0.01, cf2=0.005)


@pytest.fixture(scope="session")
def fmu_of(tmp_path_factory):
    """The FMI 2.0 and 3.0 FMUs by version, at the paths every FMU test module uses:
    the first module builds them, the rest find them current."""
    base = tmp_path_factory.getbasetemp()
    return {2: build_fmu(base / "fmu" / "PlanarTwoLink.fmu"),
            3: build_fmu(base / "fmu3" / "PlanarTwoLink-fmi3.fmu", fmi_version=3)}


def torque_sequence(bound, steps=STEPS, h=H):
    """Commands (the passive entry nonzero, to be ignored) and a disturbance on both joints."""
    t = np.arange(steps) * h
    tau = 0.3 * bound * np.stack([np.sin(2 * np.pi * 0.7 * t) + (t > 2.0),
                                  np.cos(2 * np.pi * 1.3 * t * (1 + t / 5))], -1)
    dist = 0.02 * bound * np.stack([np.sin(5.0 * t), np.sign(np.sin(2.0 * t))], -1)
    return tau, dist


def open_loop(plant, case, steps=STEPS, dq0=(0.0, 0.0)):
    tau, dist = torque_sequence(case.tau_bound, steps)
    plant.reset(case.q0, dq0)
    return np.array([plant.step(H, u, d) for u, d in zip(tau, dist, strict=True)])


def same_bits(a, b) -> bool:
    """Equal to the last bit (and the sign of zero), not just ==."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


# --------------------------------------------------------------------- the law

def test_the_scalar_law_equals_the_array_law_bit_for_bit():
    rng = np.random.default_rng(1)
    dq = np.concatenate([rng.normal(0.0, 0.02, (500, 2)), rng.normal(0.0, 5.0, (500, 2)),
                         [[0.0, -0.0], [1e-300, -1e-300], [COULOMB_VELOCITY, -1e3]]])
    b, cf = (0.02, 0.01), (0.01, 0.005)
    array = friction_torque(dq, b, cf)
    scalar = [[joint_friction(v[0], b[0], cf[0]), joint_friction(v[1], b[1], cf[1])]
              for v in dq.tolist()]
    assert same_bits(array, scalar)
    assert same_bits(FRICTION.torque(dq), array)
    # The law itself, and the C library's tanh (what model.c calls), not numpy's.
    expected = [[-bi * v - ci * math.tanh(v / 0.01) for v, bi, ci in zip(row, b, cf,
                                                                        strict=True)]
                for row in dq.tolist()]
    assert same_bits(array, expected)
    assert np.all(array * dq <= 0.0)     # it always opposes the motion


def test_the_coulomb_velocity_is_the_same_in_c_and_python():
    source = (PACKAGE / "src" / "model.c").read_text()
    value = re.search(r"#define\s+COULOMB_VELOCITY\s+(\S+)", source).group(1)
    assert float(value) == COULOMB_VELOCITY == 0.01
    assert "0.01 rad/s" in source
    # ... and in the model descriptions' words.
    for name in ("modelDescription.xml", "modelDescription3.xml"):
        assert "tanh(dq1 / 0.01 rad/s)" in (PACKAGE / name).read_text()


def test_friction_is_a_validated_frozen_value():
    assert Friction() == NO_FRICTION and NO_FRICTION.is_zero
    assert (FRICTION.b, FRICTION.cf) == ((0.02, 0.01), (0.01, 0.005))
    assert not FRICTION.is_zero and not Friction(cf2=1e-300).is_zero
    assert Friction.from_dict(FRICTION.as_dict()) == FRICTION
    assert Friction(b1=1).b1 == 1.0 and isinstance(Friction(b1=1).b1, float)
    with pytest.raises(AttributeError):
        FRICTION.b1 = 0.5
    with pytest.raises(ValueError, match="unknown b3"):
        Friction.from_dict({"b3": 0.1})
    assert require_friction(None, "f") is NO_FRICTION
    assert require_friction(FRICTION, "f") is FRICTION


@pytest.mark.parametrize("name", FRICTION_NAMES)
@pytest.mark.parametrize("bad", [-0.01, -math.inf, math.inf, math.nan, 10**400, "0.1", True])
def test_bad_coefficients_are_refused_naming_them(name, bad):
    # The same kind of error as a bad mass: a ValueError naming the field and the value.
    with pytest.raises(ValueError, match=rf"Friction\.{name} must be"):
        Friction(**{name: bad})


def test_a_friction_of_the_wrong_kind_is_a_type_error():
    case = paper_case("sim1_pp")
    for build in (lambda: NativePlant(case.system, case.params, 1e-3, (0.1, 0.1)),
                  lambda: make_plant(case.system, case.params, friction={"b1": 0.1}),
                  lambda: rk4_step(case.system, case.params, [*case.q0, 0, 0], [0, 0], H, H,
                                   friction=0.1)):
        with pytest.raises(TypeError, match="argument 'friction' must be a ptlum.plant.Friction"):
            build()


# ------------------------------------------------------- without friction: unchanged

def _frictionless_stepper():
    """plant/stepper.py of the last commit without friction, as a module of its own."""
    try:
        source = subprocess.run(["git", "-C", str(ROOT), "show",
                                 f"{FRICTIONLESS_COMMIT}:plant/stepper.py"],
                                capture_output=True, text=True, check=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        pytest.skip(f"no git history with commit {FRICTIONLESS_COMMIT} here")
    module = types.ModuleType("frictionless_stepper")
    exec(compile(source.replace("from .", "from ptlum.plant."), "frictionless_stepper",
                 "exec"), module.__dict__)
    return module


@pytest.mark.parametrize("name", ["sim1_pp", "sim1_pa", "sim2_pa"])
def test_no_friction_is_bit_for_bit_the_frictionless_plant(name, fmu_of):
    old = _frictionless_stepper()
    case = paper_case(name)
    reference = open_loop(old.NativePlant(case.system, case.params), case, 2000,
                          dq0=(0.3, -0.4))
    for friction in (None, NO_FRICTION, Friction(0, 0, 0, 0)):
        native = NativePlant(case.system, case.params, friction=friction)
        assert same_bits(open_loop(native, case, 2000, dq0=(0.3, -0.4)), reference)
    # The FMUs, with their friction parameters at 0, step as the frictionless stepper did.
    for version, path in fmu_of.items():
        with FMUPlantCS(case.system, case.params, fmu_path=path, fmi_version=version) as arm:
            assert same_bits(open_loop(arm, case, 2000, dq0=(0.3, -0.4)), reference)
    # The batch path too.
    x0 = np.array([[*case.q0, 1.5, -2.0], [*case.q0, -3.0, 4.0]])
    old_x, new_x = x0, x0
    for _ in range(200):
        old_x = old.rk4_step(case.system, case.params, old_x, [0.3, 0.2], H, H)
        new_x = rk4_step(case.system, case.params, new_x, [0.3, 0.2], H, H,
                         friction=NO_FRICTION)
    assert same_bits(new_x, old_x)


# --------------------------------------------------------- with friction: the twins

@pytest.mark.parametrize("name", ["sim1_pp", "sim1_pa", "sim2_pp", "sim3_pa"])
def test_cs_equals_native_bit_for_bit_with_friction(name, fmu_of):
    case = paper_case(name)
    native = open_loop(make_plant(case.system, case.params, "native", friction=FRICTION), case)
    for version, path in fmu_of.items():
        with make_plant(case.system, case.params, "fmu-cs", fmu_path=path,
                        fmi_version=version, friction=FRICTION) as arm:
            assert arm.friction == FRICTION
            assert same_bits(open_loop(arm, case), native), f"FMI {version}.0"
    # The friction is felt (on the passive joint too).
    frictionless = open_loop(NativePlant(case.system, case.params), case)
    assert np.abs(frictionless - native).max() > 1e-2
    passive_only = Friction(**{f"b{case.system.passive_joint}": 0.05})
    assert np.abs(open_loop(NativePlant(case.system, case.params, friction=passive_only),
                            case, 1000) - frictionless[:1000]).max() > 1e-4


def test_cs_equals_native_with_substeps_friction_and_a_reset(fmu_of):
    # 2.5 ms communication steps of 3 substeps, a fully actuated arm, and the friction
    # surviving reset() (it is written to the FMU anew, as the masses are).
    case = paper_case("sim2_pa")
    native = NativePlant(None, case.params, 1e-3, FRICTION)
    tau, dist = torque_sequence(case.tau_bound, 400, 2.5e-3)
    with FMUPlantCS(None, case.params, 1e-3, fmu_of[2], friction=FRICTION) as arm:
        for _ in range(2):
            states = []
            for plant in (native, arm):
                plant.reset(case.q0, (0.5, -1.0))
                states.append([plant.step(2.5e-3, u, d) for u, d in zip(tau, dist,
                                                                          strict=True)])
            assert same_bits(*states)


def test_batch_steps_equal_single_steps_with_friction():
    case = paper_case("sim1_pp")
    x = np.array([[*case.q0, 1.5, -2.0], [*case.q0, -0.003, 0.004]])   # one in the tanh's knee
    singles = list(x)
    for _ in range(500):
        x = rk4_step(case.system, case.params, x, [0.1, 0.0], H, H, friction=FRICTION)
        singles = [rk4_step(case.system, case.params, s, [0.1, 0.0], H, H, friction=FRICTION)
                   for s in singles]
    assert same_bits(x, singles)


def test_fmpy_start_values_set_the_friction(fmu_of):
    # Plain FMI, fmpy's own master: b1 .. cf2 as start values act like Friction(...).
    case = paper_case("sim1_pa")
    start = {**case.params.as_dict(), **FRICTION.as_dict(), "passive_joint": 1,
             "q1": 0.4, "q2": -1.2, "dq1": 0.3, "dq2": 0.8, "tau2": 0.9}
    result = simulate_fmu(str(fmu_of[2]), fmi_type="CoSimulation", start_values=start,
                          stop_time=1.0, step_size=H, output_interval=H)
    got = np.array([result[n] for n in ("q1", "q2", "dq1", "dq2")]).T
    arm = NativePlant(case.system, case.params, friction=FRICTION)
    arm.reset((0.4, -1.2), (0.3, 0.8))
    expected = [arm.state] + [arm.step(H, (0.0, 0.9)) for _ in range(len(got) - 1)]
    # To rounding only: fmpy's steps are differences of its time grid, not exactly 1 ms.
    assert np.abs(got - expected).max() <= 1e-12
    frictionless = simulate_fmu(str(fmu_of[2]), fmi_type="CoSimulation", step_size=H,
                                start_values={**start, **NO_FRICTION.as_dict()},
                                stop_time=1.0, output_interval=H)
    assert abs(frictionless["dq2"][-1] - result["dq2"][-1]) > 1e-3


@pytest.mark.parametrize("version, name", [(2, n) for n in case_names()]
                         + [(3, "sim1_pp"), (3, "sim1_pa")])
def test_me_within_1e4_of_native_with_friction(fmu_of, version, name):
    # CVODE (rtol 1e-12) against the native RK4 at 1 ms, 5 s of closed loop.
    case = paper_case(name)
    native = pd_closed_loop(NativePlant(case.system, case.params, friction=FRICTION), case,
                            STEPS)
    with make_plant(case.system, case.params, "fmu-me", fmu_path=fmu_of[version],
                    fmi_version=version, friction=FRICTION) as arm:
        me = pd_closed_loop(arm, case, STEPS)
    difference = np.abs(me - native).max()
    print(f"{name} FMI {version}.0: fmu-me vs native with friction, max {difference:.3g}")
    assert difference <= 1e-4


# ----------------------------------------------------------------- the physics

@pytest.mark.parametrize("name", ["sim1_pp", "sim1_pa"])
def test_friction_dissipates_the_energy_of_a_coasting_arm(name):
    # No torque, horizontal plane: dT/dt = dq . tau_f = -sum(b dq^2 + cf dq tanh(dq/v)) < 0.
    case = paper_case(name)
    energies = {}
    for label, friction in (("none", None), ("friction", FRICTION)):
        arm = NativePlant(case.system, case.params, friction=friction)
        arm.reset(case.q0, (1.5, -2.0))
        states = np.array([arm.state] + [arm.step(H, (0.0, 0.0)) for _ in range(3000)])
        energies[label] = dynamics.kinetic_energy(case.params, states[:, :2], states[:, 2:])
    with_friction, without = energies["friction"], energies["none"]
    assert np.all(np.diff(with_friction) < 0.0)           # strictly, every step
    assert with_friction[-1] < 0.9 * with_friction[0]
    # Without friction it is conserved to the integrator's accuracy (test_plant_stepper).
    assert np.abs(without / without[0] - 1.0).max() <= 1e-8


# ------------------------------------------------------------ the FMU's checks

def _instance(path, version):
    """A bare FMU instance of either version, with a logger that keeps the messages."""
    description = read_model_description(str(path))
    api = _binding(version)
    slave = api.slave_class(guid=description.guid, unzipDirectory=extract(str(path)),
                            modelIdentifier="PlanarTwoLink", instanceName="friction")
    messages, keep_alive = [], []
    api.instantiate(slave, messages, keep_alive)
    slave.keep_alive = keep_alive
    vr = {v.name: v.valueReference for v in description.modelVariables}
    set_real = slave.setReal if version == 2 else slave.setFloat64
    get_real = slave.getReal if version == 2 else slave.getFloat64
    return slave, vr, messages, set_real, get_real


def _initialize(slave, version) -> None:
    """Into initialisation mode, where variables can be read."""
    if version == 2:
        slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()


def _refused(call, messages) -> str:
    messages.clear()
    with pytest.raises(FMICallException):
        call()
    return " ".join(messages)


@pytest.mark.parametrize("version", [2, 3])
def test_the_fmu_refuses_bad_friction_naming_the_parameter(fmu_of, version):
    slave, vr, messages, set_real, get_real = _instance(fmu_of[version], version)
    function = "fmi2SetReal" if version == 2 else "fmi3SetFloat64"
    try:
        for name in FRICTION_NAMES:
            said = _refused(lambda n=name: set_real([vr[n]], [-0.5]), messages)
            assert f"{function}: parameter {name} must be >= 0, got -0.5" in said
            said = _refused(lambda n=name: set_real([vr[n]], [math.nan]), messages)
            assert f"{function}: {name} = nan is not finite" in said
        # A refused call changes nothing; 0 and positive values are taken.
        _initialize(slave, version)
        assert get_real([vr[n] for n in FRICTION_NAMES]) == [0.0] * 4
        set_real([vr[n] for n in FRICTION_NAMES], [0.0, 0.01, 0.02, 0.0])
        assert get_real([vr[n] for n in FRICTION_NAMES]) == [0.0, 0.01, 0.02, 0.0]
        # Fixed parameters: not after initialisation (as the masses).
        slave.exitInitializationMode()
        said = _refused(lambda: set_real([vr["cf1"]], [0.1]), messages)
        assert "cf1 can only be set before initialization ends" in said
    finally:
        slave.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_fmu_states_carry_the_friction_and_check_it(fmu_of, version):
    slave, vr, messages, set_real, get_real = _instance(fmu_of[version], version)
    get_state = slave.getFMUstate if version == 2 else slave.getFMUState
    serialize = slave.serializeFMUstate if version == 2 else slave.serializeFMUState
    deserialize = slave.deSerializeFMUstate if version == 2 else slave.deserializeFMUState
    set_state = slave.setFMUstate if version == 2 else slave.setFMUState
    try:
        set_real([vr[n] for n in FRICTION_NAMES], list(FRICTION.as_dict().values()))
        _initialize(slave, version)
        data = serialize(get_state())
        set_real([vr["b1"]], [0.5])
        set_state(deserialize(data))
        assert get_real([vr[n] for n in FRICTION_NAMES]) == list(FRICTION.as_dict().values())
        # A serialized state whose b1 is negative is refused, naming b1.
        values = np.frombuffer(data[8:], dtype=np.float64)
        index = int(np.flatnonzero(values == FRICTION.b1)[0])
        bad = bytearray(data)
        bad[8 + 8 * index: 16 + 8 * index] = struct.pack("d", -1.0)
        said = _refused(lambda: deserialize(bytes(bad)), messages)
        assert "the serialized state has an invalid b1" in said
    finally:
        slave.freeInstance()
