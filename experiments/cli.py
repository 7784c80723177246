"""The ``ptlum`` command line: a thin layer over library functions.

Every subcommand lives in the module that does its work, as a pair
``configure_parser(parser)`` and ``main(args) -> int``; this file only wires
them and turns the two kinds of failure into one line and an exit status.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys

from ptlum.errors import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_USAGE, SimulationError, UsageError

__all__ = ["main", "COMMANDS"]

#: subcommand -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "plan": ("ptlum.experiments.planning", "plan a trajectory for a config, write the plan file"),
    "run": ("ptlum.experiments.run", "plan (or load a plan), co-simulate, write summary and log"),
    "inspect": ("ptlum.experiments.inspect", "print a run's summary recomputed from its log"),
    "paper": ("ptlum.experiments.paper", "reproduce the paper's six cases and check its claims"),
    "sweep": ("ptlum.experiments.sweep", "Monte Carlo robustness sweep on Dask"),
    "fmu": ("ptlum.fmu.cli", "build the plant FMU"),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line and exit 2, as for every usage error
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _build_parser(only: str | None) -> argparse.ArgumentParser:
    parser = _Parser(prog="ptlum", description="Planar two-link underactuated manipulators: "
                     "planning, sliding-mode control, FMI co-simulation.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, (module, help_text) in COMMANDS.items():
        command = sub.add_parser(name, help=help_text, description=help_text)
        # Only the command being run imports its module: start-up stays fast.
        if only == name:
            importlib.import_module(module).configure_parser(command)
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
    try:
        parser = _build_parser(command if command in COMMANDS else None)
        args = parser.parse_args(argv)
        module = importlib.import_module(COMMANDS[args.command][0])
        return int(module.main(args) or 0)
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


if __name__ == "__main__":
    sys.exit(main())
