"""The whole ``ptlum sweep`` command as a user waits for it: fresh processes, timed from the
shell, on 1 and 2 local workers.

For each worker count it runs ``experiments/sweeps/sim1_pp_mass.toml`` (fmu-cs, 5 s
runs) twice in a new process: with 1 sample and with ``--samples`` (default 64). The
fixed start-up is the 1-sample command's wall time less one sample's own cost (the
difference of the two commands over the extra samples, on 1 worker); the speed-up is
the 64-sample command's wall time on 1 worker over that on 2. Targets (issue 12): a
start-up of at most 2 s, and a speed-up of at least 1.6. Prints a Markdown table; the
figures are the best of ``--repeats``.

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


def whole_command(workers: int, samples: int, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as folder:
            started = time.perf_counter()
            subprocess.run([str(PTLUM), "sweep", str(SWEEP), "--workers", str(workers),
                            "--samples", str(samples), "--out", str(Path(folder) / "out"),
                            "--plant", "fmu-cs", "--quiet"], check=True,
                           stdout=subprocess.DEVNULL, env=dict(os.environ))
            best = min(best, time.perf_counter() - started)
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)
    walls = {(w, n): whole_command(w, n, args.repeats) for w in (1, 2)
             for n in (1, args.samples)}
    per_sample = (walls[1, args.samples] - walls[1, 1]) / (args.samples - 1)
    print(f"ptlum sweep {SWEEP.name}, fmu-cs, whole command in a fresh process (best of "
          f"{args.repeats})\n")
    print("| workers | 1 sample (s) | fixed start-up (s) | "
          f"{args.samples} samples (s) | speed-up |")
    print("|---|---|---|---|---|")
    for w in (1, 2):
        print(f"| {w} | {walls[w, 1]:.2f} | {walls[w, 1] - per_sample:.2f} | "
              f"{walls[w, args.samples]:.2f} | "
              f"{walls[1, args.samples] / walls[w, args.samples]:.2f} |")
    print(f"\none sample costs {per_sample * 1e3:.0f} ms on one worker; targets: start-up "
          f"<= 2 s, speed-up >= 1.6")
    return 0


if __name__ == "__main__":
    sys.exit(main())
