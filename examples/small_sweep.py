"""A small Monte Carlo robustness sweep: sim1_pp with both link masses within +-10 %.

A sweep is a base experiment, what varies around it and how many samples. The planner
and the controller keep the nominal model; only the true plant of each sample differs.
``run_sweep`` plans once, runs each sample as a Dask task on a LocalCluster (here 2
worker processes) and streams each row into results.csv as it finishes. Samples are
drawn deterministically from (seed, index), so the same 16 rows come back every time.
Writes sweep/{sweep.json, plan.json, results.csv} under --out.

    python examples/small_sweep.py [--out DIR]
"""

import argparse
import tempfile
from pathlib import Path

from ptlum.experiments.paper import paper_config
from ptlum.experiments.sweeps.config import sweep_from_dict
from ptlum.experiments.sweeps.runner import run_sweep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="output folder (default: a new temporary one)")
    out = parser.parse_args().out or Path(tempfile.mkdtemp(prefix="ptlum-sweep-"))
    out.mkdir(parents=True, exist_ok=True)

    # The same mapping a sweep TOML file holds (experiments/sweeps/sim1_pp_mass.toml is
    # this sweep with 200 samples on fmu-cs; load_sweep(path) reads such a file). With no
    # file, a relative "base" would be taken from the current folder: give it absolute.
    sweep = sweep_from_dict({
        "base": str(paper_config("sim1_pp")),
        "samples": 16,
        "implementation": "native",
        "vary": {"plant.m1": {"relative": 0.1}, "plant.m2": {"relative": 0.1}},
    })

    # Without resume=True a folder that already has a results.csv is refused; with it, the
    # table is continued (checked to come from the same sweep) and only missing samples
    # run, so running this script twice with the same --out reuses the rows.
    outcome = run_sweep(sweep, out / "sweep", workers=2, resume=True)

    rows = outcome.rows                  # dicts, in sample order
    successes = [row for row in rows if row["success"]]
    errors = sorted(row["terminal_error"] for row in rows if row["completed"]) or [float("nan")]
    print(f"{len(rows)} samples ({len(outcome.ran)} run now, in {outcome.wall_s:.1f} s), "
          f"{sum(not row['completed'] for row in rows)} failed to complete")
    print(f"success (terminal error <= {sweep.success_threshold:g}): "
          f"{len(successes)}/{len(rows)} = {len(successes) / len(rows):.0%}")
    print(f"terminal error: median {errors[len(errors) // 2]:.2e}, worst {errors[-1]:.2e}")
    # The nominal plan is tuned to the model: the passive link drifts off its target as
    # soon as the true m2 differs by a few per cent (m1 matters much less), so only
    # samples close to the model succeed. Which ones:
    for row in successes:
        print(f"  succeeded: m1 = {row['plant.m1']:.4f}, m2 = {row['plant.m2']:.4f} kg")
    print(f"table: {outcome.results}")
    print(f"output in {out}")


if __name__ == "__main__":
    main()
