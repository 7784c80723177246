"""Bad input never crashes the host: each case returns fmi2Error with a logged message.

Every call runs in a child process, so that a crash (a segfault in the C code)
fails these tests instead of taking the test run down.
"""

import json
import subprocess
import sys
import textwrap

import pytest

from ptlum.fmu import build_fmu

FMI2_ERROR = 3

CHILD = textwrap.dedent(r'''
    import ctypes, json, math, sys
    from ctypes import c_double, c_int, c_void_p
    import fmpy
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import (FMU2Model, FMU2Slave, fmi2CallbackAllocateMemoryTYPE,
                           fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE, fmi2EventInfo)

    path = sys.argv[1]
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(path)
    messages = []

    def log(env, name, status, category, message):
        messages.append(message.decode().replace("%%", "%"))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(log)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)

    def new(cls, guid=md.guid):
        fmu = cls(guid=guid, unzipDirectory=unzipped, modelIdentifier="PlanarTwoLink",
                  instanceName=cls.__name__)
        fmu.instantiate(callbacks=callbacks)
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
        return {"status": status, "messages": list(messages)}

    results = {}
    cs = new(FMU2Slave)
    results["negative mass"] = attempt(lambda: cs.setReal([vr["m1"]], [-1.0]))
    results["zero length"] = attempt(lambda: cs.setReal([vr["L2"]], [0.0]))
    results["nan inertia"] = attempt(lambda: cs.setReal([vr["J2"]], [math.nan]))
    results["inf max_step"] = attempt(lambda: cs.setReal([vr["max_step"]], [math.inf]))
    results["passive_joint 3"] = attempt(lambda: cs.setInteger([vr["passive_joint"]], [3]))
    results["unknown value reference"] = attempt(lambda: cs.setReal([999], [1.0]))
    results["getReal before initialization"] = attempt(lambda: cs.getReal([vr["q1"]]))
    results["doStep before initialization"] = attempt(lambda: cs.doStep(0.0, 1e-3))
    results["exit without enter"] = attempt(lambda: cs.exitInitializationMode())
    cs.setupExperiment(startTime=0.0)
    cs.enterInitializationMode()
    cs.exitInitializationMode()
    results["nan torque"] = attempt(lambda: cs.setReal([vr["tau1"]], [math.nan]))
    results["inf disturbance"] = attempt(lambda: cs.setReal([vr["tau2_dist"]], [math.inf]))
    results["parameter after initialization"] = attempt(lambda: cs.setReal([vr["m1"]], [1.0]))
    results["state after initialization"] = attempt(lambda: cs.setReal([vr["q1"]], [1.0]))
    results["enter initialization twice"] = attempt(lambda: cs.enterInitializationMode())
    results["setupExperiment after initialization"] = attempt(
        lambda: cs.setupExperiment(startTime=0.0))
    results["negative step"] = attempt(lambda: cs.doStep(0.0, -1e-3))
    results["nan step"] = attempt(lambda: cs.doStep(0.0, math.nan))
    results["wrong communication point"] = attempt(lambda: cs.doStep(5.0, 1e-3))
    results["step of 1e12 substeps"] = attempt(lambda: cs.doStep(0.0, 1e9))
    results["Model Exchange call on Co-Simulation"] = attempt(
        lambda: raw(cs, "fmi2SetTime", c_double(1.0)))
    results["directional derivative"] = attempt(
        lambda: cs.getDirectionalDerivative([vr["q1"]], [vr["tau1"]], [1.0]))
    results["input derivatives"] = attempt(
        lambda: cs.setRealInputDerivatives([vr["tau1"]], [1], [1.0]))
    results["cancelStep"] = attempt(lambda: cs.cancelStep())
    results["deserialise garbage"] = attempt(lambda: cs.deSerializeFMUstate(b"\0" * 152))
    results["deserialise 3 bytes"] = attempt(lambda: cs.deSerializeFMUstate(b"abc"))
    results["foreign FMU state"] = attempt(
        lambda: raw(cs, "fmi2SetFMUstate", c_void_p(ctypes.addressof(c_double(1.0)))))

    # Refused calls change nothing: the instance steps on, from where it was.
    messages.clear()
    cs.setReal([vr["tau1"]], [0.5])
    cs.doStep(0.0, 1e-3)
    results["usable after refusals"] = {"status": 0, "messages": list(messages),
                                        "q1": cs.getReal([vr["q1"]])[0]}
    # A diverging step leaves the error state; reset recovers.
    results["diverging step"] = attempt(
        lambda: (cs.setReal([vr["tau1"]], [1e308]), cs.doStep(1e-3, 1.0)))
    results["doStep in error state"] = attempt(lambda: cs.doStep(1e-3, 1e-3))
    results["reset recovers"] = attempt(lambda: (
        cs.reset(), cs.setupExperiment(startTime=0.0), cs.enterInitializationMode(),
        cs.exitInitializationMode(), cs.doStep(0.0, 1e-3)))
    cs.terminate()
    cs.freeInstance()

    me = new(FMU2Model)
    results["continuous-time mode before initialization"] = attempt(
        lambda: me.enterContinuousTimeMode())
    results["Co-Simulation call on Model Exchange"] = attempt(
        lambda: raw(me, "fmi2DoStep", c_double(0.0), c_double(1e-3), c_int(1)))
    me.setupExperiment(startTime=0.0)
    me.enterInitializationMode()
    me.exitInitializationMode()
    me.newDiscreteStates()
    me.enterContinuousTimeMode()
    results["nan continuous state"] = attempt(
        lambda: me.fmi2SetContinuousStates(me.component, (c_double * 4)(0, math.nan, 0, 0), 4))
    results["3 derivatives of 4"] = attempt(
        lambda: me.fmi2GetDerivatives(me.component, (c_double * 3)(), 3))
    results["nan time"] = attempt(lambda: me.setTime(math.nan))
    me.terminate()
    me.freeInstance()

    wrong = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=unzipped,
                      modelIdentifier="PlanarTwoLink")
    messages.clear()
    try:
        wrong.instantiate(callbacks=callbacks)
        results["wrong GUID"] = {"status": 0, "messages": list(messages)}
    except Exception:
        results["wrong GUID"] = {"status": 3, "messages": list(messages)}
    wrong.freeLibrary()

    # The ptlum adapters turn the same refusals into SimulationError with the FMU's words.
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

    for cls in (FMUPlantCS, FMUPlantME):
        with cls(case.system, case.params, fmu_path=path) as arm:
            arm.reset(case.q0)
            results[f"{cls.__name__} nan torque"] = adapter(
                lambda: arm.step(1e-3, [math.nan, 0.0]))
            results[f"{cls.__name__} steps on"] = adapter(lambda: arm.step(1e-3, [0.1, 0.0]))
    with FMUPlantCS(case.system, case.params, fmu_path=path) as arm:
        results["FMUPlantCS diverging step"] = adapter(lambda: arm.step(1.0, [1e308, 0.0]))
        results["FMUPlantCS reset after divergence"] = adapter(
            lambda: (arm.reset(case.q0), arm.step(1e-3, [0.1, 0.0])))
    bad = case.params.__class__(**case.params.as_dict())
    object.__setattr__(bad, "m1", -0.2)   # PlantParams refuses it; the FMU must too
    results["FMUPlantCS negative mass"] = adapter(
        lambda: FMUPlantCS(case.system, bad, fmu_path=path))
    print(json.dumps(results))
''')


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory):
    # Every FMU test module asks for the same path: the first builds, the rest find it current.
    return build_fmu(tmp_path_factory.getbasetemp() / "fmu" / "PlanarTwoLink.fmu")


