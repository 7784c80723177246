"""``ptlum inspect LOG``: a run's summary recomputed from its ``log.mcap`` alone.

The log's ``/ptlum/state`` and ``/ptlum/control`` topics give the trajectory
and torques; its ``ptlum`` metadata record gives ``target``, ``tf`` and
``system`` (see :data:`experiments.mcaplog.METADATA_KEYS`). Nothing else is
read, so the summary printed here equals the run's ``summary.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ptlum.atomic import check_writable_folder

from .mcaplog import METADATA_NAME, RunLog, read_run_log

__all__ = ["configure_parser", "main", "summarize_log"]


def summarize_log(log: RunLog) -> dict:
    """The summary of the run recorded in ``log``.

    Parameters
    ----------
    log : RunLog
        A log read by :func:`experiments.mcaplog.read_run_log`.

    Returns
    -------
    dict
        What :func:`experiments.summary.summarize` returns for the logged
        time, state and torques, with the logged target, tf and system.

    Raises
    ------
    UsageError
        If the log lacks the ptlum topics or metadata keys that this needs.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> from ptlum.plant import presets
    >>> from ptlum.experiments.mcaplog import CONTROL_FIELDS, REFERENCE_FIELDS, write_run_log
    >>> case = presets["sim1_pp"]
    >>> t = np.array([0.0, 0.001]); x = np.tile([2.01, 0.94, 0.0, 0.0], (2, 1))
    >>> path = write_run_log(pathlib.Path(tempfile.mkdtemp()) / "log.mcap", time=t, state=x,
    ...                      control=dict.fromkeys(CONTROL_FIELDS, np.zeros(2)),
    ...                      reference=dict.fromkeys(REFERENCE_FIELDS, np.zeros(2)),
    ...                      params=case.params, target=case.qd, tf=0.001, system=case.system)
    >>> summarize_log(read_run_log(path))["terminal_error"]
    0.0
    """
    # Imported here: the summary is another module's, and inspect only needs it now.
    from .summary import summarize
    info = log.info
    # The run's identity as summary.json states it, when the log records it.
    identity = {key: info[source] for key, source in (("name", "case"),
                                                       ("plant", "plant_implementation"))
                if source in info}
    return {**identity, **summarize(log.time, log.state, log.tau, target=log.target,
                                    tf=log.tf, system=log.system)}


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
    log = read_run_log(path)
    summary = summarize_log(log)
    if args.plot is not None:
        from .figures import plot_log
        check_writable_folder(args.plot.parent, f"--plot {args.plot}: folder")
        plot_log(args.plot, log)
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
