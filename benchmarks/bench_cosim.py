"""Closed-loop co-simulation cost against fmpy's own open-loop simulate_fmu.

sim1_pp, 5 s at a 1 ms communication step, the paper's plan replayed (planned
once, outside the timings). Timed in the same run, median of several repeats:

- ptlum's closed loop with the ``fmu-cs`` plant: plant instantiation plus
  ``cosimulate`` (read outputs, controller ``output()``, hold, ``doStep``);
- ``fmpy.simulate_fmu`` of the same FMU, open loop, same horizon, step and
  output interval, with a recorded torque signal as input (its own set-up,
  instantiation and result recording included, as ptlum's are);
- the ``native`` and ``fmu-me`` plants for context.

Target: fmu-cs closed loop / simulate_fmu <= 1.5. Usage::

    .venv/bin/python benchmarks/bench_cosim.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from ptlum.experiments.config import load_config
from ptlum.experiments.planning import plan_experiment as plan
from ptlum.experiments.run import simulate
from ptlum.fmu import ensure_fmu

TARGET_RATIO = 1.5
CONFIG = Path(__file__).resolve().parents[1] / "experiments" / "paper" / "sim1_pp.toml"


def time_closed_loop(config, plan_, implementation, fmu_path, repeats):
    """Median seconds of simulate() (plant set-up + closed loop), of the loop alone, a result."""
    total, loop = [], []
    result = None
    for _ in range(repeats):
        start = time.perf_counter()
        result = simulate(config, plan_, implementation, fmu_path=fmu_path)
        total.append(time.perf_counter() - start)
        loop.append(result.wall_s)
    return statistics.median(total), statistics.median(loop), result


def time_simulate_fmu(fmu_path, config, tau, repeats):
    """Median seconds of fmpy.simulate_fmu over the same horizon, step and output interval."""
    from fmpy import simulate_fmu

    step, duration = config.simulation.step, config.simulation.duration
    names = ("time", "tau1", "tau2", "tau1_dist", "tau2_dist")
    signal = np.zeros(len(tau), dtype=[(name, float) for name in names])
    signal["time"] = np.arange(len(tau)) * step
    signal["tau1"], signal["tau2"] = tau[:, 0], tau[:, 1]
    start_values = {"q1": config.q0[0], "q2": config.q0[1], **config.params.as_dict(),
                    "passive_joint": config.system.passive_joint,
                    "max_step": config.max_step}
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        simulate_fmu(str(fmu_path), fmi_type="CoSimulation", stop_time=duration,
                     step_size=step, output_interval=step, input=signal,
                     start_values=start_values)
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    config = load_config(CONFIG)
    plan_ = plan(config)
    fmu_path = ensure_fmu()
    steps = round(config.simulation.duration / config.simulation.step)
    rows = []
    _, _, cs_run = time_closed_loop(config, plan_, "fmu-cs", fmu_path, 1)  # warm, and the input
    # Interleave the two measurements that form the ratio, so that load from
    # other processes on a shared machine falls on both alike.
    pairs = [(time_closed_loop(config, plan_, "fmu-cs", fmu_path, 1),
              time_simulate_fmu(fmu_path, config, cs_run.tau, 1)) for _ in range(args.repeats)]
    cs_total = statistics.median(pair[0][0] for pair in pairs)
    cs_loop = statistics.median(pair[0][1] for pair in pairs)
    fmpy_total = statistics.median(pair[1] for pair in pairs)
    native_total, native_loop, _ = time_closed_loop(config, plan_, "native", None, args.repeats)
    me_total, me_loop, _ = time_closed_loop(config, plan_, "fmu-me", fmu_path,
                                            max(1, args.repeats // 2))
    rows.append(("fmpy.simulate_fmu, open loop (baseline)", fmpy_total, None))
    rows.append(("ptlum closed loop, fmu-cs", cs_total, cs_loop))
    rows.append(("ptlum closed loop, native", native_total, native_loop))
    rows.append(("ptlum closed loop, fmu-me (CVODE)", me_total, me_loop))
    print(f"sim1_pp, {config.simulation.duration:g} s at h = {config.simulation.step:g} s "
          f"({steps} steps), median of {args.repeats}")
    print(f"| {'run':42s} | total s | loop s | us/step | vs simulate_fmu |")
    print(f"|{'-' * 44}|---------|--------|---------|-----------------|")
    for label, total, loop in rows:
        loop_text = f"{loop:6.3f}" if loop is not None else "     -"
        print(f"| {label:42s} | {total:7.3f} | {loop_text} | {total / steps * 1e6:7.1f} | "
              f"{total / fmpy_total:15.2f} |")
    ratio = cs_total / fmpy_total
    verdict = "meets" if ratio <= TARGET_RATIO else "misses"
    print(f"fmu-cs closed loop / simulate_fmu = {ratio:.2f} ({verdict} the target "
          f"<= {TARGET_RATIO})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
