"""The processes of a local Dask cluster: forked from one that has the simulation stack.

A worker must import the simulation stack (python-control alone takes about 2.4 s here)
and load the planner's compiled kernels (0.3 s) before its first sample. Spawned the
usual way, each worker does that itself, after the driver has done the same, one after
the other. Instead the workers are forked from a forkserver (Python's
``multiprocessing``, which Dask supports as ``distributed.worker.multiprocessing-method``)
that imports the stack and loads the kernels once (:mod:`~.worker_preload`), and
:func:`prepare_local_workers` starts that forkserver in the background, so that the
command line can start it first thing and the import runs while the driver imports
and plans. A forked worker then starts in about 0.1 s, and closes as fast.

Importing this module is cheap (the standard library only; Dask, whose config says how
a worker's environment starts, is imported when the forkserver starts, 0.5-0.9 s that
the driver would spend later anyway): the command line imports it before anything
heavy.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import threading
from multiprocessing import forkserver

__all__ = ["default_worker_count", "prepare_local_workers", "WORKER_PRELOAD"]

#: What the forkserver imports before it forks any worker: Dask's worker itself, and the
#: module that loads the simulation stack and its kernels.
WORKER_PRELOAD = ("distributed", "ptlum.experiments.sweeps.worker_preload")


def default_worker_count() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:       # not on Linux
        return os.cpu_count() or 1


def prepare_local_workers() -> str:
    """Start, in the background, the process that local Dask workers will be forked from.

    The forkserver imports :data:`WORKER_PRELOAD` while the caller goes on; a worker
    forked from it starts with the simulation stack imported and the planner's kernels
    loaded. Calling it again is free while that forkserver runs. Where the platform has
    no forkserver (Windows) nothing is started and workers are spawned as Dask does by
    default.

    Returns
    -------
    str
        The start method for ``distributed.worker.multiprocessing-method``:
        ``"forkserver"``, or ``"spawn"`` without one.

    Examples
    --------
    >>> prepare_local_workers() in ("forkserver", "spawn")
    True
    """
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return "spawn"
    # The list is read when the forkserver starts; setting it again changes nothing for
    # a forkserver already running (distributed sets its own list the first time it
    # asks for the context, which then only matters if the forkserver had to restart).
    multiprocessing.get_context("forkserver").set_forkserver_preload(list(WORKER_PRELOAD))
    with _worker_environment(), _sigint_ignored():
        forkserver.ensure_running()
    return "forkserver"


@contextlib.contextmanager
def _worker_environment():
    """The environment Dask gives a worker before spawning it, set while the forkserver
    starts (its workers inherit the forkserver's, not their own).

    ``distributed.nanny.pre-spawn-environ`` holds what must be set before numpy loads,
    ``OPENBLAS_NUM_THREADS = 1`` above all: a forkserver that loaded numpy with one BLAS
    thread per core made two workers on two cores contend for them, and a robustness
    run took 2.3 times as long. Variables already set in the environment win, as Dask
    has it.
    """
    import dask.config
    import distributed  # noqa: F401  (registers the distributed.* defaults; imported anyway)

    wanted = {name: os.environ.get(name, str(value)) for name, value in
              dask.config.get("distributed.nanny.pre-spawn-environ").items()
              if value is not None}
    saved = {name: os.environ.get(name) for name in wanted}
    os.environ.update(wanted)
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                del os.environ[name]
            else:
                os.environ[name] = value


@contextlib.contextmanager
def _sigint_ignored():
    """A Ctrl-C reaches the whole process group, the forkserver too, which may still be
    importing: it and the workers it forks ignore it (an ignored signal stays ignored
    across exec, and Python then installs no KeyboardInterrupt handler) and leave it to
    the driver, which shuts the cluster down. Only the main thread may set handlers."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
