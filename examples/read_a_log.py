"""Run one experiment, read its log.mcap back into numpy arrays, and plot it.

``run_experiment`` writes a run folder (plan.json, log.mcap, run.png, summary.json);
``read_run_log`` reads the MCAP log with every CRC checked, into one array per topic
and field, plus the run's metadata and attachments. The numbers read back are the
very doubles that were simulated. Draws q1, q2 and tau_a from the log alone into
log_plot.png under --out (matplotlib's object API: no pyplot, no display needed).

    python examples/read_a_log.py [--out DIR]
"""

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ptlum.experiments.cosim import summarize
from ptlum.experiments.logs import read_run_log
from ptlum.experiments.paper import paper_case
from ptlum.experiments.run import run_experiment


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="output folder (default: a new temporary one)")
    out = parser.parse_args().out or Path(tempfile.mkdtemp(prefix="ptlum-log-"))
    out.mkdir(parents=True, exist_ok=True)

    config = paper_case("sim1_pp").config
    # continuous=False skips the no-hold yardstick (seconds of adaptive ODE solving; see
    # closed_loop_python_control.py), which only adds a line to summary.json.
    outcome = run_experiment(config, "native", folder=out / "run", continuous=False)
    print(f"run folder: {outcome.folder} ({', '.join(p.name for p in outcome.files.values())})")

    log = read_run_log(outcome.files["log"])
    print(f"{len(log.time)} steps; topics: {log.message_counts}")
    print(f"metadata: case={log.info['case']}, plant={log.info['plant_implementation']}, "
          f"system={log.system.value}, target={log.target}, tf={log.tf}")
    print(f"attachments: {sorted(log.attachments)}")
    # Properties are shortcuts into log.topics, e.g. log.state[:, 0] is this array:
    q1 = log.topics["/ptlum/state"]["q1"]
    same = np.array_equal(log.state, outcome.result.state)
    print(f"log state equals the simulated state bit for bit: {same}")

    # The summary recomputed from the log alone matches summary.json.
    again = summarize(log.time, log.state, log.tau, log.target, log.tf, log.system)
    written = json.loads(outcome.files["summary"].read_text())
    print(f"terminal error: {again['terminal_error']:.3e} (summary.json: "
          f"{written['terminal_error']:.3e}), |S| at the end: {abs(log.control['S'][-1]):.1e}")

    active = log.system.active           # the actuated joint: tau_a = tau1 on a Pendubot
    figure = Figure(figsize=(7, 5), layout="constrained")
    FigureCanvasAgg(figure)              # attaches itself to the figure as its canvas
    angles, torque = figure.subplots(2, 1, sharex=True)
    angles.plot(log.time, q1, label="q1")
    angles.plot(log.time, log.state[:, 1], label="q2")
    angles.plot(log.time, log.reference["q_a_ref"], "k--", lw=0.8, label="reference q1")
    angles.plot(log.time, log.reference["q_p"], "k:", lw=0.8, label="planned q2")
    angles.axvline(log.tf, color="grey", lw=0.5)
    angles.set_ylabel("angle (rad)")
    angles.legend()
    torque.plot(log.time, log.tau[:, active], color="C3")
    torque.set_ylabel(f"tau{active + 1} (N m)")
    torque.set_xlabel("t (s)")
    figure.suptitle(f"{log.info['case']}, read back from {outcome.files['log'].name}")
    figure.savefig(out / "log_plot.png", dpi=100)
    print(f"plot: {out / 'log_plot.png'}")
    print(f"output in {out}")


if __name__ == "__main__":
    main()
