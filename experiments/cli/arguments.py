"""Argument types and messages shared by the ``ptlum`` subcommands."""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Iterator

from ptlum.planner import Plan

__all__ = ["positive_int", "nonnegative_int", "positive_float", "port_number", "plan_note",
           "reporting"]


def _integer(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {text!r}") \
            from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    return _integer(text, 1)


def nonnegative_int(text: str) -> int:
    """An argparse type: an integer >= 0."""
    return _integer(text, 0)


def add_cluster_arguments(parser: argparse.ArgumentParser) -> None:
    """``--workers N | --scheduler ADDRESS``: where a command's Dask work runs
    (:func:`ptlum.experiments.sweeps.runner.sweep_client`)."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, default=None, metavar="N",
                       help="worker processes of a local Dask cluster (default: the core "
                            "count)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on an existing Dask scheduler, e.g. tcp://host:8786")


def port_number(text: str) -> int:
    """An argparse type: a TCP port, 0 (any free one) to 65535."""
    value = _integer(text, 0)
    if value > 65535:
        raise argparse.ArgumentTypeError(f"expected a port from 0 to 65535, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not (0.0 < value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def plan_note(plan: Plan) -> list[str]:
    """What a user must be told about a plan beyond its h: a moved target, no landing, an
    optimum whose search stopped early.

    Examples
    --------
    >>> from ptlum.experiments.paper import paper_case
    >>> from ptlum.experiments.planning import plan_experiment
    >>> for line in plan_note(plan_experiment(paper_case("sim1_pa").config)):
    ...     print(line)
      target snapped onto the acrobot's reachable curve: q1d -1.999 -> -2.001834 (moved ...)
    """
    notes = []
    if plan.qd_requested is not None:
        requested, planned = plan.qd_requested[0], plan.qd[0]
        notes.append(f"  target snapped onto the acrobot's reachable curve: q1d {requested:g} "
                     f"-> {planned:.6f} (moved {planned - requested:+.2e} rad)")
    if not plan.converged:
        notes.append(f"  NOT CONVERGED: h = {plan.fitness:.3g} > tolerance {plan.tolerance:g}; "
                     f"kept for study (the plan file says converged: false)")
    if plan.optimum_converged is False:
        notes.append(f"  the optimum's last local search stopped early ({plan.optimum_message}); "
                     f"the plan lands, and more local_iterations may lower its value")
    return notes


@contextlib.contextmanager
def reporting() -> Iterator[None]:
    """Around what a command prints once its outputs are in place: a Ctrl-C then stops
    nothing, so it ends the printing and the command still exits as completed."""
    try:
        yield
    except KeyboardInterrupt:
        sys.stdout.flush()
