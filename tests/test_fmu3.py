"""The plant FMU in FMI 3.0: valid, the FMI 2.0 FMU's twin (Co-Simulation bit for bit,
Model Exchange within 1e-9), FMU states, the same error contract, rebuilt by fmpy."""

import json
import re
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from ptlum import fmu
from ptlum.errors import SimulationError, UsageError
from ptlum.experiments.cosim import CoSimulation
from ptlum.experiments.paper import case_names, paper_case
from ptlum.experiments.planning import plan_experiment
from ptlum.fmu import FMUPlantCS, FMUPlantME, build_fmu, make_plant
from ptlum.fmu.build import SOURCE_FILES_FMI3, FMUBuildError, fmu_is_current
from ptlum.smc import controller_system, reference_from_plan

PACKAGE = Path(fmu.__file__).parent
FMI3_HEADERS = Path(sys.modules["fmpy"].__file__).parent / "c-code"
BINARY = "binaries/x86_64-linux/PlanarTwoLink.so"
H = 1e-3
FMI3_ERROR = 3


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory):
    # The FMI 2.0 FMU at the path every FMU test module uses: built once per session.
    return build_fmu(tmp_path_factory.getbasetemp() / "fmu" / "PlanarTwoLink.fmu")


@pytest.fixture(scope="session")
def fmu3_path(tmp_path_factory):
    return build_fmu(tmp_path_factory.getbasetemp() / "fmu3" / "PlanarTwoLink-fmi3.fmu",
                     fmi_version=3)


@pytest.fixture
def source_tree(tmp_path):
    """A private copy of the FMU sources, free to edit."""
    root = tmp_path / "fmu-src"
    shutil.copytree(PACKAGE / "src", root / "src")
    for name in ("modelDescription.xml", "modelDescription3.xml"):
        shutil.copy(PACKAGE / name, root)
    return root


# ---------------------------------------------------------------- the FMU file

def test_validate_fmu_reports_no_problem(fmu3_path):
    assert validate_fmu(str(fmu3_path)) == []
    assert read_model_description(str(fmu3_path)).fmiVersion == "3.0"


def test_archive_holds_binary_description_sources_and_build_description(fmu3_path):
    with zipfile.ZipFile(fmu3_path) as archive:
        names = set(archive.namelist())
        build = archive.read("sources/buildDescription.xml").decode()
    assert {"modelDescription.xml", BINARY, "sources/buildDescription.xml"} <= names
    assert {f"sources/{name}" for name in SOURCE_FILES_FMI3} <= names
    assert "sources/fmi2.c" not in names  # one layer per FMU
    # fmpy compile builds exactly the C files of the binary, as C99.
    listed = re.findall(r'<SourceFile name="([^"]+)"/>', build)
    assert listed == [n for n in SOURCE_FILES_FMI3 if n.endswith(".c")]
    assert 'language="C99"' in build


def test_all_fmi3_functions_exported_and_nothing_else(fmu3_path, tmp_path):
    import ctypes

    header = (FMI3_HEADERS / "fmi3Functions.h").read_text()
    functions = re.findall(r"#define (fmi3\w+) +fmi3FullName\(", header)
    assert len(functions) > 70
    with zipfile.ZipFile(fmu3_path) as archive:
        library = Path(archive.extract(BINARY, tmp_path))
    dll = ctypes.CDLL(str(library))
    assert [name for name in functions if not hasattr(dll, name)] == []
    for internal in ("model_rk4", "fmu_do_step", "fmu_log", "fmi2DoStep"):
        assert not hasattr(dll, internal)


