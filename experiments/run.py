"""One run: plan (or take a plan), co-simulate, and write the run's folder.

The folder (default ``runs/<name>/``) receives ``plan.json``, ``log.mcap``,
``run.png`` and ``summary.json``. It is assembled under a temporary name and
swapped in only once complete (:func:`ptlum.atomic.assembled_folder`), so a run
that fails or is interrupted leaves the previous folder, or none, never a mix.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import subprocess
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ptlum.atomic import assembled_folder, write_text_atomic
from ptlum.errors import UsageError
from ptlum.fmu import make_plant
from ptlum.fmu.foreign import FOREIGN, ForeignFMUPlant, check_plant_implementation
from ptlum.planner import Plan, plan_text, save_plan
from ptlum.plant import PlantParams
from ptlum.plant.imperfect import ImperfectPlant
from ptlum.smc import controller_system, reference_from_plan
from ptlum.smc.iosys import FRICTION_INPUT_NAMES, MODEL_INPUT_NAMES
from ptlum.smc.replan import SUPERVISOR_OUTPUTS, supervisor_system

from .config import ExperimentConfig
from .cosim import CosimResult, CoSimulation, continuous_response, summarize
from .planning import plan_experiment

if TYPE_CHECKING:  # the logs (foxglove-sdk) load only when a run writes or serves one
    from .logs import RunLogWriter
    from .logs.live import LiveServer

__all__ = ["RunOutcome", "RUN_FILES", "check_plan_matches", "simulate", "run_experiment",
           "default_run_folder", "open_run_log", "open_plant", "check_plant"]

#: What a run folder holds; an existing folder holding anything else is not replaced.
RUN_FILES = ("plan.json", "log.mcap", "run.png", "summary.json")


@dataclass
class RunOutcome:
    """What :func:`run_experiment` produced.

    Attributes
    ----------
    config : ExperimentConfig
    plan : Plan
    result : CosimResult
    summary : dict
        The content of ``summary.json``.
    folder : Path or None
        Where the files went (None when nothing was written).
    files : dict
        Written files by role (``plan``, ``log``, ``figure``, ``summary``).
    """

    config: ExperimentConfig
    plan: Plan
    result: CosimResult
    summary: dict
    folder: Path | None = None
    files: dict = field(default_factory=dict)


def default_run_folder(config: ExperimentConfig) -> Path:
    """``runs/<name>`` in the current folder."""
    return Path("runs") / config.name


def check_plan_matches(config: ExperimentConfig, plan: Plan,
                       allow_unconverged: bool | None = None) -> None:
    """Refuse a plan that the config would not have produced: another task (a tf other
    than the config's, unless a least-time plan's shorter one), a plan that does not land
    (unless allowed), limits the config does not grant, or a target snapped further than
    the config allows. UsageError naming the field.

    Parameters
    ----------
    config : ExperimentConfig
    plan : Plan
    allow_unconverged : bool, optional
        Accept a plan with ``converged = False``; default the config's
        ``[planner] allow_unconverged``.
    """
    # A plan is made with the model (``[model]``, by default the plant's parameters).
    expected = {"system": config.system.value, "q0": list(config.q0),
                "plant": config.model.as_dict()}
    for key, value in expected.items():
        if getattr(plan, key) != value:
            raise UsageError(f"plan was made for {key} = {getattr(plan, key)!r}, "
                             f"but the config has {key} = {value!r}")
    # The least time's plan is shorter than the config's tf, its upper bound.
    if plan.tf != config.tf and not (plan.objective == "time" and plan.tf < config.tf):
        raise UsageError(f"plan was made for tf = {plan.tf!r}, but the config has "
                         f"tf = {config.tf!r}" + (" (a plan of objective 'time' may be "
                                                  "shorter, not longer)"
                                                  if plan.objective == "time" else ""))
    wanted = plan.qd_requested if plan.qd_requested is not None else plan.qd
    if list(wanted) != list(config.qd):
        raise UsageError(f"plan was made for qd = {wanted!r}, but the config has "
                         f"qd = {list(config.qd)!r}")
    if plan.qd_requested is not None:
        move = abs(plan.qd[0] - plan.qd_requested[0])
        granted = config.snap_tolerance if config.snap_to_reachable else 0.0
        if move > granted:
            raise UsageError(f"plan moved q1d by {move:.3g} rad onto the reachable curve; the "
                             f"config allows {granted:g} (task.snap_to_reachable, "
                             f"task.snap_tolerance)")
    spec = config.planner
    allowed = spec.allow_unconverged if allow_unconverged is None else allow_unconverged
    if not plan.converged and not allowed:
        raise UsageError(f"plan did not land (converged: false, h = {plan.fitness:.3g} > "
                         f"{plan.tolerance:g}); pass --allow-unconverged to run it anyway")
    if spec.tau_max is not None and plan.peak_abs_tau_a > spec.tau_max:
        raise UsageError(f"plan needs a peak |tau_a| of {plan.peak_abs_tau_a:.4g} N m, more "
                         f"than the config's planner.tau_max = {spec.tau_max:g}")
    if spec.dq_max is not None and max(plan.peak_abs_dq) > spec.dq_max:
        raise UsageError(f"plan reaches a peak |dq| of {max(plan.peak_abs_dq):.4g} rad/s, more "
                         f"than the config's planner.dq_max = {spec.dq_max:g}")


def simulate(config: ExperimentConfig, plan: Plan, implementation: str | None = None, *,
             plant_params: PlantParams | None = None, q0=None, disturbance=None,
             fmu_path=None, drive: Callable[[CoSimulation], None] | None = None) -> CosimResult:
    """Co-simulate one run of a config with a plan.

    The controller and the plan use the config's (nominal) model; the plant may
    differ from it, which is how model error, initial error and disturbances are
    studied.

    Parameters
    ----------
    config : ExperimentConfig
    plan : Plan
    implementation : str, optional
        "native", "fmu-cs", "fmu-me" or "fmu" (the config's foreign FMU); default the
        config's ``[plant] implementation``.
    plant_params : PlantParams, optional
        The true plant's parameters (default: the config's).
    q0 : array_like, shape (2,), optional
        The true initial angles (default: the config's).
    disturbance : ndarray, shape (T, 2), optional
        External torque on the plant at each communication point.
    fmu_path : path-like, optional
        The FMU to load (default: built on demand).
    drive : callable, optional
        ``drive(loop)`` runs the :class:`~ptlum.experiments.cosim.CoSimulation` to its
        end (the live view paces it); default: at once.

    Returns
    -------
    CosimResult

    Examples
    --------
    >>> from ptlum.experiments.paper import paper_case
    >>> from ptlum.experiments.planning import plan_experiment
    >>> config = paper_case("sim3_pa").config
    >>> run = simulate(config, plan_experiment(config))
    >>> bool(abs(run.state[-1, 1] - config.qd[1]) < 2e-3)
    True
    """
    implementation = check_plant_implementation(implementation or config.implementation)
    events: list = []
    supervisor = None
    if config.replan is None:
        controller = controller_system(config.system, config.model, config.gains)
    else:
        # The controller's model follows the supervisor's estimate.
        controller = controller_system(config.system, config.model, config.gains,
                                       model_inputs=True, friction_inputs=True,
                                       hold_input=True)
        first = dataclasses.replace(config.task, q0=tuple(plan.q0), qd=tuple(plan.qd),
                                    tf=plan.tf)
        settings = config.replan
        if settings.settle_by is None:      # no recovery that the run could not see end
            settings = dataclasses.replace(settings, settle_by=config.simulation.duration)
        supervisor = supervisor_system(first, plan.p, settings, config.simulation.step,
                                       events=events)
    with open_plant(config, implementation, plant_params, fmu_path) as arm:
        if config.imperfections is not None and not config.imperfections.perfect:
            arm = ImperfectPlant(arm, config.imperfections,
                                 communication_step=config.simulation.step)
        loop = CoSimulation(arm, controller, reference_from_plan(plan),
                            config.q0 if q0 is None else q0, step=config.simulation.step,
                            duration=config.simulation.duration, disturbance=disturbance,
                            supervisor=supervisor)
        if drive is None:
            loop.advance(len(loop.time))
        else:
            drive(loop)
        result = loop.result()
        if supervisor is not None:
            outputs = loop.supervisor_outputs()
            result.replans = [event.as_dict() for event in events]
            named = dict(zip(SUPERVISOR_OUTPUTS, outputs.tolist(), strict=True))
            result.estimate = {"theta": [named[name] for name in MODEL_INPUT_NAMES],
                               "identified": bool(named["identified"]),
                               "hold_scale": named["hold_scale"]}
            if config.replan.friction:
                result.estimate["friction"] = {name: named[name]
                                               for name in FRICTION_INPUT_NAMES}
        return result


def open_plant(config: ExperimentConfig, implementation: str | None = None,
               plant_params: PlantParams | None = None, fmu_path=None):
    """The plant of a run: ptlum's own (:func:`ptlum.fmu.make_plant`) or the config's
    foreign FMU (:class:`ptlum.fmu.foreign.ForeignFMUPlant`, implementation "fmu").

    Parameters
    ----------
    config : ExperimentConfig
    implementation : str, optional
        Default the config's.
    plant_params : PlantParams, optional
        The true plant's parameters; a foreign FMU takes its own from
        ``[plant.parameters]`` and refuses others.
    fmu_path : path-like, optional
        The FMU file (default: ptlum's, built on demand; for "fmu", ``[plant] fmu``).
    """
    implementation = check_plant_implementation(implementation or config.implementation)
    if implementation != FOREIGN:
        return make_plant(config.system, plant_params or config.params, implementation,
                          max_step=config.max_step, fmu_path=fmu_path,
                          fmi_version=config.fmi_version, friction=config.friction)
    if config.foreign is None:
        raise UsageError('plant "fmu" needs a foreign FMU in the config: [plant] fmu = '
                         '"FILE" and a [plant.variables] table')
    if plant_params is not None and plant_params != config.params:
        raise UsageError("a foreign FMU's physical parameters are its own ([plant.parameters]);"
                         " ptlum cannot vary plant.m1..J2 of it")
    return ForeignFMUPlant(config.foreign, config.system, fmu_path=fmu_path,
                           max_step=config.max_step)


def check_plant(config: ExperimentConfig, implementation: str | None = None, fmu_path=None,
                q0=None) -> None:
    """Refuse, before any work, a foreign FMU that the run could not use: the mapping
    held against its model description, then one initialisation at the config's initial
    state read back (UsageError naming the variable or signal). Nothing for the other
    plants.
    """
    if check_plant_implementation(implementation or config.implementation) != FOREIGN:
        return
    with open_plant(config, FOREIGN, fmu_path=fmu_path) as arm:
        arm.reset(config.q0 if q0 is None else q0)


def _git_revision() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=5, cwd=Path(__file__).resolve().parent)
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""


def _run_summary(config: ExperimentConfig, plan: Plan, result: CosimResult,
                 continuous: bool | None) -> dict:
    """The content of ``summary.json``, with the continuous yardstick's difference when
    asked (default: for the native plant)."""
    summary = {"name": config.name, "plant": result.plant}
    if result.plant in ("fmu-cs", "fmu-me"):
        summary["fmi_version"] = config.fmi_version   # which build of ptlum's FMU ran
    target = plan.qd
    accepted = [event for event in result.replans or () if event["accepted"]]
    if accepted:
        # The Acrobot's last re-plan aims at the q1 the identified arm can reach.
        target = accepted[-1]["target"]
    summary.update(summarize(result.time, result.state, result.tau, target, plan.tf,
                             config.system))
    summary["cosim_wall_s"] = result.wall_s
    summary["step"] = config.simulation.step
    summary["duration"] = config.simulation.duration
    summary["plan_fitness"] = plan.fitness
    summary["plan_converged"] = plan.converged
    summary["passive"] = "open-loop" if config.replan is None else "replan"
    if result.replans is not None:
        summary["replans"] = result.replans
        summary["estimate"] = result.estimate
    if continuous is None:
        continuous = result.plant == "native"
    if continuous and config.replan is None:
        # The yardstick integrates the same loop continuously: a re-planning loop is
        # discrete by nature, and has none.
        states = continuous_response(
            config.system, config.params,
            controller_system(config.system, config.model, config.gains),
            reference_from_plan(plan), config.q0, result.time)
        summary["continuous_reference_max_abs_diff"] = np.max(
            np.abs(states - result.state), axis=0).tolist()
    return summary


def open_run_log(path: Path, config: ExperimentConfig, plan: Plan, implementation: str, *,
                 params: PlantParams | None = None, metadata: dict | None = None,
                 attachments: dict | None = None, context=None) -> RunLogWriter:
    """The log writer of one run of ``config`` with ``plan``: its metadata and attachments.

    Parameters
    ----------
    path : Path
        The log's file (normally ``<run folder>/log.mcap``).
    config : ExperimentConfig
    plan : Plan
    implementation : str
        The plant's implementation.
    params : PlantParams, optional
        The true plant's parameters, when they differ from the config's (a sweep's
        sample); they draw the arm.
    metadata, attachments : dict, optional
        More metadata keys and attachments (e.g. a sweep's sample).
    context : foxglove.Context, optional
        Log into this context (a live server's).

    Returns
    -------
    RunLogWriter
    """
    from .logs import RunLogWriter

    info = {"case": config.name, "plant_implementation": implementation,
            "config": config.source, "seed": str(plan.seed),
            "git_revision": _git_revision(), **(metadata or {})}
    files = {"config.toml": ("application/toml", config.source.encode()),
             "plan.json": ("application/json", plan_text(plan).encode()),
             **(attachments or {})}
    return RunLogWriter(path, params=params or config.params, target=plan.qd, tf=plan.tf,
                        system=config.system, planner_history=plan.history or None,
                        metadata=info, attachments=files, context=context)


def _simulate_and_log(config: ExperimentConfig, plan: Plan, implementation: str,
                      folder: Path | None, live: LiveServer | None, fmu_path) -> CosimResult:
    """The co-simulation, with its log written into ``folder`` (None: no log) and, live,
    served while it runs."""
    with contextlib.ExitStack() as stack:
        writer = channels = None
        if folder is not None:
            writer = stack.enter_context(open_run_log(
                folder / "log.mcap", config, plan, implementation,
                context=live.context if live else None))
            channels = writer.channels
        elif live is not None:
            from .logs import RunChannels

            channels = RunChannels(live.context, params=config.params, system=config.system,
                                   target=plan.qd)
            stack.callback(channels.close)
        drive = None if live is None else (lambda loop: live.drive(loop, channels))
        result = simulate(config, plan, implementation, fmu_path=fmu_path, drive=drive)
        if writer is not None and live is None:
            _log_run(writer.channels, result)
        return result


def _log_run(channels, result: CosimResult) -> None:
    """The steps in time order, each re-plan between the blocks of steps around it."""

    def steps(start: int, stop: int | None, final: bool) -> None:
        block = slice(start, stop)
        channels.log_steps(result.time[block], result.state[block],
                           {k: v[block] for k, v in result.control.items()},
                           {k: v[block] for k, v in result.reference.items()}, final=final)

    start = 0
    for event in result.replans or ():
        # The re-plan at t was made once the step at t was taken: the steps up to it first.
        stop = int(np.searchsorted(result.time, event["t"], side="right"))
        if stop > start:
            steps(start, stop, final=False)
        channels.log_replan(event)
        start = stop
    steps(start, None, final=True)


def run_experiment(config: ExperimentConfig, implementation: str | None = None,
                   plan: Plan | None = None, folder=None, *, write_files: bool = True,
                   continuous: bool | None = None, figure: bool = True, log: bool = True,
                   planner_callback: Callable[[int, float, int], None] | None = None,
                   fmu_path=None, live: LiveServer | None = None,
                   allow_unconverged: bool | None = None) -> RunOutcome:
    """Plan (unless a plan is given), co-simulate and write the run's folder.

    Parameters
    ----------
    config : ExperimentConfig
    implementation : str, optional
        Plant implementation; default the config's.
    plan : Plan, optional
        Replay this plan instead of planning (it must be for the config's task).
    folder : path-like, optional
        Output folder; default ``runs/<name>``. Assembled under a temporary name and
        swapped in when complete; an existing folder is replaced only if it holds
        nothing but :data:`RUN_FILES`.
    write_files : bool, default True
        False runs without writing anything.
    continuous : bool, optional
        Also run the continuous (no zero-order hold) reference and report the
        largest state difference; default: for the native plant only.
    figure : bool, default True
        Draw ``run.png``.
    log : bool, default True
        Write ``log.mcap`` (sweeps and benchmarks may do without).
    planner_callback : callable, optional
        Progress of the planner, ``callback(iteration, best, evaluations)``.
    fmu_path : path-like, optional
        Use this FMU for the fmu-cs / fmu-me plants (default: built on demand).
    live : LiveServer, optional
        Also serve the run's channels on this server while it runs, paced at its speed
        (:mod:`ptlum.experiments.logs.live`); the log is written all the same.
    allow_unconverged : bool, optional
        Plan (or replay a plan) that does not land; default the config's
        ``[planner] allow_unconverged``.

    Returns
    -------
    RunOutcome
    """
    implementation = check_plant_implementation(implementation or config.implementation)
    check_plant(config, implementation, fmu_path)
    if plan is None:
        plan = plan_experiment(config, allow_unconverged=allow_unconverged,
                               callback=planner_callback)
    else:
        check_plan_matches(config, plan, allow_unconverged)
    if not write_files:
        result = _simulate_and_log(config, plan, implementation, None, live, fmu_path)
        return RunOutcome(config, plan, result, _run_summary(config, plan, result, continuous))
    target = Path(folder) if folder is not None else default_run_folder(config)
    files = {}
    with assembled_folder(target, RUN_FILES, "run folder") as tmp:
        result = _simulate_and_log(config, plan, implementation, tmp if log else None, live,
                                   fmu_path)
        if log:
            files["log"] = "log.mcap"
        summary = _run_summary(config, plan, result, continuous)
        files["plan"] = save_plan(plan, tmp / "plan.json").name
        if figure:
            from .reports.run_figure import plot_run, torque_bound

            bound, label = torque_bound(config)
            files["figure"] = plot_run(
                tmp / "run.png", result.time, result.state, result.tau, result.reference,
                plan.qd, config.system, plan.tf, title=f"{config.name} ({result.plant})",
                tau_bound=bound, bound_label=label, control=result.control).name
        files["summary"] = write_text_atomic(
            tmp / "summary.json", json.dumps(summary, indent=2) + "\n").name
    return RunOutcome(config, plan, result, summary, target,
                      {role: target / name for role, name in files.items()})

