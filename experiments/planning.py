"""``ptlum plan CONFIG``: plan a config's trajectory and write the plan file.

Prints one line (h, evaluations, seconds, peak torque, output path). On a terminal a
progress bar shows the iteration and the best score; ``--quiet`` and non-terminals get
none. Bad input exits 2 with one line and writes nothing; a search that cannot meet the
config's limits exits 1 and writes nothing.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ptlum.atomic import check_writable_folder
from ptlum.errors import UsageError
from ptlum.planner import plan, save_plan

from .config import load_config

__all__ = ["configure_parser", "main", "default_output", "ProgressBar"]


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
    parser.add_argument("--seed", type=int, default=None,
                        help="override [planner] seed (integer >= 0)")
    parser.add_argument("--method", default=None,
                        help="override [planner] method (default, pso, cmaes, de, polish, "
                             "pso+polish, cmaes+polish, de+polish)")
    parser.add_argument("--out", default=None,
                        help="plan file to write (default: <config name>.plan.json)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def default_output(config) -> Path:
    """Where the plan goes without ``--out``: ``<name>.plan.json`` in the current folder."""
    return Path(f"{config.name}.plan.json")


class ProgressBar:
    """A tqdm bar fed by the planner's callback (iteration, best score, evaluations)."""

    def __init__(self, label: str):
        from tqdm import tqdm

        self._bar = tqdm(desc=f"plan {label}", unit="it", file=sys.stderr, leave=False,
                         dynamic_ncols=True)

    def __call__(self, iteration: int, best: float, evaluations: int) -> None:
        self._bar.update(iteration - self._bar.n)
        self._bar.set_postfix_str(f"best {best:.3e}, {evaluations} evals", refresh=False)

    def close(self) -> None:
        self._bar.close()


def main(args: argparse.Namespace) -> int:
    """Run ``ptlum plan``; return the exit status (0 on success).

    Raises
    ------
    UsageError
        Bad config, seed or method (the CLI prints one line and exits 2).
    planner.PlanningError
        No plan within the config's limits (exit 1).
    """
    config = load_config(args.config)
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed must be an integer >= 0, got {args.seed}")
    out = Path(args.out) if args.out else default_output(config)
    if out.exists() and out.is_dir():
        raise UsageError(f"--out {out} is a directory")
    check_writable_folder(out.parent, f"--out {out}: folder")
    bar = ProgressBar(config.name) if not args.quiet and sys.stderr.isatty() else None
    try:
        result = plan(config, seed=args.seed, method=args.method, callback=bar)
    finally:
        if bar is not None:
            bar.close()
    save_plan(result, out)
    print(f"{config.name}: h = {result.fitness:.3e}, {result.evaluations} evaluations, "
          f"{result.wall_s:.2f} s, peak |tau_a| = {result.peak_abs_tau_a:.3f} N m "
          f"({result.method}, seed {result.seed}) -> {out}")
    return 0
