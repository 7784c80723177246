"""Closed-loop reaching against the paper's open loop, on plants unlike the model.

For each case, every one of the six physical parameters of the true plant is drawn
uniformly within +-spread of the model's at once (the model stays nominal); the same
draws run open loop (the paper's method) and with ``[controller] passive = "replan"``
(re-plans at tf x (1/6, 1/3, 1/2, 2/3)), optionally with measurement noise. Success as in
issue 12: at the end of the run each joint within 1e-2 rad of the target (the Acrobot's
q1: of the true arm's reachable q1) and each velocity within 1e-2 rad/s. Prints a
Markdown table: success rates, the share of runs within the torque bound (both modes),
the re-plans' compute time, and how many runs a lost motion stopped.

    .venv/bin/python benchmarks/study_replan.py [--samples N] [--cases sim1_pp,...]
        [--spreads 0.1,0.2] [--plant native|fmu-cs] [--workers 2] [--noise | --noise-only]
        [--recovery | --no-recovery] [--identify-friction | --no-identify-friction]
"""

from __future__ import annotations

import argparse
import os

# One BLAS thread per process, set before numpy loads (the pool's workers inherit it, as
# Dask's workers get it from distributed.nanny.pre-spawn-environ): with OpenBLAS's default
# of one thread per core, two workers on two cores contend, and the re-plans' compute
# times read up to 1.6 times what they are (sim1_pp, 30 draws, 2 workers: 47 / 172 ms
# median / worst against 29-37 / 123-228 ms; the worst of 30 is one re-plan, and
# scatters).
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from dataclasses import replace  # noqa: E402

import numpy as np  # noqa: E402

SUCCESS = 1e-2
#: The Acrobot's must-show: q2 on target and q1 on the true arm's reachable q1 to this.
PRECISE = 1e-3


