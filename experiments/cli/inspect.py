"""``ptlum inspect LOG``: a run's summary recomputed from its ``log.mcap`` alone."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ptlum.atomic import check_writable_folder
from ptlum.errors import UsageError

from ..logs import METADATA_NAME, read_run_log
from ..reports.inspect import summarize_log

__all__ = ["configure_parser", "main"]


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``ptlum inspect``."""
    parser.add_argument("log", type=Path, help="a run's log.mcap (or the run folder holding it)")
    parser.add_argument("--json", action="store_true",
                        help="print the summary as JSON, as summary.json holds it")
    parser.add_argument("--plot", type=Path, metavar="PNG",
                        help="also draw the run's figure (angles, velocities, torque) to PNG")


def _flatten(value, prefix: str = "") -> list[tuple[str, object]]:
    if isinstance(value, dict):
        rows = []
        for key, item in value.items():
            rows += _flatten(item, f"{prefix}.{key}" if prefix else str(key))
        return rows
    return [(prefix, value)]


def _text(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_text(v) for v in value) + "]"
    return "-" if value is None else str(value)


def main(args: argparse.Namespace) -> int:
    """Print the summary of the run in ``args.log``; return the exit status."""
    path = args.log / "log.mcap" if args.log.is_dir() else args.log
    if args.plot is not None:
        # The figure's folder must exist: a typo in it should not grow new folders.
        if args.plot.is_dir():
            raise UsageError(f"--plot {args.plot} is a folder; give the PNG file's name")
        if not args.plot.parent.is_dir():
            raise UsageError(f"--plot {args.plot}: folder {args.plot.parent} does not exist")
        check_writable_folder(args.plot.parent, f"--plot {args.plot}: folder")
    log = read_run_log(path)
    summary = summarize_log(log)
    if args.plot is not None:
        from ..reports.run_figure import plot_log

        plot_log(args.plot, log)
        # On stderr, so that --json output stays one JSON document.
        print(f"figure -> {args.plot}", file=sys.stderr, flush=True)
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    info = log.info
    described = ", ".join(f"{key} {info[key]}" for key in ("case", "system",
                                                            "plant_implementation")
                          if key in info)
    steps = log.time.size
    print(f"{path}: {steps} steps, t = {log.time[0]:g} .. {log.time[-1]:g} s"
          + (f" ({described})" if described else "")
          + ("" if METADATA_NAME in log.metadata else " (no ptlum metadata)"))
    rows = _flatten(summary)
    width = max((len(key) for key, _ in rows), default=0)
    for key, value in rows:
        print(f"  {key:<{width}}  {_text(value)}")
    return 0
