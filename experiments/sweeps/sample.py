"""One sample of a sweep: what a Dask task runs on a worker, and the plan it tracks.

Every task shares one :class:`SweepJob` (the base config as text, the nominal plan
as a dict, the FMU as bytes: workers need no shared disk and no build tools) and
runs :func:`run_sample`, which never raises for a failed run: a failure is a row.
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ptlum.atomic import write_bytes_atomic
from ptlum.errors import UsageError

from ..config import ExperimentConfig, config_from_text
from .config import Sample, SweepConfig

__all__ = ["SweepJob", "SampleOutcome", "make_job", "run_sample", "plan_for", "failure_row",
           "one_line"]

_REASON_LENGTH = 400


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
    >>> from ptlum.experiments.sweeps.config import example_sweep, load_sweep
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


def one_line(exc: BaseException) -> str:
    text = " ".join(f"{type(exc).__name__}: {exc}".split())
    return text if len(text) <= _REASON_LENGTH else text[:_REASON_LENGTH - 3] + "..."


def failure_row(sample: Sample, **result) -> dict:
    """A table row for ``sample``: not completed, unless ``result`` says otherwise."""
    row = {"sample": sample.index, **dict(sample.values)}
    row.update({"completed": False, "success": False, "terminal_error": None,
                "peak_abs_tau_a": None, "settling_time": None, "failure": ""})
    row.update(result)
    return row


def _log_bytes(config: ExperimentConfig, plan_, sample: Sample, result,
               implementation: str) -> bytes:
    from ..run import open_run_log

    with tempfile.TemporaryDirectory(prefix="ptlum-sweep-log-") as folder:
        path = Path(folder) / "log.mcap"
        drawn = {"sample": sample.index, "values": dict(sample.values),
                 "plant": sample.plant.as_dict(), "q0": list(sample.q0),
                 "disturbance": None if sample.disturbance is None else
                 [sample.disturbance.std, sample.disturbance.bandwidth_hz]}
        with open_run_log(path, config, plan_, implementation, params=sample.plant,
                          metadata={"sweep_sample": sample.index, "sweep_seed": sample.seed},
                          attachments={"sample.json": ("application/json",
                                                       json.dumps(drawn).encode())}) as log:
            log.channels.log_steps(result.time, result.state, result.control,
                                   result.reference)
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
    >>> from ptlum.experiments.sweeps.config import example_sweep, load_sweep
    >>> sweep = load_sweep(example_sweep("sim1_pp_mass"), implementation="native")
    >>> job = make_job(sweep, plan_for(sweep.base))
    >>> row = run_sample(sweep.draw(0), job).row
    >>> row["sample"], row["completed"]
    (0, True)
    """
    from ..cosim import communication_points, summarize
    from ..run import simulate
    from .disturbance import disturbance_torque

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
        error = summary["terminal_error"]   # finite: the co-simulation stops at a NaN
        row = failure_row(sample, completed=True, success=bool(error <= job.success_threshold),
                   terminal_error=float(error),
                   peak_abs_tau_a=float(summary["peak_abs_tau"][config.system.active]),
                   settling_time=summary["settling_time"])
        log = (_log_bytes(config, plan_, sample, result, job.implementation)
               if job.write_log else None)
        return SampleOutcome(row, log)
    except Exception as exc:  # failures are data: any error of one sample is its row
        return SampleOutcome(failure_row(sample, failure=one_line(exc)))


# ---------------------------------------------------------------------------
# The plan, once per planning problem
# ---------------------------------------------------------------------------

_PLANS: dict[str, object] = {}


def _planning_problem(config: ExperimentConfig) -> str:
    spec = config.planner
    return json.dumps({"system": config.system.value, "params": config.params.as_dict(),
                       "q0": config.q0, "qd": config.qd, "tf": config.tf,
                       "snap": config.snap_to_reachable, "snap_tolerance": config.snap_tolerance,
                       "method": spec.method, "seed": spec.seed,
                       "settings": dict(spec.settings), "tau_max": spec.tau_max,
                       "dq_max": spec.dq_max, "allow_unconverged": spec.allow_unconverged},
                      sort_keys=True)


def plan_for(config: ExperimentConfig):
    """The nominal plan of a config, computed once per planning problem in this process.

    Samples of a sweep differ only in the true plant and start, never in what the
    planner sees, so a sweep (and a study of several sweeps on the same base) plans once.

    Parameters
    ----------
    config : ExperimentConfig

    Returns
    -------
    ptlum.planner.Plan

    Examples
    --------
    >>> from ptlum.experiments.paper import paper_case
    >>> config = paper_case("sim1_pp").config
    >>> plan_for(config) is plan_for(config)
    True
    """
    from ..planning import plan_experiment

    key = _planning_problem(config)
    if key not in _PLANS:
        _PLANS[key] = plan_experiment(config)
    return _PLANS[key]
