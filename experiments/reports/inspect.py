"""A run's summary recomputed from its ``log.mcap`` alone (``ptlum inspect``).

The log's ``/ptlum/state`` and ``/ptlum/control`` topics give the trajectory
and torques; its ``ptlum`` metadata record gives ``target``, ``tf`` and
``system`` (see :data:`ptlum.experiments.logs.METADATA_KEYS`). Nothing else is
read, and every entry equals the same entry of the run's ``summary.json`` (which
also holds what only the run knew: its wall time, the continuous yardstick).
"""

from __future__ import annotations

from ..cosim import summarize
from ..logs import RunLog

__all__ = ["summarize_log"]


def summarize_log(log: RunLog) -> dict:
    """The summary of the run recorded in ``log``.

    Parameters
    ----------
    log : RunLog
        A log read by :func:`ptlum.experiments.logs.read_run_log`.

    Returns
    -------
    dict
        What :func:`ptlum.experiments.cosim.summarize` returns for the logged
        time, state and torques, with the logged target, tf and system.

    Raises
    ------
    UsageError
        If the log lacks the ptlum topics or metadata keys that this needs.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> from ptlum.experiments.paper import paper_case
    >>> from ptlum.experiments.logs import (CONTROL_FIELDS, REFERENCE_FIELDS,
    ...                                             read_run_log, write_run_log)
    >>> case = paper_case("sim1_pp")
    >>> t = np.array([0.0, 0.001]); x = np.tile([2.01, 0.94, 0.0, 0.0], (2, 1))
    >>> path = write_run_log(pathlib.Path(tempfile.mkdtemp()) / "log.mcap", time=t, state=x,
    ...                      control=dict.fromkeys(CONTROL_FIELDS, np.zeros(2)),
    ...                      reference=dict.fromkeys(REFERENCE_FIELDS, np.zeros(2)),
    ...                      params=case.params, target=case.qd, tf=0.001, system=case.system)
    >>> summarize_log(read_run_log(path))["terminal_error"]
    0.0
    """
    info = log.info
    # The run's identity as summary.json states it, when the log records it.
    identity = {key: info[source] for key, source in (("name", "case"),
                                                       ("plant", "plant_implementation"))
                if source in info}
    return {**identity, **summarize(log.time, log.state, log.tau, target=log.target,
                                    tf=log.tf, system=log.system)}
