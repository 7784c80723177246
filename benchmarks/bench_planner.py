"""Planner benchmarks of issue 3: success and speed, the paper's PSO, compile cost, cost
per fitness evaluation.

Run from the repository root::

    .venv/bin/python benchmarks/bench_planner.py              # 100 seeds per case
    .venv/bin/python benchmarks/bench_planner.py --seeds 10 --pso-seeds 5

Prints Markdown tables. Not a test: the numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ptlum.experiments.paper import case_names, paper_case
from ptlum.experiments.planning import plan_experiment
from ptlum.planner import PlanningError, kernel, plan_task
from ptlum.planner import basis as basis_mod
from ptlum.planner.task import Task
from ptlum.plant import dynamics

ROOT = Path(__file__).resolve().parent.parent

CASES = case_names()
_COMPILE_SNIPPET = ("import time; t = time.perf_counter(); from ptlum.planner import kernel; "
                    "kernel.warm_up(); print(time.perf_counter() - t)")


def compile_cost() -> tuple[float, float]:
    """Seconds for import + first kernel calls: in a fresh cache, then from that cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        times = []
        for _ in range(2):
            out = subprocess.run([sys.executable, "-c", _COMPILE_SNIPPET], cwd=ROOT, env=env,
                                 capture_output=True, text=True, check=True)
            times.append(float(out.stdout.strip()))
    return times[0], times[1]


def straightforward_fitness(task: Task, p: np.ndarray) -> float:
    """h by scipy solve_ivp RK45 at rtol 1e-8, one particle, using the library's numpy code.

    Written out as a re-implementation from the text would be (position,
    velocity and acceleration evaluated separately), not through
    Task.constraint_rhs, which shares the basis bookkeeping and runs ~1.5x faster.
    """
    from scipy.integrate import solve_ivp

    a, pj, tf = task.system.active, task.system.passive, task.tf

    def rhs(t, y):
        q, dq = np.empty(2), np.empty(2)
        q[a] = basis_mod.position(p, [t], tf, task.q_a0)[0]
        dq[a] = basis_mod.velocity(p, [t], tf)[0]
        ddqa = basis_mod.acceleration(p, [t], tf)[0]
        q[pj], dq[pj] = y
        m = dynamics.mass_matrix(task.params, q)
        h = dynamics.bias(task.params, q, dq)
        return [y[1], -(m[pj, a] * ddqa + h[pj]) / m[pj, pj]]

    end = solve_ivp(rhs, (0.0, tf), [task.q_p0, 0.0], method="RK45", rtol=1e-8).y[:, -1]
    qa_end = basis_mod.position(p, [tf], tf, task.q_a0)[0]
    return abs(qa_end - task.q_ad) + abs(end[0] - task.q_pd) + abs(end[1])


def cost_per_evaluation(rng) -> list[tuple[str, float, float]]:
    rows = []
    for name in ("sim1_pp", "sim1_pa"):
        task = paper_case(name).task
        lower, upper = basis_mod.bounds(task.tf)
        swarm = lower + (upper - lower) * rng.random((200, 9))
        kernel.evaluate_swarm(task, swarm[:2])
        start = time.perf_counter()
        for _ in range(5):
            kernel.evaluate_swarm(task, swarm)
        fast = (time.perf_counter() - start) / (5 * len(swarm))
        start = time.perf_counter()
        for p in swarm[:5]:
            straightforward_fitness(task, p)
        slow = (time.perf_counter() - start) / 5
        rows.append((name, fast, slow))
    return rows


def run_default(seeds: int):
    rows = []
    for name in CASES:
        config = paper_case(name).config
        ok, walls, taus, evals, hs = 0, [], [], [], []
        for seed in range(seeds):
            start = time.perf_counter()
            try:
                result = plan_experiment(config, seed=seed)
            except PlanningError:
                walls.append(time.perf_counter() - start)
                continue
            walls.append(time.perf_counter() - start)
            taus.append(result.peak_abs_tau_a)
            evals.append(result.evaluations)
            hs.append(result.fitness)
            ok += result.fitness <= 1e-6 and result.peak_abs_tau_a <= config.planner.tau_max
        rows.append((name, config.planner.tau_max, ok / seeds, np.median(walls), max(walls),
                     np.median(taus), np.median(evals), max(hs)))
        print(f"  done {name}", file=sys.stderr, flush=True)
    return rows


