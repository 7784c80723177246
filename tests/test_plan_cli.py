"""``ptlum plan``: one summary line, exit statuses, no partial plan file."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ptlum.experiments.cli import main
from ptlum.experiments.paper import paper_config

ROOT = Path(__file__).resolve().parent.parent


def test_plan_writes_the_file_and_one_line(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["plan", str(paper_config("sim2_pp")), "--out", str(out), "--seed", "2"]) == 0
    captured = capsys.readouterr()
    lines = captured.out.strip().splitlines()
    assert len(lines) == 1 and "h = " in lines[0] and "evaluations" in lines[0]
    assert captured.err == ""        # not a terminal: no progress bar
    data = json.loads(out.read_text())
    assert data["seed"] == 2 and data["fitness"] <= 1e-6


def _toml_with(tmp_path, old, new):
    text = (paper_config("sim1_pp")).read_text()
    assert old in text
    path = tmp_path / "cfg.toml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize(("old", "new", "culprit"), [
    ("m1 = 0.2", "m1 = -0.2", "plant.m1"),
    ('method = "default"', 'method = "annealing"', "planner.method"),
    ("q0 = [2.80, 1.90]", "q0 = [2.80]", "task.q0"),
    ("tf = 3.0", "tf = nan", "task.tf"),
    ('method = "default"', 'objective = "fastest"', "planner.objective"),
    ("tau_max = 3.0", 'objective = "time"', 'planner.objective = "time" needs planner.tau_max'),
    ('method = "default"', "orders = 0", "planner.orders"),
    ('method = "default"', "orders = 6",
     "planner.orders = 6 is too large for task.tf = 3.0 s with planner.min_ramp = 0.25 s"),
    ('method = "default"', "orders = 8\nmin_ramp = 0.2", "use at most 7 orders"),
    ('method = "default"', "min_ramp = 0.0", "planner.min_ramp"),
    ('method = "default"', "min_ramp = 1.5", "planner.min_ramp (1.5) must be < task.tf / 2"),
    ('method = "default"', 'method = "pso"\nobjective = "effort"',
     "method 'pso' searches for objective 'land' only"),
])
def test_bad_config_exits_2_with_one_line_and_no_file(tmp_path, capsys, old, new, culprit):
    out = tmp_path / "p.json"
    status = main(["plan", str(_toml_with(tmp_path, old, new)), "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and culprit in err and "Traceback" not in err
    assert not out.exists()


def test_bad_arguments_exit_2(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["plan", str(paper_config("sim1_pp")), "--method", "x", "--out",
                 str(out)]) == 2
    assert main(["plan", str(paper_config("sim1_pp")), "--seed", "-1", "--out", str(out)]) == 2
    assert not out.exists()
    capsys.readouterr()


def test_unsatisfiable_limit_exits_1_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "p.json"
    config = _toml_with(tmp_path, "tau_max = 3.0", "tau_max = 0.001\nstarts = 2")
    assert main(["plan", str(config), "--out", str(out)]) == 1
    assert "tau_max" in capsys.readouterr().err
    assert not out.exists()


def test_an_optimal_plan_prints_its_objective_and_runs(tmp_path, capsys):
    config = _toml_with(tmp_path, 'method = "default"',
                        'objective = "time"\norders = 4\nmin_ramp = 0.1\nlanded_starts = 3')
    plan = tmp_path / "p.json"
    assert main(["plan", str(config), "--out", str(plan)]) == 0
    line = capsys.readouterr().out.strip()
    data = json.loads(plan.read_text())
    assert data["objective"] == "time" and data["tf"] < 3.0 and data["orders"] == 4
    assert f"least time tf = {data['tf']:.4g} s within tau_max = 3 N m, K = 4" in line
    # ptlum run takes the shorter plan and runs for the config's duration; the arm lands.
    out = tmp_path / "run"
    assert main(["run", str(config), "--plan", str(plan), "--out", str(out), "--quiet",
                 "--no-continuous"]) == 0
    capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["duration"] == 5.0 and summary["at_tf"]["t"] == pytest.approx(data["tf"],
                                                                               abs=1e-3)
    assert summary["terminal_error"] < 1e-2


def test_a_landed_plan_of_another_tf_is_refused(tmp_path, capsys):
    plan = tmp_path / "p.json"
    assert main(["plan", str(paper_config("sim1_pp")), "--out", str(plan)]) == 0
    config = _toml_with(tmp_path, "tf = 3.0", "tf = 3.5")
    capsys.readouterr()
    assert main(["run", str(config), "--plan", str(plan), "--out", str(tmp_path / "r"),
                 "--quiet"]) == 2
    assert "plan was made for tf = 3.0, but the config has tf = 3.5" in capsys.readouterr().err


def test_console_script_is_quiet_off_a_terminal(tmp_path):
    out = tmp_path / "p.json"
    script = Path(sys.executable).parent / "ptlum"
    done = subprocess.run([str(script), "plan", str(paper_config("sim1_pa")), "--out",
                           str(out), "--quiet"], capture_output=True, text=True, cwd=tmp_path,
                          env=dict(os.environ), timeout=120)
    assert done.returncode == 0, done.stderr
    # One line, and one more saying that the Acrobot's target was snapped and by how much.
    lines = done.stdout.splitlines()
    assert done.stderr == "" and len(lines) == 2
    assert "snapped" in lines[1] and "-2.83e-03 rad" in lines[1]
    assert out.exists()
