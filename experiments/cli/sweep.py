"""``ptlum sweep SWEEP.toml``: a Monte Carlo robustness sweep on Dask."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from ptlum.atomic import check_writable_folder
from ptlum.errors import SimulationError
from ptlum.fmu.foreign import PLANT_IMPLEMENTATIONS

from ..sweeps.config import load_sweep
from ..sweeps.runner import default_out_dir, run_sweep
from ..sweeps.table import read_results, table_header
from .arguments import add_cluster_arguments, positive_int

__all__ = ["configure_parser", "main"]


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``ptlum sweep``.

    Examples
    --------
    >>> import argparse
    >>> parser = argparse.ArgumentParser()
    >>> configure_parser(parser)
    >>> parser.parse_args(["s.toml", "--workers", "2", "--resume"]).workers
    2
    """
    parser.add_argument("sweep", help="sweep config (TOML), e.g. experiments/sweeps/*.toml")
    add_cluster_arguments(parser)
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="results folder (default runs/sweeps/<name>)")
    parser.add_argument("--samples", type=positive_int, default=None, metavar="N",
                        help="override the sweep's number of samples (draws do not depend "
                             "on it, so a sweep can be extended with --resume)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the table in DIR: run only the missing samples")
    parser.add_argument("--plant", choices=PLANT_IMPLEMENTATIONS, default=None,
                        help="plant implementation (default: the sweep's, else the base "
                             "config's)")
    parser.add_argument("--logs", action="store_true",
                        help="write an MCAP log per sample to DIR/logs/")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _resume_hint(args: argparse.Namespace, folder: Path, sweep) -> str:
    results = folder / "results.csv"
    kept = len(read_results(results, table_header(sweep))[0]) if results.exists() else 0
    command = ["ptlum", "sweep", args.sweep, "--out", str(folder), "--resume"]
    if args.samples is not None:
        command += ["--samples", str(args.samples)]
    if args.plant is not None:
        command += ["--plant", args.plant]
    return (f"ptlum sweep: {kept} of {sweep.samples} rows kept in {results}; continue with: "
            f"{shlex.join(command)}")


def main(args: argparse.Namespace) -> int:
    """Run ``ptlum sweep``; return the exit status."""
    from ..reports.sweep_report import format_summary, write_report

    sweep = load_sweep(args.sweep, implementation=args.plant, samples=args.samples)
    folder = check_writable_folder(Path(args.out) if args.out else default_out_dir(sweep),
                                   "--out")
    show = not args.quiet and sys.stderr.isatty()
    try:
        outcome = run_sweep(sweep, folder, workers=args.workers, scheduler=args.scheduler,
                            resume=args.resume, write_logs=args.logs, progress=show)
    except KeyboardInterrupt:
        if (folder / "results.csv").exists():
            print(_resume_hint(args, folder, sweep), file=sys.stderr)
        raise
    figures = write_report(outcome.sweep, outcome.rows, folder)
    print(format_summary(outcome.sweep, outcome.rows, ran=len(outcome.ran),
                         wall_s=outcome.wall_s))
    print(f"  -> {outcome.results}" + "".join(f", {p.name}" for p in figures.values()))
    if outcome.unrun:
        index, reason = next(iter(outcome.unrun.items()))
        raise SimulationError(f"{len(outcome.unrun)} samples could not run on the cluster "
                              f"(sample {index}: {reason}); --resume runs them")
    return 0
