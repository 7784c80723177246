"""What one run of the robustness benchmark costs with ``passive = "replan"``, and where.

The benchmark's 722 runs are 8 s closed-loop simulations at 1 ms; with replan each step
also runs the supervisor (identifier, observer, the model's refresh, the recovery line)
and a few re-plans. This script times a seeded sample of the benchmark's own runs in one
process, each with replan and open loop (the same run without the supervisor, the
baseline), and splits the replan time into its parts by timing the functions each step
calls. Usage::

    .venv/bin/python benchmarks/bench_replan_run.py [CONFIG] [--runs 40] [--seed 0]

CONFIG is a paper config (default sim1_pp); replan is switched on for it. The table:
mean seconds per run by category, replan against open loop; then the parts, as a share
of the replan time and in microseconds per step. ``ptlum robustness`` on 2 workers takes
about (runs x mean) / 2 / 0.78-0.87: two simulations sharing this 2-core machine each
run slower than one alone (sim1_pp: 540 s measured for 722 runs at 1.16 s alone, 391 s
at 0.94 s, 225 s at 0.49 s).
"""

from __future__ import annotations

import argparse
import collections
import random
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _replan_config(path: Path, folder: Path) -> Path:
    # A passive key the config already sets gives way (TOML refuses a key set twice).
    text = re.sub(r"^passive\s*=.*$\n?", "", path.read_text(), flags=re.M)
    text, count = re.subn(r"^\[controller\]$", '[controller]\npassive = "replan"', text,
                          flags=re.M)
    if count != 1:
        sys.exit(f"{path}: no [controller] table to switch to replan")
    target = folder / f"{path.stem}_replan.toml"
    target.write_text(text)
    return target


class _Timers:
    """Seconds spent in each wrapped function (nested ones counted in their own too)."""

    def __init__(self):
        self.seconds = collections.Counter()
        self.labels = []                        # in the order wrapped: the table's
        self._patched = []

    def wrap(self, owner, name: str, label: str) -> None:
        original = getattr(owner, name)
        seconds = self.seconds

        def timed(*args, **kwargs):
            started = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                seconds[label] += time.perf_counter() - started

        setattr(owner, name, timed)
        self.labels.append(label)
        self._patched.append((owner, name, original))

    def restore(self) -> None:
        for owner, name, original in reversed(self._patched):
            setattr(owner, name, original)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", nargs="?", default=str(ROOT / "experiments" / "paper" /
                                                          "sim1_pp.toml"))
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    from ptlum.experiments import robustness
    from ptlum.experiments.config import load_config
    from ptlum.experiments.planning import plan_experiment
    from ptlum.planner import plan_text

    open_path = Path(args.config).resolve()
    with tempfile.TemporaryDirectory() as folder:
        replan_path = _replan_config(open_path, Path(folder))
        config = load_config(replan_path)
        tau_bound = config.planner.tau_max
        plan = plan_text(plan_experiment(config))
        runs = robustness.robustness_runs(tau_bound)
        sample = random.Random(args.seed).sample(runs, min(args.runs, len(runs)))

        def one(path, run):
            started = time.perf_counter()
            robustness._simulate_one(str(path), plan, "native", tau_bound, run)
            return time.perf_counter() - started

        one(replan_path, sample[0])                 # compiled kernels loaded, caches warm
        one(open_path, sample[0])
        from ptlum.plant.identification import MomentumIdentifier
        from ptlum.plant.imperfect import ImperfectPlant
        from ptlum.plant.observer import KalmanObserver
        from ptlum.smc import iosys, replan, routine

        timers = _Timers()
        timers.wrap(ImperfectPlant, "step", "plant step")
        timers.wrap(iosys, "_controller_output", "controller law (compiled)")
        timers.wrap(routine, "step", "supervisor routine (compiled: identifier sample, "
                    "observer step, line at rest, hold test)")
        timers.wrap(routine, "output", "supervisor output (compiled)")
        timers.wrap(KalmanObserver, "refresh", "observer gains and levels")
        timers.wrap(KalmanObserver, "_solved", "  of which gains (Riccati equation, scipy)")
        timers.wrap(MomentumIdentifier, "estimate_of", "identifier estimate")
        timers.wrap(replan, "plan_task", "re-plan searches")
        by_category = collections.defaultdict(lambda: ([], []))
        replan_total = 0.0
        for run in sample:                          # interleaved: drift hits both alike
            seconds = one(replan_path, run)
            replan_total += seconds
            by_category[run.category][0].append(seconds)
        timers.restore()
        for run in sample:
            by_category[run.category][1].append(one(open_path, run))

    steps = len(sample) * round(robustness.DURATION / config.simulation.step)
    print(f"{open_path.stem}: {len(sample)} runs of the benchmark's grid (seed "
          f"{args.seed}), one process, 8 s at {config.simulation.step * 1e3:g} ms each\n")
    print("| category | runs | replan s/run | open loop s/run | ratio |")
    print("|---|---|---|---|---|")
    for category in robustness.CATEGORIES:
        if category not in by_category:
            continue
        closed, open_ = (statistics.mean(v) for v in by_category[category])
        print(f"| {category} | {len(by_category[category][0])} | {closed:.3f} | "
              f"{open_:.3f} | {closed / open_:.1f} |")
    closed = [s for v in by_category.values() for s in v[0]]
    open_ = [s for v in by_category.values() for s in v[1]]
    mean_closed, mean_open = statistics.mean(closed), statistics.mean(open_)
    print(f"| **all** | {len(closed)} | **{mean_closed:.3f}** | {mean_open:.3f} | "
          f"{mean_closed / mean_open:.1f} |")
    print("\n| part of a replan run | share | us per step |")
    print("|---|---|---|")
    parts = {label: timers.seconds[label] for label in timers.labels}
    parts["rest (the supervisor's and controller's Python, the loop)"] = replan_total - sum(
        v for k, v in parts.items() if not k.startswith(" "))
    for label, seconds in parts.items():
        print(f"| {label} | {seconds / replan_total:.0%} | {seconds / steps * 1e6:.1f} |")
    ideal = len(runs) * mean_closed / 2
    print(f"\nAll {len(runs)} runs on 2 workers: {ideal:.0f} s if two ran as fast as one, "
          f"about {ideal / 0.87:.0f}-{ideal / 0.78:.0f} s as measured (target 300 s).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
