"""Robustness sweeps on Dask (issue 7): determinism, failures as data, worker loss,
resume after Ctrl-C, and one-line usage errors.

One 2-worker LocalCluster serves the whole module; runs are 3.2 s (fmu-cs) so that
the file stays well under a minute and a half.
"""

import dataclasses
import logging
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from terminal import popen_as_from_a_terminal

from ptlum.experiments import cli
from ptlum.experiments.sweeps.config import load_sweep
from ptlum.experiments.sweeps.disturbance import TorqueNoise, band_limited_noise
from ptlum.experiments.sweeps.runner import run_sweep, sweep_client
from ptlum.experiments.sweeps.sample import make_job, run_sample
from ptlum.experiments.sweeps.table import read_results
from ptlum.fmu import ensure_fmu
from ptlum.planner import load_plan

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "experiments" / "paper" / "sim1_pp.toml"

SWEEP = """\
base = "base.toml"
samples = {samples}
seed = 3
implementation = "fmu-cs"
[vary]
"plant.m2" = {{ relative = 0.05 }}
"task.q0" = {{ absolute = 0.01 }}
[disturbance]
torque = {{ std = 0.01, bandwidth_hz = 20 }}
"""


def write_sweep(folder: Path, samples: int = 8, text: str | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    # The paper's config with a shorter run: tf = 3 s, so 3.2 s still reaches tf.
    (folder / "base.toml").write_text(
        PAPER.read_text().replace("duration = 5.0", "duration = 3.2"))
    path = folder / "sweep.toml"
    path.write_text(SWEEP.format(samples=samples) if text is None else text)
    return path


@pytest.fixture(scope="module")
def client():
    with sweep_client(workers=2) as dask_client:
        yield dask_client


def local_rows(sweep, folder: Path, samples):
    """The same samples run one by one in this process, without Dask."""
    job = make_job(sweep, load_plan(folder / "plan.json"), ensure_fmu().read_bytes())
    return [run_sample(sample, job).row for sample in samples]


def test_eight_samples_on_two_workers_equal_a_plain_loop(client, tmp_path):
    sweep = load_sweep(write_sweep(tmp_path))
    assert len(client.nthreads()) == 2
    first = run_sweep(sweep, tmp_path / "a", client=client)
    second = run_sweep(sweep, tmp_path / "b", client=client)
    table = (tmp_path / "a" / "results.csv").read_text()
    assert table == (tmp_path / "b" / "results.csv").read_text()
    rows, clean = read_results(tmp_path / "a" / "results.csv")
    assert clean and [row["sample"] for row in rows] == list(range(8))
    assert rows == first.rows == second.rows
    assert all(row["completed"] and row["failure"] == "" for row in rows)
    assert rows == local_rows(sweep, tmp_path / "a", [sweep.draw(i) for i in range(8)])
    # Each drawn value is within its spread and the draws do differ.
    m2 = np.array([row["plant.m2"] for row in rows])
    assert np.all(np.abs(m2 / 0.5 - 1) <= 0.05) and len(set(m2)) == 8


def test_a_sample_that_fails_is_a_failed_row_and_the_others_complete(client, tmp_path):
    sweep = load_sweep(write_sweep(tmp_path))
    samples = [sweep.draw(i) for i in range(8)]
    # An infinite torque is impossible: the FMU refuses it.
    samples[5] = dataclasses.replace(samples[5], disturbance=TorqueNoise(math.inf, 20.0))
    outcome = run_sweep(sweep, tmp_path / "out", client=client, samples=samples)
    rows = {row["sample"]: row for row in outcome.rows}
    assert sorted(rows) == list(range(8))
    failed = rows.pop(5)
    assert not failed["completed"] and not failed["success"]
    assert failed["terminal_error"] is None
    assert "SimulationError" in failed["failure"] and "\n" not in failed["failure"]
    assert all(row["completed"] for row in rows.values())


def test_resume_after_ctrl_c_runs_only_the_missing_samples(client, tmp_path):
    sweep_file = write_sweep(tmp_path, samples=24)
    out = tmp_path / "out"
    results = out / "results.csv"
    command = [sys.executable, "-m", "ptlum", "sweep", str(sweep_file),
               "--workers", "1", "--out", str(out), "--quiet"]
    process = popen_as_from_a_terminal(command, cwd=ROOT, stdout=subprocess.PIPE,
                                       stderr=subprocess.PIPE, text=True,
                                       start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not (results.exists() and results.read_text().count("\n") >= 4):
            assert process.poll() is None and time.monotonic() < deadline
            time.sleep(0.02)
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, stderr
    assert "interrupted" in stderr
    kept, _ = read_results(results)
    done = {row["sample"] for row in kept}
    assert 3 <= len(done) < 24
    # The interruption says how many rows were kept and how to continue.
    assert f"{len(done)} of 24 rows kept in {results}" in stderr
    assert f"continue with: ptlum sweep {sweep_file} --out {out} --resume" in stderr

    sweep = load_sweep(sweep_file)
    outcome = run_sweep(sweep, out, client=client, resume=True)
    assert sorted(outcome.ran) == sorted(set(range(24)) - done)
    rows, clean = read_results(results)
    assert clean and [row["sample"] for row in rows] == list(range(24))
    assert rows == local_rows(sweep, out, [sweep.draw(i) for i in range(24)])
    # Resuming a complete sweep runs nothing and starts no cluster.
    assert run_sweep(sweep, out, resume=True).ran == []


def test_without_resume_an_existing_table_is_refused(tmp_path, capsys):
    sweep_file = write_sweep(tmp_path)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "results.csv").write_text("sample\n")
    assert cli.main(["sweep", str(sweep_file), "--out", str(tmp_path / "out")]) == 2
    assert "--resume" in capsys.readouterr().err


@pytest.mark.parametrize("change, culprit", [
    (('"plant.m2"', '"plant.m3"'), 'unknown key vary."plant.m3"; did you mean vary."plant.m2"?'),
    (("relative = 0.05", "relative = -0.05"), "must be >= 0, got -0.05"),
    (("samples = 8", "samples = 0"), "samples must be >= 1, got 0"),
    (('base = "base.toml"', 'base = "missing.toml"'), "missing.toml does not exist"),
    (("bandwidth_hz = 20", "bandwidth_hz = 20, gain = 1"), "disturbance.torque.gain"),
])
def test_bad_sweep_configs_exit_2_with_one_line(tmp_path, capsys, change, culprit):
    old, new = change
    text = SWEEP.format(samples=8)
    assert old in text
    sweep_file = write_sweep(tmp_path, text=text.replace(old, new))
    assert cli.main(["sweep", str(sweep_file), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and culprit in err, err
    assert not (tmp_path / "out").exists()


def _worker_start():
    """What a worker has before its first task: its parent's command line and the
    environment that parent started with (numpy loaded its BLAS there), and whether the
    planner's kernels and python-control are loaded."""
    from ptlum.planner import kernel

    parent = Path(f"/proc/{os.getppid()}")
    environment = dict(entry.split(b"=", 1) for entry in
                       (parent / "environ").read_bytes().split(b"\0") if b"=" in entry)
    worker_log = logging.getLogger("distributed.worker")

    def passes(message):
        record = logging.LogRecord(worker_log.name, logging.ERROR, __file__, 0, message, (),
                                   None)
        return all(f.filter(record) for f in worker_log.filters)

    return ((parent / "cmdline").read_bytes().replace(b"\0", b" ").decode(),
            environment.get(b"OPENBLAS_NUM_THREADS"), kernel._compile_seconds is not None,
            "control" in sys.modules,
            (passes("Failed to communicate with scheduler during heartbeat."),
             passes("Worker stream died during communication")))


@pytest.mark.skipif(not Path("/proc/self/cmdline").exists(), reason="reads /proc (Linux)")
def test_local_workers_are_forked_with_the_simulation_stack_and_kernels_loaded():
    # A new cluster, so that no task has run on its worker yet.
    with sweep_client(workers=1) as fresh:
        [(parent, blas_threads, kernels_loaded, control_loaded, logged)] = \
            fresh.run(_worker_start).values()
    assert "multiprocessing.forkserver" in parent and "worker_preload" in parent, parent
    assert kernels_loaded
    # Every sample builds python-control systems: imported before the fork, not by
    # each worker on its first sample.
    assert control_loaded
    # Dask's pre-spawn environment reached the forkserver before numpy loaded: one BLAS
    # thread per worker, as a spawned worker has (two threads each made two workers on
    # two cores contend: 2.3 times as long a robustness run).
    assert blas_threads == os.environ.get("OPENBLAS_NUM_THREADS", "1").encode()
    # A closing cluster's failed heartbeat is not printed (two tracebacks after a run
    # that succeeded); every other worker error still is.
    assert logged == (False, True)


def test_draws_depend_on_seed_and_index_only(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path))
    assert sweep.draw(6) == sweep.draw(6)
    reseeded = dataclasses.replace(sweep, seed=4)
    assert reseeded.draw(6).values != sweep.draw(6).values
    # Dropping a varied parameter leaves the others' draws alone.
    fewer = dataclasses.replace(sweep, vary=sweep.vary[1:])
    assert dict(fewer.draw(6).values)["task.q0.q1"] == dict(sweep.draw(6).values)["task.q0.q1"]
    noise = band_limited_noise(np.random.default_rng(0), 4001, 1e-3, 0.5, 10.0)
    assert math.isclose(noise.std(), 0.5)
    freqs = np.fft.rfftfreq(4001, 1e-3)
    assert np.abs(np.fft.rfft(noise))[freqs > 10.0].max() < 1e-9


def test_a_worker_killed_during_a_task_still_gives_a_complete_table(client, tmp_path):
    # Last in the file: the cluster loses a worker (its nanny starts a new one).
    sweep = load_sweep(write_sweep(tmp_path, samples=16))
    pids = client.run(os.getpid)
    first_row = threading.Event()
    outcome = {}

    def sweep_in_background():
        outcome["value"] = run_sweep(sweep, tmp_path / "out", client=client,
                                     on_row=lambda row: first_row.set())

    runner = threading.Thread(target=sweep_in_background)
    runner.start()
    killed = None
    try:
        assert first_row.wait(60)
        deadline = time.monotonic() + 30
        while killed is None and time.monotonic() < deadline:
            busy = [address for address, keys in client.processing().items()
                    if any(str(key).startswith("ptlum-sample-") for key in keys)]
            if busy:
                killed = pids[busy[0]]
                os.kill(killed, signal.SIGKILL)
            else:
                time.sleep(0.005)
    finally:
        runner.join(120)
    assert killed is not None and not runner.is_alive()
    rows = outcome["value"].rows
    assert [row["sample"] for row in rows] == list(range(16))
    assert all(row["completed"] and row["failure"] == "" for row in rows)
    assert killed not in client.run(os.getpid).values()


def test_a_sample_s_log_is_a_run_log_of_the_true_plant(tmp_path):
    from ptlum.experiments.logs import read_run_log
    from ptlum.experiments.sweeps.sample import plan_for

    sweep = load_sweep(write_sweep(tmp_path), implementation="native")
    sample = sweep.draw(3)
    plan = plan_for(sweep.base)
    outcome = run_sample(sample, make_job(sweep, plan, write_log=True))
    path = tmp_path / "sample.mcap"
    path.write_bytes(outcome.log)
    log = read_run_log(path)
    info = log.info
    # The same keys, with the same meanings, as a run's log; the sample's own beside them.
    assert info["config"] == sweep.base.source and info["seed"] == str(plan.seed)
    assert info["case"] == sweep.base.name and info["sweep_sample"] == "3"
    assert info["sweep_seed"] == str(sweep.seed) and "git_revision" in info
    assert log.params == sample.plant != sweep.base.params
    assert set(log.attachments) == {"config.toml", "plan.json", "sample.json"}
    assert log.time.size == 3201 and outcome.row["completed"]     # 3.2 s at 1 ms
