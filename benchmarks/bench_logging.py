"""What the run log costs the user, side by side with the writer it replaced.

Two measures, each in fresh processes, for the current writer (foxglove-sdk) and for the
hand-framed writer with its numba record assembler that it replaced (the tree of
``BASELINE_REVISION``, unpacked from this repository's git history into a temporary
folder and run there):

1. **Whole command.** The wall time of a whole ``ptlum run CONFIG --plan PLAN`` process
   (imports, plant set-up, closed loop, summary, figure, the folder written), with the
   log and without it, interleaved (with, without, with, ...) so that a change in the
   machine's load touches both alike. "Without" is the same command with
   ``run_experiment(log=False)``, patched in by this script only. Reported: both
   medians, and the log's share of the whole command two ways: the wall time spent in
   the run's own log call (``_write_log``: the writer's import, the log, the rename),
   timed inside each process with the log, over that process's wall time (precise);
   and the median of the paired differences of whole processes over the run without
   the log (what a stopwatch sees, but a 2 s process here jitters by +-10 %, more than
   the log costs). Target (issue 11): at most 5 %, held on the first.
2. **First log in a fresh process.** A process that has imported what a run imports
   before it logs (``ptlum.experiments.run``: the planner, the controller, the
   plants) and holds the run's arrays times the import of the log writer and the
   writing of one 5 s log. Target: at most 150 ms.

Case sim1_pp, fmu-cs plant, 5 s at 1 ms (5001 steps). Usage::

    .venv/bin/python benchmarks/bench_logging.py [--repeats 7] [--no-baseline]

Exit status 1 when a target of the current writer is missed.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The last revision with the hand-framed MCAP writer (experiments/mcap_records.py).
BASELINE_REVISION = "8a8d509"
CASE = "sim1_pp"
TARGET_OVERHEAD = 0.05
TARGET_FIRST_LOG_S = 0.150


class Tree:
    """How to run one version of ptlum: its interpreter, folder, module names."""

    def __init__(self, name: str, folder: Path, config: Path, cli: str, run_module: str,
                 cli_run_module: str, writer: str, pythonpath: str | None, log_timer: str):
        self.name, self.folder, self.config, self.cli = name, folder, config, cli
        self.run_module, self.cli_run_module, self.writer = run_module, cli_run_module, writer
        self.pythonpath = pythonpath
        self.log_timer = log_timer      # code that adds the log's own wall time to spent[0]

    def env(self) -> dict:
        import os

        env = dict(os.environ)
        if self.pythonpath:
            env["PYTHONPATH"] = self.pythonpath
        return env

    def python(self, code: str, timeout: float = 600) -> subprocess.CompletedProcess:
        done = subprocess.run([sys.executable, "-c", code], cwd=self.folder, env=self.env(),
                              capture_output=True, text=True, timeout=timeout)
        if done.returncode != 0:
            raise RuntimeError(f"{self.name}: {done.stderr.strip()[-2000:]}")
        return done


# The current run logs in three calls: open_run_log (the writer's import, its file and
# channels), RunChannels.log_steps (the messages) and RunLogWriter.close (metadata,
# attachments, the rename). The log modules load inside the first, so the others are
# wrapped from there: importing them here would take their import out of the timing.
_CURRENT_LOG_TIMER = """
import ptlum.experiments.run as r
def timed(f):
    def call(*a, **k):
        t = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            spent[0] += time.perf_counter() - t
    return call
def first(*a, _open=r.open_run_log, **k):
    t = time.perf_counter()
    writer = _open(*a, **k)
    from ptlum.experiments.logs.channels import RunChannels
    from ptlum.experiments.logs.writer import RunLogWriter
    RunChannels.log_steps = timed(RunChannels.log_steps)
    RunLogWriter.close = timed(RunLogWriter.close)
    spent[0] += time.perf_counter() - t
    return writer
r.open_run_log = first
"""
# The hand-framed writer logged in one call.
_BASELINE_LOG_TIMER = """
import experiments.run as r
def timed(*a, _write=r._write_log, **k):
    t = time.perf_counter()
    try:
        return _write(*a, **k)
    finally:
        spent[0] += time.perf_counter() - t
