"""Experiment configs: the paper's six hold its corrected cases; bad configs name the key."""

import copy
import math
import tomllib

import pytest

from ptlum.errors import UsageError
from ptlum.experiments.config import config_from_dict, load_config
from ptlum.experiments.paper import case_names, paper_case, paper_config

# The paper's Tables 1-3 and Section 5, as corrected in docs/errata.md (E3: sim2_pp's
# J2; E4: sim3_pp on Simulation II's arm; E5: sim3_pa's q2d): an oracle typed in from the
# paper, independent of the configs it checks.
# name: (system, q0, qd, (m1, m2, L1, L2, J1, J2), (mu, phi, eps, zeta), bound, b11)
PAPER = {
    "sim1_pp": ("pendubot", (2.80, 1.90), (2.010, 0.940), (0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267),
                (0.20, 1.00, 1.30, 0.01), 3.0, 1.206),
    "sim1_pa": ("acrobot", (0.0, 0.0), (-1.999, 14.106), (1.0, 1.0, 1.0, 1.0, 0.0833, 0.0833),
                (0.25, 1.10, 1.25, 0.01), 10.0, 3.894),
    "sim2_pp": ("pendubot", (2.80, 1.90), (2.010, 0.940), (0.5, 1.0, 1.0, 1.5, 0.0417, 0.1875),
                (0.22, 1.15, 1.10, 0.01), 15.0, -2.268),
    "sim2_pa": ("acrobot", (0.0, 0.0), (-1.999, 14.106), (1.5, 1.5, 2.0, 2.0, 0.5, 0.5),
                (0.15, 1.20, 1.28, 0.01), 40.0, 3.857),
    "sim3_pp": ("pendubot", (1.05, 2.14), (0.570, 1.150), (0.5, 1.0, 1.0, 1.5, 0.0417, 0.1875),
                (0.25, 1.24, 1.20, 0.01), 25.0, 1.789),
    "sim3_pa": ("acrobot", (0.36, 0.92), (0.800, -0.520), (1.0, 1.0, 1.0, 1.0, 0.0833, 0.0833),
                (0.23, 1.16, 1.22, 0.01), 3.0, -0.152),
}


def test_the_paper_has_six_cases_in_its_order():
    assert case_names() == tuple(PAPER)


@pytest.mark.parametrize("name", list(PAPER))
def test_paper_configs_hold_the_corrected_cases(name):
    system, q0, qd, params, gains, bound, b11 = PAPER[name]
    config = load_config(paper_config(name))
    assert config.name == name and config.system.value == system
    assert config.q0 == q0 and config.qd == qd and config.tf == 3.0
    assert tuple(config.params.as_dict().values()) == params
    assert (config.gains.mu, config.gains.phi, config.gains.eps, config.gains.zeta) == gains
    assert config.paper.tau_bound == bound and config.planner.tau_max == bound
    assert config.paper.table3[3] == b11 and len(config.paper.table3) == 9
    assert config.planner.method == "default"
    assert config.snap_to_reachable == (system == "acrobot")
    assert config.source == paper_config(name).read_text()
    assert paper_case(name).config == config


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
    ("plant.implementation", "fmu", 'plant.implementation = "fmu" needs plant.fmu'),
    ("plant.variables", {"q1": "x"}, "plant.variables applies to a foreign FMU"),
    ("plant.mode", "me", "plant.mode applies to a foreign FMU"),
    ("plant.mode", "fmi", "plant.mode"),
    ("plant.fmu", "", "plant.fmu"),
    ("plant.max_step", 0.0, "plant.max_step"),
    ("task.q0", [1.0], "task.q0"),
    ("task.qd", [1.0, math.inf], "task.qd"),
    ("task.tf", 0.0, "task.tf"),
    ("task.tf", 1.0, "task.tf"),
    ("task.tf", _DELETE, "task.tf"),
    ("task.snap_to_reachable", True, "snap_to_reachable"),
    ("planner.method", "annealing", "planner.method"),
    ("planner.method", "projection", "planner: method 'projection' plans the Acrobot only"),
    ("planner.pool", 64, "unknown setting 'pool' for method 'default'"),
    ("planner.seed", -1, "planner.seed"),
    ("planner.seed", 1.5, "planner.seed"),
    ("planner.tau_max", 0.0, "planner.tau_max"),
    ("planner.dq_max", math.nan, "planner.dq_max"),
    ("planner.particles", 10, "particles"),
    ("controller.mu", _DELETE, "controller.mu"),
    ("controller.zeta", True, "controller.zeta"),
    ("controller.hold_gain", 0.0, "controller.hold_gain"),
    ("controller.hold_gain", 0.5, "controller.hold_gain must be above controller.phi = 1"),
    ("controller.hold_mu", 0.0, "controller.hold_mu"),
    ("controller.hold_mu", 2.0, "controller.hold_mu needs controller.hold_gain"),  # open loop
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


_FOREIGN = {"implementation": "fmu", "fmu": "arm.fmu",
            "variables": {"tau1": "u", "q1": {"name": "a", "scale": 2, "offset": 0.5},
                          "q2": "b", "dq1": "c", "dq2": "d"},
            "start": {"q1": "a0"}, "parameters": {"k": 3, "on": True, "b1": 0.1}}


