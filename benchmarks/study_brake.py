"""How long a brake takes (``ptlum.planner.brake.plan_brake``), and what it costs to find.

From a paper case's target at rest with the passive joint pushed to a speed, at several
passive angles: the shortest brake within the re-plans' torque margin (0.85 tau_max), its
length and predicted peak torque, and the search's compute (one process, after a warm-up
call that loads the compiled kernel). Usage::

    .venv/bin/python benchmarks/study_brake.py [CASE]      # default sim1_pp

Prints a Markdown table: one row per speed, one column per passive angle, each cell
"length s / peak N m" or "none"; then the compute's median and worst.
"""

from __future__ import annotations

import argparse
import statistics
import time

from ptlum.experiments.paper import paper_case
from ptlum.planner import Task
from ptlum.planner.brake import plan_brake
from ptlum.smc.replan import REPLAN_FAMILY, ReplanSettings

SPEEDS = (0.3, 0.6, 1.2, 2.0, 3.0, -1.2, -3.0)
ANGLES = (-2.0, 0.0, 0.94, 2.0, 3.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("case", nargs="?", default="sim1_pp")
    args = parser.parse_args()
    config = paper_case(args.case).config
    system = config.system
    margin = ReplanSettings(times=(1.0,)).torque_margin * config.planner.tau_max
    target = tuple(config.task.qd)

    def pushed(q_p: float, speed: float) -> Task:
        q0, dq0 = list(target), [0.0, 0.0]
        q0[system.passive], dq0[system.passive] = q_p, speed
        return Task(system, config.params, tuple(q0), target, 1.0, dq0=tuple(dq0))

    plan_brake(pushed(ANGLES[0], SPEEDS[0]), REPLAN_FAMILY, margin)     # load the kernel
    times = []
    print(f"{args.case}: the shortest brake within {margin:.3g} N m, from the target at rest "
          f"with the passive joint at the speed given\n")
    print("| passive speed | " + " | ".join(f"q_p = {a:g} rad" for a in ANGLES) + " |")
    print("|---|" + "---|" * len(ANGLES))
    for speed in SPEEDS:
        cells = []
        for angle in ANGLES:
            started = time.perf_counter()
            brake = plan_brake(pushed(angle, speed), REPLAN_FAMILY, margin)
            times.append(time.perf_counter() - started)
            cells.append("none" if brake is None else
                         f"{brake.task.tf:.1f} s / {brake.peak_abs_tau_a:.2f} N m")
        print(f"| {speed:g} rad/s | " + " | ".join(cells) + " |")
    print(f"\ncompute per search: median {1e3 * statistics.median(times):.0f} ms, worst "
          f"{1e3 * max(times):.0f} ms ({len(times)} searches)")


if __name__ == "__main__":
    main()