r._write_log = timed
"""


def _current(tmp: Path) -> Tree:
    from ptlum.experiments.paper import paper_config

    return Tree("foxglove-sdk writer (current)", tmp, paper_config(CASE),
                "ptlum.experiments.cli", "ptlum.experiments.run", "ptlum.experiments.cli.run",
                "ptlum.experiments.logs", None, _CURRENT_LOG_TIMER)


def _baseline(tmp: Path) -> Tree | None:
    folder = tmp / "baseline"
    folder.mkdir()
    archive = subprocess.run(["git", "archive", BASELINE_REVISION], cwd=ROOT,
                             capture_output=True)
    if archive.returncode != 0:
        print(f"baseline {BASELINE_REVISION} is not in this clone's history: "
              f"{archive.stderr.decode().strip()}; only the current writer is measured")
        return None
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive.stdout, check=True)
    return Tree(f"hand-framed writer ({BASELINE_REVISION})", folder,
                folder / "experiments" / "paper" / f"{CASE}.toml", "experiments.cli",
                "experiments.run", "experiments.run", "experiments.mcaplog", str(folder),
                _BASELINE_LOG_TIMER)


def _command(tree: Tree, plan: Path, out: Path, log: bool) -> str:
    if log:   # time the run's own log calls, and report them on stderr's last line
        patch = f"import time\nspent = [0.0]\n{tree.log_timer}\n"
    else:
        patch = (f"import functools, {tree.cli_run_module} as m\n"
                 f"m.run_experiment = functools.partial(m.run_experiment, log=False)\n")
    report = "print(spent[0], file=sys.stderr)\n" if log else ""
    return (f"import sys\n{patch}from {tree.cli} import main\n"
            f"code = main(['run', {str(tree.config)!r}, '--plan', {str(plan)!r}, "
            f"'--out', {str(out)!r}, '--plant', 'fmu-cs', '--quiet'])\n{report}"
            f"sys.exit(code)")


def whole_command(tree: Tree, tmp: Path, repeats: int) -> dict:
    plan = tmp / f"{tree.folder.name}-plan.json"
    tree.python(f"import sys; from {tree.cli} import main; sys.exit(main(['plan', "
                f"{str(tree.config)!r}, '--out', {str(plan)!r}, '--quiet']))")
    with_log, without, shares = [], [], []
    for k in range(repeats + 1):
        for log, samples in ((True, with_log), (False, without)):
            out = tmp / f"{tree.folder.name}-run-{log}"
            start = time.perf_counter()
            done = tree.python(_command(tree, plan, out, log))
            elapsed = time.perf_counter() - start
            if k:   # the first round warms the disk caches and compiled-code caches
                samples.append(elapsed)
                if log:
                    shares.append(float(done.stderr.strip().splitlines()[-1]) / elapsed)
            if log and k == repeats:
                size = (out / "log.mcap").stat().st_size
            shutil.rmtree(out, ignore_errors=True)
    differences = [a - b for a, b in zip(with_log, without, strict=True)]
    base = statistics.median(without)
    return {"with": statistics.median(with_log), "without": base,
            "share": statistics.median(shares),
            "difference": statistics.median(differences) / base,
            "spread": statistics.quantiles(differences, n=4), "size": size}


_FIRST_LOG = """
import json, sys, time
import numpy as np
data = np.load({arrays!r})
import {run_module}          # what a run has imported before it logs
start = time.perf_counter()
from {writer} import write_run_log
from {plant} import PlantParams
write_run_log({path!r}, time=data["time"], state=data["state"],
              control={{k: data[k] for k in ("tau1", "tau2", "S", "e", "de")}},
              reference={{k: data[k] for k in ("q_a_ref", "dq_a_ref", "ddq_a_ref", "q_p",
                                               "dq_p")}},
              params=PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267), target=(2.01, 0.94),
              tf=3.0, system="pendubot", planner_history=[[1, 0.1, 100]] * 40,
              metadata={{"case": "sim1_pp", "plant_implementation": "fmu-cs"}})
print(json.dumps(time.perf_counter() - start))
"""


def first_log(tree: Tree, arrays: Path, tmp: Path, repeats: int) -> float:
    plant = "ptlum.plant" if tree.pythonpath is None else "plant"
    code = _FIRST_LOG.format(arrays=str(arrays), run_module=tree.run_module,
                             writer=tree.writer, plant=plant,
                             path=str(tmp / f"{tree.folder.name}-first.mcap"))
    tree.python(code)   # warm the disk and the compiled-code caches
    return statistics.median(json.loads(tree.python(code).stdout) for _ in range(repeats))


def _run_arrays(tmp: Path) -> Path:
    """The arrays of a real sim1_pp run (fmu-cs), saved for the first-log processes."""
    import numpy as np

    from ptlum.experiments.paper import paper_case
    from ptlum.experiments.planning import plan_experiment
    from ptlum.experiments.run import simulate

    config = paper_case(CASE).config
    result = simulate(config, plan_experiment(config), "fmu-cs")
    path = tmp / "arrays.npz"
    np.savez(path, time=result.time, state=result.state, **result.control,
             **result.reference)
    return path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=9,
                        help="timed repetitions of each measure (default 9)")
    parser.add_argument("--no-baseline", action="store_true",
                        help="measure the current writer only")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        arrays = _run_arrays(tmp)
        trees = [_current(tmp)]
        if not args.no_baseline and (baseline := _baseline(tmp)) is not None:
            trees.append(baseline)
        for tree in trees:
            print(f"measuring {tree.name} ...", file=sys.stderr, flush=True)
            whole = whole_command(tree, tmp, args.repeats)
            rows.append((tree.name, whole, first_log(tree, arrays, tmp, args.repeats)))
    print(f"\nsim1_pp, fmu-cs, 5 s at 1 ms; medians of {args.repeats} fresh processes each\n")
    print("| writer | `ptlum run --plan` without log (s) | with log (s) | log's share of "
          "the command, timed inside it (target <= 5 %) | paired difference of whole "
          "processes (quartiles) | first log in a fresh process, imports included (ms, "
          "target <= 150) | log.mcap (kB) |")
    print("|---|---|---|---|---|---|---|")
    for name, whole, first in rows:
        low, _, high = whole["spread"]
        print(f"| {name} | {whole['without']:.3f} | {whole['with']:.3f} | "
              f"{100 * whole['share']:.1f} % | {100 * whole['difference']:+.1f} % "
              f"({1e3 * low:+.0f} .. {1e3 * high:+.0f} ms) | {1e3 * first:.0f} | "
              f"{whole['size'] / 1e3:.0f} |")
    _, current, current_first = rows[0]
    met = current["share"] <= TARGET_OVERHEAD and current_first <= TARGET_FIRST_LOG_S
    if len(rows) > 1:
        _, old, old_first = rows[1]
        print(f"\nfirst log: {old_first / current_first:.1f}x faster than the writer it "
              f"replaced; whole command with log: {old['with'] / current['with']:.2f}x")
    print(f"\ntargets {'met' if met else 'NOT met'}")
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
