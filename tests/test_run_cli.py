"""``ptlum run``: its files, its exit statuses, and what an interruption leaves."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from terminal import popen_as_from_a_terminal

from ptlum.experiments import cli, run
from ptlum.experiments.logs import read_run_log
from ptlum.experiments.paper import paper_config


def _config(tmp_path, **replacements) -> Path:
    text = (paper_config("sim3_pa")).read_text()
    for old, new in replacements.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


def test_run_writes_plan_summary_log_and_figure(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["run", str(paper_config("sim3_pa")), "--out", str(out), "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["log.mcap", "plan.json", "run.png",
                                                      "summary.json"]
    summary = json.loads((out / "summary.json").read_text())
    for key in ("plant", "at_tf", "final", "target", "terminal_error", "peak_abs_tau",
                "peak_abs_dq", "settling_time", "cosim_wall_s",
                "continuous_reference_max_abs_diff"):
        assert key in summary
    assert summary["plant"] == "native"
    log = read_run_log(out / "log.mcap")
    assert log.attachments["plan.json"][1] == (out / "plan.json").read_bytes()
    assert "terminal error" in capsys.readouterr().out


def test_replaying_a_plan_gives_the_same_run(tmp_path):
    first, second = tmp_path / "a", tmp_path / "b"
    config = str(paper_config("sim3_pa"))
    assert cli.main(["run", config, "--out", str(first), "--no-continuous", "--quiet"]) == 0
    assert cli.main(["run", config, "--plan", str(first / "plan.json"), "--out", str(second),
                     "--no-continuous", "--quiet"]) == 0
    a = json.loads((first / "summary.json").read_text())
    b = json.loads((second / "summary.json").read_text())
    assert a["final"] == b["final"] and a["peak_abs_tau"] == b["peak_abs_tau"]


def test_plan_for_another_task_is_refused(tmp_path, capsys):
    assert cli.main(["plan", str(paper_config("sim3_pa")), "--out", str(tmp_path / "p.json"),
                     "--quiet"]) == 0
    status = cli.main(["run", str(paper_config("sim1_pa")), "--plan", str(tmp_path / "p.json"),
                       "--out", str(tmp_path / "out")])
    assert status == 2
    assert "plan was made for" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def _assert_one_line_error(capsys, message):
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_unknown_plant_implementation_exits_2(tmp_path, capsys):
    out = tmp_path / "out"
    # argparse's own usage error, returned as the exit status
    assert cli.main(["run", str(paper_config("sim3_pa")), "--out", str(out), "--plant",
                     "simulink"]) == 2
    _assert_one_line_error(capsys, "invalid choice: 'simulink'")
    assert not out.exists()


def test_missing_fmu_exits_2(tmp_path, capsys):
    out = tmp_path / "out"
    status = cli.main(["run", str(paper_config("sim3_pa")), "--out", str(out), "--plant",
                       "fmu-cs", "--fmu", str(tmp_path / "absent.fmu"), "--quiet"])
    assert status == 2
    _assert_one_line_error(capsys, f"--fmu {tmp_path / 'absent.fmu'}: no such file")
    assert list(tmp_path.iterdir()) == []   # refused before any work: nothing written
    status = cli.main(["run", str(paper_config("sim3_pa")), "--out", str(out), "--plant",
                       "native", "--fmu", str(tmp_path / "absent.fmu"), "--quiet"])
    assert status == 2
    _assert_one_line_error(capsys, "--fmu applies to the fmu-cs and fmu-me plants")


@pytest.mark.parametrize(("old", "new", "culprit"), [
    ('implementation = "native"', 'implementation = "simulink"', "plant.implementation"),
    ("mu = 0.23", "mu = nan", "controller.mu"),
    ("max_step = 1e-3", "max_step = 1e-3\nfmi_version = 4", "plant.fmi_version"),
    ("max_step = 1e-3", "max_step = 1e-3\nb2 = -0.1", "plant.b2"),
])
def test_bad_config_exits_2_naming_the_key(tmp_path, capsys, old, new, culprit):
    config = _config(tmp_path, **{old: new})
    status = cli.main(["run", str(config), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2 and culprit in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_fmi_3_runs_the_same_as_fmi_2_from_the_config_or_the_command_line(tmp_path):
    # One C model behind both FMI layers, the same RK4 steps: the runs agree bit for bit.
    finals = []
    for extra, version in ((["--fmi-version", "2"], 2), (["--fmi-version", "3"], 3),
                           ([], 3)):
        config = _config(tmp_path, **({"max_step = 1e-3": "max_step = 1e-3\nfmi_version = 3"}
                                      if not extra else {}))
        out = tmp_path / f"run-{len(finals)}"
        assert cli.main(["run", str(config), "--plant", "fmu-cs", "--out", str(out),
                         "--no-continuous", "--quiet", *extra]) == 0
        summary = json.loads((out / "summary.json").read_text())
        finals.append((summary["final"], summary["peak_abs_tau"]))
        assert summary["fmi_version"] == version
    assert finals[0] == finals[1] == finals[2]


def test_friction_from_the_config_acts_the_same_in_native_and_fmu_cs(tmp_path):
    finals = {}
    for plant in ("native", "fmu-cs"):
        config = _config(tmp_path, **{"max_step = 1e-3":
                                      "max_step = 1e-3\nb1 = 0.02\nb2 = 0.01\ncf1 = 0.01"})
        out = tmp_path / plant
        assert cli.main(["run", str(config), "--plant", plant, "--out", str(out),
                         "--no-continuous", "--quiet"]) == 0
        finals[plant] = json.loads((out / "summary.json").read_text())["final"]
    clean = tmp_path / "clean"
    assert cli.main(["run", str(_config(tmp_path)), "--out", str(clean), "--no-continuous",
                     "--quiet"]) == 0
    assert finals["native"] == finals["fmu-cs"]                 # bit for bit
    assert finals["native"] != json.loads((clean / "summary.json").read_text())["final"]


def _interrupt_while_logging(monkeypatch):
    from ptlum.experiments.logs import RunChannels

    real_log_steps = RunChannels.log_steps
    blocks = []

    def interrupted(self, *args, **kwargs):
        real_log_steps(self, *args, **kwargs)  # the steps really are written, then Ctrl-C
        blocks.append(1)
        raise KeyboardInterrupt

    monkeypatch.setattr(RunChannels, "log_steps", interrupted)
    return blocks


def test_interrupt_while_logging_leaves_no_folder(tmp_path, monkeypatch):
    blocks = _interrupt_while_logging(monkeypatch)
    out = tmp_path / "runs" / "deep" / "out"
    status = cli.main(["run", str(paper_config("sim3_pa")), "--out", str(out),
                       "--no-continuous", "--quiet"])
    assert status == 130 and len(blocks) == 1
    # Neither the run folder, nor the folders made for it, nor a temporary name remain.
    assert list(tmp_path.iterdir()) == []


def test_interrupting_a_rerun_keeps_the_previous_run_whole(tmp_path, monkeypatch):
    out = tmp_path / "out"
    assert cli.main(["run", str(paper_config("sim3_pa")), "--out", str(out), "--no-continuous",
                     "--quiet"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert set(before) == {"plan.json", "log.mcap", "run.png", "summary.json"}
    _interrupt_while_logging(monkeypatch)
    assert cli.main(["run", str(paper_config("sim3_pa")), "--out", str(out), "--no-continuous",
                     "--quiet"]) == 130
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_a_folder_with_foreign_files_is_not_replaced(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert cli.main(["run", str(paper_config("sim3_pa")), "--out", str(out), "--quiet"]) == 2
    _assert_one_line_error(capsys, "holds notes.txt, which ptlum did not write")
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_sigterm_stops_a_run_with_130_and_no_summary(tmp_path):
    # A long run (1000 s simulated) killed while it co-simulates.
    config = _config(tmp_path, **{"duration = 5.0": "duration = 1000.0"})
    out = tmp_path / "out"
    child = popen_as_from_a_terminal([sys.executable, "-m", "ptlum", "run", str(config),
                                      "--out", str(out), "--no-continuous", "--quiet"],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     env={**os.environ, "PYTHONUNBUFFERED": "1"})
    time.sleep(4.0)
    assert child.poll() is None, child.communicate()
    child.send_signal(signal.SIGTERM)
    _, err = child.communicate(timeout=60)
    assert child.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["case.toml"]


def test_run_result_is_importable_from_python():
    from ptlum.experiments.config import load_config

    outcome = run.run_experiment(load_config(paper_config("sim3_pa")), write_files=False,
                                 continuous=False)
    assert outcome.folder is None and outcome.files == {}
    assert outcome.summary["terminal_error"] < 1e-2


def test_inspect_recomputes_summary_json_from_the_log(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["run", str(paper_config("sim1_pa")), "--out", str(out), "--plant",
                     "fmu-cs", "--quiet"]) == 0
    capsys.readouterr()
    assert cli.main(["inspect", str(out / "log.mcap"), "--json"]) == 0
    recomputed = json.loads(capsys.readouterr().out)
    written = json.loads((out / "summary.json").read_text())
    assert recomputed["plant"] == "fmu-cs" and recomputed["name"] == "sim1_pa"
    assert recomputed == {key: written[key] for key in recomputed}
    assert {"at_tf", "final", "terminal_error", "peak_abs_tau", "settling_time"} <= set(recomputed)


def test_inspect_reports_a_truncated_log_in_one_line(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["run", str(paper_config("sim3_pa")), "--out", str(out), "--no-continuous",
                     "--quiet"]) == 0
    data = (out / "log.mcap").read_bytes()
    (out / "log.mcap").write_bytes(data[: len(data) // 2])
    capsys.readouterr()
    assert cli.main(["inspect", str(out / "log.mcap")]) == 2
    _assert_one_line_error(capsys, "corrupt or truncated")


def test_ctrl_c_after_the_run_is_complete_is_not_an_interruption(tmp_path, monkeypatch):
    from ptlum.experiments.cli import run as run_command

    def interrupted(summary):     # Ctrl-C while the finished run is being reported
        raise KeyboardInterrupt

    monkeypatch.setattr(run_command, "format_summary", interrupted)
    out = tmp_path / "out"
    assert cli.main(["run", str(paper_config("sim3_pa")), "--out", str(out), "--quiet",
                     "--no-continuous"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["log.mcap", "plan.json", "run.png",
                                                     "summary.json"]