def _one(job):
    from ptlum.experiments.paper import paper_case
    from ptlum.experiments.planning import plan_experiment
    from ptlum.experiments.run import simulate
    from ptlum.planner import acrobot_passive_at_rest
    from ptlum.plant import PlantParams
    from ptlum.plant.imperfect import Imperfections
    from ptlum.smc.replan import DEFAULT_REPLAN_FRACTIONS, ReplanSettings, replan_gains

    case, spread, noise, seed, plant, extra = job
    paper = paper_case(case)
    config = paper.config
    plan = plan_experiment(config)
    rng = np.random.default_rng(seed)
    nominal = config.params
    true = PlantParams(*(v * (1 + rng.uniform(-spread, spread)) for v in (
        nominal.m1, nominal.m2, nominal.L1, nominal.L2, nominal.J1, nominal.J2)))
    imperfections = Imperfections(q_noise=1e-3, dq_noise=1e-2, seed=seed) if noise else None
    tf = config.tf
    settings = ReplanSettings(times=tuple(tf * f for f in DEFAULT_REPLAN_FRACTIONS),
                              tau_max=paper.tau_bound, **extra)
    target = list(plan.qd)
    if config.system.value == "acrobot":
        target[0] = acrobot_passive_at_rest(true, config.q0, plan.qd[1])
    rows = []
    # As [controller] passive = "replan" would: the law held at rest (replan_gains).
    held = replan_gains(config.gains, config.simulation.step)
    for mode, replan, gains in (("open-loop", None, config.gains),
                                ("replan", settings, held)):
        run = simulate(replace(config, replan=replan, gains=gains,
                               imperfections=imperfections), plan, plant, plant_params=true)
        final = run.state[-1]
        ok = (max(abs(final[0] - target[0]), abs(final[1] - target[1])) <= SUCCESS
              and np.abs(final[2:]).max() <= SUCCESS)
        peak = float(np.abs(run.tau[:, config.system.active]).max())
        compute = [e["compute_s"] for e in run.replans or ()]
        angle = max(abs(final[0] - target[0]), abs(final[1] - target[1]))
        # Runs whose active joint a lost motion stopped (ReplanSettings.stop_when_lost).
        stopped = any(e.get("stopped") for e in run.replans or ())
        rows.append((mode, bool(ok), peak <= paper.tau_bound, compute,
                     bool(angle <= PRECISE), stopped))
    return case, spread, noise, rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=40)
    parser.add_argument("--cases", default="sim1_pp,sim2_pp,sim3_pp,sim1_pa")
    parser.add_argument("--spreads", default="0.1,0.2")
    parser.add_argument("--plant", default="native")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--noise", action="store_true", help="also with noise (1 mrad, "
                        "0.01 rad/s) at the first spread")
    parser.add_argument("--noise-only", action="store_true",
                        help="only the rows with noise (implies --noise)")
    parser.add_argument("--recovery", action="store_true",
                        help="replan with recovery = true on every case (the default: "
                        "on for the Pendubot, off for the Acrobot)")
    parser.add_argument("--no-recovery", action="store_true",
                        help="replan with recovery = false on every case")
    parser.add_argument("--identify-friction", action="store_true",
                        help="replan with identify_friction = true (the default)")
    parser.add_argument("--no-identify-friction", action="store_true",
                        help="replan with identify_friction = false")
    args = parser.parse_args(argv)
    spreads = [float(s) for s in args.spreads.split(",")]
    if args.recovery and args.no_recovery:
        parser.error("give --recovery or --no-recovery, not both")
    if args.identify_friction and args.no_identify_friction:
        parser.error("give --identify-friction or --no-identify-friction, not both")
    extra = {"recovery": True} if args.recovery else \
        {"recovery": False} if args.no_recovery else {}
    if args.identify_friction or args.no_identify_friction:
        extra["friction"] = bool(args.identify_friction)
    jobs = [] if args.noise_only else [
        (case, spread, False, seed, args.plant, extra) for case in args.cases.split(",")
        for spread in spreads for seed in range(args.samples)]
    if args.noise or args.noise_only:
        jobs += [(case, spreads[0], True, seed, args.plant, extra)
                 for case in args.cases.split(",") for seed in range(args.samples)]
    started = time.perf_counter()
    results: dict = {}
    with ProcessPoolExecutor(args.workers) as pool:
        for done, (case, spread, noise, rows) in enumerate(pool.map(_one, jobs), 1):
            results.setdefault((case, spread, noise), []).append(rows)
            if done % 20 == 0:
                print(f"  {done}/{len(jobs)} runs, {time.perf_counter() - started:.0f} s",
                      file=sys.stderr, flush=True)
    print(f"{args.samples} draws per row, plant {args.plant}, all six parameters within "
          f"+-spread; success: each joint within {SUCCESS:g} rad and {SUCCESS:g} rad/s at "
          f"the end ({time.perf_counter() - started:.0f} s)\n")
    print("| case | spread | noise | open loop: success | replan: success | replan: peak "
          f"within bound | replan: both angles within {PRECISE:g} rad | re-plan compute "
          "median / worst (ms) | replan: runs stopped | open loop: peak within bound |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (case, spread, noise), draws in results.items():
        open_ok = sum(d[0][1] for d in draws) / len(draws)
        replan_ok = sum(d[1][1] for d in draws) / len(draws)
        bound = sum(d[1][2] for d in draws) / len(draws)
        compute = [c for d in draws for c in d[1][3]]
        precise = sum(d[1][4] for d in draws) / len(draws)
        open_bound = sum(d[0][2] for d in draws) / len(draws)
        stopped = sum(d[1][5] for d in draws)
        print(f"| {case} | +-{spread:.0%} | {'yes' if noise else 'no'} | {open_ok:.1%} | "
              f"{replan_ok:.1%} | {bound:.1%} | {precise:.1%} | "
              f"{1e3 * statistics.median(compute):.0f} / "
              f"{1e3 * max(compute):.0f} | {stopped} | {open_bound:.1%} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
