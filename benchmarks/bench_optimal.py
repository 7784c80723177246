"""Optimal plans (issue 13): least peak torque, effort and time against direct collocation.

For sim1_pp and sim3_pp, each objective is planned in the paper's family (K = 3, ramps of
at least 0.25 s), in K = 5 and in a richer family (``--orders``, ``--min-ramp``), over
``--seeds`` seeds, and compared with the Drake optima of the issue (DirectCollocation,
Hermite-Simpson, SNOPT). Every optimum is replayed by an independent integrator
(:func:`ptlum.planner.replay.replay`, scipy DOP853, the plant model's inverse dynamics).
Then: the same seed twice gives the same plan bit for bit; ``objective = "land"`` plans
are those of the code before issue 13 (planned in a subprocess from ``git archive`` of
that revision); ``ptlum plan`` and ``ptlum run --plant fmu-cs`` as a user runs them, each
sim1_pp optimum in closed loop.

Run from the repository root::

    .venv/bin/python benchmarks/bench_optimal.py               # 10 seeds
    .venv/bin/python benchmarks/bench_optimal.py --quick       # 2 seeds, fewer rows

Prints Markdown tables. Not a test: the times depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ptlum.experiments.paper import case_names, paper_case, paper_config
from ptlum.experiments.paper.reproduce import REACH_ANGLE, REACH_SPEED
from ptlum.experiments.planning import plan_experiment
from ptlum.planner import Family, PlanningError, kernel, plan_task
from ptlum.planner.reachable import reachable_task
from ptlum.planner.replay import replay

ROOT = Path(__file__).resolve().parent.parent
#: The last revision before issue 13: its "land" plans are the baseline.
BASELINE_REVISION = "6a58399"

#: The issue's Drake optima: (case, objective, tau_max) -> value.
DRAKE = {("sim1_pp", "effort", None): 0.2444, ("sim1_pp", "peak_torque", None): 0.339,
         ("sim1_pp", "time", 3.0): 1.009, ("sim1_pp", "time", 1.0): 1.747,
         ("sim3_pp", "effort", None): 14.492, ("sim3_pp", "time", 25.0): 0.954}
#: What the issue asks of the paper's family and of the richer one: (family, key) -> bound.
TARGETS = {("paper", ("sim1_pp", "peak_torque", None)): 0.55,
           ("paper", ("sim1_pp", "effort", None)): 0.31}
_RICH_RATIO = {"effort": 1.05, "peak_torque": 1.10, "time": 1.10}
UNITS = {"peak_torque": "N m", "effort": "N^2 m^2 s", "time": "s"}


@dataclass
class Row:
    case: str
    objective: str
    tau_max: float | None
    family_name: str
    family: Family
    values: list
    walls: list
    replay_h: list
    replay_values: list
    failures: int


def _objective_of(motion, objective: str, tf: float) -> float:
    return {"peak_torque": motion.peak_abs_tau_a, "effort": motion.effort, "time": tf}[objective]


def measure(case: str, objective: str, tau_max, family_name: str, family: Family,
            seeds: int) -> Row:
    task = paper_case(case).task
    row = Row(case, objective, tau_max, family_name, family, [], [], [], [], 0)
    for seed in range(seeds):
        try:
            plan = plan_task(task, seed=seed, objective=objective, tau_max=tau_max,
                             family=family)
        except PlanningError as exc:
            print(f"  {case} {objective} {family_name} seed {seed}: {exc}", file=sys.stderr)
            row.failures += 1
            continue
        motion = replay(replace(task, tf=plan.tf), plan.p)
        row.values.append(plan.objective_value)
        row.walls.append(plan.wall_s)
        row.replay_h.append(motion.h)
        row.replay_values.append(_objective_of(motion, objective, plan.tf))
        if tau_max is not None and motion.peak_abs_tau_a > tau_max * (1 + 1e-3):
            print(f"  {case} {objective} {family_name} seed {seed}: replayed peak "
                  f"{motion.peak_abs_tau_a:.4g} > tau_max {tau_max}", file=sys.stderr)
    return row


def target_of(row: Row) -> float | None:
    key = (row.case, row.objective, row.tau_max)
    if row.family_name == "paper":
        return TARGETS.get(("paper", key))
    if key in DRAKE:
        return DRAKE[key] * _RICH_RATIO[row.objective]
    return None


def print_table(rows: list[Row]) -> None:
    print("| case | objective | family | median | best | worst | Drake | median / Drake "
          "| target | met (median) | plan s median | plan s worst | replay h max "
          "| replay / planner |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        key = (row.case, row.objective, row.tau_max)
        label = row.objective + (f" @ {row.tau_max:g} N m" if row.tau_max else "")
        if not row.values:
            print(f"| {row.case} | {label} | {row.family_name} | all {row.failures} seeds "
                  f"failed | | | | | | | | | | |")
            continue
        median = statistics.median(row.values)
        drake = DRAKE.get(key)
        target = target_of(row)
        met = "" if target is None else ("yes" if median <= target else "no")
        ratio = f"{median / drake:.3f}" if drake else ""
        agreement = max(abs(r / v - 1.0) for r, v in zip(row.replay_values, row.values,
                                                          strict=True))
        failures = f" ({row.failures} failed)" if row.failures else ""
        print(f"| {row.case} | {label} | {row.family_name}{failures} | {median:.4g} "
              f"| {min(row.values):.4g} | {max(row.values):.4g} | {drake or ''} | {ratio} "
              f"| {'' if target is None else f'{target:.4g}'} | {met} "
              f"| {statistics.median(row.walls):.2f} | {max(row.walls):.2f} "
              f"| {max(row.replay_h):.1e} | {agreement:.1e} |")


def six_cases(families: dict[str, Family], seeds: int) -> None:
    """The README's table: every paper case under every objective, next to its Table 3 plan."""
    print(f"\nThe six paper cases, median over seeds 0..{seeds - 1} (time at the case's "
          f"torque bound tau_b; Table 3 plans replayed as printed):")
    print("| case | tau_b N m | plan | h | peak abs tau_a N m | effort N^2 m^2 s | tf s "
          "| plan s |")
    print("|---|---|---|---|---|---|---|---|")
    for case in case_names():
        paper = paper_case(case)
        task, tau_b = paper.task, paper.tau_bound
        if paper.config.snap_to_reachable:   # the Acrobot cases: plan for the reachable q1d
            task = reachable_task(task, paper.config.snap_tolerance)[0]
        motion = replay(task, np.asarray(paper.table3))
        print(f"| {case} | {tau_b:g} | Table 3 | {motion.h:.1e} | {motion.peak_abs_tau_a:.4g} "
              f"| {motion.effort:.4g} | {task.tf:g} | |")
        for name, family in families.items():
            for objective in ("land", "peak_torque", "effort", "time"):
                if objective == "land" and name != "paper":
                    continue
                tau_max = tau_b if objective in ("land", "time") else None
                plans, failed = [], 0
                for seed in range(seeds):
                    try:
                        plans.append(plan_task(task, seed=seed, objective=objective,
                                               tau_max=tau_max, family=family))
                    except PlanningError:
                        failed += 1
                label = f"{objective}, {name}" + (f" ({failed} failed)" if failed else "")
                if not plans:
                    print(f"| {case} | {tau_b:g} | {label} | all failed | | | | |")
                    continue
                motions = [replay(replace(task, tf=plan.tf), plan.p) for plan in plans]
                print(f"| {case} | {tau_b:g} | {label} | {max(m.h for m in motions):.1e} "
                      f"| {statistics.median(m.peak_abs_tau_a for m in motions):.4g} "
                      f"| {statistics.median(m.effort for m in motions):.4g} "
                      f"| {statistics.median(plan.tf for plan in plans):.4g} "
                      f"| {statistics.median(plan.wall_s for plan in plans):.2f} |")


