"""``ptlum run CONFIG``: plan (or load a plan), co-simulate, write the run's folder.

The folder (default ``runs/<name>/``) receives ``log.mcap``, ``plan.json``,
``run.png`` and, last, ``summary.json``; every file is written under a
temporary name and renamed, so an interrupted run never leaves a file that
looks complete.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ptlum.atomic import check_writable_folder, write_text_atomic
from ptlum.errors import UsageError
from ptlum.fmu import IMPLEMENTATIONS, make_plant
from ptlum.planner import Plan, load_plan, plan, plan_text, save_plan
from ptlum.plant import PlantParams, System
from ptlum.smc import Reference, controller_system

from .config import ExperimentConfig, load_config
from .cosim import CosimResult, continuous_response, cosimulate
from .summary import summarize

__all__ = ["RunOutcome", "reference_from_plan", "check_implementation", "check_plan_matches",
           "simulate",
           "run_experiment", "configure_parser", "main"]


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


def reference_from_plan(plan_: Plan) -> Reference:
    """The controller's reference for a plan, with the planned passive trajectory.

    Parameters
    ----------
    plan_ : Plan

    Returns
    -------
    Reference
    """
    system = System(plan_.system)

    def passive(t):
        motion = plan_.trajectory(t)
        return motion.q[:, system.passive], motion.dq[:, system.passive]

    return Reference(system, plan_.p, plan_.tf, plan_.q0, passive=passive)


def check_implementation(implementation: str) -> None:
    """Refuse an unknown plant implementation (UsageError naming it and the choices);
    checked before planning, so that a typo costs no work."""
    if implementation not in IMPLEMENTATIONS:
        raise UsageError(f"unknown plant implementation {implementation!r}; expected one of "
                         f"{', '.join(IMPLEMENTATIONS)}")


def check_plan_matches(config: ExperimentConfig, plan_: Plan) -> None:
    """Refuse a plan made for another task than the config's (UsageError naming the field)."""
    expected = {"system": config.system.value, "tf": config.tf,
                "q0": list(config.q0), "plant": config.params.as_dict()}
    for key, value in expected.items():
        if getattr(plan_, key) != value:
            raise UsageError(f"plan was made for {key} = {getattr(plan_, key)!r}, "
                             f"but the config has {key} = {value!r}")
    wanted = plan_.qd_requested if plan_.qd_requested is not None else plan_.qd
    if list(wanted) != list(config.qd):
        raise UsageError(f"plan was made for qd = {wanted!r}, but the config has "
                         f"qd = {list(config.qd)!r}")


def simulate(config: ExperimentConfig, plan_: Plan, implementation: str | None = None, *,
             plant_params: PlantParams | None = None, q0=None, disturbance=None,
             fmu_path=None, progress: Callable[[int, int], None] | None = None) -> CosimResult:
    """Co-simulate one run of a config with a plan.

    The controller and the plan use the config's (nominal) model; the plant may
    differ from it, which is how model error, initial error and disturbances are
    studied.

    Parameters
    ----------
    config : ExperimentConfig
    plan_ : Plan
    implementation : str, optional
        "native", "fmu-cs" or "fmu-me"; default the config's ``[plant] implementation``.
    plant_params : PlantParams, optional
        The true plant's parameters (default: the config's).
    q0 : array_like, shape (2,), optional
        The true initial angles (default: the config's).
    disturbance : ndarray, shape (T, 2), optional
        External torque on the plant at each communication point.
    fmu_path : path-like, optional
        The FMU to load (default: built on demand).
    progress : callable, optional

    Returns
    -------
    CosimResult

    Examples
    --------
    >>> from ptlum.experiments.config import load_config
    >>> from ptlum.planner import plan
    >>> from ptlum.experiments.paper import paper_config
    >>> config = load_config(paper_config("sim3_pa"))
    >>> run = simulate(config, plan(config))
    >>> bool(abs(run.state[-1, 1] - config.qd[1]) < 2e-3)
    True
    """
    implementation = implementation or config.implementation
    controller = controller_system(config.system, config.gains, config.params)
    reference = reference_from_plan(plan_)
    true_params = plant_params or config.params
    with make_plant(implementation, true_params, config.system, config.max_step,
                    fmu_path=fmu_path) as arm:
        return cosimulate(arm, controller, reference, config.q0 if q0 is None else q0,
                          step=config.simulation.step, duration=config.simulation.duration,
                          disturbance=disturbance, progress=progress)


def _git_revision() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=5, cwd=Path(__file__).resolve().parent)
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""


def _summary(config: ExperimentConfig, plan_: Plan, result: CosimResult,
             continuous: np.ndarray | None) -> dict:
    summary = {"name": config.name, "plant": result.plant}
    summary.update(summarize(result.time, result.state, result.tau, plan_.qd, plan_.tf,
                             config.system))
    summary["cosim_wall_s"] = result.wall_s
    summary["step"] = config.simulation.step
    summary["duration"] = config.simulation.duration
    summary["plan_fitness"] = plan_.fitness
    if continuous is not None:
        summary["continuous_reference_max_abs_diff"] = np.max(
            np.abs(continuous - result.state), axis=0).tolist()
    return summary