def test_same_variables_units_and_start_values_as_fmi2(fmu_path, fmu3_path):
    two = read_model_description(str(fmu_path))
    three = read_model_description(str(fmu3_path))

    def table(description):
        return {v.name: (v.valueReference, v.causality, v.variability, v.unit, v.start,
                         v.min, v.max) for v in description.modelVariables}

    variables = table(three)
    time = variables.pop("time")
    assert time[:3] == (0, "independent", "continuous")  # FMI 3.0's time, VR 0
    assert variables == table(two)
    assert {v.name: v.type for v in three.modelVariables}["passive_joint"] == "Int32"
    assert [u.name for u in three.unitDefinitions] == [u.name for u in two.unitDefinitions]
    assert three.numberOfContinuousStates == two.numberOfContinuousStates == 4
    for kind in ("coSimulation", "modelExchange"):
        assert getattr(three, kind).canGetAndSetFMUstate  # fmpy spells it so for both
        assert getattr(three, kind).canSerializeFMUstate


def test_instantiation_token_agrees_with_config_header_and_build_checks_it(source_tree,
                                                                           tmp_path):
    header = (PACKAGE / "src" / "config.h").read_text()
    token = re.search(r'MODEL_INSTANTIATION_TOKEN\s+"([^"]+)"', header).group(1)
    xml = (PACKAGE / "modelDescription3.xml").read_text()
    assert f'instantiationToken="{token}"' in xml
    assert token != re.search(r'MODEL_GUID\s+"([^"]+)"', header).group(1)
    edited = source_tree / "src" / "config.h"
    edited.write_text(edited.read_text().replace(token, "{00000000-bad}"))
    with pytest.raises(FMUBuildError, match="instantiation token of modelDescription3.xml"):
        build_fmu(tmp_path / "x.fmu", source_dir=source_tree, fmi_version=3)


def test_rebuild_follows_the_fmi3_sources_only(source_tree, tmp_path):
    out = build_fmu(tmp_path / "PlanarTwoLink-fmi3.fmu", source_dir=source_tree, fmi_version=3)
    assert fmu_is_current(out, source_dir=source_tree, fmi_version=3)
    assert not fmu_is_current(out, source_dir=source_tree)  # not an FMI 2.0 FMU
    fmi2 = source_tree / "src" / "fmi2.c"
    fmi2.write_text(fmi2.read_text() + "/* edited */\n")  # not part of the FMI 3.0 FMU
    assert fmu_is_current(out, source_dir=source_tree, fmi_version=3)
    shared = source_tree / "src" / "fmu_common.c"
    shared.write_text(shared.read_text() + "/* edited */\n")
    assert not fmu_is_current(out, source_dir=source_tree, fmi_version=3)


def test_default_paths_and_environment(monkeypatch, tmp_path, fmu3_path):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("PTLUM_FMU3", raising=False)
    assert fmu.default_fmu_path(3) == tmp_path / "build" / "PlanarTwoLink-fmi3.fmu"
    assert fmu.default_fmu_path().name == "PlanarTwoLink.fmu"  # FMI 2.0 stays the default
    monkeypatch.setenv("PTLUM_FMU3", str(fmu3_path))
    assert fmu.ensure_fmu(fmi_version=3) == fmu3_path


@pytest.mark.parametrize("bad", [1, 4, "3", 3.5, True, None])
def test_unknown_fmi_version_is_refused_naming_it(bad, fmu3_path):
    case = paper_case("sim1_pp")
    for call in (lambda: build_fmu(fmi_version=bad),
                 lambda: FMUPlantCS(case.system, case.params, fmi_version=bad),
                 lambda: FMUPlantME(case.system, case.params, fmi_version=bad),
                 lambda: make_plant(case.system, case.params, "native", fmi_version=bad)):
        with pytest.raises(ValueError, match=re.escape(repr(bad))) as caught:
            call()
        assert isinstance(caught.value, UsageError)  # the CLI exits 2 with the one line


def test_an_fmu_of_the_other_version_is_refused(fmu_path, fmu3_path):
    case = paper_case("sim1_pp")
    with pytest.raises(UsageError, match=r"is an FMI 2\.0 FMU.*fmi_version=2"):
        FMUPlantCS(case.system, case.params, fmu_path=fmu_path, fmi_version=3)
    with pytest.raises(UsageError, match=r"is an FMI 3\.0 FMU.*fmi_version=3"):
        FMUPlantME(case.system, case.params, fmu_path=fmu3_path)


