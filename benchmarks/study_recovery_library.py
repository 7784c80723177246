"""Whether the re-plans' kind of motion, started well, lands a pushed Pendubot: recoveries
from the target at rest followed by continuation in the passive joint's velocity
(docs/replanning.md, "The family, started well").

The oracle (`study_pulse_oracle.py`, casadi) showed that a torque history within tau_max
lands from the target at rest with the elbow moving at up to 3 rad/s, where the
re-plans' searches found nothing from 1.2 rad/s. This study asks whether that is the
family's limit or its starts'. For each motion time T it builds a library: the least-peak
motion of the family (``--orders``, ``--beta-max``, ramps of at least 0.1 s) that takes
the arm from the target at rest, elbow at v, back to the target at rest, for v = +-step,
+-2 step, ... up to ``--vmax``. The first speed of each sign comes from the least-peak
multistart (:func:`ptlum.planner.optimal.optimal_search`); each next one from the last by
one local search (:func:`ptlum.planner.optimal.improve`), bisecting back toward the last
landed speed up to three times when it misses. A speed enters the library when its
motion lands within tau_max; a speed that stays out after the bisections does not end the
sweep (a later one may land from the last entry), 0.5 rad/s without a landing does.

Then it takes the oracle's ``after-elbow`` problems, one per pulse profile of the
robustness benchmark (from the target at rest with the elbow at the jump its last pulse
gives, impulse / d, in the time left once that pulse ends, centre plus 2 sigma): for the
shortest T of the libraries that fits the time left, the re-plans' own polish
(:func:`ptlum.planner.plan_task`, method "default", two random starts after the warm ones)
warm-started from the library's three motions nearest the jump (within 0.3 rad/s), the
next T when it finds nothing. A landing counts once :func:`ptlum.planner.replay.replay`
(DOP853, sharing no code with the kernel) confirms it within 1e-3 rad and rad/s, ten times
the benchmark's tolerance, as the oracle's do, with its peak |tau_a| within tau_max.
Compute is the polish's alone, over the problems it ran on (the libraries are built
before a run).

    .venv/bin/python benchmarks/study_recovery_library.py [--case sim1_pp]
        [--times 1.5,2,2.5] [--orders 4] [--beta-max 8] [--step 0.05] [--vmax 3.5]
        [--profiles 0-49]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

# One BLAS thread: compute times that do not depend on the machine's other work.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import numpy as np  # noqa: E402

#: What a replayed landing must reach (rad, rad/s), as the oracle's re-integration.
VERIFIED = 1e-3
#: Library motions farther than this from the jump (rad/s) are not used as starts.
NEAR = 0.3
#: Bisections back toward the last landed speed when a continuation step misses.
BISECTIONS = 3
#: A sign's sweep ends after this much speed (rad/s) without a landing: sim2_pp's 1.25 s
#: library, swept to 3.5 rad/s, found none in 195 s.
GIVE_UP = 0.5


def build_library(task_at, family, limits, step: float, vmax: float):
    """{v: (vector, peak)} of the least-peak landings from the target at rest with the
    passive joint at v, by continuation in v from a multistart at +-step."""
    from ptlum.planner.optimal import improve, optimal_search

    library = {}
    for sign in (1.0, -1.0):
        last = None                  # (v, vector) of the last speed that landed
        for v in sign * np.arange(step, vmax + 1e-9, step):
            if abs(v - (last[0] if last else 0.0)) > GIVE_UP + 1e-9:
                break
            if last is None:
                best = optimal_search(task_at(v), "peak_torque", family=family, limits=limits)
                if best.starts == 0 or best.value > limits.tau_max:
                    continue
                last = (v, best.p)
                library[round(float(v), 6)] = (best.p, best.value)
                continue
            # Bisect back toward the last landed speed: a smaller step often lands where
            # the full one jumped out of the basin.
            low, high = last[0], v
            for _ in range(BISECTIONS + 1):
                found = improve(task_at(high), "peak_torque", last[1], family, limits)
                if found.value <= limits.tau_max:          # inf when it did not land
                    last = (high, found.p)
                    library[round(float(high), 6)] = (found.p, found.value)
                    if high == v:
                        break
                    low, high = high, v
                    continue
                high = 0.5 * (low + high)
    return library


def nearest_starts(library, v: float, count: int = 3) -> list:
    """The vectors of the library's ``count`` speeds nearest v, within NEAR."""
    speeds = np.array(sorted(library))
    if speeds.size == 0:
        return []
    order = np.argsort(np.abs(speeds - v))[:count]
    return [library[speeds[i]][0] for i in order if abs(speeds[i] - v) <= NEAR]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="sim1_pp")
    parser.add_argument("--times", default="1.5,2,2.5")
    parser.add_argument("--orders", type=int, default=4)
    parser.add_argument("--beta-max", type=float, default=8.0)
    parser.add_argument("--step", type=float, default=0.05)
    parser.add_argument("--vmax", type=float, default=3.5)
    parser.add_argument("--profiles", default="0-49")
    args = parser.parse_args(argv)

    from study_pulse_oracle import parse_profiles  # its sibling: the same --profiles

    from ptlum.errors import UsageError
    from ptlum.experiments.paper import paper_case
    from ptlum.experiments.robustness import DURATION
    from ptlum.planner import Family, Limits, PlanningError, Task, plan_task
    from ptlum.planner.replay import replay
    from ptlum.plant.dynamics import inertia_coefficients
    from ptlum.plant.imperfect import random_pulses

    try:
        profiles = parse_profiles(args.profiles)
        times = sorted(float(v) for v in args.times.split(","))
    except ValueError:
        parser.error(f"--profiles and --times: expected numbers (and ranges such as 0-49), "
                     f"got {args.profiles!r} and {args.times!r}")
    try:
        paper = paper_case(args.case)
        family = Family(orders=args.orders, min_ramp=0.1, beta_max=args.beta_max)
        for horizon in times:
            family.check_tf(horizon)
    except (UsageError, ValueError) as exc:
        print(f"study_recovery_library: {exc}", file=sys.stderr)
        return 2
    if not (0 < args.step <= args.vmax):
        parser.error(f"--step must be in (0, --vmax], got {args.step} and {args.vmax}")
    config, bound = paper.config, paper.tau_bound
    if config.system.passive != 1:
        print(f"study_recovery_library: {args.case} is not a Pendubot case (the Acrobot's "
              "bound is exact: study_pulse_feasibility.py)", file=sys.stderr)
        return 2
    target, arm = config.qd, config.params
    limits = Limits(tau_max=bound)
    d = inertia_coefficients(arm)[2]

    def task_at(horizon):
        return lambda v: Task(config.system, arm, target, target, horizon, dq0=(0.0, float(v)))

    print(f"{args.case}: libraries of least-peak recoveries from the target at rest, "
          f"{args.orders} orders, |beta| <= {args.beta_max:g} rad/s, within tau_max = "
          f"{bound:g} N m\n")
    print("| T (s) | speeds that land | v from | v to | peak median (N m) | build (s) |\n"
          "|---|---|---|---|---|---|")
    libraries = {}
    for horizon in times:
        started = time.perf_counter()
        library = build_library(task_at(horizon), family, limits, args.step, args.vmax)
        libraries[horizon] = library
        speeds = sorted(library)
        span = (f"{speeds[0]:.2f} | {speeds[-1]:.2f}" if speeds else "| ")
        peak = statistics.median(v[1] for v in library.values()) if library else float("nan")
        print(f"| {horizon:g} | {len(speeds)} | {span} | {peak:.2f} | "
              f"{time.perf_counter() - started:.0f} |", flush=True)

    print(f"\n{args.case}, after-elbow: the polish from the nearest library motions\n")
    print("| profile | dq2 jump (rad/s) | from (s) | T (s) | peak (N m) | replay miss | "
          "compute (ms) |\n|---|---|---|---|---|---|---|")
    landed, computes = 0, []
    for profile in profiles:
        pulses = random_pulses(profile, bound, 7.0)
        last = max((p for p in pulses if p.joint == 2), key=lambda p: p.center)
        jump = last.impulse() / d
        start = last.center + 2 * last.sigma
        found, spent, tried = None, 0.0, False
        for horizon in times:
            starts = nearest_starts(libraries[horizon], jump)
            if horizon > DURATION - start or not starts:
                continue
            task = task_at(horizon)(jump)
            tried = True
            began = time.perf_counter()
            try:
                plan = plan_task(task, tau_max=bound, family=family, settings={"starts": 2},
                                 initial=starts, jacobian="sensitivities")
            except PlanningError:
                plan = None
            spent += time.perf_counter() - began
            if plan is not None:
                check = replay(task, plan.p)
                miss = float(np.abs(check.residuals).max())
                if miss <= VERIFIED and check.peak_abs_tau_a <= bound:
                    found = (horizon, check.peak_abs_tau_a, miss)
                    break
        if tried:
            computes.append(spent)
        landed += found is not None
        cells = (f"{found[0]:g} | {found[1]:.2f} | {found[2]:.1e}" if found else
                 "not found | | ")
        print(f"| {profile} | {jump:.2f} | {start:.2f} | {cells} | {1e3 * spent:.0f} |",
              flush=True)
    cost = (f"median {1e3 * statistics.median(computes):.0f} ms, worst "
            f"{1e3 * max(computes):.0f} ms" if computes else "none")
    print(f"\n{args.case}: {landed} of {len(profiles)} after-elbow problems land within "
          f"{bound:g} N m; {len(computes)} had a library motion near their jump and a T "
          f"within the time left; the polish's compute on those: {cost}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
