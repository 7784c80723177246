"""How late the robustness benchmark's pulses come, and whether a re-plan can still land
after one (docs/replanning.md, "Not yet done", Robustness).

Prints, for the benchmark's 50 pulse profiles of a case, when the last pulse is centred
and how many leave the passive joint under 2 s after its own last pulse, with that
pulse's impulse. Then, for the Pendubot, whether the re-plans' search (their family, the
case's tau_max) lands a motion from the target at rest with the passive joint moving at
dq, given T s. For the Acrobot, in how many profiles any controller could succeed: its
passive shoulder's momentum p1 changes only by the pulses on it (no torque, no gravity,
T independent of q1), so at 8 s p1 is their net impulse, and both velocities can be
within the success tolerance only if |p1| <= tol (|m11| + |m12|) at the target:

    .venv/bin/python benchmarks/study_pulse_feasibility.py [--case sim1_pp]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def main(argv=None) -> int:
    from ptlum.experiments.paper import paper_case
    from ptlum.experiments.robustness import DURATION
    from ptlum.planner import PlanningError, Task, plan_task
    from ptlum.plant.dynamics import inertia_coefficients
    from ptlum.plant.imperfect import random_pulses
    from ptlum.smc.replan import REPLAN_FAMILY

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="sim1_pp")
    parser.add_argument("--speeds", default="0.1,0.3,0.6,1.2,2.0")
    parser.add_argument("--times", default="1.0,1.5,2.0,3.0")
    args = parser.parse_args(argv)
    paper = paper_case(args.case)
    config, tau_bound = paper.config, paper.tau_bound
    passive = config.system.passive
    if passive == 0:
        return _acrobot_bound(paper)
    last, ends, impulses = [], [], []
    for profile in range(50):       # the benchmark's profiles: seeds 0..49, in [0, 7 s]
        pulses = random_pulses(profile, tau_bound, 7.0)
        last.append(max(p.center for p in pulses))
        own = max((p for p in pulses if p.joint == passive + 1), key=lambda p: p.center)
        ends.append(own.center + 2 * own.sigma)
        impulses.append(abs(own.impulse()))
    inertia = inertia_coefficients(config.params)[2 if passive == 1 else 0]
    late = int(np.sum(np.array(ends) > DURATION - 2.0))
    print(f"{args.case}: last pulse centred at {min(last):.2f} s or later (median "
          f"{np.median(last):.2f} s); the passive joint's last pulse ends with under 2 s "
          f"left in {late} of 50, its impulse {np.median(impulses):.3f} N m s at the "
          f"median (a jump of {np.median(impulses) / inertia:.2f} rad/s at rest)")
    times = [float(v) for v in args.times.split(",")]
    print("\n| dq_passive at the start | " + " | ".join(f"{t:g} s" for t in times) + " |")
    print("|---|" + "---|" * len(times))
    for speed in (float(v) for v in args.speeds.split(",")):
        cells = []
        for horizon in times:
            dq0 = [0.0, 0.0]
            dq0[passive] = speed
            task = Task(config.system, config.params, config.qd, config.qd, horizon,
                        dq0=tuple(dq0))
            try:
                plan = plan_task(task, tau_max=tau_bound, family=REPLAN_FAMILY)
                cells.append(f"{plan.peak_abs_tau_a:.2f} N m")
            except PlanningError as exc:
                cells.append("no" if exc.plan is None else f"no (h {exc.plan.fitness:.2g})")
            except ValueError as exc:    # a horizon shorter than the family's motions
                cells.append(f"no ({str(exc).splitlines()[0][:30]})")
        print(f"| {speed:g} rad/s | " + " | ".join(cells) + " |", flush=True)
    return 0


def _acrobot_bound(paper) -> int:
    """The Acrobot's bound on the perturbation category of ``paper`` (a paper case; the
    module docstring)."""
    from ptlum.experiments.robustness import DURATION, SUCCESS
    from ptlum.planner import plan_task
    from ptlum.plant.dynamics import mass_matrix
    from ptlum.plant.imperfect import random_pulses

    case, config = paper.config.name, paper.config
    plan = plan_task(paper.task, tau_max=paper.tau_bound,
                     snap_to_reachable=config.snap_to_reachable)
    m = mass_matrix(config.params, plan.qd)
    largest = SUCCESS * (abs(m[0, 0]) + abs(m[0, 1]))
    net = np.array([abs(sum(p.impulse(0.0, DURATION) for p in random_pulses(k, paper.tau_bound,
                                                                             7.0)
                            if p.joint == 1)) for k in range(50)])
    possible = int(np.sum(net <= largest))
    print(f"{case}: at {DURATION:g} s the shoulder's p1 is the net impulse of its pulses, "
          f"{np.median(net):.3g} N m s at the median (least {net.min():.3g}); at rest within "
          f"{SUCCESS:g} rad/s it can be at most {largest:.3g} N m s, so any controller can "
          f"succeed in at most {possible} of the 50 profiles (score <= {possible / 50:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