# --------------------------------------------------- FMI 3.0 against FMI 2.0

def closed_loop(config, plan, plant):
    """The co-simulation of `ptlum run` (experiments.run.simulate) on a given plant."""
    controller = controller_system(config.system, config.params, config.gains)
    loop = CoSimulation(plant, controller, reference_from_plan(plan), config.q0,
                        step=config.simulation.step, duration=config.simulation.duration)
    loop.advance(len(loop.time))
    return loop.result()


@pytest.mark.parametrize("name", list(case_names()))
def test_cs_fmi3_equals_fmi2_bit_for_bit_on_every_paper_case(fmu_path, fmu3_path, name):
    # The paper's plan tracked by the sliding-mode controller for 5 s: the torques
    # depend on every state, so one differing bit anywhere would spread.
    config = paper_case(name).config
    plan = plan_experiment(config)
    results = {}
    for version, path in ((2, fmu_path), (3, fmu3_path)):
        with FMUPlantCS(config.system, config.params, config.max_step, path,
                        fmi_version=version) as arm:
            results[version] = closed_loop(config, plan, arm)
    two, three = results[2], results[3]
    assert config.simulation.duration == 5.0 and two.time[-1] == pytest.approx(5.0)
    assert np.array_equal(three.state, two.state)
    assert np.array_equal(three.tau, two.tau)
    assert np.ptp(two.state[:, 1]) > 0.1  # a real manoeuvre, not rest


def torque_sequence(bound, steps, h):
    t = np.arange(steps) * h
    tau = 0.3 * bound * np.stack([np.sin(2 * np.pi * 0.7 * t) + (t > 2.0),
                                  np.cos(2 * np.pi * 1.3 * t * (1 + t / 5))], -1)
    dist = 0.02 * bound * np.stack([np.sin(5.0 * t), np.sign(np.sin(2.0 * t))], -1)
    return tau, dist


def run(plant, q0, tau, dist, h, dq0=(0.0, 0.0)):
    plant.reset(q0, dq0)
    return np.array([plant.step(h, u, d) for u, d in zip(tau, dist, strict=True)])


@pytest.mark.parametrize("h, max_step, system", [(3e-3, 1e-3, "acrobot"),
                                                 (2.5e-3, 1e-3, None),
                                                 (7e-4, 1e-3, "pendubot")])
def test_cs_substeps_and_disturbances_equal_fmi2(fmu_path, fmu3_path, h, max_step, system):
    case = paper_case("sim2_pa")
    tau, dist = torque_sequence(case.tau_bound, 400, h)
    states = []
    for version, path in ((2, fmu_path), (3, fmu3_path)):
        with FMUPlantCS(system, case.params, max_step, path, fmi_version=version) as arm:
            states.append(run(arm, case.q0, tau, dist, h, dq0=(0.3, -0.2)))
    assert np.array_equal(states[0], states[1])


@pytest.mark.parametrize("name", ["sim1_pp", "sim2_pa"])
def test_me_fmi3_within_1e9_of_fmi2(fmu_path, fmu3_path, name):
    # The same CVODE (fmpy's, BDF, rtol 1e-12, max step 1 ms, restarted where the
    # inputs jump) on the same derivative arithmetic: the two may differ only by
    # what the solver does with equal numbers, bounded here by 1e-9 over 5 s.
    case = paper_case(name)
    tau, dist = torque_sequence(case.tau_bound, 1000, 5e-3)
    states = []
    for version, path in ((2, fmu_path), (3, fmu3_path)):
        with FMUPlantME(case.system, case.params, fmu_path=path, fmi_version=version) as arm:
            states.append(run(arm, case.q0, tau, dist, 5e-3))
            assert arm.time == pytest.approx(5.0)
    assert np.max(np.abs(states[0] - states[1])) <= 1e-9
    assert np.ptp(states[0][:, 1]) > 0.5