def determinism(families: dict[str, Family]) -> None:
    print("\nSame seed, same plan (bit for bit), seed 4:")
    task = paper_case("sim1_pp").task
    for name, family in families.items():
        for objective, tau_max in (("peak_torque", None), ("effort", None), ("time", 3.0)):
            first = plan_task(task, seed=4, objective=objective, tau_max=tau_max, family=family)
            again = plan_task(task, seed=4, objective=objective, tau_max=tau_max, family=family)
            same = np.array_equal(first.p, again.p) and first.tf == again.tf
            print(f"  {name:>6} {objective:<12} {'identical' if same else 'DIFFERENT'}")


_BASELINE_SNIPPET = """
import json, sys
import ptlum
assert ptlum.__file__.startswith(sys.argv[1]), ptlum.__file__   # the baseline, not this tree
from ptlum.experiments.paper import case_names, paper_case
from ptlum.experiments.planning import plan_experiment
out = {}
for name in case_names():
    for seed in (0, 3):
        plan = plan_experiment(paper_case(name).config, seed=seed)
        out[f"{name}-{seed}"] = list(plan.rho) + list(plan.beta)
json.dump(out, sys.stdout)
"""


def land_unchanged() -> None:
    print(f"\nobjective = \"land\" against the code before issue 13 ({BASELINE_REVISION}), "
          f"six cases x seeds 0, 3:")
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "archive", BASELINE_REVISION], cwd=ROOT,
                                 capture_output=True)
        if archive.returncode != 0:
            print(f"  {BASELINE_REVISION} is not in this clone's history; skipped")
            return
        subprocess.run(["tar", "-x", "-C", tmp], input=archive.stdout, check=True)
        # The baseline's layout as its pyproject installs it (package-dir): the layer
        # folders become subpackages of ptlum/; PYTHONPATH then shadows the editable
        # install of this tree.
        for layer in ("plant", "planner", "smc", "fmu", "experiments"):
            os.symlink(Path(tmp) / layer, Path(tmp) / "ptlum" / layer)
        done = subprocess.run([sys.executable, "-c", _BASELINE_SNIPPET, tmp], cwd=tmp,
                              capture_output=True, text=True,
                              env=dict(os.environ, PYTHONPATH=tmp))
        if done.returncode != 0:
            print(f"  the baseline could not plan: {done.stderr.strip()[-300:]}")
            return
        baseline = json.loads(done.stdout)
    differing = []
    for name in case_names():
        for seed in (0, 3):
            plan = plan_experiment(paper_case(name).config, seed=seed)
            if list(plan.rho) + list(plan.beta) != baseline[f"{name}-{seed}"]:
                differing.append(f"{name}-{seed}")
    print(f"  {12 - len(differing)} of 12 plans identical bit for bit"
          + (f"; differ: {', '.join(differing)}" if differing else ""))


