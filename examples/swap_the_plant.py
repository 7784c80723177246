"""Run one plan against the three plant implementations, then against a wrong model.

The co-simulation master takes any object with ``reset``, ``step`` and ``state``:
``make_plant`` returns the native RK4 stepper, the FMU in Co-Simulation (its own RK4,
the native stepper's twin in C: equal bit for bit) or the FMU in Model Exchange
(integrated by CVODE: equal to within the solver's tolerance). The FMU is compiled on
first use and kept (``ptlum.fmu.default_fmu_path()``). Last, the true arm is made 10 %
heavier than the controller's model, which is how model error is studied. Writes
final_states.csv under --out.

    python examples/swap_the_plant.py [--out DIR]
"""

import argparse
import dataclasses
import tempfile
from pathlib import Path

import numpy as np

from ptlum.experiments.cosim import cosimulate, summarize
from ptlum.experiments.paper import paper_case
from ptlum.experiments.planning import plan_experiment
from ptlum.experiments.run import simulate
from ptlum.fmu import IMPLEMENTATIONS, ensure_fmu, make_plant
from ptlum.smc import controller_system, reference_from_plan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="output folder (default: a new temporary one)")
    out = parser.parse_args().out or Path(tempfile.mkdtemp(prefix="ptlum-swap-"))
    out.mkdir(parents=True, exist_ok=True)

    config = paper_case("sim1_pp").config
    plan = plan_experiment(config)       # planned once: the plan does not depend on the plant
    # Compiles the FMU only if missing or out of date, at $PTLUM_FMU if set, else at
    # ./build/PlanarTwoLink.fmu of the current folder (or ~/.cache/ptlum if unwritable).
    fmu = ensure_fmu()
    print(f"FMU: {fmu}")

    controller = controller_system(config.system, config.params, config.gains)
    states = {}
    for implementation in IMPLEMENTATIONS:       # ("native", "fmu-cs", "fmu-me")
        # The FMU plants hold a loaded library and an unpacked folder: `with` frees them.
        with make_plant(config.system, config.params, implementation,
                        max_step=config.max_step, fmu_path=fmu) as plant:
            result = cosimulate(plant, controller, reference_from_plan(plan), config.q0,
                                step=config.simulation.step,
                                duration=config.simulation.duration)
        states[implementation] = result.state
        # The largest difference anywhere along the 5 s trajectory, not only at the end.
        diff = np.max(np.abs(result.state - states["native"]))
        print(f"{implementation:7s} final [q1 q2 dq1 dq2] = "
              f"{np.array2string(result.state[-1], precision=6)}  "
              f"max |x - x_native| = {diff:.3g}")

    np.savetxt(out / "final_states.csv", [states[name][-1] for name in IMPLEMENTATIONS],
               delimiter=",", fmt="%.17g", header="q1,q2,dq1,dq2 (rows: "
               + ", ".join(IMPLEMENTATIONS) + ")")

    # Model error: PlantParams is a frozen dataclass, so replace() makes the true arm.
    # simulate() keeps the config's (nominal) model for the controller and the plan.
    for m2 in (config.params.m2, 1.1 * config.params.m2):
        true_arm = dataclasses.replace(config.params, m2=m2)
        run = simulate(config, plan, "native", plant_params=true_arm)
        error = summarize(run.time, run.state, run.tau, plan.qd, plan.tf,
                          config.system)["terminal_error"]
        print(f"true m2 = {m2:.3f} kg (model {config.params.m2:g}): "
              f"terminal error = {error:.3e}")
    print(f"output in {out}")


if __name__ == "__main__":
    main()