def test_fmpy_runs_fmi3_cs_and_me_like_fmi2(fmu_path, fmu3_path):
    # fmpy's own masters, no ptlum adapter: start values by name, the default experiment.
    start = {"tau1": 0.5, "tau2_dist": -0.1, "m2": 0.7, "passive_joint": 1, "dq1": 0.2}
    for kind, tolerance in (("CoSimulation", 0.0), ("ModelExchange", 1e-9)):
        two = simulate_fmu(str(fmu_path), fmi_type=kind, start_values=start, stop_time=1.0)
        three = simulate_fmu(str(fmu3_path), fmi_type=kind, start_values=start, stop_time=1.0)
        for name in ("q1", "q2", "dq1", "dq2"):
            assert np.max(np.abs(three[name] - two[name])) <= tolerance, (kind, name)
        assert three["time"][-1] == pytest.approx(1.0)


def test_make_plant_and_the_adapters_with_fmi3(fmu3_path):
    case = paper_case("sim3_pp")
    for name in ("fmu-cs", "fmu-me"):
        with make_plant(case.system, case.params, name, fmu_path=fmu3_path,
                        fmi_version=3) as arm:
            assert (arm.implementation, arm.fmi_version) == (name, 3)
            arm.reset(case.q0, (0.1, 0.2), t0=4.0)
            assert np.array_equal(arm.state, [*case.q0, 0.1, 0.2])
            arm.step(H, [0.5, 0.0])
            assert arm.time == pytest.approx(4.0 + H)
            assert "fmi_version=3" in repr(arm)
    arm = FMUPlantCS(case.system, case.params, fmu_path=fmu3_path, fmi_version=3)
    arm.close()
    with pytest.raises(SimulationError, match="closed"):
        arm.step(H, [0.0, 0.0])


# ------------------------------------------------------------------ FMU state

def test_fmu_state_get_set_and_serialise_round_trip(fmu3_path, tmp_path):
    from fmpy import extract
    from fmpy.fmi3 import FMU3Slave

    description = read_model_description(str(fmu3_path))
    vr = {v.name: v.valueReference for v in description.modelVariables}
    unzipped = extract(str(fmu3_path), unzipdir=tmp_path / "unzipped")

    def slave(name):
        instance = FMU3Slave(guid=description.guid, unzipDirectory=unzipped,
                             modelIdentifier="PlanarTwoLink", instanceName=name)
        instance.instantiate()
        instance.enterInitializationMode(startTime=0.0)
        instance.setFloat64([vr["dq2"]], [1.5])
        instance.exitInitializationMode()
        return instance

    def advance(instance, t, steps):
        for k in range(steps):
            instance.setFloat64([vr["tau1"]], [np.sin(t + k * H)])
            instance.doStep(t + k * H, H)
        return instance.getFloat64([vr[n] for n in ("time", "q1", "q2", "dq1", "dq2")])

    first_instance = slave("state")
    advance(first_instance, 0.0, 300)
    saved = first_instance.getFMUState()
    first = advance(first_instance, 0.3, 500)
    assert first[0] == pytest.approx(0.8)  # time, value reference 0
    first_instance.setFMUState(saved)
    assert advance(first_instance, 0.3, 500) == first  # bit for bit

    data = first_instance.serializeFMUState(saved)
    assert isinstance(data, bytes) and len(data) > 100
    restored = first_instance.deserializeFMUState(data)
    assert first_instance.serializeFMUState(restored) == data
    first_instance.setFMUState(restored)
    assert advance(first_instance, 0.3, 500) == first

    # A second instance restores a state serialised by the first: rollouts in parallel.
    second = slave("other")
    state = second.deserializeFMUState(data)
    second.setFMUState(state)
    assert advance(second, 0.3, 500) == first
    for instance, states in ((second, [state]), (first_instance, [restored, saved])):
        for s in states:
            instance.freeFMUState(s)
        instance.terminate()
        instance.freeInstance()


