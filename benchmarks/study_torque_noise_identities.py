"""Why ``replan`` loses to the open loop under torque noise: the momentum identities.

The identifier (:class:`ptlum.plant.identification.MomentumIdentifier`) references every
row to the start at rest: ``Y(q, dq) theta = T``, T the integral of the commanded torque
since t = 0. Torque the actuator adds on its own (the robustness benchmark's torque noise)
is in the arm's momentum but not in T, and its integral is a random walk that every later
row carries. This study replays replan runs of a paper case offline, the commanded torque
and the true state (plus white sensor noise of the given sigma), and fits theta from the
whole 8 s two ways:

- ``start``: the product's identifier itself, fed sample by sample as the supervisor
  feeds it (bias-compensated least squares, rows from the start, the ratios from the
  passive joint's identity);
- ``start, both identities``: the same with ``ratio_from_passive = false``, the ratios
  too from both identities together;
- ``window W``: the same identifier with ``window = W`` (``identity_window`` in a
  config), its fit with an unknown offset per identity and per window of W seconds
  (fixed effects), whether or not the estimate would take it; a ``*`` marks where it
  would (the two fits disagree).

It prints the worst relative error of (a, b, d) per run, and of the ratio b / d, all that
the Pendubot's passive joint depends on. Usage::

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


def _error(theta, true, identified: bool) -> str:
    """The worst relative error of (a, b, d), then that of b / d."""
    if not identified:
        return "nominal"
    theta = np.asarray(theta)
    ratio = theta[1] / theta[2] / (true[1] / true[2]) - 1.0
    return f"{np.abs(theta / true - 1.0).max():.2%} ({abs(ratio):.2%})"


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
    print("| noise | repeat | online estimate | start | start, both identities | " +
          " | ".join(f"window {w:g} s" for w in windows) + " |")
    print("|---" * (5 + len(windows)) + "|")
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
            passive = config.system.passive
            identifiers = [MomentumIdentifier(config.params, config.q0, passive=passive),
                           MomentumIdentifier(config.params, config.q0)] + [
                MomentumIdentifier(config.params, config.q0, window=w) for w in windows]
            for k in range(1, len(q)):
                for identifier in identifiers:
                    identifier.update(h, q[k], dq[k], tau[k - 1])
            cells = [_error(result.estimate["theta"], true, result.estimate["identified"])]
            for identifier in identifiers[:2]:
                estimate = identifier.estimate()
                cells.append(_error(estimate.theta, true, estimate.identified))
            for identifier in identifiers[2:]:
                _, windowed = identifier.fits_of(identifier.state)
                taken = "*" if identifier.estimate().windowed else ""
                cells.append(_error(windowed.theta, true, windowed.identified) + taken)
            label = f"{level:g} N m" if kind == "torque" else f"sensors x{level:g}"
            print(f"| {label} | {repeat} | " + " | ".join(cells) + " |", flush=True)
    print("\n(nominal: not identified, the model kept; here the model is the true arm; in "
          "brackets the error of b / d; * the estimate takes the windowed fit)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
