"""Monte Carlo robustness sweeps on Dask (``ptlum sweep``).

Every sample of a sweep (:mod:`~ptlum.experiments.sweeps.config`) is one Dask task:
the true plant and start differ from the nominal ones, the controller and the plan do
not. The driver plans once (the varied quantities never change the planning
problem), ships the job (:mod:`~ptlum.experiments.sweeps.sample`) to the workers, and
streams each finished row into ``DIR/results.csv`` (default ``runs/sweeps/<name>/``,
:mod:`~ptlum.experiments.sweeps.table`) as it arrives, so a killed sweep keeps every
finished row; ``--resume`` runs only the missing indices.

The results folder::

    sweep.json     what the rows depend on (sweep identity); --resume checks it
    plan.json      the nominal plan every sample tracks (reused by --resume)
    results.csv    one row per sample, rewritten in index order when the sweep ends
    terminal_error.png, success_rate.png   drawn by ptlum sweep (reports.sweep_report)
    logs/sample_000012.mcap   with --logs only

Failures are data: an exception inside a sample (divergence, an FMU error) is a
failed row and the sweep goes on. A worker process that dies is restarted by its
nanny and Dask reruns its task (``distributed.scheduler.allowed-failures`` times;
past that the sample is a failed row too). Ctrl-C cancels the pending tasks, keeps
the finished rows and exits 130.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ptlum.atomic import write_bytes_atomic, write_text_atomic
from ptlum.errors import UsageError

from .config import Sample, SweepConfig
from .sample import SweepJob, failure_row, make_job, one_line, plan_for, run_sample
from .table import StreamingTable, read_results, table_header, write_table
from .workers import default_worker_count, prepare_local_workers

__all__ = ["SweepOutcome", "sweep_client", "run_sweep", "default_out_dir",
           "default_worker_count"]

# ---------------------------------------------------------------------------
# The cluster
# ---------------------------------------------------------------------------

@contextlib.contextmanager
def sweep_client(workers: int | None = None, scheduler: str | None = None,
                 quiet_logs: bool = True) -> Iterator:
    """A Dask client: on a new LocalCluster, or on an existing scheduler.

    A LocalCluster's workers are forked from a process that has the simulation stack
    imported and the planner's kernels loaded (:mod:`~.workers`): they start in about
    0.1 s, not in the 3-4 s of a worker that imports it all itself.

    Parameters
    ----------
    workers : int, optional
        Worker processes of the LocalCluster (one thread each); default the core count.
    scheduler : str, optional
        Address of an existing scheduler (``tcp://host:8786``); its workers must have
        ptlum installed. Excludes ``workers``.
    quiet_logs : bool, default True
        Only errors from distributed's loggers (a restarted worker is expected, not news).

    Yields
    ------
    distributed.Client
        Closed on exit, with the LocalCluster if one was started.

    Examples
    --------
    Starting a cluster takes seconds, so this one is not run as a doctest
    (``tests/test_sweep.py`` runs real clusters)::

        with sweep_client(workers=1) as client:
            client.submit(sum, [1, 2]).result()     # 3
    """
    import dask
    from distributed import Client, LocalCluster

    if workers is not None and scheduler is not None:
        raise UsageError("give --workers or --scheduler, not both")
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise UsageError(f"cannot connect to the Dask scheduler at {scheduler}: "
                             f"{one_line(exc)}") from None
        try:
            yield client
        finally:
            client.close()
        return
    count = default_worker_count() if workers is None else workers
    if count < 1:
        raise UsageError(f"--workers must be >= 1, got {count}")
    # The workers are forked from a forkserver that has the simulation stack imported
    # (.workers); the method stays set while the cluster lives, for restarted workers.
    # The preload (this module's dask_setup) leaves Ctrl-C to the driver, which shuts
    # the workers down, and imports the stack where workers are spawned.
    # The scheduler's HTTP server starts even without a dashboard: on a free loopback
    # port, so that a busy 8787 (another cluster) is no warning, and nothing listens
    # beyond this machine.
    method = prepare_local_workers()
    with dask.config.set({"distributed.worker.multiprocessing-method": method}):
        cluster = LocalCluster(n_workers=count, threads_per_worker=1, processes=True,
                               dashboard_address="127.0.0.1:0", preload=[__name__],
                               silence_logs=logging.ERROR if quiet_logs else logging.WARNING)
        try:
            client = Client(cluster)
            try:
                yield client
            finally:
                client.close()
        finally:
            cluster.close()


class ClosingHeartbeatFilter(logging.Filter):
    """Drops a LocalCluster worker's "Failed to communicate with scheduler during
    heartbeat" error, and only it.

    When the cluster closes, the scheduler goes first and a worker's heartbeat still in
    flight fails; distributed logs that at ERROR with two chained tracebacks
    (dask/distributed#7105, open), at the end of a run that succeeded. On a LocalCluster
    the scheduler lives in the driver's process, so a scheduler that is really gone ends
    the driver's own wait with its own error; the worker's report adds nothing.
    """

    MESSAGE = "Failed to communicate with scheduler during heartbeat"

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith(self.MESSAGE)


def dask_setup(worker) -> None:
    """Dask preload hook of the LocalCluster's workers: ignore SIGINT, and drop the
    heartbeat error of a closing cluster (:class:`ClosingHeartbeatFilter`).

    A Ctrl-C on a terminal reaches every process of the group; the driver cancels
    the tasks and closes the cluster, so the workers need not (and should not print
    a traceback each).
    """
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    worker_log = logging.getLogger("distributed.worker")
    if not any(isinstance(f, ClosingHeartbeatFilter) for f in worker_log.filters):
        worker_log.addFilter(ClosingHeartbeatFilter())
    from .. import run  # noqa: F401  (the simulation stack, imported while starting up)


def _total_threads(client) -> int:
    try:
        return max(1, sum(client.nthreads().values()))
    except Exception:  # a scheduler hiccup must not end the sweep; keep a sane window
        return 1


# ---------------------------------------------------------------------------
# The sweep
# ---------------------------------------------------------------------------

@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    sweep : SweepConfig
    folder : Path
    rows : list of dict
        Every row of the table, in index order (earlier runs' rows included).
    ran : list of int
        Indices run this time, in completion order.
    unrun : dict
        Index -> reason, for tasks the cluster could not run at all (not a sample's
        failure, e.g. a worker without ptlum); they have no row, ``--resume`` runs them.
    wall_s : float
    """

    sweep: SweepConfig
    folder: Path
    rows: list[dict]
    ran: list[int] = field(default_factory=list)
    unrun: dict[int, str] = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def results(self) -> Path:
        return self.folder / "results.csv"


def default_out_dir(sweep: SweepConfig) -> Path:
    """``runs/sweeps/<name>``."""
    return Path("runs") / "sweeps" / sweep.name


def _identity_mismatch(recorded: dict, current: dict) -> str | None:
    for key in sorted(set(recorded) | set(current)):
        if recorded.get(key) != current.get(key):
            return key
    return None


def _prepare_folder(sweep: SweepConfig, folder: Path, resume: bool):
    """Check the folder against the sweep; return (rows, plan or None)."""
    from ptlum.planner import load_plan

    results, meta, plan_file = (folder / "results.csv", folder / "sweep.json",
                                folder / "plan.json")
    if not resume:
        if results.exists():
            raise UsageError(f"{results} exists: pass --resume to continue that sweep, or "
                             f"choose another --out")
        return [], None
    if not results.exists():
        return [], None
    try:
        recorded = json.loads(meta.read_text())["identity"]
    except (OSError, ValueError, KeyError, TypeError):
        raise UsageError(f"cannot resume: {meta} is missing or unreadable") from None
    differing = _identity_mismatch(recorded, json.loads(json.dumps(sweep.identity())))
    if differing is not None:
        raise UsageError(f"cannot resume: the rows in {folder} were made with another "
                         f"{differing} than this sweep's")
    rows, clean = read_results(results, table_header(sweep))
    if not clean:
        write_table(results, table_header(sweep), rows)   # drop a torn line before appending
    return rows, load_plan(plan_file) if plan_file.exists() else None


def run_sweep(sweep: SweepConfig, folder: str | os.PathLike | None = None, *, client=None,
              workers: int | None = None, scheduler: str | None = None,
              resume: bool = False, write_logs: bool = False, progress: bool = False,
              samples: Sequence[Sample] | None = None, fmu_path=None,
              on_row: Callable[[dict], None] | None = None) -> SweepOutcome:
    """Run a sweep's missing samples on Dask and stream their rows into the table.

    Parameters
    ----------
    sweep : SweepConfig
    folder : path-like, optional
        Results folder (default :func:`default_out_dir`).
    client : distributed.Client, optional
        Use this client (left open); otherwise one is made by :func:`sweep_client`
        from ``workers`` / ``scheduler`` once there is work to do, and closed at the end.
    workers, scheduler : optional
        See :func:`sweep_client`.
    resume : bool, default False
        Continue the table in ``folder`` (checked to come from the same sweep) and run
        only the indices it lacks. Without it an existing table is an error.
    write_logs : bool, default False
        Also write ``logs/sample_NNNNNN.mcap`` per completed sample.
    progress : bool, default False
        A tqdm bar on stderr.
    samples : sequence of Sample, optional
        Run these samples instead of ``sweep.draw(i)`` for the missing indices (a rerun
        of chosen samples, or a test that forces one to fail).
    fmu_path : path-like, optional
        The FMU to ship (default :func:`fmu.ensure_fmu`, or for a foreign FMU the base
        config's ``[plant] fmu``).
    on_row : callable, optional
        Called with each new row after it is flushed.

    Returns
    -------
    SweepOutcome

    Raises
    ------
    UsageError
        An existing table without ``resume``, or one from another sweep.
    KeyboardInterrupt
        After cancelling the pending tasks; the finished rows are in the table.

    Examples
    --------
    A 200-sample sweep takes about half a minute, so this one is not run as a
    doctest (``tests/test_sweep.py`` runs short sweeps)::

        from ptlum.experiments.sweeps.config import example_sweep, load_sweep
        sweep = load_sweep(example_sweep("sim1_pp_mass"))
        outcome = run_sweep(sweep, "/tmp/mass", workers=2)
        len(outcome.rows)                           # 200
    """
    started = time.perf_counter()
    folder = Path(folder) if folder is not None else default_out_dir(sweep)
    header = table_header(sweep)
    if sweep.implementation == "fmu":  # a foreign FMU: its mapping checked before any work
        from ..run import check_plant

        check_plant(sweep.base, "fmu", fmu_path)
    rows, plan_ = _prepare_folder(sweep, folder, resume)
    done = {row["sample"] for row in rows}
    if samples is None:
        # Indices, not samples: a million-sample sweep draws each one when it submits it.
        missing = [i for i in range(sweep.samples) if i not in done]
        todo = _LazySamples(sweep, missing)
    else:
        todo = [sample for sample in samples if sample.index not in done]
    folder.mkdir(parents=True, exist_ok=True)
    if plan_ is None:
        from ptlum.planner import save_plan

        # A resumed sweep reuses the plan its rows were made with (bit-identical rows
        # even if the planner changed since); a new one records the plan it tracks.
        plan_ = plan_for(sweep.base)
        save_plan(plan_, folder / "plan.json")
    write_text_atomic(folder / "sweep.json", json.dumps(
        {"name": sweep.name, "sweep_file": str(sweep.path or ""), "samples": sweep.samples,
         "columns": header, "fingerprint": sweep.fingerprint(),
         "identity": sweep.identity()}, indent=2) + "\n")
    results = folder / "results.csv"
    if not results.exists():
        write_table(results, header, [])
    outcome = SweepOutcome(sweep, folder, rows)
    if todo:
        fmu_bytes = None
        if sweep.implementation == "fmu":  # a foreign FMU: its own file travels
            fmu_bytes = Path(fmu_path or sweep.base.foreign.path).read_bytes()
        elif sweep.implementation != "native":
            from ptlum.fmu import ensure_fmu

            own = fmu_path or ensure_fmu(fmi_version=sweep.base.fmi_version)
            fmu_bytes = Path(own).read_bytes()
        job = make_job(sweep, plan_, fmu_bytes, write_logs)
        with contextlib.ExitStack() as stack:
            if client is None:
                client = stack.enter_context(sweep_client(workers, scheduler))
            table = StreamingTable(results, header)
            stack.callback(table.close)
            _execute(client, job, todo, table, outcome, progress, on_row)
    outcome.rows.sort(key=lambda row: row["sample"])
    write_table(results, header, outcome.rows)   # final table in index order
    outcome.wall_s = time.perf_counter() - started
    return outcome


class _LazySamples:
    """The samples of chosen indices, drawn on iteration."""

    def __init__(self, sweep: SweepConfig, indices: list[int]):
        self._sweep, self._indices = sweep, indices

    def __len__(self) -> int:
        return len(self._indices)

    def __iter__(self) -> Iterator[Sample]:
        return (self._sweep.draw(i) for i in self._indices)


def _execute(client, job: SweepJob, todo: Sequence[Sample], table: StreamingTable,
             outcome: SweepOutcome, progress: bool, on_row) -> None:
    from distributed import as_completed
    from distributed.scheduler import KilledWorker
    from tqdm import tqdm

    # A bounded number of tasks in flight: a million-sample sweep must not put a
    # million pickled jobs on the scheduler at once.
    window = max(16, 4 * _total_threads(client))
    token = hashlib.sha256(f"{job.digest}{time.time_ns()}".encode()).hexdigest()[:10]
    # The job (FMU bytes, plan) is a task of its own that the samples depend on: it
    # reaches each worker once instead of with every sample, and unlike scattered data
    # the scheduler can recompute it if every worker holding it dies.
    shared_job = client.submit(_the_job, job, pure=False, key=f"ptlum-job-{token}")
    pending = iter(todo)
    indices: dict = {}

    def submit():
        sample = next(pending, None)
        if sample is None:
            return None
        future = client.submit(run_sample, sample, shared_job, pure=False,
                               key=f"ptlum-sample-{token}-{sample.index}")
        indices[future.key] = sample
        return future

    bar = tqdm(total=len(todo), desc=f"sweep {outcome.sweep.name}", unit="run",
               file=sys.stderr, disable=not progress, dynamic_ncols=True)
    failed = 0
    futures = as_completed([f for f in (submit() for _ in range(window)) if f is not None])
    try:
        for future in futures:
            sample = indices.pop(future.key)
            row = None
            try:
                result = future.result()
                row = result.row
                if result.log is not None:
                    write_bytes_atomic(outcome.folder / "logs" / f"sample_{sample.index:06d}"
                                       ".mcap", result.log)
            except KilledWorker as exc:
                # Dask already retried on fresh workers: this sample kills its worker.
                row = failure_row(sample, failure=f"worker process died running this sample "
                                           f"({one_line(exc)})")
            except Exception as exc:  # the cluster could not run the task at all
                outcome.unrun[sample.index] = one_line(exc)
            if row is not None:
                table.append(row)
                outcome.rows.append(row)
                outcome.ran.append(sample.index)
                failed += not row["completed"]
                if on_row is not None:
                    on_row(row)
            future.release()
            bar.update(1)
            if failed:
                bar.set_postfix(failed=failed, refresh=False)
            following = submit()
            if following is not None:
                futures.add(following)
    except BaseException:
        # Ctrl-C (or anything else): stop the cluster's work, keep the flushed rows.
        with contextlib.suppress(Exception):
            client.cancel(list(futures.futures) + [shared_job], force=True)
        raise
    finally:
        bar.close()
    shared_job.release()


def _the_job(job: SweepJob) -> SweepJob:
    return job