# --------------------------------------------------------------- error contract

CHILD = textwrap.dedent(r'''
    import ctypes, json, math, sys
    from ctypes import byref, c_bool, c_double, c_int, c_size_t, c_uint, c_void_p
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import FMU3Model, FMU3Slave

    path = sys.argv[1]
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(path)
    messages = []

    def log(env, status, category, message):
        messages.append(message.decode())

    def new(cls, token=md.guid, **options):
        fmu = cls(guid=token, unzipDirectory=unzipped, modelIdentifier="PlanarTwoLink",
                  instanceName=cls.__name__)
        fmu.instantiate(logMessage=log, **options)
        return fmu

    def raw(fmu, name, *args):
        function = fmu.dll[name]
        function.restype = c_int
        return function(c_void_p(fmu.component), *args)

    def attempt(call):
        messages.clear()
        try:
            returned = call()
            status = returned if isinstance(returned, int) else 0
        except FMICallException as exc:
            status = exc.status
        except Exception:          # fmpy: "Failed to instantiate FMU"
            status = 3
        return {"status": status, "messages": list(messages)}

    results = {}
    cs = new(FMU3Slave)
    results["negative mass"] = attempt(lambda: cs.setFloat64([vr["m1"]], [-1.0]))
    results["nan inertia"] = attempt(lambda: cs.setFloat64([vr["J2"]], [math.nan]))
    results["passive_joint 3"] = attempt(lambda: cs.setInt32([vr["passive_joint"]], [3]))
    results["unknown value reference"] = attempt(lambda: cs.setFloat64([999], [1.0]))
    results["time is not settable"] = attempt(lambda: cs.setFloat64([0], [1.0]))
    results["nValues differs"] = attempt(lambda: raw(
        cs, "fmi3SetFloat64", (c_uint * 1)(vr["tau1"]), c_size_t(1), (c_double * 2)(),
        c_size_t(2)))
    results["doStep before initialization"] = attempt(lambda: cs.doStep(0.0, 1e-3))
    results["getFloat64 before initialization"] = attempt(lambda: cs.getFloat64([vr["q1"]]))
    results["no Float32 variables"] = attempt(lambda: cs.setFloat32([vr["q1"]], [1.0]))
    cs.enterInitializationMode(startTime=0.0)
    cs.exitInitializationMode()
    results["nan torque"] = attempt(lambda: cs.setFloat64([vr["tau1"]], [math.nan]))
    results["parameter after initialization"] = attempt(
        lambda: cs.setFloat64([vr["m1"]], [1.0]))
    results["enter initialization twice"] = attempt(lambda: cs.enterInitializationMode())
    results["negative step"] = attempt(lambda: cs.doStep(0.0, -1e-3))
    results["wrong communication point"] = attempt(lambda: cs.doStep(5.0, 1e-3))
    results["Model Exchange call on Co-Simulation"] = attempt(
        lambda: raw(cs, "fmi3SetTime", c_double(1.0)))
    results["directional derivative"] = attempt(
        lambda: cs.getDirectionalDerivative([vr["q1"]], [vr["tau1"]], [1.0]))
    results["clocks"] = attempt(lambda: raw(cs, "fmi3GetShiftDecimal", None, c_size_t(0), None))
    results["deserialise garbage"] = attempt(lambda: cs.deserializeFMUState(b"\0" * 152))
    results["foreign FMU state"] = attempt(
        lambda: raw(cs, "fmi3SetFMUState", c_void_p(ctypes.addressof(c_double(1.0)))))
    messages.clear()
    cs.setFloat64([vr["tau1"]], [0.5])
    cs.doStep(0.0, 1e-3)
    results["usable after refusals"] = {"status": 0, "messages": list(messages)}
    results["diverging step"] = attempt(
        lambda: (cs.setFloat64([vr["tau1"]], [1e308]), cs.doStep(1e-3, 1.0)))
    results["doStep in error state"] = attempt(lambda: cs.doStep(1e-3, 1e-3))
    results["reset recovers"] = attempt(lambda: (
        cs.reset(), cs.enterInitializationMode(startTime=0.0), cs.exitInitializationMode(),
        cs.doStep(0.0, 1e-3)))
    cs.terminate()
    cs.freeInstance()

    me = new(FMU3Model)
    results["Co-Simulation call on Model Exchange"] = attempt(lambda: raw(
        me, "fmi3DoStep", c_double(0.0), c_double(1e-3), c_bool(True), byref(c_bool()),
        byref(c_bool()), byref(c_bool()), byref(c_double())))
    me.enterInitializationMode(startTime=0.0)
    me.exitInitializationMode()
    me.updateDiscreteStates()
    me.enterContinuousTimeMode()
    results["nan continuous state"] = attempt(
        lambda: me.setContinuousStates((c_double * 4)(0, math.nan, 0, 0), 4))
    results["3 derivatives of 4"] = attempt(
        lambda: me.getContinuousStateDerivatives((c_double * 3)(), 3))
    me.terminate()
    me.freeInstance()

    results["wrong instantiation token"] = attempt(lambda: new(FMU3Slave, token="{0000}"))
    results["event mode in Co-Simulation"] = attempt(lambda: new(FMU3Slave, eventModeUsed=True))

    from ptlum.errors import SimulationError
    from ptlum.fmu import FMUPlantCS, FMUPlantME
    from ptlum.experiments.paper import paper_case

    case = paper_case("sim1_pp")

    def adapter(call):
        try:
            call()
        except SimulationError as exc:
            return {"status": 3, "messages": [str(exc)]}
        return {"status": 0, "messages": []}

    bad = case.params.__class__(**case.params.as_dict())
    object.__setattr__(bad, "m1", -1.0)   # PlantParams refuses it; the FMU must too
    for cls in (FMUPlantCS, FMUPlantME):
        results[f"{cls.__name__} negative mass"] = adapter(
            lambda: cls(case.system, bad, fmu_path=path, fmi_version=3))
        with cls(case.system, case.params, fmu_path=path, fmi_version=3) as arm:
            results[f"{cls.__name__} nan torque"] = adapter(
                lambda: arm.step(1e-3, [math.nan, 0.0]))
            results[f"{cls.__name__} steps on"] = adapter(lambda: arm.step(1e-3, [0.1, 0.0]))
    with FMUPlantCS(case.system, case.params, fmu_path=path, fmi_version=3) as arm:
        results["FMUPlantCS diverging step"] = adapter(lambda: arm.step(1.0, [1e308, 0.0]))
    print(json.dumps(results))
''')


