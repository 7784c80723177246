"""The whole ``ptlum sweep`` command as a user waits for it: fresh processes, timed from the
shell, on 1 and 2 local workers.

For each worker count it runs ``experiments/sweeps/sim1_pp_mass.toml`` (fmu-cs, 5 s
runs) twice in a new process: with 1 sample and with ``--samples`` (default 64). One
sample's own cost is the difference of the two commands over the extra samples, on 1
worker. Of the 1-sample command it reports:

- before the first sample: from the command's start until its one row reaches
  ``results.csv`` (polled every 5 ms), less one sample's cost: imports, the plan, the
  cluster, the worker's start;
- the fixed cost: the whole command less one sample's cost, which adds what follows the
  last sample (the cluster's close, the two figures, the exit).

The speed-up is the 64-sample command's wall time on 1 worker over that on 2. Targets
(issue 12): at most 2 s before the first sample, and a speed-up of at least 1.6. Prints
a Markdown table; the figures are the best of ``--repeats``.

    .venv/bin/python benchmarks/bench_sweep_startup.py [--samples 64] [--repeats 2]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SWEEP = Path(__file__).resolve().parents[1] / "experiments" / "sweeps" / "sim1_pp_mass.toml"
PTLUM = Path(sys.executable).with_name("ptlum")


def whole_command(workers: int, samples: int, repeats: int) -> tuple[float, float]:
    """The best wall time of the command, and the best time until its first row."""
    best, first_best = float("inf"), float("inf")
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as folder:
            results = Path(folder) / "out" / "results.csv"
            started = time.perf_counter()
            process = subprocess.Popen(
                [str(PTLUM), "sweep", str(SWEEP), "--workers", str(workers), "--samples",
                 str(samples), "--out", str(results.parent), "--plant", "fmu-cs", "--quiet"],
                stdout=subprocess.DEVNULL, env=dict(os.environ))
            first = None
            while process.poll() is None:
                # The header is the first line; a row makes a second.
                if first is None and results.exists() and \
                        results.read_bytes().count(b"\n") >= 2:
                    first = time.perf_counter() - started
                time.sleep(0.005)
            if process.returncode != 0:
                raise SystemExit(f"ptlum sweep exited with {process.returncode}")
            wall = time.perf_counter() - started
            best = min(best, wall)
            first_best = min(first_best, wall if first is None else first)
    return best, first_best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)
    measured = {(w, n): whole_command(w, n, args.repeats) for w in (1, 2)
                for n in (1, args.samples)}
    walls = {key: wall for key, (wall, _) in measured.items()}
    per_sample = (walls[1, args.samples] - walls[1, 1]) / (args.samples - 1)
    print(f"ptlum sweep {SWEEP.name}, fmu-cs, whole command in a fresh process (best of "
          f"{args.repeats})\n")
    print("| workers | 1 sample (s) | before the first sample (s) | fixed cost (s) | "
          f"{args.samples} samples (s) | speed-up |")
    print("|---|---|---|---|---|---|")
    for w in (1, 2):
        print(f"| {w} | {walls[w, 1]:.2f} | {measured[w, 1][1] - per_sample:.2f} | "
              f"{walls[w, 1] - per_sample:.2f} | {walls[w, args.samples]:.2f} | "
              f"{walls[1, args.samples] / walls[w, args.samples]:.2f} |")
    print(f"\none sample costs {per_sample * 1e3:.0f} ms on one worker; targets: at most "
          f"2 s before the first sample, speed-up >= 1.6")
    return 0


if __name__ == "__main__":
    sys.exit(main())
