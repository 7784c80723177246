"""Cost of the MCAP run log against the closed loop it records (issue 6: <= 25% extra).

The script runs the sim1_pp closed loop (default 5 s at h = 1 ms, 5001
communication points) and writes its log, several times in one process, and
reports medians:

- closed loop alone: :func:`experiments.cosim.cosimulate` with the chosen
  plant (FMU Co-Simulation by default), its set-up (plant instantiation,
  reference and controller construction) excluded;
- writer alone: :func:`experiments.mcaplog.write_run_log` on the finished
  :class:`~experiments.cosim.CosimResult`, as ``ptlum run`` calls it (same
  arrays, planner history, metadata and attachments), from the call until the
  file has been renamed onto ``log.mcap``. Every repetition writes over the
  same ``log.mcap``, as a re-run into the same folder does;
- overhead: the extra wall time of a run with the log over the same run
  without it, two ways: the median of the per-repetition ratios (each writer
  call against the loop run just before it, so that both see the machine in
  the same state: its speed drifts by tens of percent over a minute here), and
  the writer median over the loop median. The target holds only if both meet it;
- file size, and kB per simulated second.

The two are timed in alternation (loop, write, loop, write, ...) so that a
change in the machine's load touches both alike. Beside wall time, the CPU time
of the process (all its threads) is shown: on a shared machine it moves less
with the other users' load, and it tells whether the writer's worker thread
overlapped the formatting (wall < CPU) or had no core to run on. Usage::

    .venv/bin/python benchmarks/bench_logging.py [--plant native|fmu-cs|fmu-me]
        [--duration 5] [--step 1e-3] [--repeats 15] [--fmu PATH] [--out DIR]

A second table times the whole of ``ptlum run --plan`` (``run_experiment``
with a given plan: plant set-up, closed loop, summary, figure) with and
without its log, interleaved likewise: the overhead a user of the command sees.

The writer's work runs on two worker threads beside the main thread
(:mod:`experiments.mcap_records`), so its wall time depends on the second core
being free. Exit status 1 when either overhead figure is above the target.
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ptlum.experiments.cosim import CosimResult, cosimulate  # noqa: E402
from ptlum.experiments.logs.mcaplog import write_run_log  # noqa: E402
from ptlum.experiments.paper import paper_case  # noqa: E402
from ptlum.plant import NativePlant  # noqa: E402
from ptlum.smc import Reference, controller_system  # noqa: E402

TARGET_OVERHEAD = 0.25
CASE_NAME = "sim1_pp"
# What a planned run passes beside the arrays: a planner history of a typical
# length, and the config and plan files as attachments.
PLANNER_HISTORY = [(i, 1.0 / (i + 1), 40 * (i + 1)) for i in range(60)]
ATTACHMENTS = {"config.toml": ("application/toml", b"[case]\nname = 'sim1_pp'\n" * 20),
               "plan.json": ("application/json", b'{"p": [1.428, 0.86]}' * 20)}


def make_plant(implementation: str, case, fmu_path: Path | None):
    """The plant to run the closed loop on (a context manager)."""
    if implementation == "native":
        return contextlib.nullcontext(NativePlant(case.system, case.params))
    from ptlum.fmu import make_plant as make_fmu_plant

    return make_fmu_plant(implementation, case.params, case.system, max_step=1e-3,
                          fmu_path=fmu_path)


def write_log(path: Path, result: CosimResult, case) -> Path:
    """Write ``result``'s log the way ``ptlum run`` does."""
    metadata = {"case": case.name, "plant_implementation": result.plant,
                "config": f"experiments/paper/{case.name}.toml", "seed": "1",
                "git_revision": "0" * 40}
    return write_run_log(path, time=result.time, state=result.state, control=result.control,
                         reference=result.reference, params=case.params, target=case.qd,
                         tf=case.tf, system=case.system, planner_history=PLANNER_HISTORY,
                         metadata=metadata, attachments=ATTACHMENTS)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plant", choices=("native", "fmu-cs", "fmu-me"), default="fmu-cs")
    parser.add_argument("--duration", type=float, default=5.0, help="simulated seconds")
    parser.add_argument("--step", type=float, default=1e-3, help="communication step (s)")
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--fmu", type=Path, default=None, help="FMU (default: ensure_fmu())")
    parser.add_argument("--out", type=Path, default=None,
                        help="folder for log.mcap (default: a temporary folder)")
    args = parser.parse_args(argv)

    case = paper_case(CASE_NAME)
    reference = Reference(case.system, case.table3, case.tf, case.q0)
    controller = controller_system(case.system, case.params, case.gains)
    loop_s, write_s, loop_cpu_s, write_cpu_s = [], [], [], []
    with contextlib.ExitStack() as stack:
        folder = args.out or Path(stack.enter_context(tempfile.TemporaryDirectory()))
        path = folder / "log.mcap"
        plant = stack.enter_context(make_plant(args.fmu, case, args.plant))
        # One untimed round first: imports, FMU load, caches and the file's first creation.
        result = cosimulate(plant, controller, reference, case.q0, step=args.step,
                            duration=args.duration)
        write_log(path, result, case)
        for _ in range(args.repeats):
            start, start_cpu = time.perf_counter(), time.process_time()
            result = cosimulate(plant, controller, reference, case.q0, step=args.step,
                                duration=args.duration)
            loop_s.append(time.perf_counter() - start)
            loop_cpu_s.append(time.process_time() - start_cpu)
            start, start_cpu = time.perf_counter(), time.process_time()
            write_log(path, result, case)
            write_s.append(time.perf_counter() - start)
            write_cpu_s.append(time.process_time() - start_cpu)
        size = path.stat().st_size

    loop, write = statistics.median(loop_s), statistics.median(write_s)
    loop_cpu, write_cpu = statistics.median(loop_cpu_s), statistics.median(write_cpu_s)
    ratios = [w / c for w, c in zip(write_s, loop_s, strict=True)]
    paired = statistics.median(ratios)
    overhead = max(paired, write / loop)
    steps = result.time.size
    print(f"logging overhead: {CASE_NAME}, plant {args.plant}, {args.duration:g} s at "
          f"h = {args.step:g} s ({steps} steps), median of {args.repeats} repetitions")
    rows = [
        ("closed loop alone (cosimulate), wall", f"{1e3 * loop:8.1f} ms",
         f"min {1e3 * min(loop_s):.1f}, max {1e3 * max(loop_s):.1f}; "
         f"CPU {1e3 * loop_cpu:.1f} ms"),
        ("writer alone (write_run_log, incl. rename), wall", f"{1e3 * write:8.1f} ms",
         f"min {1e3 * min(write_s):.1f}, max {1e3 * max(write_s):.1f}; "
         f"CPU {1e3 * write_cpu:.1f} ms"),
        ("overhead, median of paired ratios, wall", f"{100 * paired:8.1f} %",
         f"min {100 * min(ratios):.1f}, max {100 * max(ratios):.1f}"),
        ("overhead, writer median / loop median, wall", f"{100 * write / loop:8.1f} %",
         f"target <= {100 * TARGET_OVERHEAD:.0f} % (both): "
         f"{'met' if overhead <= TARGET_OVERHEAD else 'NOT met'}; "
         f"CPU {100 * write_cpu / loop_cpu:.1f} %"),
        ("log.mcap size", f"{size / 1e3:8.1f} kB", f"{size} bytes"),
        ("size per simulated second", f"{size / 1e3 / args.duration:8.1f} kB/s", ""),
    ]
    width = max(len(name) for name, _, _ in rows)
    for name, value, note in rows:
        print(f"  {name:<{width}}  {value}  {note}".rstrip())
    whole_run(args.plant, args.repeats, args.fmu)
    return 0 if overhead <= TARGET_OVERHEAD else 1


def whole_run(implementation: str, repeats: int, fmu_path: Path | None) -> None:
    """Time run_experiment (the command's function) with and without its log."""
    from ptlum.experiments.config import load_config
    from ptlum.experiments.planning import plan_experiment as plan
    from ptlum.experiments.run import run_experiment

    config = load_config(Path(__file__).resolve().parents[1] / "experiments" / "paper"
                         / f"{CASE_NAME}.toml")
    plan_ = plan(config)
    with_log, without = [], []
    with tempfile.TemporaryDirectory() as folder:
        for k in range(repeats + 1):
            for log, samples in ((True, with_log), (False, without)):
                start = time.perf_counter()
                run_experiment(config, implementation, plan_, Path(folder) / str(log),
                               continuous=False, log=log, fmu_path=fmu_path)
                if k:  # the first round warms caches and is not counted
                    samples.append(time.perf_counter() - start)
    run_with, run_without = statistics.median(with_log), statistics.median(without)
    print(f"whole run (run_experiment with a plan, figure included), median of {repeats}: "
          f"{1e3 * run_without:.1f} ms without the log, {1e3 * run_with:.1f} ms with it: "
          f"{100 * (run_with / run_without - 1):.1f} % extra")


if __name__ == "__main__":
    sys.exit(main())