def test_a_foreign_fmu_is_read_relative_to_the_config_with_its_mapping(tmp_path):
    data = copy.deepcopy(_base())
    data["plant"].update(copy.deepcopy(_FOREIGN))
    config = config_from_dict(data, path=tmp_path / "c.toml")
    foreign = config.foreign
    assert config.implementation == "fmu" and foreign.path == tmp_path / "arm.fmu"
    assert foreign.mode == "cs"
    q1 = foreign.mapping.channel("q1")
    assert (q1.variable, q1.scale, q1.offset, q1.from_fmu(1.0)) == ("a", 2.0, 0.5, 2.5)
    assert [c.variable for c in foreign.mapping.start] == ["a0"]
    assert foreign.mapping.parameters == (("k", 3), ("on", True), ("b1", 0.1))
    assert config_from_dict(_base()).foreign is None


@pytest.mark.parametrize(("change", "culprit"), [
    ({"variables": {"tau1": "u", "q1": "a", "q2": "b", "dq1": "c"}},
     "plant.variables lacks the output dq2"),
    ({"variables": {**_FOREIGN["variables"], "tau9": "x"}},
     "unknown signal plant.variables.tau9; did you mean plant.variables.tau"),
    ({"variables": {**_FOREIGN["variables"], "q2": {"name": "b", "scale": 0}}},
     "plant.variables.q2.scale must not be 0"),
    ({"variables": {**_FOREIGN["variables"], "q2": {"name": "b", "scale": "2"}}},
     "plant.variables.q2.scale must be a finite number, got '2'"),
    ({"variables": {**_FOREIGN["variables"], "q2": {"name": "b", "gain": 2}}},
     "unknown key plant.variables.q2.gain"),
    ({"start": {"tau1": "x"}}, "unknown signal plant.start.tau1"),
    ({"parameters": {"k": "three"}}, "plant.parameters.k must be a finite number or "
                                     "true/false, got 'three'"),
    ({"variables": None}, "plant.variables"),
])
def test_a_malformed_mapping_names_its_key(change, culprit):
    data = copy.deepcopy(_base())
    data["plant"].update(copy.deepcopy(_FOREIGN))
    data["plant"].update(change)
    if change.get("variables", 0) is None:
        del data["plant"]["variables"]
    with pytest.raises(UsageError, match=culprit.replace(".", r"\.").replace("?", r"\?")):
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


def test_a_replan_config_s_defaults_are_the_supervisor_s():
    # The schema states each replan key's default for the config file, ReplanSettings
    # for Python: a config that names none of them gets ReplanSettings' own defaults.
    import dataclasses

    from ptlum.smc.replan import ReplanSettings

    data = _base()
    data["controller"]["passive"] = "replan"
    settings = config_from_dict(data).replan
    given = {"times", "tau_max", "dq_max"}        # from the task and the planner
    for field in dataclasses.fields(ReplanSettings):
        if field.name not in given:
            assert getattr(settings, field.name) == field.default, field.name


def test_the_hold_gain_is_replan_s_deadbeat_slope_by_default_and_open_loop_has_none():
    # The paper's law (open loop) is unchanged unless asked; replan holds the target with
    # 1 / step, the slope that cancels one step's disturbance in the next.
    data = _base()
    assert config_from_dict(data).gains.hold is None
    data["controller"]["passive"] = "replan"
    assert config_from_dict(data).gains.hold == pytest.approx(1.0 / data["simulation"]["step"])
    data["controller"]["hold_gain"] = 250.0
    assert config_from_dict(data).gains.hold == 250.0


def test_replan_holds_on_a_steeper_surface_by_default():
    # replan holds on the surface of slope HOLD_MU (or mu, if steeper); open loop keeps
    # the paper's mu, and takes a given hold_mu with a hold_gain only.
    from ptlum.smc.replan import HOLD_MU

    data = _base()
    assert config_from_dict(data).gains.hold_mu is None
    data["controller"]["passive"] = "replan"
    assert config_from_dict(data).gains.hold_mu == max(HOLD_MU, data["controller"]["mu"])
    data["controller"]["hold_mu"] = 0.5
    assert config_from_dict(data).gains.hold_mu == 0.5
    data["controller"].update(passive="open-loop", hold_gain=250.0)
    assert config_from_dict(data).gains.hold_mu == 0.5


def test_the_lost_motion_keys_reach_the_supervisor():
    data = _base()
    data["controller"].update(passive="replan", stop_when_lost=False,
                              lost_velocity=0.5)
    settings = config_from_dict(data).replan
    assert settings.stop_when_lost is False and settings.lost_velocity == 0.5
    assert settings.brake is True
    data["controller"]["brake"] = False
    assert config_from_dict(data).replan.brake is False
    data["controller"]["brake"] = "yes"
    with pytest.raises(UsageError, match="brake"):
        config_from_dict(data)
    data["controller"].update(passive="open-loop", lost_velocity=None, stop_when_lost=None,
                              brake=False)
    with pytest.raises(UsageError, match="brake applies to"):
        config_from_dict(data)


def test_a_recovery_s_mid_course_re_plans_reach_the_supervisor():
    from ptlum.smc.replan import RECOVERY_REPLANS

    data = _base()
    data["controller"]["passive"] = "replan"
    assert config_from_dict(data).replan.recovery_replans == RECOVERY_REPLANS
    for given in ([], [0.25, 0.75]):
        data["controller"]["recovery_replans"] = given
        assert config_from_dict(data).replan.recovery_replans == tuple(given)
    data["controller"]["passive"] = "open-loop"
    with pytest.raises(UsageError, match="recovery_replans applies to"):
        config_from_dict(data)
