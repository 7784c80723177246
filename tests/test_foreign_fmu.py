"""A foreign arm FMU as the plant: built by other exporters, driven through a mapping.

The test arm (``tests/foreign_arm_fmu.py``: pythonfmu, FMI 2.0 Co-Simulation;
``tests/foreign_arm_fmu3.py``: pythonfmu3, FMI 3.0 Co-Simulation; both on the physics of
``tests/foreign_arm_physics.py``, exported once per test module and run in this process
by fmpy) names its variables its own way, works in degrees with the shoulder measured
from 90 degrees and the elbow with the opposite sign, and has viscous friction on both
joints, which ptlum's plant lacks. The closed loop of the paper's sim1_pp through the
mapping is held against a native reference with the same friction. Model Exchange is
exercised on ptlum's own FMU, mapped as if it were foreign.
"""

import json
import math
import random
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from ptlum.errors import UsageError
from ptlum.experiments import cli
from ptlum.experiments.config import load_config
from ptlum.experiments.cosim import cosimulate
from ptlum.experiments.paper import paper_config
from ptlum.experiments.run import run_experiment
from ptlum.fmu.foreign import ForeignFMU, ForeignFMUPlant, InitialStateError
from ptlum.fmu.mapping import MappingError, parse_mapping, resolve_mapping
from ptlum.plant import System
from ptlum.plant.dynamics import forward_dynamics
from ptlum.plant.stepper import actuated_torque
from ptlum.smc import controller_system, reference_from_plan

DEG = math.pi / 180
FRICTION = (0.01, 0.004)     # b1, b2 (N m s/rad)
HERE = Path(__file__).parent

VARIABLES = f"""
[plant.variables]
tau1 = "motor_torque_1"
tau2 = "motor_torque_2"
tau1_dist = "ext_torque_1"
tau2_dist = "ext_torque_2"
q1 = {{ name = "shoulder_deg", scale = {DEG!r}, offset = {math.pi / 2!r} }}
q2 = {{ name = "elbow_deg", scale = {-DEG!r} }}
dq1 = {{ name = "shoulder_rate", scale = {DEG!r} }}
dq2 = {{ name = "elbow_rate", scale = {-DEG!r} }}
"""
START = f"""
[plant.start]
q1 = {{ name = "shoulder_start", scale = {DEG!r}, offset = {math.pi / 2!r} }}
q2 = {{ name = "elbow_start", scale = {-DEG!r} }}
"""
PARAMETERS = f"""
[plant.parameters]
arm_mass_1 = 0.2
arm_mass_2 = 0.5
arm_length_1 = 0.5
arm_length_2 = 0.8
arm_inertia_1 = 0.0042
arm_inertia_2 = 0.0267
b1 = {FRICTION[0]}
b2 = {FRICTION[1]}
"""


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    """The test arm as FMI 2.0 (pythonfmu) and FMI 3.0 (pythonfmu3), built once."""
    from pythonfmu.builder import FmuBuilder as Builder2
    from pythonfmu3.builder import FmuBuilder as Builder3

    folder = tmp_path_factory.mktemp("foreign")
    physics = [HERE / "foreign_arm_physics.py"]
    return {"2.0": Path(Builder2.build_FMU(HERE / "foreign_arm_fmu.py", dest=folder,
                                           project_files=physics)),
            "3.0": Path(Builder3.build_FMU(HERE / "foreign_arm_fmu3.py", dest=folder,
                                           project_files=physics))}


@pytest.fixture
def arm_fmu(fmus) -> Path:
    """The FMI 2.0 arm."""
    return fmus["2.0"]


@pytest.fixture(params=["2.0", "3.0"])
def each_fmu(fmus, request) -> Path:
    """The arm in each FMI version."""
    return fmus[request.param]


def _config(folder: Path, fmu: Path, *, variables=VARIABLES, start=START,
            parameters=PARAMETERS, extra="", replace=None) -> Path:
    """sim1_pp with its plant swapped for the foreign FMU (copied beside the config)."""
    text = paper_config("sim1_pp").read_text()
    text = text.replace('implementation = "native"',
                        f'implementation = "fmu"\nfmu = "arm.fmu"\n{extra}')
    head, tail = text.split("[task]")
    text = head + variables + start + parameters + "\n[task]" + tail
    for old, new in (replace or {}).items():
        assert old in text
        text = text.replace(old, new)
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / "arm.fmu").exists():
        shutil.copyfile(fmu, folder / "arm.fmu")
    path = folder / "case.toml"
    path.write_text(text)
    return path


