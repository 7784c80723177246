"""Plan the paper's case sim1_pp and co-simulate it, piece by piece, from Python.

The pieces ``ptlum run`` puts together: a config (here one of the paper's cases), the
planner (nine trajectory parameters for the active joint), the sliding-mode controller
as a python-control system, the native RK4 plant, and the fixed-step co-simulation
master. Prints the plan's landing error h, then the simulated run's terminal error,
peak torque and settling time; writes plan.json and trajectory.csv under --out.

    python examples/plan_and_simulate.py [--out DIR]
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np

from ptlum.experiments.cosim import cosimulate, summarize
from ptlum.experiments.paper import paper_case
from ptlum.planner import plan_task, save_plan
from ptlum.plant import NativePlant
from ptlum.smc import controller_system, reference_from_plan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="output folder (default: a new temporary one)")
    out = parser.parse_args().out or Path(tempfile.mkdtemp(prefix="ptlum-plan-"))
    out.mkdir(parents=True, exist_ok=True)

    # The case's config holds the arm, the task (q0 -> qd in tf), the gains and the step.
    config = paper_case("sim1_pp").config

    # plan_experiment(config) from ptlum.experiments.planning does the same from the whole
    # config; plan_task is the planner's own front door: a Task and the limits to hold.
    plan = plan_task(config.task, tau_max=config.planner.tau_max)
    save_plan(plan, out / "plan.json")
    print(f"plan: h = {plan.fitness:.2e} after {plan.evaluations} evaluations, "
          f"planned peak |tau_a| = {plan.peak_abs_tau_a:.3f} N m")

    # Every factory takes (system, params, ...). The controller gets the *model* of the
    # arm, the plant the *true* arm: here they are the same (swap_the_plant.py varies it).
    plant = NativePlant(config.system, config.params, config.max_step)
    controller = controller_system(config.system, config.params, config.gains)
    reference = reference_from_plan(plan)

    # The master holds each torque over one communication step (zero-order hold).
    result = cosimulate(plant, controller, reference, config.q0,
                        step=config.simulation.step, duration=config.simulation.duration)

    # terminal_error is h of the *simulated* motion at tf: |q_a - q_ad| + |q_p - q_pd| + |dq_p|.
    summary = summarize(result.time, result.state, result.tau, plan.qd, plan.tf,
                        config.system)
    np.savetxt(out / "trajectory.csv", np.column_stack([result.time, result.state, result.tau]),
               delimiter=",", fmt="%.17g", header="t,q1,q2,dq1,dq2,tau1,tau2", comments="")

    active = config.system.active
    print(f"terminal error at tf = {plan.tf:g} s: {summary['terminal_error']:.3e}")
    print(f"peak |tau_a|: {summary['peak_abs_tau'][active]:.3f} N m "
          f"(bound {config.planner.tau_max:g})")
    print(f"settling time: {summary['settling_time']} s")
    print(f"final q: {np.round(result.state[-1, :2], 5).tolist()} (target {plan.qd})")
    print(f"output in {out}")


if __name__ == "__main__":
    main()
