"""``ptlum run CONFIG``: plan (or replay a plan), co-simulate, write ``runs/<name>/``.

The run folder appears whole or not at all (:func:`ptlum.experiments.run.run_experiment`
assembles it under a temporary name); bad input (config, plan file, folder, --fmu,
--port) exits 2 before any work and leaves no folder; Ctrl-C exits 130 only when the
run did not complete.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys
from pathlib import Path

from ptlum.atomic import check_replaceable, check_writable_folder
from ptlum.errors import UsageError
from ptlum.fmu import FMI_VERSIONS
from ptlum.fmu.foreign import PLANT_IMPLEMENTATIONS
from ptlum.planner import load_plan

from ..config import load_config
from ..run import RUN_FILES, check_plan_matches, default_run_folder, run_experiment
from .arguments import plan_note, port_number, positive_float, reporting
from .progress import planner_progress

__all__ = ["configure_parser", "main", "format_summary"]


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``ptlum run``.

    Examples
    --------
    >>> import argparse
    >>> parser = argparse.ArgumentParser()
    >>> configure_parser(parser)
    >>> parser.parse_args(["a.toml", "--plant", "fmu-cs"]).plant
    'fmu-cs'
    """
    parser.add_argument("config", help="experiment config (TOML)")
    parser.add_argument("--plant", choices=PLANT_IMPLEMENTATIONS, default=None,
                        help="plant implementation (default: the config's [plant] "
                             "implementation; fmu: the config's foreign FMU)")
    parser.add_argument("--plan", default=None, help="replay this plan file instead of planning")
    parser.add_argument("--out", default=None,
                        help="run folder (default runs/<name>); an existing one is replaced "
                             "only if it holds nothing but a run's files")
    parser.add_argument("--fmu", default=None,
                        help="use this FMU file (default: build ptlum's on demand)")
    parser.add_argument("--fmi-version", type=int, choices=FMI_VERSIONS, default=None,
                        help="the FMI version of ptlum's FMU for fmu-cs / fmu-me (default: "
                             "the config's [plant] fmi_version, 2)")
    parser.add_argument("--no-continuous", action="store_true",
                        help="skip the continuous reference run (native plant)")
    parser.add_argument("--allow-unconverged", action="store_true", default=None,
                        help="run a plan whose h stays above its tolerance instead of "
                             "exiting 1")
    parser.add_argument("--live", action="store_true",
                        help="also serve the run over Foxglove's WebSocket protocol while it "
                             "runs (Foxglove: Open connection -> Foxglove WebSocket)")
    parser.add_argument("--port", type=port_number, default=None, metavar="N",
                        help="the live view's port on 127.0.0.1 (default 8765; needs --live)")
    parser.add_argument("--speed", type=positive_float, default=None, metavar="X",
                        help="the live view's pace: simulated seconds per second (default 1; "
                             "needs --live)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def format_summary(summary: dict) -> str:
    """The lines ``ptlum run`` prints about a finished run."""
    settled = summary["settling_time"]
    lines = [
        f"{summary['name']} ({summary['plant']}): terminal error {summary['terminal_error']:.3e}"
        f" at tf = {summary['at_tf']['t']:g} s, settled "
        + (f"at {settled:.3f} s" if settled is not None else "never"),
        f"  peak |tau| = [{summary['peak_abs_tau'][0]:.3f}, {summary['peak_abs_tau'][1]:.3f}]"
        f" N m, peak |dq| = [{summary['peak_abs_dq'][0]:.3f}, {summary['peak_abs_dq'][1]:.3f}]"
        f" rad/s, closed loop {summary['cosim_wall_s']:.3f} s",
    ]
    if "continuous_reference_max_abs_diff" in summary:
        worst = max(summary["continuous_reference_max_abs_diff"])
        lines.append(f"  largest state difference to the continuous reference: {worst:.3e}")
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    """Run ``ptlum run``; return the exit status."""
    config = load_config(args.config)
    if args.fmi_version is not None:
        config = dataclasses.replace(config, fmi_version=args.fmi_version)
    plan = load_plan(args.plan) if args.plan else None
    if plan is not None:
        check_plan_matches(config, plan, args.allow_unconverged)  # before any work
    folder = Path(args.out) if args.out else default_run_folder(config)
    # The run folder is made beside its target: that is where writing must work.
    check_writable_folder(folder.parent, "--out")
    check_replaceable(folder, RUN_FILES, "--out")
    if not args.live and (args.port is not None or args.speed is not None):
        raise UsageError("--port and --speed set the live view: add --live")
    if args.fmu is not None:
        if (args.plant or config.implementation) == "native":
            raise UsageError("--fmu applies to the fmu-cs and fmu-me plants and a foreign FMU; "
                             "this run's plant is native (--plant)")
        if not Path(args.fmu).is_file():
            raise UsageError(f"--fmu {args.fmu}: no such file")
    with contextlib.ExitStack() as stack:
        live = None
        if args.live:  # bound before any work: a taken port is bad input
            from ..logs.live import DEFAULT_PORT, LiveServer

            live = stack.enter_context(LiveServer(
                DEFAULT_PORT if args.port is None else args.port,
                1.0 if args.speed is None else args.speed))
            print(f"live view: {live.url} (Foxglove: Open connection -> Foxglove "
                  f"WebSocket)", file=sys.stderr, flush=True)
        bar = planner_progress(config.name, args.quiet) if plan is None else None
        if bar is not None:
            stack.callback(bar.close)
        outcome = run_experiment(config, args.plant, plan, folder,
                                 continuous=False if args.no_continuous else None,
                                 planner_callback=bar, fmu_path=args.fmu, live=live,
                                 allow_unconverged=args.allow_unconverged)
    with reporting():
        for line in plan_note(outcome.plan):
            print(line)
        print(format_summary(outcome.summary))
        print(f"  -> {outcome.folder}/")
    return 0