class FrictionArm:
    """ptlum's rigid-body model plus the FMU's viscous friction, fixed-step RK4 at 1 ms."""

    def __init__(self, system, params, friction, dt=1e-3):
        self.system, self.params, self.dt = System.parse(system), params, dt
        self.b = np.asarray(friction)
        self.x = np.zeros(4)

    def reset(self, q0, dq0=(0.0, 0.0), t0=0.0):
        self.x = np.array([*q0, *dq0], dtype=float)

    def _f(self, x, tau):
        ddq = forward_dynamics(self.params, x[:2], x[2:], tau - self.b * x[2:])
        return np.concatenate([x[2:], ddq])

    def step(self, h, tau, tau_dist=None):
        tau = actuated_torque(self.system, tau, tau_dist)
        n = max(1, math.ceil(h / self.dt - 1e-9))
        dt, x = h / n, self.x
        for _ in range(n):
            k1 = self._f(x, tau)
            k2 = self._f(x + dt / 2 * k1, tau)
            k3 = self._f(x + dt / 2 * k2, tau)
            k4 = self._f(x + dt * k3, tau)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.x = x
        return x.copy()

    @property
    def state(self):
        return self.x.copy()


def test_sim1_pp_through_the_mapping_matches_the_native_model_with_friction(each_fmu,
                                                                           tmp_path):
    """Closed loop of sim1_pp, 5 s at 1 ms. Foreign plant: the pythonfmu FMU's own
    fixed-step RK4 (1 ms substeps, one per communication step), in SI inside and degrees
    at its interface. Reference: :class:`FrictionArm`, the same RK4 at 1 ms on
    ptlum.plant.dynamics.forward_dynamics with the same friction. Final state within
    1e-6 rad (rad/s)."""
    config = load_config(_config(tmp_path / "case", each_fmu))
    outcome = run_experiment(config, folder=tmp_path / "run", figure=False)
    assert outcome.summary["plant"] == "fmu"
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == [
        "log.mcap", "plan.json", "summary.json"]
    reference = cosimulate(FrictionArm("pendubot", config.params, FRICTION),
                           controller_system(config.system, config.params, config.gains),
                           reference_from_plan(outcome.plan), config.q0,
                           step=config.simulation.step, duration=config.simulation.duration)
    difference = np.abs(outcome.result.state[-1] - reference.state[-1])
    print(f"max final-state difference, foreign FMU vs native with friction: "
          f"{difference.max():.3e}")
    assert difference.max() < 1e-6
    # The friction is felt: without it the native run ends elsewhere.
    frictionless = cosimulate(FrictionArm("pendubot", config.params, (0.0, 0.0)),
                              controller_system(config.system, config.params, config.gains),
                              reference_from_plan(outcome.plan), config.q0,
                              step=config.simulation.step, duration=config.simulation.duration)
    assert np.abs(frictionless.state[-1] - reference.state[-1]).max() > 1e-4


def _mapping(**changes):
    tables = {"tau1": "motor_torque_1", "tau2": "motor_torque_2",
              "q1": {"name": "shoulder_deg", "scale": DEG, "offset": math.pi / 2},
              "q2": {"name": "elbow_deg", "scale": -DEG},
              "dq1": {"name": "shoulder_rate", "scale": DEG},
              "dq2": {"name": "elbow_rate", "scale": -DEG}}
    tables.update(changes)
    return parse_mapping({k: v for k, v in tables.items() if v is not None},
                         {"q1": {"name": "shoulder_start", "scale": DEG,
                                 "offset": math.pi / 2}})


