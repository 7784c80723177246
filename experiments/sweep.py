"""``ptlum sweep SWEEP.toml``: Monte Carlo robustness sweeps on Dask.

Every sample of a sweep (:mod:`experiments.sweep_config`) is one Dask task: the
true plant and start differ from the nominal ones, the controller and the plan do
not. The driver plans once (the varied quantities never change the planning
problem), ships the plan as a dict and the FMU as bytes with each task (workers need
no shared disk and no build tools), and streams each finished row into
``DIR/results.csv`` (default ``runs/sweeps/<name>/``) as it arrives, so a killed
sweep keeps every finished row; ``--resume`` runs only the missing indices.

The results folder::

    sweep.json     what the rows depend on (sweep identity); --resume checks it
    plan.json      the nominal plan every sample tracks (reused by --resume)
    results.csv    one row per sample, rewritten in index order when the sweep ends
    terminal_error.png, success_rate.png
    logs/sample_000012.mcap   with --logs only

Columns of ``results.csv``: ``sample``, the drawn values (``plant.m2``,
``task.q0.q1``, ...: the true plant's value), ``completed`` (the simulation ran to
the end), ``success`` (completed and ``terminal_error <= success_threshold``),
``terminal_error`` (h at tf, as :func:`experiments.summary.summarize`),
``peak_abs_tau_a`` (N m), ``settling_time`` (s, empty when never settled) and
``failure`` (why a sample did not complete: the exception, one line).

Failures are data: an exception inside a sample (divergence, an FMU error) is a
failed row and the sweep goes on. A worker process that dies is restarted by its
nanny and Dask reruns its task (``distributed.scheduler.allowed-failures`` times;
past that the sample is a failed row too). Ctrl-C cancels the pending tasks, keeps
the finished rows and exits 130.
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import csv
import hashlib
import io
import json
import logging
import math
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ptlum.atomic import check_writable_folder, write_bytes_atomic, write_text_atomic
from ptlum.errors import SimulationError, UsageError
from ptlum.fmu import IMPLEMENTATIONS

from .config import ExperimentConfig, config_from_text
from .sweep_config import Sample, SweepConfig, load_sweep

__all__ = ["SweepJob", "SampleOutcome", "SweepOutcome", "RESULT_COLUMNS", "make_job",
           "run_sample", "plan_for", "sweep_client", "run_sweep", "read_results",
           "default_out_dir", "configure_parser", "main"]

#: Columns after ``sample`` and the drawn values.
RESULT_COLUMNS = ("completed", "success", "terminal_error", "peak_abs_tau_a",
                  "settling_time", "failure")
_FLOAT_COLUMNS = ("terminal_error", "peak_abs_tau_a", "settling_time")
_BOOL_COLUMNS = ("completed", "success")
_REASON_LENGTH = 400
_log = logging.getLogger(__name__)


# ---------------------------------------------------------------------------
# One sample: what runs on a worker
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class SweepJob:
    """What every task of a sweep shares; pickled with each task.

    Attributes
    ----------
    config_text : str
        The base experiment config (TOML), rebuilt on the worker.
    config_path : str or None
        Where it came from (for messages and logs).
    plan : dict
        The nominal plan, :meth:`planner.Plan.to_dict`.
    implementation : str
        Plant implementation.
    fmu : bytes or None
        The FMU file for "fmu-cs" / "fmu-me" (None for "native").
    success_threshold : float
    write_log : bool
        Return each sample's MCAP log as bytes.
    digest : str
        SHA-256 of config and plan: the worker's cache key for their parsed forms.
    """

    config_text: str
    config_path: str | None
    plan: dict
    implementation: str
    fmu: bytes | None
    success_threshold: float
    write_log: bool = False
    digest: str = ""


@dataclass(frozen=True)
class SampleOutcome:
    """What one task returns: the table row, and the MCAP log when asked for."""

    row: dict
    log: bytes | None = None


def make_job(sweep: SweepConfig, plan_, fmu_bytes: bytes | None = None,
             write_log: bool = False) -> SweepJob:
    """The shared part of a sweep's tasks.

    Parameters
    ----------
    sweep : SweepConfig
    plan_ : planner.Plan
        The nominal plan.
    fmu_bytes : bytes, optional
        Content of the FMU file (needed for the FMU implementations).
    write_log : bool, default False

    Returns
    -------
    SweepJob

    Examples
    --------
    >>> from ptlum.experiments.sweep_config import example_sweep, load_sweep
    >>> sweep = load_sweep(example_sweep("sim1_pp_mass"), implementation="native")
    >>> job = make_job(sweep, plan_for(sweep.base))
    >>> job.implementation, job.fmu is None
    ('native', True)
    """
    if sweep.implementation != "native" and fmu_bytes is None:
        raise UsageError(f"plant {sweep.implementation} needs the FMU's bytes")
    plan_dict = plan_.to_dict()
    text = sweep.base.source + "\0" + json.dumps(plan_dict, sort_keys=True)
    return SweepJob(config_text=sweep.base.source,
                    config_path=str(sweep.base.path) if sweep.base.path else None,
                    plan=plan_dict, implementation=sweep.implementation,
                    fmu=fmu_bytes if sweep.implementation != "native" else None,
                    success_threshold=sweep.success_threshold, write_log=write_log,
                    digest=hashlib.sha256(text.encode()).hexdigest())


# Per worker process: parsed configs and plans, and FMU files written from bytes. A
# sweep has one of each, so the caches stay tiny; they are cleared past a few entries.
_PREPARED: dict[str, tuple] = {}
_FMU_FILES: dict[str, Path] = {}
_CACHE_LIMIT = 8


def _prepared(job: SweepJob) -> tuple[ExperimentConfig, object]:
    from ptlum.planner import plan_from_dict

    key = job.digest or hashlib.sha256(job.config_text.encode()).hexdigest()
    if key not in _PREPARED:
        if len(_PREPARED) >= _CACHE_LIMIT:
            _PREPARED.clear()
        config = config_from_text(job.config_text, job.config_path)
        _PREPARED[key] = (config, plan_from_dict(job.plan))
    return _PREPARED[key]


def _private_folder() -> Path:
    """``$TMPDIR/ptlum-sweep-fmu-<uid>``, mode 0700; a fresh private folder if that one
    is not ours alone (a shared /tmp must not hand us someone else's library)."""
    uid = os.getuid() if hasattr(os, "getuid") else 0
    folder = Path(tempfile.gettempdir()) / f"ptlum-sweep-fmu-{uid}"
    with contextlib.suppress(OSError):
        folder.mkdir(mode=0o700, exist_ok=True)
        status = folder.lstat()
        if folder.is_dir() and not folder.is_symlink() and status.st_uid == uid and not (
                status.st_mode & 0o077):
            return folder
    folder = Path(tempfile.mkdtemp(prefix="ptlum-sweep-fmu-"))
    atexit.register(shutil.rmtree, folder, True)
    return folder


def _fmu_file(content: bytes) -> Path:
    """A worker-local file holding ``content``, written at most once per process.

    Named by its SHA-256 in a private folder: the processes of one machine share it,
    a killed worker leaves nothing new behind, and a file is used only if its content
    hashes to its name.
    """
    key = hashlib.sha256(content).hexdigest()
    path = _FMU_FILES.get(key)
    if path is None or not path.is_file():
        path = _private_folder() / f"{key}.fmu"
        try:
            current = hashlib.sha256(path.read_bytes()).hexdigest() == key
        except OSError:
            current = False
        if not current:
            write_bytes_atomic(path, content)
        _FMU_FILES[key] = path
    return path


def _one_line(exc: BaseException) -> str:
    text = " ".join(f"{type(exc).__name__}: {exc}".split())
    return text if len(text) <= _REASON_LENGTH else text[:_REASON_LENGTH - 3] + "..."


def _row(sample: Sample, **result) -> dict:
    row = {"sample": sample.index, **dict(sample.values)}
    row.update({"completed": False, "success": False, "terminal_error": None,
                "peak_abs_tau_a": None, "settling_time": None, "failure": ""})
    row.update(result)
    return row


def _log_bytes(config: ExperimentConfig, plan_, sample: Sample, result,
               implementation: str) -> bytes:
    from . import mcaplog

    with tempfile.TemporaryDirectory(prefix="ptlum-sweep-log-") as folder:
        path = Path(folder) / "log.mcap"
        drawn = {"sample": sample.index, "values": dict(sample.values),
                 "plant": sample.plant.as_dict(), "q0": list(sample.q0),
                 "disturbance": None if sample.disturbance is None else
                 [sample.disturbance.std, sample.disturbance.bandwidth_hz]}
        mcaplog.write_run_log(
            path, time=result.time, state=result.state, control=result.control,
            reference=result.reference, params=sample.plant, target=plan_.qd, tf=plan_.tf,
            system=config.system,
            metadata={"case": f"{config.name} sample {sample.index}",
                      "plant_implementation": implementation,
                      "config": str(config.path or ""), "seed": str(sample.seed)},
            attachments={"config.toml": ("application/toml", config.source.encode()),
                         "sample.json": ("application/json", json.dumps(drawn).encode())})
        return path.read_bytes()


def run_sample(sample: Sample, job: SweepJob) -> SampleOutcome:
    """Simulate one sample and make its table row; never raises for a failed run.

    The controller and the plan use the base config's model; the plant uses
    ``sample.plant`` and starts from ``sample.q0``; the disturbance (if any) is drawn
    from the sample's own stream. Called on a Dask worker by :func:`run_sweep`, and
    equally in a plain loop (same rows, bit for bit).

    Parameters
    ----------
    sample : Sample
    job : SweepJob

    Returns
    -------
    SampleOutcome
        ``row``: as a row of ``results.csv``. A run that raised (any ``Exception``:
        divergence, FMU error, bad drawn value) has ``completed = False`` and the
        exception, in one line, as ``failure``.

    Examples
    --------
    >>> from ptlum.experiments.sweep_config import example_sweep, load_sweep
    >>> sweep = load_sweep(example_sweep("sim1_pp_mass"), implementation="native")
    >>> job = make_job(sweep, plan_for(sweep.base))
    >>> row = run_sample(sweep.draw(0), job).row
    >>> row["sample"], row["completed"]
    (0, True)
    """
    from .cosim import communication_points
    from .disturbance import disturbance_torque
    from .run import simulate
    from .summary import summarize

    try:
        config, plan_ = _prepared(job)
        fmu_path = _fmu_file(job.fmu) if job.fmu is not None else None
        step, duration = config.simulation.step, config.simulation.duration
        n = len(communication_points(step, duration))
        torque = disturbance_torque(sample.disturbance, config.system, n, step,
                                    sample.disturbance_rng())
        result = simulate(config, plan_, job.implementation, plant_params=sample.plant,
                          q0=sample.q0, disturbance=torque, fmu_path=fmu_path)
        summary = summarize(result.time, result.state, result.tau, plan_.qd, plan_.tf,
                            config.system)
        error = summary["terminal_error"]
        if not math.isfinite(error):
            raise SimulationError(f"terminal error is {error}")
        row = _row(sample, completed=True, success=bool(error <= job.success_threshold),
                   terminal_error=float(error),
                   peak_abs_tau_a=float(summary["peak_abs_tau"][config.system.active]),
                   settling_time=summary["settling_time"])
        log = (_log_bytes(config, plan_, sample, result, job.implementation)
               if job.write_log else None)
        return SampleOutcome(row, log)
    except Exception as exc:  # failures are data: any error of one sample is its row
        return SampleOutcome(_row(sample, failure=_one_line(exc)))


# ---------------------------------------------------------------------------
# The plan, once per planning problem
# ---------------------------------------------------------------------------

_PLANS: dict[str, object] = {}


def _planning_problem(config: ExperimentConfig) -> str:
    spec = config.planner
    return json.dumps({"system": config.system.value, "params": config.params.as_dict(),
                       "q0": config.q0, "qd": config.qd, "tf": config.tf,
                       "snap": config.snap_to_reachable, "method": spec.method,
                       "seed": spec.seed, "settings": dict(spec.settings),
                       "tau_max": spec.tau_max, "dq_max": spec.dq_max}, sort_keys=True)


def plan_for(config: ExperimentConfig):
    """The nominal plan of a config, computed once per planning problem in this process.

    Samples of a sweep differ only in the true plant and start, never in what the
    planner sees, so a sweep (and a study of several sweeps on the same base) plans once.

    Parameters
    ----------
    config : ExperimentConfig

    Returns
    -------
    planner.Plan

    Examples
    --------
    >>> from ptlum.experiments.config import load_config
    >>> from ptlum.experiments.paper import paper_config
    >>> config = load_config(paper_config("sim1_pp"))
    >>> plan_for(config) is plan_for(config)
    True
    """
    from ptlum.planner import plan

    key = _planning_problem(config)
    if key not in _PLANS:
        _PLANS[key] = plan(config)
    return _PLANS[key]


# ---------------------------------------------------------------------------
# The results table
# ---------------------------------------------------------------------------

def _header(sweep: SweepConfig) -> list[str]:
    return ["sample", *sweep.columns, *RESULT_COLUMNS]


def _format(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)      # round-trips exactly: resumed tables are bit-identical
    return str(value)


def _csv_line(header: Sequence[str], row: dict) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow([_format(row[key]) for key in header])
    return buffer.getvalue()


def _parse(record: dict, header: Sequence[str]) -> dict:
    row = {}
    for key in header:
        text = record[key]
        if key == "sample":
            row[key] = int(text)
        elif key in _BOOL_COLUMNS:
            if text not in ("True", "False"):
                raise ValueError(f"{key} = {text!r}")
            row[key] = text == "True"
        elif key == "failure":
            row[key] = text
        else:
            row[key] = float(text) if text != "" else None
    return row


def read_results(path: str | os.PathLike, header: Sequence[str] | None = None
                 ) -> tuple[list[dict], bool]:
    """Rows of a results table, skipping a torn last line or an unreadable row.

    Parameters
    ----------
    path : path-like
    header : sequence of str, optional
        The expected columns; a table with others raises UsageError.

    Returns
    -------
    rows : list of dict
        In file order, the first row of each sample index.
    clean : bool
        False when something was skipped (the file should be rewritten).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "results.csv"
    >>> _ = path.write_text("sample,completed,success,terminal_error,peak_abs_tau_a,"
    ...                     "settling_time,failure\\n0,True,True,0.001,2.5,,\\n1,Tr")
    >>> rows, clean = read_results(path)
    >>> [r["sample"] for r in rows], clean
    ([0], False)
    """
    text = Path(path).read_text()
    clean = text.endswith("\n") or text == ""
    # A sweep killed while writing leaves at most one torn line, the last one.
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines.pop()
    reader = csv.DictReader(lines)
    if reader.fieldnames is None:
        return [], clean
    if header is not None and list(reader.fieldnames) != list(header):
        raise UsageError(f"{path} has columns {', '.join(reader.fieldnames)}; this sweep "
                         f"writes {', '.join(header)}")
    rows, seen = [], set()
    for record in reader:
        try:
            row = _parse(record, reader.fieldnames)
        except (TypeError, ValueError):
            clean = False
            continue
        if row["sample"] in seen:
            clean = False
            continue
        seen.add(row["sample"])
        rows.append(row)
    return rows, clean


def _write_table(path: Path, header: Sequence[str], rows: Iterable[dict]) -> None:
    text = _csv_line(header, dict(zip(header, header, strict=True)))
    text += "".join(_csv_line(header, row) for row in rows)
    write_text_atomic(path, text)


class _StreamingTable:
    """Appends one row per call and flushes it: a killed sweep keeps every finished row."""

    def __init__(self, path: Path, header: Sequence[str]):
        self.header = list(header)
        self._file = path.open("a", newline="")

    def append(self, row: dict) -> None:
        # One write of the whole line, then flush: at most the last line can be torn.
        self._file.write(_csv_line(self.header, row))
        self._file.flush()

    def close(self) -> None:
        self._file.close()


# ---------------------------------------------------------------------------
# The cluster
# ---------------------------------------------------------------------------

def default_worker_count() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:       # not on Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def sweep_client(workers: int | None = None, scheduler: str | None = None,
                 quiet_logs: bool = True) -> Iterator:
    """A Dask client: on a new LocalCluster, or on an existing scheduler.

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
    from distributed import Client, LocalCluster

    if workers is not None and scheduler is not None:
        raise UsageError("give --workers or --scheduler, not both")
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise UsageError(f"cannot connect to the Dask scheduler at {scheduler}: "
                             f"{_one_line(exc)}") from None
        try:
            yield client
        finally:
            client.close()
        return
    count = default_worker_count() if workers is None else workers
    if count < 1:
        raise UsageError(f"--workers must be >= 1, got {count}")
    # The preload (this module's dask_setup) imports the simulation stack while the
    # cluster starts and leaves Ctrl-C to the driver, which shuts the workers down.
    cluster = LocalCluster(n_workers=count, threads_per_worker=1, processes=True,
                           dashboard_address=None, preload=[__name__],
                           silence_logs=logging.ERROR if quiet_logs else logging.WARNING)
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def dask_setup(worker) -> None:
    """Dask preload hook of the LocalCluster's workers: ignore SIGINT.

    A Ctrl-C on a terminal reaches every process of the group; the driver cancels
    the tasks and closes the cluster, so the workers need not (and should not print
    a traceback each).
    """
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    from . import run  # noqa: F401  (the simulation stack, imported while starting up)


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
    rows, clean = read_results(results, _header(sweep))
    if not clean:
        _write_table(results, _header(sweep), rows)   # drop a torn line before appending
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
        The FMU to ship (default :func:`fmu.ensure_fmu`).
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

        from ptlum.experiments.sweep_config import load_sweep
        sweep = load_sweep(example_sweep("sim1_pp_mass"))
        outcome = run_sweep(sweep, "/tmp/mass", workers=2)
        len(outcome.rows)                           # 200
    """
    started = time.perf_counter()
    folder = Path(folder) if folder is not None else default_out_dir(sweep)
    header = _header(sweep)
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
        _write_table(results, header, [])
    outcome = SweepOutcome(sweep, folder, rows)
    if todo:
        fmu_bytes = None
        if sweep.implementation != "native":
            from ptlum.fmu import ensure_fmu

            fmu_bytes = Path(fmu_path or ensure_fmu()).read_bytes()
        job = make_job(sweep, plan_, fmu_bytes, write_logs)
        with contextlib.ExitStack() as stack:
            if client is None:
                client = stack.enter_context(sweep_client(workers, scheduler))
            table = _StreamingTable(results, header)
            stack.callback(table.close)
            _execute(client, job, todo, table, outcome, progress, on_row)
    outcome.rows.sort(key=lambda row: row["sample"])
    _write_table(results, header, outcome.rows)   # final table in index order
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


