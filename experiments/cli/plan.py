"""``ptlum plan CONFIG``: plan a config's trajectory and write the plan file.

Prints one line (h, evaluations, seconds, peak torque, the objective's value for an
optimal plan, output path), and says so when an Acrobot target was snapped onto its
reachable curve. On a terminal a progress bar
shows the iteration and the best score; ``--quiet`` and non-terminals get none. Bad
input exits 2 with one line and writes nothing; a search that cannot land, or cannot
meet the config's limits, exits 1 with the best h reached and writes nothing.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ptlum.atomic import check_writable_folder
from ptlum.errors import UsageError
from ptlum.planner import METHODS, save_plan
from ptlum.planner.plans import PLAN_FORMAT, objective_text

from ..config import load_config
from ..planning import plan_experiment
from .arguments import nonnegative_int, plan_note, reporting
from .progress import planner_progress

__all__ = ["configure_parser", "main", "default_output"]


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Add the ``plan`` subcommand's arguments.

    Examples
    --------
    >>> import argparse
    >>> parser = argparse.ArgumentParser()
    >>> configure_parser(parser)
    >>> parser.parse_args(["a.toml", "--seed", "3"]).seed
    3
    """
    parser.add_argument("config", help="experiment config (TOML)")
    parser.add_argument("--seed", type=nonnegative_int, default=None,
                        help="override [planner] seed (integer >= 0)")
    parser.add_argument("--method", default=None, choices=METHODS, metavar="NAME",
                        help=f"override [planner] method ({', '.join(METHODS)})")
    parser.add_argument("--out", default=None,
                        help="plan file to write (default: <config name>.plan.json)")
    parser.add_argument("--allow-unconverged", action="store_true", default=None,
                        help="keep a plan whose h stays above its tolerance (for study; the "
                             "file says converged: false) instead of exiting 1")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _is_plan_file(path: Path) -> bool:
    try:
        return json.loads(path.read_text()).get("format") == PLAN_FORMAT
    except (OSError, UnicodeDecodeError, ValueError, AttributeError):
        return False


def default_output(config) -> Path:
    """Where the plan goes without ``--out``: ``<name>.plan.json`` in the current folder."""
    return Path(f"{config.name}.plan.json")


def main(args: argparse.Namespace) -> int:
    """Run ``ptlum plan``; return the exit status (0 on success).

    Raises
    ------
    UsageError
        Bad config, seed or method (the CLI prints one line and exits 2).
    ptlum.planner.PlanningError
        No plan that lands within the config's limits (exit 1).
    """
    config = load_config(args.config)
    out = Path(args.out) if args.out else default_output(config)
    if out.is_dir():
        raise UsageError(f"--out {out} is a folder; give the plan file's name")
    if out.exists() and not _is_plan_file(out):
        raise UsageError(f"--out {out} exists and is not a ptlum plan file; ptlum replaces "
                         f"only its own plans")
    check_writable_folder(out.parent, f"--out {out}: folder")
    bar = planner_progress(config.name, args.quiet)
    try:
        result = plan_experiment(config, seed=args.seed, method=args.method,
                                 allow_unconverged=args.allow_unconverged, callback=bar)
    finally:
        if bar is not None:
            bar.close()
    save_plan(result, out)
    with reporting():
        searched = (f"{result.method}, seed {result.seed}" if result.objective == "land" else
                    f"{objective_text(result)}, K = {result.orders}, seed {result.seed}")
        print(f"{config.name}: h = {result.fitness:.3e}, {result.evaluations} evaluations, "
              f"{result.wall_s:.2f} s, peak |tau_a| = {result.peak_abs_tau_a:.3f} N m "
              f"({searched}) -> {out}")
        for line in plan_note(result):
            print(line)
    return 0