def test_the_plant_steps_in_ptlum_units_and_forwards_a_disturbance(arm_fmu):
    mapping = parse_mapping(
        {"tau1": "motor_torque_1", "tau2_dist": "ext_torque_2",
         "q1": {"name": "shoulder_deg", "scale": DEG, "offset": math.pi / 2},
         "q2": {"name": "elbow_deg", "scale": -DEG},
         "dq1": {"name": "shoulder_rate", "scale": DEG},
         "dq2": {"name": "elbow_rate", "scale": -DEG}},
        {"q1": {"name": "shoulder_start", "scale": DEG, "offset": math.pi / 2},
         "q2": {"name": "elbow_start", "scale": -DEG}})
    from ptlum.plant import PlantParams

    params = PlantParams(1.0, 1.0, 1.0, 1.0, 0.1, 0.1)   # the FMU's defaults, no friction
    with ForeignFMUPlant(ForeignFMU(arm_fmu, mapping), "pendubot") as arm:
        native = FrictionArm("pendubot", params, (0.0, 0.0))
        for plant in (arm, native):
            plant.reset((0.3, -0.2))
            for _ in range(20):
                x = plant.step(1e-3, [0.5, 9.0], tau_dist=[0.0, 0.05])
        assert np.abs(arm.state - native.state).max() < 1e-12
        assert arm.time == pytest.approx(0.02)
        with pytest.raises(Exception, match="tau1_dist = 0.1 but the FMU has no input"):
            arm.step(1e-3, [0.0, 0.0], tau_dist=[0.1, 0.0])
    assert x.shape == (4,)


def _run(capsys, config, tmp_path, *more):
    out = tmp_path / "out"
    status = cli.main(["run", str(config), "--out", str(out), "--quiet", *more])
    err = capsys.readouterr().err
    return status, err, out


def _one_line(err):
    return "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(("change", "culprit"), [
    ({"variables": VARIABLES.replace('"motor_torque_1"', '"motor_torque_one"')},
     "plant.variables.tau1: the FMU has no variable 'motor_torque_one'; did you mean "
     "'motor_torque_"),
    ({"variables": VARIABLES.replace('"motor_torque_2"', '"b2"')},
     "plant.variables.tau2 -> 'b2' has causality 'parameter'; the input tau2 needs "
     "causality 'input'"),
    ({"variables": VARIABLES.replace('name = "elbow_rate"', 'name = "ext_torque_2"')
      .replace('tau2_dist = "ext_torque_2"\n', '')},
     "plant.variables.dq2 -> 'ext_torque_2' has causality 'input'"),
    ({"variables": VARIABLES.replace('"motor_torque_2"', '"fail_after"')},
     "plant.variables.tau2 -> 'fail_after' is of type Integer"),
    ({"variables": VARIABLES.replace(f'name = "elbow_deg", scale = {-DEG!r}',
                                     'name = "elbow_deg"')},
     "plant.variables.q2 -> 'elbow_deg' is in 'deg' (1 deg = 0.01745329252 SI): "
     "plant.variables.q2.scale must be 0.01745329252 (or -0.01745329252), got 1"),
    ({"variables": VARIABLES.replace('"shoulder_deg"', '"q1_tmp"')
      .replace('"shoulder_rate"', '"shoulder_deg"').replace('"q1_tmp"', '"shoulder_rate"')},
     "plant.variables.q1 -> 'shoulder_rate' has unit 'deg/s' (angular velocity), but q1 "
     "is an angle"),
    ({"variables": VARIABLES.replace('tau1 = "motor_torque_1"\n', '')},
     "plant.variables lacks tau1, the torque of the active joint of the pendubot"),
    ({"start": ""},
     "the FMU starts at q1 = 1.570796327, not the initial state's 2.8: map the variable "
     "that sets it in [plant.start] (plant.start.q1)"),
    ({"start": START.replace('"shoulder_start"', '"shoulder_deg"')},
     "plant.start.q1 -> 'shoulder_deg' (causality 'output', variability 'continuous', "
     "initial 'calculated') cannot be set before initialisation"),
    ({"parameters": PARAMETERS + "arm_colour = 3\n"},
     "plant.parameters.arm_colour: the FMU has no variable 'arm_colour'"),
    ({"parameters": PARAMETERS + "fail_after = 2.5\n"},
     "plant.parameters.fail_after: 'fail_after' is of type Integer, got 2.5"),
    ({"extra": 'mode = "me"'},
     "plant.mode = 'me': FMU ", ),
    ({"variables": VARIABLES.replace("[plant.variables]", "[plant.variables]\ndq3 = \"x\"")},
     "unknown signal plant.variables.dq3; did you mean plant.variables.dq"),
    ({"variables": VARIABLES.replace(f"scale = {DEG!r}, offset", "scale = 0, offset")},
     "plant.variables.q1.scale must not be 0"),
    ({"variables": ""}, "plant.fmu needs a [plant.variables] table"),
])
def test_a_mapping_that_does_not_fit_exits_2_before_any_work(arm_fmu, tmp_path, capsys,
                                                              change, culprit):
    status, err, out = _run(capsys, _config(tmp_path / "c", arm_fmu, **change), tmp_path)
    assert status == 2, err
    assert culprit in err and _one_line(err), err
    assert not out.exists()