def _execute(client, job: SweepJob, todo: Sequence[Sample], table: _StreamingTable,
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
                row = _row(sample, failure=f"worker process died running this sample "
                                           f"({_one_line(exc)})")
            except Exception as exc:  # the cluster could not run the task at all
                outcome.unrun[sample.index] = _one_line(exc)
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


# ---------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------

def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value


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
    parser.add_argument("sweep", help="sweep config (TOML), see experiments/sweeps/")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_positive_int, default=None, metavar="N",
                       help="worker processes of a local Dask cluster (default: the core "
                            "count)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on an existing Dask scheduler, e.g. tcp://host:8786")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="results folder (default runs/sweeps/<name>)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the table in DIR: run only the missing samples")
    parser.add_argument("--plant", choices=IMPLEMENTATIONS, default=None,
                        help="plant implementation (default: the sweep's, else the base "
                             "config's)")
    parser.add_argument("--logs", action="store_true",
                        help="write an MCAP log per sample to DIR/logs/")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def main(args: argparse.Namespace) -> int:
    """Run ``ptlum sweep``; return the exit status."""
    from .sweep_report import format_summary, write_report

    sweep = load_sweep(args.sweep, implementation=args.plant)
    folder = check_writable_folder(Path(args.out) if args.out else default_out_dir(sweep),
                                   "--out")
    show = not args.quiet and sys.stderr.isatty()
    outcome = run_sweep(sweep, folder, workers=args.workers, scheduler=args.scheduler,
                        resume=args.resume, write_logs=args.logs, progress=show)
    figures = write_report(outcome.sweep, outcome.rows, folder)
    print(format_summary(outcome.sweep, outcome.rows, ran=len(outcome.ran),
                         wall_s=outcome.wall_s))
    print(f"  -> {outcome.results}" + "".join(f", {p.name}" for p in figures.values()))
    if outcome.unrun:
        index, reason = next(iter(outcome.unrun.items()))
        raise SimulationError(f"{len(outcome.unrun)} samples could not run on the cluster "
                              f"(sample {index}: {reason}); --resume runs them")
    return 0
