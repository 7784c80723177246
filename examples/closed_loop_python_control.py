"""The closed loop as one python-control system, simulated by python-control.

``closed_loop_system`` wires reference -> controller -> plant -> controller by signal
name into a system with no inputs, the plant's four states, and the outputs
``q1 q2 dq1 dq2 tau1 tau2 S e de``. Unlike the co-simulation master it is the
*continuous* loop: the torque is recomputed at every solver stage, with no zero-order
hold, so it is the yardstick the 1 ms co-simulation is measured against. Writes the
response to closed_loop.npz under --out.

    python examples/closed_loop_python_control.py [--out DIR]
"""

import argparse
import tempfile
from pathlib import Path

import control
import numpy as np

from ptlum.experiments.paper import paper_case
from ptlum.experiments.planning import plan_experiment
from ptlum.plant import plant_system
from ptlum.smc import closed_loop_system, controller_system, reference_from_plan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="output folder (default: a new temporary one)")
    out = parser.parse_args().out or Path(tempfile.mkdtemp(prefix="ptlum-loop-"))
    out.mkdir(parents=True, exist_ok=True)

    config = paper_case("sim1_pp").config
    system, params = config.system, config.params
    plan = plan_experiment(config)
    loop = closed_loop_system(plant_system(system, params),
                              controller_system(system, params, config.gains),
                              reference_from_plan(plan))
    print(f"outputs: {loop.output_labels}")
    print(f"states:  {loop.state_labels}, inputs: {loop.input_labels}")

    t = np.linspace(0.0, config.simulation.duration, 501)
    x0 = [*config.q0, 0.0, 0.0]              # start at rest
    # Mind the solver's tolerance. Nothing controls the passive joint: the default RK45
    # (rtol 1e-3) leaves it a residual speed at tf (~0.03 rad/s) and, with no gravity, it
    # drifts on at that speed. Tight tolerances make this the exact continuous loop.
    tight = control.input_output_response(loop, t, 0.0, x0, solve_ivp_method="DOP853",
                                          solve_ivp_kwargs={"rtol": 1e-9, "atol": 1e-11})
    loose = control.input_output_response(loop, t, 0.0, x0)
    for label, response in (("DOP853, rtol 1e-9", tight), ("default RK45", loose)):
        q = response.outputs[:2, -1]         # outputs are (signal, time)
        print(f"{label:18s} final q = {np.round(q, 6).tolist()}, "
              f"max |q - qd| = {np.max(np.abs(q - plan.qd)):.2e}")

    # Parameters are prefixed per subsystem (plant_*, smc_*): a heavier true arm, with
    # the controller's model left nominal, needs no rebuild of the loop.
    heavier = control.input_output_response(
        loop, t, 0.0, x0, params={"plant_m2": 1.1 * params.m2}, solve_ivp_method="DOP853",
        solve_ivp_kwargs={"rtol": 1e-9, "atol": 1e-11})
    print(f"true m2 +10 %      final q = {np.round(heavier.outputs[:2, -1], 6).tolist()}")

    peak = np.max(np.abs(tight.outputs[loop.output_labels.index("tau1")]))
    print(f"peak |tau1| (continuous): {peak:.3f} N m")
    np.savez(out / "closed_loop.npz", time=tight.time, outputs=tight.outputs,
             labels=np.array(loop.output_labels))
    print(f"output in {out}")


if __name__ == "__main__":
    main()