def _rezip(source: Path, target: Path, rename) -> Path:
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for item in old.infolist():
            name = rename(item.filename)
            if name is not None:
                new.writestr(name, old.read(item))
    return target


@pytest.mark.parametrize(("damage", "culprit"), [
    ("missing", "FMU not found: "),
    ("corrupt", "not a valid FMU (zip) file"),
    ("platform", "has no binary for this platform (binaries/linux64/DegreeArm.so missing; "
                 "it has darwin64, win64)"),
    ("description", "no modelDescription.xml in the archive"),
])
def test_a_broken_fmu_file_is_one_line(arm_fmu, tmp_path, capsys, damage, culprit):
    config = _config(tmp_path / "c", arm_fmu)
    fmu = tmp_path / "c" / "arm.fmu"
    if damage == "missing":
        fmu.unlink()
    elif damage == "corrupt":
        fmu.write_bytes(fmu.read_bytes()[:5000])
    elif damage == "platform":
        _rezip(arm_fmu, fmu, lambda n: n.replace("linux64/DegreeArm.so",
                                                 "darwin64/DegreeArm.dylib"))
    else:
        _rezip(arm_fmu, fmu, lambda n: None if n == "modelDescription.xml" else n)
    status, err, out = _run(capsys, config, tmp_path)
    assert status == 2 and culprit in err and _one_line(err), err
    assert not out.exists()


def test_ptlum_run_takes_the_foreign_fmu_by_plant_and_fmu_options(arm_fmu, tmp_path, capsys):
    config = _config(tmp_path / "c", arm_fmu, replace={
        'implementation = "fmu"': 'implementation = "native"', "duration = 5.0": "duration = 3.0"})
    (tmp_path / "c" / "arm.fmu").rename(tmp_path / "elsewhere.fmu")
    out = tmp_path / "out"
    assert cli.main(["run", str(config), "--plant", "fmu", "--fmu", str(tmp_path / "elsewhere.fmu"),
                     "--out", str(out), "--quiet"]) == 0
    assert "sim1_pp (fmu): terminal error" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["plant"] == "fmu" and "continuous_reference_max_abs_diff" not in summary
    assert cli.main(["config", "check", str(config)]) == 0


def test_an_fmu_error_during_the_run_stops_it_with_the_fmu_s_message(each_fmu, tmp_path,
                                                                      capsys):
    config = _config(tmp_path / "c", each_fmu, parameters=PARAMETERS + "fail_after = 1500\n")
    status, err, out = _run(capsys, config, tmp_path)
    assert status == 1
    assert ": the elbow motor overheated" in err and _one_line(err), err
    assert not out.exists() and list(tmp_path.glob("out*")) == []


def test_inspect_lists_the_variables_and_suggests_a_mapping(each_fmu, capsys):
    assert cli.main(["fmu", "inspect", str(each_fmu)]) == 0
    out = capsys.readouterr().out
    fmi3 = each_fmu.stem.endswith("3")
    assert f"FMI {'3.0' if fmi3 else '2.0'}, {each_fmu.stem}, Co-Simulation" in out
    line = next(line for line in out.splitlines() if line.strip().startswith("elbow_start"))
    assert line.split()[1:] == ["parameter", "fixed", "Float64" if fmi3 else "Real", "deg",
                                "0"]
    assert 'tau1 = "motor_torque_1"' in out
    assert f'q1 = {{ name = "shoulder_deg", scale = {DEG!r} }}' in out
    assert cli.main(["fmu", "inspect", str(each_fmu.with_name("absent.fmu"))]) == 2