def _write_log(folder: Path, config: ExperimentConfig, plan_: Plan, result: CosimResult,
               plan_text: str) -> Path:
    from . import mcaplog

    metadata = {"case": config.name, "plant_implementation": result.plant,
                "config": config.source, "seed": str(plan_.seed),
                "git_revision": _git_revision()}
    return mcaplog.write_run_log(
        folder / "log.mcap", time=result.time, state=result.state, control=result.control,
        reference=result.reference, params=config.params, target=plan_.qd, tf=plan_.tf,
        system=config.system, planner_history=plan_.history or None, metadata=metadata,
        attachments={"config.toml": ("application/toml", config.source.encode()),
                     "plan.json": ("application/json", plan_text.encode())})


def run_experiment(config: ExperimentConfig, implementation: str | None = None,
                   plan_: Plan | None = None, folder=None, *, write_files: bool = True,
                   continuous: bool | None = None, figure: bool = True, log: bool = True,
                   planner_callback=None, fmu_path=None) -> RunOutcome:
    """Plan (unless a plan is given), co-simulate and write the run's folder.

    Parameters
    ----------
    config : ExperimentConfig
    implementation : str, optional
        Plant implementation; default the config's.
    plan_ : Plan, optional
        Replay this plan instead of planning (it must be for the config's task).
    folder : path-like, optional
        Output folder; default ``runs/<name>``.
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

    Returns
    -------
    RunOutcome
    """
    implementation = implementation or config.implementation
    check_implementation(implementation)
    if plan_ is None:
        plan_ = plan(config, callback=planner_callback)
    else:
        check_plan_matches(config, plan_)
    result = simulate(config, plan_, implementation, fmu_path=fmu_path)
    if continuous is None:
        continuous = implementation == "native"
    continuous_states = None
    if continuous:
        continuous_states = continuous_response(
            config.params, config.system,
            controller_system(config.system, config.gains, config.params),
            reference_from_plan(plan_), config.q0, result.time)
    summary = _summary(config, plan_, result, continuous_states)
    outcome = RunOutcome(config, plan_, result, summary)
    if write_files:
        folder = Path(folder) if folder is not None else Path("runs") / config.name
        outcome.folder = folder
        # The log first: an interruption while it is written leaves the folder empty.
        if log:
            outcome.files["log"] = _write_log(folder, config, plan_, result, plan_text(plan_))
        outcome.files["plan"] = save_plan(plan_, folder / "plan.json")
        if figure:
            from .figures import plot_run

            outcome.files["figure"] = plot_run(
                folder / "run.png", result.time, result.state, result.tau, result.reference,
                plan_.qd, config.system, plan_.tf, title=f"{config.name} ({result.plant})",
                tau_bound=config.planner.tau_max)
        outcome.files["summary"] = write_text_atomic(
            folder / "summary.json", json.dumps(summary, indent=2) + "\n")
    return outcome


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``ptlum run``."""
    parser.add_argument("config", help="experiment config (TOML)")
    parser.add_argument("--plant", choices=IMPLEMENTATIONS, default=None,
                        help="plant implementation (default: the config's [plant] "
                             "implementation)")
    parser.add_argument("--plan", default=None, help="replay this plan file instead of planning")
    parser.add_argument("--out", default=None, help="output folder (default runs/<name>)")
    parser.add_argument("--fmu", default=None,
                        help="use this FMU file (default: build ptlum's on demand)")
    parser.add_argument("--no-continuous", action="store_true",
                        help="skip the continuous reference run (native plant)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _format_summary(summary: dict) -> str:
    settled = summary["settling_time"]
    lines = [
        f"{summary['name']} ({summary['plant']}): terminal error {summary['terminal_error']:.3e}"
        f" at tf = {summary['at_tf']['t']:g} s, settled "
        + (f"at {settled:.3f} s" if settled is not None else "never"),
        f"  peak |tau| = [{summary['peak_abs_tau'][0]:.3f}, {summary['peak_abs_tau'][1]:.3f}]"
        f" N m, peak |dq| = [{summary['peak_abs_dq'][0]:.3f}, {summary['peak_abs_dq'][1]:.3f}]"
        f" rad/s, closed loop {summary['cosim_wall_s']:.3f} s",
    ]
    if "continuous_reference_max_abs_diff" in summary:
        worst = max(summary["continuous_reference_max_abs_diff"])
        lines.append(f"  largest state difference to the continuous reference: {worst:.3e}")
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    """Run ``ptlum run``; return the exit status."""
    config = load_config(args.config)
    plan_ = load_plan(args.plan) if args.plan else None
    if plan_ is not None:
        check_plan_matches(config, plan_)  # before anything is created
    folder = check_writable_folder(Path(args.out) if args.out else Path("runs") / config.name,
                                   "--out")
    bar = None
    if plan_ is None and not args.quiet and sys.stderr.isatty():
        from .planning import ProgressBar

        bar = ProgressBar(config.name)
    try:
        outcome = run_experiment(config, args.plant, plan_, folder,
                                 continuous=False if args.no_continuous else None,
                                 planner_callback=bar, fmu_path=args.fmu)
    finally:
        if bar is not None:
            bar.close()
    print(_format_summary(outcome.summary))
    print(f"  -> {outcome.folder}/")
    if not math.isfinite(outcome.summary["terminal_error"]):
        return 1
    return 0