@pytest.fixture(scope="module")
def child_results(fmu3_path):
    # In a child process, so that a crash in the C code fails the tests, not the run.
    done = subprocess.run([sys.executable, "-c", CHILD, str(fmu3_path)], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, f"child exited {done.returncode}:\n{done.stderr[-3000:]}"
    return json.loads(done.stdout.strip().splitlines()[-1])


REFUSED = {
    # case: words the logged message must contain (the FMI 2.0 messages, fmi3 names)
    "negative mass": "fmi3SetFloat64: parameter m1 must be > 0, got -1",
    "nan inertia": "J2 = nan is not finite",
    "passive_joint 3": "fmi3SetInt32: passive_joint must be 0",
    "unknown value reference": "value reference 999",
    "time is not settable": "value reference 0 is not a settable Real variable",
    "nValues differs": "fmi3SetFloat64: 2 values for 1 scalar variables",
    "doStep before initialization": "fmi3DoStep is not allowed in state Instantiated",
    "getFloat64 before initialization": "fmi3GetFloat64 is not allowed in state Instantiated",
    "no Float32 variables": "the model has no Float32 variables",
    "nan torque": "fmi3SetFloat64: tau1 = nan is not finite",
    "parameter after initialization": "m1 can only be set before initialization ends "
                                      "(state StepMode)",
    "enter initialization twice": "fmi3EnterInitializationMode is not allowed in state StepMode",
    "negative step": "must be finite and > 0",
    "wrong communication point": "communication point 5",
    "Model Exchange call on Co-Simulation": "fmi3SetTime is a Model Exchange function",
    "directional derivative": "not supported",
    "clocks": "the model has no clocks",
    "deserialise garbage": "not a state of this model",
    "foreign FMU state": "not an FMU state of this model",
    "diverging step": "diverged",
    "doStep in error state": "not allowed in state Error",
    "Co-Simulation call on Model Exchange": "fmi3DoStep is a Co-Simulation function",
    "nan continuous state": "is not finite",
    "3 derivatives of 4": "3 values, the model has 4",
    "wrong instantiation token": "does not match",
    "event mode in Co-Simulation": "eventModeUsed needs hasEventMode",
    "FMUPlantCS negative mass": "fmi3SetFloat64(parameters) failed (Error): [Error] "
                                "fmi3SetFloat64: parameter m1 must be > 0",
    "FMUPlantME negative mass": "fmi3SetFloat64(parameters) failed (Error)",
    "FMUPlantCS nan torque": "fmu-cs plant: fmi3SetFloat64(inputs) failed (Error): [Error]",
    "FMUPlantME nan torque": "fmu-me plant: fmi3SetFloat64(inputs) failed",
    "FMUPlantCS diverging step": "fmi3DoStep failed (Error): [Error] fmi3DoStep: the state "
                                 "diverged",
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_bad_input_gives_fmi3_error_with_a_message(child_results, case):
    result = child_results[case]
    assert result["status"] == FMI3_ERROR
    assert any(REFUSED[case] in message for message in result["messages"]), result["messages"]


@pytest.mark.parametrize("case", ["usable after refusals", "reset recovers",
                                  "FMUPlantCS steps on", "FMUPlantME steps on"])
def test_refused_calls_leave_the_instance_usable(child_results, case):
    assert child_results[case] == {"status": 0, "messages": []}


# ------------------------------------------------------------------ fmpy compile

@pytest.mark.skipif(shutil.which("cmake") is None, reason="fmpy compile needs CMake")
def test_fmpy_compile_rebuilds_from_sources(fmu3_path, tmp_path):
    # What an importer on another platform does: rebuild the binary from sources/
    # (fmpy reads the files to compile from sources/buildDescription.xml in FMI 3.0).
    from fmpy import extract
    from fmpy.build import build_platform_binary

    unzipped = Path(extract(str(fmu3_path), unzipdir=tmp_path / "unzipped"))
    (unzipped / BINARY).unlink()
    (tmp_path / "cmake").mkdir()
    build_platform_binary(unzipdir=unzipped, build_dir=tmp_path / "cmake")
    assert (unzipped / BINARY).is_file()
    rebuilt = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as archive:
        for path in unzipped.rglob("*"):
            archive.write(path, path.relative_to(unzipped).as_posix())
    assert validate_fmu(str(rebuilt)) == []
    kwargs = dict(fmi_type="CoSimulation", stop_time=0.5, output_interval=1e-3,
                  start_values={"tau1": 0.5, "tau2": -0.2})
    result = simulate_fmu(str(rebuilt), **kwargs)
    original = simulate_fmu(str(fmu3_path), **kwargs)
    # Another compiler's flags (CMake's Release) may reorder floating-point work.
    assert np.max(np.abs(result["q2"] - original["q2"])) <= 1e-12
    assert abs(original["q2"][-1] - original["q2"][0]) > 1e-3