# ------------------------------------------------------------------------- fuzzing
_GOOD = {"tau1": "motor_torque_1", "tau2": "motor_torque_2",
         "q1": {"name": "shoulder_deg", "scale": DEG, "offset": 1.0},
         "q2": {"name": "elbow_deg", "scale": -DEG}, "dq1": {"name": "shoulder_rate",
                                                            "scale": DEG},
         "dq2": {"name": "elbow_rate", "scale": DEG}}
_BAD_VALUES = [0, 0.0, float("nan"), float("inf"), "1", None, [], {}, True, -0.0, 1,
               "shoulder_deg", {"name": ""}, {"name": 3}, {"scale": 1.0},
               {"name": "b1"}, {"name": "fail_after"}, {"name": "nope"},
               {"name": "shoulder_deg", "scale": 1.0}, {"name": "motor_torque_1", "scale": 2},
               {"name": "elbow_deg", "unit": "deg"}, {"name": "x", "check_unit": "no"}]


def _malformed(rng: random.Random):
    """A mapping table broken in one to three random ways."""
    table = json.loads(json.dumps(_GOOD))
    for _ in range(rng.randint(1, 3)):
        if not isinstance(table, dict):
            break
        kind = rng.randrange(6)
        signal = rng.choice(list(table) or ["q1"])
        if kind == 0:
            table.pop(signal, None)                                   # missing signal
        elif kind == 1:
            table[rng.choice(["q3", "tau3", "Q1", "dq", "tau_1", ""])] = "shoulder_deg"
        elif kind == 2:
            table[signal] = rng.choice(_BAD_VALUES)
        elif kind == 3:
            entry = table.get(signal)
            entry = {"name": entry} if isinstance(entry, str) else dict(entry or {})
            entry[rng.choice(["scale", "offset"])] = rng.choice(
                [0, float("nan"), "2", None, [1], True, float("-inf")])
            table[signal] = entry
        elif kind == 4:
            table[signal] = rng.choice(["b2", "arm_mass_1", "elbow_start", "dt",
                                        "shoulder_rate", "motor_torque_2"])
        else:
            table = rng.choice([[], "q1", 3, None, {"q1": {"q1": "x"}}])
    return table


def test_fuzzed_mappings_are_refused_in_one_line(arm_fmu, tmp_path, capsys):
    """300 seeded random breakages: always a UsageError of one line, never another
    exception; every tenth through ``ptlum run``, which exits 2 and writes nothing."""
    rng = random.Random(20261217)
    refused = 0
    for case in range(300):
        table = _malformed(rng)
        try:
            mapping = parse_mapping(table, None, None)
            resolve_mapping(mapping, arm_fmu, "pendubot")
        except UsageError as exc:
            refused += 1
            assert str(exc) and "\n" not in str(exc), (case, table, exc)
        else:
            continue    # a breakage that happens to be harmless (e.g. two swapped names)
        if case % 10 == 0:
            lines = "\n".join(f"{key} = {_toml(value)}" for key, value in table.items()) \
                if isinstance(table, dict) else f"x = {_toml(table)}"
            variables = "\n[plant.variables]\n" + lines + "\n" if isinstance(table, dict) \
                else f"\nvariables = {_toml(table)}\n"
            config = _config(tmp_path / f"c{case}", arm_fmu, variables=variables,
                             start="", parameters="")
            status, err, out = _run(capsys, config, tmp_path / f"c{case}")
            assert status == 2 and _one_line(err), (case, table, err)
            assert not out.exists()
    assert refused > 250


