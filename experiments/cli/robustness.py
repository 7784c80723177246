"""``ptlum robustness``: the robustness benchmark of one config on Dask
(:func:`ptlum.experiments.robustness.run_robustness`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ptlum.atomic import check_replaceable, check_writable_folder
from ptlum.fmu.foreign import PLANT_IMPLEMENTATIONS

from ..config import load_config
from ..robustness import ROBUSTNESS_FILES, default_folder, format_scores, run_robustness
from .arguments import add_cluster_arguments, reporting

__all__ = ["configure_parser", "main"]


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``ptlum robustness``.

    Examples
    --------
    >>> import argparse
    >>> parser = argparse.ArgumentParser()
    >>> configure_parser(parser)
    >>> parser.parse_args(["c.toml", "--quick", "--workers", "2"]).workers
    2
    """
    parser.add_argument("config", help="experiment config (TOML)")
    add_cluster_arguments(parser)
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="results folder (default runs/<name>-robustness)")
    parser.add_argument("--quick", action="store_true",
                        help="the coarse grid: 3 levels, 2 repeats, 3 pulse profiles")
    parser.add_argument("--plant", choices=PLANT_IMPLEMENTATIONS, default=None,
                        help="plant implementation (default: the config's)")
    parser.add_argument("--quiet", action="store_true", help="no progress")


def main(args: argparse.Namespace) -> int:
    """Run ``ptlum robustness``; print the scores."""
    config = load_config(args.config)          # bad input refused before any work
    folder = Path(args.out) if args.out else default_folder(config)
    check_writable_folder(folder.parent, "--out")
    check_replaceable(folder, ROBUSTNESS_FILES, "--out")

    def progress(done: int, total: int) -> None:
        if not args.quiet and (done % 25 == 0 or done == total):
            print(f"  {done}/{total} runs", file=sys.stderr, flush=True)

    summary = run_robustness(args.config, folder, quick=args.quick, workers=args.workers,
                             scheduler=args.scheduler, implementation=args.plant,
                             progress=progress)
    with reporting():
        print(format_scores(summary))
        print(f"\n{summary['runs']} runs in {summary['wall_s']:.1f} s (set-up "
              f"{summary['setup_s']:.1f} s, {summary['per_run_s']:.2f} s per run); "
              f"results in {folder}")
    return 0