@pytest.fixture(scope="module")
def child_results(fmu_path):
    done = subprocess.run([sys.executable, "-c", CHILD, str(fmu_path)], capture_output=True,
                          text=True, timeout=120)
    # A negative return code is a signal: the FMU crashed the host process.
    assert done.returncode == 0, f"child exited {done.returncode}:\n{done.stderr[-3000:]}"
    return json.loads(done.stdout.strip().splitlines()[-1])


REFUSED = {
    # case: words the logged message must contain
    "negative mass": "m1 must be > 0",
    "zero length": "L2 must be > 0",
    "nan inertia": "J2 = nan is not finite",
    "inf max_step": "max_step = inf is not finite",
    "passive_joint 3": "passive_joint must be 0",
    "unknown value reference": "value reference 999",
    "getReal before initialization": "fmi2GetReal is not allowed in state Instantiated",
    "doStep before initialization": "fmi2DoStep is not allowed in state Instantiated",
    "exit without enter": "fmi2ExitInitializationMode is not allowed",
    "nan torque": "tau1 = nan is not finite",
    "inf disturbance": "tau2_dist = inf is not finite",
    "parameter after initialization": "m1 can only be set before initialization ends",
    "state after initialization": "q1 can only be set before initialization ends",
    "enter initialization twice":
        "fmi2EnterInitializationMode is not allowed in state StepComplete",
    "setupExperiment after initialization": "fmi2SetupExperiment is not allowed",
    "negative step": "must be finite and > 0",
    "nan step": "must be finite and > 0",
    "wrong communication point": "communication point 5",
    "step of 1e12 substeps": "RK4 substeps",
    "Model Exchange call on Co-Simulation": "fmi2SetTime is a Model Exchange function",
    "directional derivative": "not supported",
    "input derivatives": "not supported",
    "cancelStep": "not supported",
    "deserialise garbage": "not a state of this model",
    "deserialise 3 bytes": "3 bytes",
    "foreign FMU state": "not an FMU state of this model",
    "diverging step": "diverged",
    "doStep in error state": "not allowed in state Error",
    "continuous-time mode before initialization": "not allowed in state Instantiated",
    "Co-Simulation call on Model Exchange": "fmi2DoStep is a Co-Simulation function",
    "nan continuous state": "is not finite",
    "3 derivatives of 4": "3 values, the model has 4",
    "nan time": "not finite",
    "wrong GUID": "does not match",
    "FMUPlantCS nan torque": "tau1 = nan is not finite",
    "FMUPlantME nan torque": "tau1 = nan is not finite",
    "FMUPlantCS diverging step": "diverged",
    "FMUPlantCS negative mass": "m1 must be > 0",
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_bad_input_gives_fmi2_error_with_a_message(child_results, case):
    result = child_results[case]
    assert result["status"] == FMI2_ERROR
    assert any(REFUSED[case] in message for message in result["messages"]), result["messages"]


@pytest.mark.parametrize("case", ["usable after refusals", "reset recovers",
                                  "FMUPlantCS steps on", "FMUPlantME steps on",
                                  "FMUPlantCS reset after divergence"])
def test_refused_calls_leave_the_instance_usable(child_results, case):
    assert child_results[case]["status"] == 0
    assert child_results[case]["messages"] == []


def test_adapter_errors_name_the_plant_and_the_call(child_results):
    message = child_results["FMUPlantCS nan torque"]["messages"][0]
    assert message.startswith("fmu-cs plant: fmi2SetReal(inputs) failed (Error): [Error]")