def _toml(value) -> str:
    """A value as TOML writes it (tables inline); None as a string TOML cannot hold."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") \
            if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {_toml(v)}" for k, v in value.items()) \
            + " }"
    return "{}"    # None: an empty table, wrong wherever an entry is expected


def test_a_sweep_ships_the_foreign_fmu_to_its_worker(arm_fmu, tmp_path):
    from ptlum.experiments.sweeps.config import load_sweep
    from ptlum.experiments.sweeps.runner import run_sweep, sweep_client

    # Without friction the foreign arm is the paper's: every sample lands.
    _config(tmp_path / "c", arm_fmu, replace={"duration = 5.0": "duration = 3.0",
                                              "b1 = 0.01": "b1 = 0.0", "b2 = 0.004": "b2 = 0.0"})
    sweep_file = tmp_path / "c" / "sweep.toml"
    sweep_file.write_text('base = "case.toml"\nsamples = 2\n[vary."task.q0"]\n'
                          'absolute = 0.001\n')
    sweep = load_sweep(sweep_file)
    assert sweep.implementation == "fmu"
    with sweep_client(workers=1) as client:
        outcome = run_sweep(sweep, tmp_path / "sweep", client=client)
    assert [row["completed"] for row in outcome.rows] == [True, True], outcome.rows
    assert all(row["success"] for row in outcome.rows), outcome.rows
    (tmp_path / "c" / "mass.toml").write_text(
        'base = "case.toml"\nsamples = 2\n[vary."plant.m2"]\nrelative = 0.1\n')
    with pytest.raises(UsageError, match="a foreign FMU's physical parameters are its own"):
        load_sweep(tmp_path / "c" / "mass.toml")


def test_the_readback_refuses_a_wrong_initial_state_from_python(arm_fmu):
    mapping = _mapping()     # start sets q1 only: q2 keeps the FMU's own start, 0
    with ForeignFMUPlant(ForeignFMU(arm_fmu, mapping), "pendubot") as arm:
        arm.reset((1.0, 0.0))
        with pytest.raises(InitialStateError, match="plant.start.q2"):
            arm.reset((1.0, 0.5))
    with pytest.raises(MappingError, match="lacks the output dq2"):
        _mapping(dq2=None)


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def ptlum_fmu(request, tmp_path_factory) -> tuple[Path, int]:
    """ptlum's own FMU (Co-Simulation and Model Exchange in one binary), FMI 2.0 and 3.0,
    built for this file."""
    from ptlum.fmu import build_fmu

    folder = tmp_path_factory.mktemp(f"own{request.param}")
    return build_fmu(folder / "PlanarTwoLink.fmu", fmi_version=request.param), request.param


@pytest.mark.parametrize("mode", ["cs", "me"])
def test_an_fmu_with_model_exchange_runs_through_the_mapping(ptlum_fmu, mode):
    """ptlum's own FMU as a foreign one (identity names, no [plant.start]: the outputs'
    start values set the state), in FMI 2.0 and 3.0: CS bit for bit with FMUPlantCS, ME
    (fmpy's CVODE, rtol 1e-12) bit for bit with FMUPlantME, after 0.5 s."""
    from ptlum.fmu import FMUPlantCS, FMUPlantME
    from ptlum.plant import PlantParams

    path, version = ptlum_fmu
    params = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    names = ("tau1", "tau2", "tau1_dist", "tau2_dist", "q1", "q2", "dq1", "dq2")
    mapping = parse_mapping({n: n for n in names},
                            parameters={**params.as_dict(), "passive_joint": 2})
    own_kind = FMUPlantCS if mode == "cs" else FMUPlantME
    with ForeignFMUPlant(ForeignFMU(path, mapping, mode), "pendubot") as arm, \
            own_kind("pendubot", params, fmu_path=path, fmi_version=version) as own:
        for plant in (arm, own):
            plant.reset((2.8, 1.9), (0.1, -0.2))
            for i in range(500):
                plant.step(1e-3, [0.2 * math.sin(i / 50), 0.0], tau_dist=[0.0, 0.01])
        assert arm.state.tolist() == own.state.tolist()
        assert abs(arm.state[2]) > 0.05          # it moved


def test_model_exchange_of_a_co_simulation_only_fmu_is_refused(arm_fmu):
    with pytest.raises(MappingError, match="is Co-Simulation only"):
        ForeignFMUPlant(ForeignFMU(arm_fmu, _mapping(), "me"), "pendubot")
