"""The best plans of sim1_pp: least peak torque, least effort, least time, against one that lands.

Plans the paper's case sim1_pp four ways with ``plan_task(..., objective=...)``: any plan
that lands (the default), the least peak |tau_a|, the least integral of tau_a^2 and the
least time within the paper's bound of 3 N m, in the paper's family (orders 1-3, ramps
of at least 0.25 s) or a richer one (``--orders``, ``--min-ramp``). Prints each plan's
motion time, peak torque and effort, and draws their torques and velocities side by
side (``plot_plans``) to objectives.png under --out.

    python examples/optimal_plans.py [--orders K] [--min-ramp S] [--out DIR]

The README's figure is ``--orders 8 --min-ramp 0.05``.
"""

import argparse
import tempfile
from pathlib import Path

from ptlum.experiments.paper import paper_case
from ptlum.experiments.reports.plan_figure import plot_plans
from ptlum.planner import Family, plan_task
from ptlum.planner.replay import replay


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--orders", type=int, default=3, help="K of the family (default 3)")
    parser.add_argument("--min-ramp", type=float, default=0.25,
                        help="shortest ramp of the family (s, default 0.25)")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="output folder (default: a new temporary one)")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="ptlum-optimal-"))
    out.mkdir(parents=True, exist_ok=True)
    case = paper_case("sim1_pp")
    family = Family(args.orders, args.min_ramp)
    plans = [plan_task(case.task, tau_max=case.tau_bound)]       # lands, paper's family
    for objective in ("peak_torque", "effort", "time"):
        plans.append(plan_task(case.task, objective=objective, tau_max=case.tau_bound,
                               family=family))
    print(f"sim1_pp, family K = {family.orders}, min_ramp = {family.min_ramp:g} s")
    print(f"{'plan':<12} {'tf (s)':>7} {'peak |tau_a| (N m)':>19} {'effort (N^2 m^2 s)':>19}"
          f" {'planning (s)':>13}")
    for plan in plans:
        motion = replay(plan.task, plan.p)         # an independent check of each plan
        print(f"{plan.objective:<12} {plan.tf:7.3f} {motion.peak_abs_tau_a:19.3f} "
              f"{motion.effort:19.4f} {plan.wall_s:13.2f}")
    figure = plot_plans(out / "objectives.png", plans, tau_bound=case.tau_bound,
                        title=f"sim1_pp: four plans (optima in K = {family.orders}, ramps "
                              f">= {family.min_ramp:g} s)")
    print(f"figure {figure.name}; output in {out}")


if __name__ == "__main__":
    main()
