"""The command line as a user meets it: usage, version, config help, and the one-line
refusals of bad input, with nothing left behind."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib

import pytest

from ptlum import __version__
from ptlum.experiments import cli
from ptlum.experiments.config import config_from_text, json_schema
from ptlum.experiments.paper import paper_config
from ptlum.planner import load_plan


def _one_line_error(capsys, *parts):
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    for part in parts:
        assert part in err, err
    return err


def _config(tmp_path, old, new, case="sim1_pp"):
    text = paper_config(case).read_text()
    assert old in text
    path = tmp_path / f"{case}.toml"
    path.write_text(text.replace(old, new))
    return path


def test_version_and_bare_usage(capsys):
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"ptlum {__version__}"
    assert cli.main([]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: ptlum") and all(c in out for c in cli.COMMANDS)


def test_console_script_and_python_m_ptlum_are_the_same_command():
    done = subprocess.run([sys.executable, "-m", "ptlum", "--version"], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.strip() == f"ptlum {__version__}"


def test_config_schema_is_json_schema_of_both_kinds(capsys):
    assert cli.main(["config", "schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema == json_schema("experiment")
    plant = schema["$defs"]["PlantSection"]
    assert plant["additionalProperties"] is False and "m1" in plant["required"]
    assert plant["properties"]["m2"]["exclusiveMinimum"] == 0
    assert "mass" in plant["properties"]["m2"]["description"]
    assert cli.main(["config", "schema", "--kind", "sweep"]) == 0
    assert "vary" in json.loads(capsys.readouterr().out)["$defs"]["SweepFile"]["properties"]


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
def test_config_template_is_a_commented_config_that_loads(system, capsys, tmp_path):
    assert cli.main(["config", "template", "--system", system]) == 0
    text = capsys.readouterr().out
    assert text.count("#") > 20            # commented, key by key
    config = config_from_text(text)
    assert config.system.value == system
    path = tmp_path / "mine.toml"
    path.write_text(text)
    assert cli.main(["config", "check", str(path)]) == 0
    assert "a valid experiment config" in capsys.readouterr().out
    assert tomllib.loads(text)["name"] == f"my_{system}"


def test_a_misspelt_key_suggests_the_closest(tmp_path, capsys):
    path = _config(tmp_path, "tau_max = 3.0", "tau_mx = 3.0")
    assert cli.main(["config", "check", str(path)]) == 2
    _one_line_error(capsys, "unknown key planner.tau_mx; did you mean planner.tau_max?")
    path = _config(tmp_path, 'system = "pendubot"', 'system = "pendubott"')
    assert cli.main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    _one_line_error(capsys, "system must be one of", "did you mean 'pendubot'?")
    assert not (tmp_path / "out").exists()


def test_a_value_out_of_range_names_the_key_path(tmp_path, capsys):
    path = _config(tmp_path, "m2 = 0.5", "m2 = -0.5")
    assert cli.main(["plan", str(path), "--out", str(tmp_path / "p.json")]) == 2
    _one_line_error(capsys, "plant.m2 must be > 0, got -0.5")
    assert [p.name for p in tmp_path.iterdir()] == ["sim1_pp.toml"]


def test_a_search_that_does_not_land_exits_1_unless_kept_for_study(tmp_path, capsys):
    # The paper's PSO, cut short: it ends far above its own h_min = 5e-4.
    path = _config(tmp_path, 'method = "default"',
                   'method = "pso"\nparticles = 10\niterations = 3')
    path.write_text(path.read_text().replace("tau_max = 3.0", "# no torque bound"))
    out = tmp_path / "p.json"
    assert cli.main(["plan", str(path), "--out", str(out)]) == 1
    err = _one_line_error(capsys, "did not land: best h = ", "> tolerance 0.0005",
                          "--allow-unconverged")
    assert not out.exists()
    assert cli.main(["plan", str(path), "--out", str(out), "--allow-unconverged"]) == 0
    assert "NOT CONVERGED" in capsys.readouterr().out
    plan = load_plan(out)
    assert plan.converged is False and plan.fitness > plan.tolerance == 5e-4
    assert json.loads(out.read_text())["converged"] is False
    assert err.split("best h = ")[1].split(" ")[0] == f"{plan.fitness:.3g}"


def test_an_acrobot_target_far_off_its_curve_is_not_snapped_unasked(tmp_path, capsys):
    # q1d moved by 0.3 rad: snapping it back would plan another task.
    path = _config(tmp_path, "qd = [0.800, -0.520]", "qd = [1.100, -0.520]", case="sim3_pa")
    assert cli.main(["plan", str(path), "--out", str(tmp_path / "p.json")]) == 2
    _one_line_error(capsys, "would move q1d by -0.3013 rad", "task.snap_tolerance = 0.05")
    bigger = _config(tmp_path, "snap_to_reachable = true",
                     "snap_to_reachable = true\nsnap_tolerance = 0.5", case="sim3_pa")
    bigger.write_text(bigger.read_text().replace("qd = [0.800, -0.520]",
                                                 "qd = [1.100, -0.520]"))
    assert cli.main(["plan", str(bigger), "--out", str(tmp_path / "p.json")]) == 0
    assert "q1d 1.1 -> 0.798690 (moved -3.01e-01 rad)" in capsys.readouterr().out


def test_inspect_plot_refuses_a_missing_folder_and_says_where_it_wrote(tmp_path, capsys):
    out = tmp_path / "run"
    assert cli.main(["run", str(paper_config("sim3_pa")), "--out", str(out), "--quiet",
                     "--no-continuous"]) == 0
    capsys.readouterr()
    assert cli.main(["inspect", str(out), "--plot", str(tmp_path / "nope" / "a.png")]) == 2
    _one_line_error(capsys, "does not exist")
    assert not (tmp_path / "nope").exists()
    assert cli.main(["inspect", str(out), "--json", "--plot", str(tmp_path / "a.png")]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["name"] == "sim3_pa"       # stdout stays JSON
    assert f"figure -> {tmp_path / 'a.png'}" in captured.err
    assert (tmp_path / "a.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("command", [["paper", "--plant", "native"],
                                     ["run", "CONFIG", "--plant", "simulink"]])
def test_bad_input_leaves_no_new_folder(command, tmp_path, capsys):
    out = tmp_path / "a" / "b"
    argv = [str(paper_config("sim3_pa")) if a == "CONFIG" else a for a in command]
    if command[0] == "paper":
        (tmp_path / "a").mkdir()
        (tmp_path / "a" / "b").write_text("a file where the folder should go")
    assert cli.main([*argv, "--out", str(out)]) == 2
    capsys.readouterr()
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*")) == (
        ["a", "a/b"] if command[0] == "paper" else [])


def test_a_replayed_plan_is_held_to_the_config(tmp_path, capsys):
    # A plan that does not land runs only when asked for.
    unlanded = _config(tmp_path, 'method = "default"',
                       'method = "pso"\nparticles = 10\niterations = 3')
    unlanded.write_text(unlanded.read_text().replace("tau_max = 3.0", "# no bound"))
    plan = tmp_path / "p.json"
    assert cli.main(["plan", str(unlanded), "--out", str(plan), "--allow-unconverged"]) == 0
    capsys.readouterr()
    assert cli.main(["run", str(unlanded), "--plan", str(plan), "--out",
                     str(tmp_path / "run"), "--quiet"]) == 2
    _one_line_error(capsys, "plan did not land (converged: false", "--allow-unconverged")
    assert cli.main(["run", str(unlanded), "--plan", str(plan), "--out", str(tmp_path / "run"),
                     "--quiet", "--no-continuous", "--allow-unconverged"]) == 0
    capsys.readouterr()
    # A plan beyond the config's torque bound is another task.
    loose = tmp_path / "loose.toml"
    loose.write_text(paper_config("sim3_pp").read_text().replace("tau_max = 25.0", "# none"))
    assert cli.main(["plan", str(loose), "--out", str(plan)]) == 0
    tight = _config(tmp_path, "tau_max = 25.0", "tau_max = 5.0", case="sim3_pp")
    capsys.readouterr()
    assert cli.main(["run", str(tight), "--plan", str(plan), "--out", str(tmp_path / "x"),
                     "--quiet"]) == 2
    _one_line_error(capsys, "more than the config's planner.tau_max = 5")


@pytest.mark.parametrize("out", [".", ".."])
def test_out_must_name_a_folder(out, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", str(paper_config("sim3_pa")), "--out", out, "--quiet"]) == 2
    _one_line_error(capsys, "name the folder itself")
    assert list(tmp_path.iterdir()) == []


def test_a_config_with_a_key_that_holds_a_newline_is_one_line(tmp_path, capsys):
    path = _config(tmp_path, "m2 = 0.5", 'm2 = 0.5\n"m\\n2" = 1.0')
    assert cli.main(["config", "check", str(path)]) == 2
    _one_line_error(capsys, 'unknown key plant."m\\n2"; did you mean plant.m2?')


def test_a_run_too_long_to_hold_is_refused(tmp_path, capsys):
    path = _config(tmp_path, "duration = 5.0", "duration = 1e300")
    assert cli.main(["run", str(path), "--out", str(tmp_path / "run")]) == 2
    _one_line_error(capsys, "at most 2000000 are allowed")


def test_plan_replaces_only_its_own_files(tmp_path, capsys):
    config = _config(tmp_path, "seed = 0", "seed = 1", case="sim2_pp")
    assert cli.main(["plan", str(config), "--out", str(config)]) == 2
    _one_line_error(capsys, "is not a ptlum plan file")
    assert "seed = 1" in config.read_text()                    # the config is untouched
    plan = tmp_path / "p.json"
    assert cli.main(["plan", str(config), "--out", str(plan)]) == 0
    assert cli.main(["plan", str(config), "--out", str(plan), "--seed", "2"]) == 0
    assert load_plan(plan).seed == 2                           # a plan is replaced