def _config_with(folder: Path, case: str, objective: str, family: Family,
                 tau_max: float | None) -> Path:
    text = paper_config(case).read_text()
    extra = f'objective = "{objective}"\norders = {family.orders}\nmin_ramp = {family.min_ramp}\n'
    if tau_max is not None:
        extra += f"tau_max = {tau_max}\n"
        text = "\n".join(line for line in text.splitlines()
                         if not line.startswith("tau_max")) + "\n"
    text = text.replace("[planner]\n", "[planner]\n" + extra, 1)
    path = folder / f"{case}-{objective}-{family.orders}.toml"
    path.write_text(text)
    return path


def _off(sample: dict, summary: dict) -> float:
    """The larger joint angle error of a summary's state sample (rad)."""
    target = summary["target"]
    return max(abs(sample["q1"] - target[0]), abs(sample["q2"] - target[1]))


def closed_loop(families: dict[str, Family]) -> None:
    print("\nAs a user runs them: `ptlum plan` (a fresh process) and `ptlum run --plan "
          "--plant fmu-cs`, sim1_pp, seed 0:")
    print(f"Reached: both joints within {REACH_ANGLE:g} rad of the target and below "
          f"{REACH_SPEED:g} rad/s (the paper's criterion, experiments.paper.reproduce).")
    print("| family | objective | ptlum plan s | objective value | plan tf s "
          "| h at plan tf | max abs(q - qd) at plan tf | ... at 5 s | max abs dq at 5 s "
          "| reached at 5 s | peak abs tau1 N m |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for name, family in families.items():
            for objective, tau_max in (("land", None), ("peak_torque", None),
                                       ("effort", None), ("time", 3.0)):
                if objective == "land" and name != "paper":
                    continue
                config = _config_with(folder, "sim1_pp", objective, family, tau_max)
                plan = folder / f"{config.stem}.plan.json"
                start = time.perf_counter()
                planned = subprocess.run([sys.executable, "-m", "ptlum", "plan", str(config),
                                          "--out", str(plan), "--quiet"], cwd=ROOT,
                                         capture_output=True, text=True)
                wall = time.perf_counter() - start
                if planned.returncode != 0:
                    print(f"| {name} | {objective} | {wall:.2f} | failed: "
                          f"{planned.stderr.strip()[-120:]} | | | | | | | |")
                    continue
                out = folder / f"{config.stem}-run"
                ran = subprocess.run([sys.executable, "-m", "ptlum", "run", str(config),
                                      "--plan", str(plan), "--plant", "fmu-cs", "--out",
                                      str(out), "--quiet", "--no-continuous"], cwd=ROOT,
                                     capture_output=True, text=True)
                data = json.loads(plan.read_text())
                if ran.returncode != 0:
                    print(f"| {name} | {objective} | {wall:.2f} | {data['objective_value']} "
                          f"| {data['tf']:.4g} | run failed: {ran.stderr.strip()[-120:]} "
                          f"| | | | | |")
                    continue
                summary = json.loads((out / "summary.json").read_text())
                final = summary["final"]
                speed = max(abs(final["dq1"]), abs(final["dq2"]))
                reached = _off(final, summary) <= REACH_ANGLE and speed <= REACH_SPEED
                value = data["objective_value"]
                print(f"| {name} | {objective} | {wall:.2f} "
                      f"| {'' if value is None else f'{value:.4g}'} | {data['tf']:.4g} "
                      f"| {summary['terminal_error']:.2e} | {_off(summary['at_tf'], summary):.2e} "
                      f"| {_off(final, summary):.2e} | {speed:.1e} | {'yes' if reached else 'no'} "
                      f"| {summary['peak_abs_tau'][0]:.3f} |")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--quick", action="store_true", help="2 seeds, the richer family only "
                        "for sim1_pp, no baseline or closed loop")
    parser.add_argument("--orders", type=int, default=8, help="K of the richer family")
    parser.add_argument("--min-ramp", type=float, default=0.05,
                        help="shortest ramp of K = 5 and the richer family (s)")
    parser.add_argument("--table-seeds", type=int, default=3,
                        help="seeds per entry of the six-case table")
    args = parser.parse_args(argv)
    seeds = 2 if args.quick else args.seeds
    families = {"paper": Family(), "K = 5": Family(5, args.min_ramp),
                f"K = {args.orders}": Family(args.orders, args.min_ramp)}
    kernel.warm_up()
    problems = [("sim1_pp", "peak_torque", None), ("sim1_pp", "effort", None),
                ("sim1_pp", "time", 3.0), ("sim1_pp", "time", 1.0),
                ("sim3_pp", "effort", None), ("sim3_pp", "time", 25.0)]
    rows = []
    print(f"{seeds} seeds per row; plan s is Plan.wall_s (in process, kernel compiled)\n")
    for name, family in families.items():
        for case, objective, tau_max in problems:
            if args.quick and case == "sim3_pp" and name != "paper":
                continue
            rows.append(measure(case, objective, tau_max, name, family, seeds))
    print_table(rows)
    determinism({k: v for k, v in families.items() if k != "K = 5"})
    if not args.quick:
        six_cases({k: v for k, v in families.items() if k in ("paper", "K = 5")},
                  args.table_seeds)
        land_unchanged()
        closed_loop(families)
    return 0


if __name__ == "__main__":
    sys.exit(main())
