"""The two kinds of failure a ptlum command reports, and their exit statuses."""

from __future__ import annotations

__all__ = ["UsageError", "SimulationError", "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE",
           "EXIT_INTERRUPTED"]

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class UsageError(ValueError):
    """Bad input: a config, a plan file, an argument. The CLI exits 2 with the message."""


class SimulationError(RuntimeError):
    """A run that started but could not finish (divergence, FMU error). The CLI exits 1."""
