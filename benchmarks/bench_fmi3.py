"""Cost of one communication step of the plant FMU in FMI 3.0 against FMI 2.0, from Python.

One step is what the co-simulation does every millisecond: set the inputs, advance
by h, read the state. The script builds (or finds current) both FMUs of the one
model, checks both with fmpy's validator, and times in the same run, alternating
the two versions within each repeat so that a busy machine slows both alike:

- ``FMUPlantCS.step`` with ``fmi_version=2`` and ``fmi_version=3``: the ptlum adapter,
  the figure the target is about (FMI 3.0 at most 1.2x FMI 2.0 per step);
- the adapter's three prepared C calls alone (the floor of each version);
- ``FMUPlantME.step`` of both, over a shorter horizon, for context.

It also checks that the two Co-Simulation runs end in the same state, bit for bit.
Each figure is the median of the repeats. Usage::

    .venv/bin/python benchmarks/bench_fmi3.py [--steps 20000] [--h 1e-3] [--repeats 7]
                                              [--fmu2 PATH] [--fmu3 PATH]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from fmpy.validation import validate_fmu

from ptlum.experiments.paper import paper_case
from ptlum.fmu import FMUPlantCS, FMUPlantME, ensure_fmu

TARGET_RATIO = 1.2
CASE = "sim1_pp"


def commands(steps: int, h: float) -> list[tuple[float, float]]:
    """What a controller hands over each step: plain floats, a smooth torque."""
    t = np.arange(steps) * h
    return [(0.5 * np.sin(2 * np.pi * tk), 0.0) for tk in t.tolist()]


def one_run(plant, tau, h: float) -> tuple[float, np.ndarray]:
    """Seconds per ``plant.step`` over the commands, and the final state."""
    plant.reset(paper_case(CASE).q0)
    start = time.perf_counter()
    for command in tau:
        plant.step(h, command)
    return (time.perf_counter() - start) / len(tau), plant.state


def one_raw_run(plant: FMUPlantCS, tau, h: float) -> float:
    """Seconds per step of the adapter's three prepared C calls, without the adapter."""
    write_inputs, advance, read_states = plant._write_inputs, plant._advance, plant._read_states
    inputs = plant._inputs
    plant.reset(paper_case(CASE).q0)
    t = 0.0
    start = time.perf_counter()
    for tau1, tau2 in tau:
        inputs[0] = tau1
        inputs[1] = tau2
        write_inputs()
        advance(t, h, 1)
        read_states()
        t += h
    return (time.perf_counter() - start) / len(tau)


def interleaved(plants: dict[int, object], run, repeats: int) -> dict[int, float]:
    """Median per version, the versions taking turns within each repeat."""
    samples: dict[int, list[float]] = {version: [] for version in plants}
    for _ in range(repeats):
        for version, plant in plants.items():
            samples[version].append(run(plant))
    return {version: statistics.median(values) for version, values in samples.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="steps per repeat")
    parser.add_argument("--h", type=float, default=1e-3, help="communication step (s)")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--fmu2", type=Path, default=None, help="FMI 2.0 FMU (default: built)")
    parser.add_argument("--fmu3", type=Path, default=None, help="FMI 3.0 FMU (default: built)")
    args = parser.parse_args(argv)

    paths = {2: ensure_fmu(args.fmu2), 3: ensure_fmu(args.fmu3, fmi_version=3)}
    problems = {version: validate_fmu(str(path)) for version, path in paths.items()}
    tau = commands(args.steps, args.h)
    case = paper_case(CASE)

    finals: dict[int, np.ndarray] = {}

    def step_run(plant):
        seconds, finals[plant.fmi_version] = one_run(plant, tau, args.h)
        return seconds

    cs = {v: FMUPlantCS(case.system, case.params, fmu_path=p, fmi_version=v)
          for v, p in paths.items()}
    try:
        adapter = interleaved(cs, step_run, args.repeats)
        raw = interleaved(cs, lambda plant: one_raw_run(plant, tau, args.h), args.repeats)
    finally:
        for plant in cs.values():
            plant.close()
    me_tau = tau[:min(len(tau), 2000)]
    me = {v: FMUPlantME(case.system, case.params, fmu_path=p, fmi_version=v)
          for v, p in paths.items()}
    try:
        cvode = interleaved(me, lambda plant: one_run(plant, me_tau, args.h)[0],
                            max(1, args.repeats // 3))
    finally:
        for plant in me.values():
            plant.close()

    for version, path in paths.items():
        verdict = "no problems found" if not problems[version] else "; ".join(problems[version])
        print(f"FMI {version}.0 FMU: {path}\n  fmpy validate: {verdict}")
    print(f"\n{args.steps} steps of h = {args.h:g} s per repeat (FMUPlantME: {len(me_tau)}), "
          f"median of {args.repeats} repeats, {CASE}\n")
    print(f"| {'per communication step':<40} | {'FMI 2.0 us':>10} | {'FMI 3.0 us':>10} "
          f"| {'3.0 / 2.0':>9} |")
    print(f"|{'-' * 42}|{'-' * 12}|{'-' * 12}|{'-' * 11}|")
    rows = (("FMUPlantCS.step (ptlum adapter)", adapter),
            ("prepared C calls: set, step, get", raw),
            ("FMUPlantME.step (CVODE, rtol 1e-12)", cvode))
    for label, figures in rows:
        print(f"| {label:<40} | {figures[2] * 1e6:10.2f} | {figures[3] * 1e6:10.2f} "
              f"| {figures[3] / figures[2]:8.2f}x |")
    ratio = adapter[3] / adapter[2]
    same = np.array_equal(finals[2], finals[3])
    verdict = "meets" if ratio <= TARGET_RATIO else "MISSES"
    print(f"\nFMI 3.0 Co-Simulation costs {ratio:.2f}x FMI 2.0 per step: {verdict} the target "
          f"of <= {TARGET_RATIO:g}x. Final states {'equal bit for bit' if same else 'DIFFER'}.")
    return 0 if not any(problems.values()) and same else 1


if __name__ == "__main__":
    sys.exit(main())
