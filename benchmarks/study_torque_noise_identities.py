"""Why ``replan`` loses to the open loop under torque noise: the momentum identities.

The identifier (:class:`ptlum.plant.identification.MomentumIdentifier`) references every
row to the start at rest: ``Y(q, dq) theta = T``, T the integral of the commanded torque
since t = 0. Torque the actuator adds on its own (the robustness benchmark's torque noise)
is in the arm's momentum but not in T, and its integral is a random walk that every later
row carries. This study replays replan runs of a paper case offline, the commanded torque
and the true state (plus white sensor noise of the given sigma), and fits theta from the
whole 8 s two ways:

- ``start``: the product's identifier itself, fed sample by sample as the supervisor
  feeds it (bias-compensated least squares, rows from the start);
- ``window W``: the same rows with an unknown offset per identity and per window of W
  seconds (fixed effects: each window's rows and right-hand sides taken from their own
  mean), the velocity noise's share compensated as the identifier does, scaled by
  1 - 1/K for a window of K samples. A numpy prototype, not in the library.

It prints the worst relative error of (a, b, d) per run. Usage::

    .venv/bin/python benchmarks/study_torque_noise_identities.py [--case sim3_pp]
        [--torque 0.25,1.5] [--sensor 0.2,1.0] [--windows 0.25,0.5,1,2] [--repeats 2]

``--torque`` are sigmas in N m; ``--sensor`` fractions of the benchmark's 5 mrad and
0.05 rad/s (0.2 is 1 mrad and 0.01 rad/s).
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DURATION = 8.0


def _fixed_effects(q, dq, tau, h, q0, window: float) -> np.ndarray:
    """theta from the identities with an offset per window (module docstring)."""
    from ptlum.plant.identification import momentum_regressor, velocity_noise_normal
    from ptlum.plant.observer import SECOND_DIFFERENCE_VARIANCE

    second = np.diff(dq, n=2, axis=0)
    v1, v2 = (second ** 2).mean(axis=0) / SECOND_DIFFERENCE_VARIANCE
    g = np.sin(q[:, 1]) * (dq[:, 0] ** 2 - v1 + dq[:, 0] * dq[:, 1])
    s = np.concatenate([[0.0], np.cumsum(0.5 * h * (g[1:] + g[:-1]))])
    torque = np.vstack([np.zeros(2), np.cumsum(h * tau[:-1], axis=0)])
    rows = momentum_regressor(q, dq, s, q0)
    c = np.cos(q[:, 1])
    k = max(2, round(window / h))
    normal, moment, noise = np.zeros((3, 3)), np.zeros(3), np.zeros((3, 3))
    for start in range(1, len(q), k):
        block = slice(start, min(start + k, len(q)))
        count = block.stop - block.start
        if count < 2:
            continue
        a = (rows[block] - rows[block].mean(axis=0)).reshape(-1, 3)
        b = (torque[block] - torque[block].mean(axis=0)).reshape(-1)
        normal += a.T @ a
        moment += a.T @ b
        noise += (1.0 - 1.0 / count) * velocity_noise_normal(
            v1, v2, count, c[block].sum(), (c[block] ** 2).sum())
    return np.linalg.solve(normal - noise, moment)


def _error(theta, true, identified: bool) -> str:
    if not identified:
        return "nominal"
    return f"{np.abs(np.asarray(theta) / true - 1.0).max():.2%}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="sim3_pp")
    parser.add_argument("--torque", default="0.25,1.5")
    parser.add_argument("--sensor", default="0.2,1.0")
    parser.add_argument("--windows", default="0.25,0.5,1,2")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)

    from ptlum.experiments.config import load_config
    from ptlum.experiments.config.experiment import SimulationSpec
    from ptlum.experiments.planning import plan_experiment
    from ptlum.experiments.run import simulate
    from ptlum.plant.dynamics import inertia_coefficients
    from ptlum.plant.identification import MomentumIdentifier
    from ptlum.plant.imperfect import Imperfections

    text = (ROOT / "experiments" / "paper" / f"{args.case}.toml").read_text()
    text, count = re.subn(r"^\[controller\]$", '[controller]\npassive = "replan"', text,
                          flags=re.M)
    if count != 1:
        sys.exit(f"{args.case}: no [controller] table to switch to replan")
    windows = [float(v) for v in args.windows.split(",")]
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"{args.case}_replan.toml"
        path.write_text(text)
        config = load_config(path)
    plan = plan_experiment(config)
    h = config.simulation.step
    true = np.array(inertia_coefficients(config.params))
    cases = [("torque", float(v)) for v in args.torque.split(",") if v] + \
        [("sensor", float(v)) for v in args.sensor.split(",") if v]
    print(f"{args.case}, replan runs of {DURATION:g} s, theta fitted from all of it: "
          f"worst relative error of (a, b, d)\n")
    print("| noise | repeat | online estimate | start | " +
          " | ".join(f"window {w:g} s" for w in windows) + " |")
    print("|---" * (4 + len(windows)) + "|")
    for kind, level in cases:
        for repeat in range(args.repeats):
            imperfections = Imperfections(torque_noise=level, seed=repeat) if kind == "torque" \
                else Imperfections(q_noise=5e-3 * level, dq_noise=0.05 * level, seed=repeat)
            run = replace(config, simulation=SimulationSpec(DURATION, h),
                          imperfections=imperfections)
            result = simulate(run, plan, "native")
            state = result.state.copy()
            if kind == "sensor":     # the sensors' noise, drawn anew at the same sigma
                sigma = np.array([5e-3 * level] * 2 + [0.05 * level] * 2)
                state += sigma * np.random.default_rng(100 + repeat).standard_normal(
                    state.shape)
            q, dq, tau = state[:, :2], state[:, 2:], result.tau
            identifier = MomentumIdentifier(config.params, config.q0)
            for k in range(1, len(q)):
                identifier.update(h, q[k], dq[k], tau[k - 1])
            estimate = identifier.estimate()
            fits = [_fixed_effects(q, dq, tau, h, config.q0, w) for w in windows]
            cells = [_error(result.estimate["theta"], true, result.estimate["identified"]),
                     _error(estimate.theta, true, estimate.identified)]
            cells += [_error(theta, true, True) for theta in fits]
            label = f"{level:g} N m" if kind == "torque" else f"sensors x{level:g}"
            print(f"| {label} | {repeat} | " + " | ".join(cells) + " |", flush=True)
    print("\n(nominal: not identified, the model kept; here the model is the true arm)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