def run_pso(seeds: int):
    rows = []
    for name in CASES:
        config = paper_case(name).config
        plain, polished, h_plain, walls_plain, walls_pol = 0, 0, [], [], []
        for seed in range(seeds):
            # The paper's PSO as printed: its settings, its h_min, no torque limit; a
            # search that ends above h_min is kept (that is what is counted).
            result = plan_task(config.task, "pso", seed,
                               snap_to_reachable=config.snap_to_reachable,
                               allow_unconverged=True)
            plain += result.fitness < 5e-4
            h_plain.append(result.fitness)
            walls_plain.append(result.wall_s)
            try:
                result = plan_experiment(config, seed=seed, method="pso+polish")
                polished += result.fitness <= 1e-6
                walls_pol.append(result.wall_s)
            except PlanningError:
                pass
        rows.append((name, plain / seeds, np.median(h_plain), np.median(walls_plain),
                     polished / seeds, np.median(walls_pol) if walls_pol else float("nan")))
        print(f"  done pso {name}", file=sys.stderr, flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=100, help="seeds per case, default method")
    parser.add_argument("--pso-seeds", type=int, default=20, help="seeds per case, paper PSO")
    parser.add_argument("--sections", default="compile,cost,default,pso",
                        help="comma-separated subset of compile,cost,default,pso")
    args = parser.parse_args()
    sections = set(args.sections.split(","))

    if "compile" in sections:
        compile_table()
    kernel.warm_up()
    if "cost" in sections:
        cost_table()
    if "default" in sections:
        default_table(args.seeds)
    if "pso" in sections:
        pso_table(args.pso_seeds)


def compile_table() -> None:
    cold, cached = compile_cost()
    print("## First-run cost (import + first kernel calls, separate processes)\n")
    print("| fresh cache (compile) | second process (cache on disk) |\n|---|---|")
    print(f"| {cold:.2f} s | {cached:.2f} s |\n")


def cost_table() -> None:
    print("## Cost per fitness evaluation\n")
    print("| case | kernel (swarm of 200) | solve_ivp RK45 rtol 1e-8, one at a time | ratio |")
    print("|---|---|---|---|")
    for name, fast, slow in cost_per_evaluation(np.random.default_rng(0)):
        print(f"| {name} | {fast * 1e6:.0f} us | {slow * 1e3:.1f} ms | {slow / fast:.0f}x |")
    print()


def default_table(seeds: int) -> None:
    print(f"## Default method ({seeds} seeds per case, paper configs)\n")
    print("| case | tau_max (N m) | success (h <= 1e-6 within tau_max) | median wall | "
          "worst wall | median peak abs tau_a | median evaluations | worst h |")
    print("|---|---|---|---|---|---|---|---|")
    for name, tau_max, share, med, worst, tau, ev, h in run_default(seeds):
        print(f"| {name} | {tau_max:g} | {share:.0%} | {med:.3f} s | {worst:.3f} s | "
              f"{tau:.2f} N m | {ev:.0f} | {h:.1e} |")
    print()


def pso_table(seeds: int) -> None:
    print(f"## The paper's PSO ({seeds} seeds per case)\n")
    print("| case | pso: h < 5e-4 | pso: median h | pso: median wall | "
          "pso+polish: h <= 1e-6 within tau_max | pso+polish: median wall |")
    print("|---|---|---|---|---|---|")
    for name, plain, h, wall, polished, wall_pol in run_pso(seeds):
        print(f"| {name} | {plain:.0%} | {h:.2e} | {wall:.2f} s | {polished:.0%} | "
              f"{wall_pol:.2f} s |")


if __name__ == "__main__":
    main()
