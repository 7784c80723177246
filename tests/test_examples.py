"""The scripts of examples/ run, each in a fresh process, and do what they say.

Each test runs one script as a user would (``python examples/NAME.py --out DIR``, from
the repository's root, so that the FMU is the one ``build/`` keeps) and checks what it
printed against what it wrote.
"""

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def run_example(name: str, out: Path) -> str:
    """Run examples/NAME.py --out OUT; return its stdout (the test fails on exit != 0)."""
    script = EXAMPLES / f"{name}.py"
    done = subprocess.run([sys.executable, str(script), "--out", str(out)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"{script.name} exited {done.returncode}:\n{done.stderr}"
    assert f"output in {out}" in done.stdout
    return done.stdout


def number(text: str, pattern: str) -> float:
    """The number after ``pattern`` (a regular expression) in ``text``."""
    found = re.search(pattern + r"\s*([-+0-9.eE]+|nan|inf)", text)
    assert found, f"{pattern!r} not in the output:\n{text}"
    return float(found.group(1))


def test_every_example_is_listed_and_tested():
    scripts = sorted(p.stem for p in EXAMPLES.glob("*.py"))
    readme = (EXAMPLES / "README.md").read_text()
    tests = Path(__file__).read_text()
    for name in scripts:
        source = (EXAMPLES / f"{name}.py").read_text()
        assert source.startswith('"""') and 'if __name__ == "__main__":' in source, name
        assert f"{name}.py" in readme, f"{name}.py is not in examples/README.md"
        assert f'run_example("{name}"' in tests, f"{name}.py has no test"


def test_plan_and_simulate(tmp_path):
    out = run_example("plan_and_simulate", tmp_path)
    # The paper's claim for sim1_pp: both joints within 2e-3 rad by tf, |tau_a| < 3 N m.
    assert number(out, r"terminal error at tf = 3 s:") < 2e-3
    assert number(out, r"peak \|tau_a\|:") < 3.0
    assert number(out, r"plan: h =") < 5e-4
    trajectory = np.loadtxt(tmp_path / "trajectory.csv", delimiter=",", skiprows=1)
    assert trajectory.shape == (5001, 7)            # 5 s at 1 ms, t + 4 states + 2 torques
    assert np.all(np.abs(trajectory[-1, 1:3] - [2.01, 0.94]) < 2e-3)
    assert json.loads((tmp_path / "plan.json").read_text())["system"] == "pendubot"


def test_swap_the_plant(tmp_path):
    out = run_example("swap_the_plant", tmp_path)
    # fmu-cs is the native stepper's twin in C: not one bit differs along the trajectory.
    assert number(out, r"fmu-cs .*max \|x - x_native\| =") == 0.0
    assert number(out, r"fmu-me .*max \|x - x_native\| =") < 1e-4
    finals = np.loadtxt(tmp_path / "final_states.csv", delimiter=",")
    assert finals.shape == (3, 4) and np.array_equal(finals[0], finals[1])
    # A 10 % heavier passive link than the model: the landing error grows by far.
    nominal = number(out, r"true m2 = 0\.500 kg .*terminal error =")
    heavier = number(out, r"true m2 = 0\.550 kg .*terminal error =")
    assert nominal < 2e-3 and heavier > 10 * nominal


def test_closed_loop_python_control(tmp_path):
    out = run_example("closed_loop_python_control", tmp_path)
    assert "outputs: ['q1', 'q2', 'dq1', 'dq2', 'tau1', 'tau2', 'S', 'e', 'de']" in out
    # Without the hold and with tight tolerances the loop lands on the target itself.
    assert number(out, r"DOP853, rtol 1e-9 .*max \|q - qd\| =") < 1e-6
    assert number(out, r"peak \|tau1\| \(continuous\):") < 3.0
    with np.load(tmp_path / "closed_loop.npz") as saved:
        assert saved["outputs"].shape == (9, len(saved["time"]))
        assert saved["labels"].tolist()[:2] == ["q1", "q2"]


def test_read_a_log(tmp_path):
    out = run_example("read_a_log", tmp_path)
    run = tmp_path / "run"
    assert {p.name for p in run.iterdir()} == {"plan.json", "log.mcap", "run.png",
                                               "summary.json"}
    assert "bit for bit: True" in out
    summary = json.loads((run / "summary.json").read_text())
    # The summary recomputed from the log is the one the run wrote (printed to 4 digits).
    assert number(out, r"terminal error:") == float(f"{summary['terminal_error']:.3e}")
    plot = tmp_path / "log_plot.png"
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and plot.stat().st_size > 10_000
    assert f"plot: {plot}" in out


def test_small_sweep(tmp_path):
    out = run_example("small_sweep", tmp_path)
    with open(tmp_path / "sweep" / "results.csv", newline="") as table:
        rows = list(csv.DictReader(table))
    assert [int(row["sample"]) for row in rows] == list(range(16))
    assert all(row["completed"] == "True" for row in rows)
    successes = sum(row["success"] == "True" for row in rows)
    assert f"success (terminal error <= 0.01): {successes}/16" in out
    assert {"plan.json", "sweep.json"} <= {p.name for p in (tmp_path / "sweep").iterdir()}


def test_optimal_plans(tmp_path):
    out = run_example("optimal_plans", tmp_path)
    # Each optimum wins at its own measure, and the least time is shorter than tf.
    rows = {line.split()[0]: [float(v) for v in line.split()[1:]] for line in out.splitlines()
            if line.split() and line.split()[0] in ("land", "peak_torque", "effort", "time")}
    assert set(rows) == {"land", "peak_torque", "effort", "time"}
    assert rows["peak_torque"][1] == min(row[1] for row in rows.values())
    assert rows["effort"][2] == min(row[2] for name, row in rows.items() if name != "time")
    assert rows["time"][0] < 3.0 and rows["time"][1] <= 3.0 * (1 + 1e-3)
    assert (tmp_path / "objectives.png").stat().st_size > 10_000
