"""The ``ptlum`` command line: a thin layer over library functions.

Every subcommand is a module of this package with a pair ``configure_parser(parser)``
and ``main(args) -> int`` that calls the library; argparse lives here only. This file
wires them and turns the kinds of failure into one line and an exit status: 0 done,
1 the simulation or search failed, 2 bad input, 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys

from ptlum import __version__
from ptlum.errors import (
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    SimulationError,
    UsageError,
)

__all__ = ["main", "COMMANDS"]

#: subcommand -> one-line help; the module is ``ptlum.experiments.cli.<subcommand>``.
COMMANDS: dict[str, str] = {
    "plan": "plan a trajectory for a config, write the plan file",
    "run": "plan (or load a plan), co-simulate, write the run folder",
    "inspect": "print a run's summary recomputed from its log",
    "paper": "reproduce the paper's six cases and check its claims",
    "sweep": "Monte Carlo robustness sweep on Dask",
    "robustness": "the robustness benchmark of a config: six categories, a score each",
    "config": "a config's JSON Schema, a starter config, or a check",
    "fmu": "build the plant FMU, or inspect any FMU",
}


#: Commands that run on a local Dask cluster unless given ``--scheduler``: the process
#: their workers are forked from starts importing the simulation stack first thing,
#: while this one imports the command and plans (``experiments.sweeps.workers``).
_LOCAL_CLUSTER_COMMANDS = ("sweep", "robustness")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line and exit 2, as for every usage error
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _module(name: str):
    return importlib.import_module(f"{__name__}.{name}")


def _build_parser(only: str | None) -> argparse.ArgumentParser:
    parser = _Parser(prog="ptlum", description="Planar two-link underactuated manipulators: "
                     "planning, sliding-mode control, FMI co-simulation.")
    parser.add_argument("--version", action="version", version=f"ptlum {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, help_text in COMMANDS.items():
        command = sub.add_parser(name, help=help_text, description=help_text)
        # Only the command being run imports its module: start-up stays fast.
        if only == name:
            _module(name).configure_parser(command)
        else:
            command.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    return parser


def _sigterm_as_interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Run the ``ptlum`` command line; return the exit status."""
    # First, so that a SIGTERM during start-up (imports, kernel compile) is an
    # interruption like any other: exit 130, nothing half-written.
    signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    if command in _LOCAL_CLUSTER_COMMANDS and not any(
            a in ("-h", "--help") or a.split("=")[0] == "--scheduler" for a in argv):
        from ..sweeps.workers import prepare_local_workers

        prepare_local_workers()
    try:
        parser = _build_parser(command if command in COMMANDS else None)
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:   # --help, --version, or a usage error already printed
            return int(exc.code or 0)
        if args.command is None:      # bare `ptlum`: say what there is
            parser.print_help()
            return EXIT_OK
        return int(_module(args.command).main(args) or 0)
    except UsageError as exc:
        print(f"ptlum {command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SimulationError as exc:
        print(f"ptlum {command}: failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print(f"ptlum {command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:  # e.g. a disk that fills up while the outputs are written
        print(f"ptlum {command}: failed: {exc}", file=sys.stderr)
        return EXIT_FAILED

