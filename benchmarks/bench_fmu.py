"""Cost of one communication step of the plant FMU from Python, against fmpy's simulate_fmu.

One step is what the co-simulation does every millisecond: set the inputs, advance
by h, read the state. The script times, over the same horizon and step (default
5 s at h = 1 ms, 5000 steps):

- ``FMUPlantCS.step``: ptlum's Co-Simulation adapter (the target: <= 15 us);
- the same three FMI calls through ctypes without the adapter (the floor);
- ``fmpy.simulate_fmu`` of the same FMU as Co-Simulation, with a time-varying input,
  per step both including and excluding its fixed set-up (extraction, parsing,
  instantiation: measured as a one-step run);
- ``NativePlant.step`` and ``FMUPlantME.step`` for context.

Each figure is the median of several repeats. Usage::

    .venv/bin/python benchmarks/bench_fmu.py [--horizon 5] [--h 1e-3] [--repeats 5] [--fmu PATH]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from ptlum.experiments.paper import paper_case
from ptlum.fmu import FMUPlantCS, FMUPlantME, ensure_fmu
from ptlum.plant import NativePlant

TARGET_US = 15.0


def torques(steps: int, h: float) -> np.ndarray:
    t = np.arange(steps) * h
    return np.stack([0.5 * np.sin(2 * np.pi * t), np.zeros_like(t)], -1)


def time_plant(plant, tau: np.ndarray, h: float, repeats: int) -> float:
    """Median seconds per step of ``plant.step`` over the torque sequence."""
    case = paper_case("sim1_pp")
    samples = []
    commands = [tuple(row) for row in tau]  # what a controller hands over: plain floats
    for _ in range(repeats):
        plant.reset(case.q0)
        start = time.perf_counter()
        for command in commands:
            plant.step(h, command)
        samples.append((time.perf_counter() - start) / len(commands))
    return statistics.median(samples)


def time_raw_calls(plant: FMUPlantCS, tau: np.ndarray, h: float, repeats: int) -> float:
    """The adapter's three C calls alone, as it prepared them (buffers bound)."""
    case = paper_case("sim1_pp")
    write_inputs, advance, read_states = plant._write_inputs, plant._advance, plant._read_states
    inputs = plant._inputs
    samples = []
    for _ in range(repeats):
        plant.reset(case.q0)
        t = 0.0
        start = time.perf_counter()
        for tau1, tau2 in tau.tolist():
            inputs[0] = tau1
            inputs[1] = tau2
            write_inputs()
            advance(t, h, 1)
            read_states()
            t += h
        samples.append((time.perf_counter() - start) / len(tau))
    return statistics.median(samples)


def time_simulate_fmu(fmu_path: Path, tau: np.ndarray, h: float, repeats: int
                      ) -> tuple[float, float]:
    """Seconds per step of fmpy's simulate_fmu: (including set-up, excluding set-up)."""
    from fmpy import simulate_fmu

    case = paper_case("sim1_pp")
    steps = len(tau)
    names = ("time", "tau1", "tau2", "tau1_dist", "tau2_dist")
    signal = np.zeros(steps, dtype=[(name, float) for name in names])
    signal["time"] = np.arange(steps) * h
    signal["tau1"], signal["tau2"] = tau[:, 0], tau[:, 1]
    start_values = {"q1": case.q0[0], "q2": case.q0[1]}

    def run(stop_time: float) -> float:
        begin = time.perf_counter()
        simulate_fmu(str(fmu_path), fmi_type="CoSimulation", stop_time=stop_time,
                     step_size=h, output_interval=h, input=signal, start_values=start_values)
        return time.perf_counter() - begin

    full = statistics.median(run(steps * h) for _ in range(repeats))
    setup = statistics.median(run(h) for _ in range(repeats))
    return full / steps, (full - setup) / (steps - 1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=float, default=5.0, help="simulated seconds")
    parser.add_argument("--h", type=float, default=1e-3, help="communication step (s)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--fmu", type=Path, default=None, help="FMU (default: ensure_fmu())")
    args = parser.parse_args(argv)

    fmu_path = ensure_fmu(args.fmu)
    steps = round(args.horizon / args.h)
    tau = torques(steps, args.h)
    case = paper_case("sim1_pp")

    rows: list[tuple[str, float]] = []
    with FMUPlantCS(case.system, case.params, fmu_path=fmu_path) as cs:
        rows.append(("FMUPlantCS.step (ptlum adapter)", time_plant(cs, tau, args.h,
                                                                   args.repeats)))
        rows.append(("raw ctypes: SetReal + DoStep + GetReal", time_raw_calls(
            cs, tau, args.h, args.repeats)))
    with_setup, without_setup = time_simulate_fmu(fmu_path, tau, args.h, args.repeats)
    rows.append(("fmpy.simulate_fmu (CS), incl. set-up", with_setup))
    rows.append(("fmpy.simulate_fmu (CS), excl. set-up", without_setup))
    rows.append(("NativePlant.step (numpy RK4)", time_plant(
        NativePlant(case.system, case.params), tau, args.h, args.repeats)))
    with FMUPlantME(case.system, case.params, fmu_path=fmu_path) as me:
        rows.append(("FMUPlantME.step (CVODE, rtol 1e-12)", time_plant(
            me, tau, args.h, max(1, args.repeats // 3))))

    reference = rows[0][1]
    print(f"plant FMU: {fmu_path}")
    print(f"{steps} steps of h = {args.h:g} s ({args.horizon:g} s), median of "
          f"{args.repeats} repeats, sim1_pp\n")
    print(f"| {'per communication step':<42} | {'us/step':>9} | {'vs FMUPlantCS':>13} |")
    print(f"|{'-' * 44}|{'-' * 11}|{'-' * 15}|")
    for label, seconds in rows:
        print(f"| {label:<42} | {seconds * 1e6:9.2f} | {seconds / reference:12.2f}x |")
    verdict = "meets" if reference * 1e6 <= TARGET_US else "MISSES"
    print(f"\nFMUPlantCS: {reference * 1e6:.2f} us/step, {verdict} the target of "
          f"{TARGET_US:g} us; simulate_fmu takes {with_setup / reference:.1f}x as long per step "
          f"({without_setup / reference:.1f}x without its set-up).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
