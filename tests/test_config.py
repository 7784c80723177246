"""Experiment configs: the paper's six equal the presets; bad configs name the key."""

import copy
import math
import tomllib

import pytest

from ptlum.errors import UsageError
from ptlum.experiments.config import config_from_dict, load_config
from ptlum.experiments.paper import case_names, paper_case, paper_config


@pytest.mark.parametrize("name", list(case_names()))
def test_paper_config_equals_its_preset(name):
    config = load_config(paper_config(name))
    case = paper_case(name)
    assert config.name == name
    assert config.system is case.system
    assert config.params == case.params
    assert config.q0 == case.q0 and config.qd == case.qd and config.tf == case.tf
    assert config.gains == case.gains
    assert config.planner.tau_max == case.tau_bound
    assert config.planner.method == "default"
    assert config.snap_to_reachable == (case.system.value == "acrobot")
    assert config.source == (paper_config(name)).read_text()


def test_paper_bounds_are_the_papers():
    bounds = [load_config(paper_config(n)).planner.tau_max
              for n in ("sim1_pp", "sim1_pa", "sim2_pp", "sim2_pa", "sim3_pp", "sim3_pa")]
    assert bounds == [3.0, 10.0, 15.0, 40.0, 25.0, 3.0]


def _base():
    return tomllib.loads((paper_config("sim1_pp")).read_text())


def test_defaults_fill_optional_keys():
    data = _base()
    del data["simulation"]
    for key in ("implementation", "max_step"):
        del data["plant"][key]
    config = config_from_dict(data)
    assert (config.simulation.duration, config.simulation.step) == (5.0, 0.001)
    assert (config.implementation, config.max_step) == ("native", 1e-3)
    assert config.planner.dq_max is None


def _set(path, value):
    def change(data):
        *parents, last = path.split(".")
        table = data
        for p in parents:
            table = table[p]
        if value is _DELETE:
            del table[last]
        else:
            table[last] = value
    return change


_DELETE = object()

BAD = [
    ("surprise", 1, "surprise"),
    ("name", _DELETE, "name"),
    ("system", "scara", "system"),
    ("plant.m1", 0.0, "plant.m1"),
    ("plant.m2", -1.0, "plant.m2"),
    ("plant.L1", math.nan, "plant.L1"),
    ("plant.J2", "heavy", "plant.J2"),
    ("plant.J1", _DELETE, "plant.J1"),
    ("plant.colour", "red", "plant.colour"),
    ("plant.implementation", "fmu", "plant.implementation"),
    ("plant.max_step", 0.0, "plant.max_step"),
    ("task.q0", [1.0], "task.q0"),
    ("task.qd", [1.0, math.inf], "task.qd"),
    ("task.tf", 0.0, "task.tf"),
    ("task.tf", 1.0, "task.tf"),
    ("task.tf", _DELETE, "task.tf"),
    ("task.snap_to_reachable", True, "snap_to_reachable"),
    ("planner.method", "annealing", "planner.method"),
    ("planner.seed", -1, "planner.seed"),
    ("planner.seed", 1.5, "planner.seed"),
    ("planner.tau_max", 0.0, "planner.tau_max"),
    ("planner.dq_max", math.nan, "planner.dq_max"),
    ("planner.particles", 10, "particles"),
    ("controller.mu", _DELETE, "controller.mu"),
    ("controller.zeta", True, "controller.zeta"),
    ("simulation.duration", -5.0, "simulation.duration"),
    ("simulation.step", 10.0, "simulation.step"),
    ("simulation.substeps", 4, "simulation.substeps"),
    ("simulation.duration", 2.0, "simulation.duration"),     # shorter than tf = 3 s
    ("simulation.step", 0.3, "whole number of simulation.step"),       # 5 s is not 0.3 s steps
    ("plant.max_step", 1e-12, "plant.max_step"),            # 1e9 substeps per step
    ("task.q0", [1e300, 1.9], "task.q0"),
]


@pytest.mark.parametrize(("method", "setting", "value"), [
    ("cmaes", "popsize", 1), ("de", "mutation", 3.0), ("de+polish", "recombination", 1.5)])
def test_settings_outside_what_the_optimiser_accepts_are_refused(method, setting, value):
    data = copy.deepcopy(_base())
    data["planner"].update(method=method, **{setting: value})
    with pytest.raises(UsageError, match=rf"'{setting}' of {method.split('+')[0]} must lie"):
        config_from_dict(data)


@pytest.mark.parametrize(("path", "value", "culprit"), BAD)
def test_bad_config_names_the_key(path, value, culprit):
    data = copy.deepcopy(_base())
    _set(path, value)(data)
    with pytest.raises(UsageError, match=culprit.replace(".", r"\.")):
        config_from_dict(data)


def test_missing_section_and_bad_toml(tmp_path):
    data = _base()
    del data["controller"]
    with pytest.raises(UsageError, match=r"^missing key controller$"):
        config_from_dict(data)
    broken = tmp_path / "broken.toml"
    broken.write_text("name = \n")
    with pytest.raises(UsageError, match="broken.toml: not valid TOML"):
        load_config(broken)
    with pytest.raises(UsageError, match="cannot read"):
        load_config(tmp_path / "absent.toml")


def test_optimiser_settings_pass_through():
    data = _base()
    data["planner"].update(method="pso", particles=20, w=0.7)
    config = config_from_dict(data)
    assert dict(config.planner.settings) == {"particles": 20, "w": 0.7}
