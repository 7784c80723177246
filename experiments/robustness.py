"""The robustness benchmark: six categories of plant imperfection, a score per category.

Modelled on the robustness leaderboard of DFKI's double_pendulum benchmark (Wiebe et al.,
IEEE Robotics & Automation Magazine 2024), adapted to rest-to-rest motion. Every run
simulates 8 s of one config (its controller: open loop or ``replan``), the model kept
nominal, the true plant changed in one way:

==================  =================================================  ====================
category            what varies                                        levels
==================  =================================================  ====================
model               m1, m2, L1, L2, J1, J2 alone (x0.75 .. x1.25);      21 per parameter
                    then b1, b2 (0 .. 0.05 N m s/rad), cf1, cf2
                    (0 .. 0.02 tau_b) alone
measurement_noise   Gaussian on q (sigma 0 .. 5 mrad) and dq            21 x 10 repeats
                    (0 .. 0.05 rad/s) together
torque_noise        Gaussian on the active torque, 0 .. 0.2 tau_b       21 x 10 repeats
torque_response     tau_k = tau_k-1 + k (tau_cmd - tau_k-1), k 0.1..2   21
delay               the measurement 0 .. 20 ms late                     21
perturbations       3 Gaussian torque pulses per joint                  50 profiles
==================  =================================================  ====================

A run succeeds when at 8 s each joint is within 1e-2 rad of the target (the Acrobot's q1:
of the true arm's reachable q1) and each velocity within 1e-2 rad/s. A level of a
repeated category passes when more than half its repeats succeed; a category's score is
the share of its levels (or profiles) that pass; the total score is the mean of the six.
``--quick`` runs 3 levels, 2 repeats and 3 profiles.
"""

from __future__ import annotations

import csv
import io
import json
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ptlum.atomic import assembled_folder, write_text_atomic
from ptlum.planner import acrobot_passive_at_rest, plan_from_dict, plan_text
from ptlum.plant import PARAMETER_NAMES
from ptlum.plant.imperfect import Imperfections, random_pulses

from .config import ExperimentConfig, load_config
from .config.experiment import SimulationSpec
from .planning import plan_experiment

__all__ = ["CATEGORIES", "RobustnessRun", "robustness_runs", "run_robustness", "default_folder",
           "ROBUSTNESS_FILES", "DURATION", "SUCCESS"]

CATEGORIES = ("model", "measurement_noise", "torque_noise", "torque_response", "delay",
              "perturbations")
#: Simulated time of every run (s): time for a controller to recover.
DURATION = 8.0
#: Success: each joint within this of the target (rad), each velocity within it (rad/s).
SUCCESS = 1e-2
#: What a robustness folder holds.
ROBUSTNESS_FILES = frozenset({"robustness.json", "runs.csv", "robustness.md",
                              "robustness.png"})
_LEVELS, _REPEATS, _PROFILES = 21, 10, 50
_QUICK = (3, 2, 3)


@dataclass(frozen=True)
class RobustnessRun:
    """One run: its category, what it varies (a parameter, or ""), the level, the repeat."""

    category: str
    parameter: str
    level: float
    repeat: int = 0


def robustness_runs(tau_bound: float, quick: bool = False) -> list[RobustnessRun]:
    """Every run of the benchmark on its grid (``quick``: the coarse one).

    Examples
    --------
    >>> runs = robustness_runs(3.0, quick=True)
    >>> len(runs), sorted({r.category for r in runs}) == sorted(CATEGORIES)
    (51, True)
    """
    levels, repeats, profiles = _QUICK if quick else (_LEVELS, _REPEATS, _PROFILES)
    unit = np.linspace(0.0, 1.0, levels)
    runs = [RobustnessRun("model", name, float(f))
            for name in PARAMETER_NAMES for f in np.linspace(0.75, 1.25, levels)]
    runs += [RobustnessRun("model", name, float(0.05 * x)) for name in ("b1", "b2")
             for x in unit]
    runs += [RobustnessRun("model", name, float(0.02 * tau_bound * x))
             for name in ("cf1", "cf2") for x in unit]
    runs += [RobustnessRun("measurement_noise", "", float(x), r) for x in unit
             for r in range(repeats)]
    runs += [RobustnessRun("torque_noise", "", float(0.2 * tau_bound * x), r) for x in unit
             for r in range(repeats)]
    runs += [RobustnessRun("torque_response", "", float(k))
             for k in np.linspace(0.1, 2.0, levels)]
    runs += [RobustnessRun("delay", "", float(round(0.02 * x, 3))) for x in unit]
    runs += [RobustnessRun("perturbations", "", float(p), p) for p in range(profiles)]
    return runs


def _true_setup(config: ExperimentConfig, run: RobustnessRun, tau_bound: float):
    """The true plant's parameters, friction and imperfections for one run."""
    params, friction, imperfections = config.params, config.friction, None
    if run.category == "model":
        if run.parameter in PARAMETER_NAMES:
            params = replace(params, **{run.parameter: getattr(params, run.parameter)
                                        * run.level})
        else:
            friction = replace(friction, **{run.parameter: run.level})
    elif run.category == "measurement_noise":
        imperfections = Imperfections(q_noise=5e-3 * run.level, dq_noise=0.05 * run.level,
                                      seed=run.repeat)
    elif run.category == "torque_noise":
        imperfections = Imperfections(torque_noise=run.level, seed=run.repeat)
    elif run.category == "torque_response":
        imperfections = Imperfections(torque_response=run.level)
    elif run.category == "delay":
        imperfections = Imperfections(delay=run.level)
    else:
        imperfections = Imperfections(pulses=random_pulses(run.repeat, tau_bound, 7.0))
    return params, friction, imperfections


def _simulate_one(config_path: str, plan_json: str, implementation: str, tau_bound: float,
                  run: RobustnessRun) -> dict:
    """One run on a worker: the row of the runs table."""
    from .run import simulate

    config = load_config(config_path)
    plan = plan_from_dict(json.loads(plan_json))
    params, friction, imperfections = _true_setup(config, run, tau_bound)
    config = replace(config, simulation=SimulationSpec(DURATION, config.simulation.step),
                     friction=friction, imperfections=imperfections)
    target = list(plan.qd)
    if config.system.value == "acrobot":   # q1 stops on the true arm's reachable curve
        target[0] = acrobot_passive_at_rest(params, config.q0, plan.qd[1])
    row = {"category": run.category, "parameter": run.parameter, "level": run.level,
           "repeat": run.repeat}
    try:
        result = simulate(config, plan, implementation, plant_params=params)
    except Exception as exc:   # a run that diverges is a failed run, not a failed benchmark
        return {**row, "success": False, "angle_error": float("nan"),
                "speed": float("nan"), "peak_tau_a": float("nan"), "hold_scale": float("nan"),
                "stops": float("nan"), "error": str(exc)[:200]}
    final = result.state[-1]
    angle = float(max(abs(final[0] - target[0]), abs(final[1] - target[1])))
    speed = float(np.abs(final[2:]).max())
    return {**row, "success": bool(angle <= SUCCESS and speed <= SUCCESS),
            "angle_error": angle, "speed": speed,
            "peak_tau_a": float(np.abs(result.tau[:, config.system.active]).max()),
            # The share of the hold's slope the supervisor ended on (NaN open loop).
            "hold_scale": (result.estimate or {}).get("hold_scale", float("nan")),
            # How often the supervisor stopped a lost motion (ReplanSettings.stop_when_lost).
            "stops": sum(1 for event in result.replans or () if event.get("stopped")),
            "error": ""}


def _scores(rows: list[dict]) -> dict[str, float]:
    """Each category's share of passing levels (repeats: more than half succeed)."""
    scores = {}
    for category in CATEGORIES:
        levels: dict[tuple, list[bool]] = {}
        for row in rows:
            if row["category"] == category:
                key = (row["parameter"], row["level"]) if category != "perturbations" else \
                    (row["repeat"],)
                levels.setdefault(key, []).append(row["success"])
        passed = [sum(v) > len(v) / 2 for v in levels.values()]
        scores[category] = sum(passed) / len(passed) if passed else float("nan")
    return scores


_AXES = {"model": "level: x0.75 (friction 0) .. x1.25 (friction max)",
         "measurement_noise": "fraction of (5 mrad, 0.05 rad/s)",
         "torque_noise": "sigma (N m)", "torque_response": "k", "delay": "delay (s)",
         "perturbations": "pulse profile"}


def _figure(path: Path, rows: list[dict], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5), constrained_layout=True)
    for ax, category in zip(axes.ravel(), CATEGORIES, strict=True):
        chosen = [r for r in rows if r["category"] == category]
        groups: dict[str, dict[float, list[bool]]] = {}
        for r in chosen:
            x = r["repeat"] if category == "perturbations" else r["level"]
            groups.setdefault(r["parameter"] or category, {}).setdefault(x, []).append(
                r["success"])
        for label, by_level in groups.items():
            xs = sorted(by_level)
            # The model's parameters share one axis: each from its first level to its last.
            position = np.linspace(0.0, 1.0, len(xs)) if category == "model" else xs
            ax.plot(position, [np.mean(by_level[x]) for x in xs], "o-", ms=3, label=label)
        ax.set_title(category)
        ax.set_xlabel(_AXES[category])
        ax.set_ylim(-0.05, 1.05)
        ax.set_ylabel("success")
        if len(groups) > 1:
            ax.legend(fontsize=6, ncol=2)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def default_folder(config: ExperimentConfig) -> Path:
    """Where a config's benchmark goes without ``--out``: ``runs/<name>-robustness``."""
    return Path("runs") / f"{config.name}-robustness"


def run_robustness(config_path: str | Path, folder: str | Path | None = None, *,
                   quick: bool = False, workers: int | None = None,
                   scheduler: str | None = None, implementation: str | None = None,
                   progress: Callable[[int, int], None] | None = None) -> dict:
    """Run the benchmark on Dask and write its folder.

    Parameters
    ----------
    config_path : path-like
        An experiment config: its plan, controller (``passive``), tau_max.
    folder : path-like, optional
        Output folder (default ``runs/<name>-robustness``), written whole or not at all:
        ``robustness.json``, ``runs.csv``, ``robustness.md``, ``robustness.png``.
    quick : bool, default False
        The coarse grid (51 runs), for tests.
    workers, scheduler
        As :func:`ptlum.experiments.sweeps.runner.sweep_client`.
    implementation : str, optional
        The plant (default the config's).
    progress : callable, optional
        ``progress(done, total)`` as runs finish.

    Returns
    -------
    dict
        The content of ``robustness.json``.
    """
    from .sweeps.runner import sweep_client

    config_path = str(Path(config_path).resolve())
    config = load_config(config_path)
    tau_bound = config.planner.tau_max
    if tau_bound is None:
        from ptlum.errors import UsageError

        raise UsageError("the robustness benchmark scales torques by the case's bound: set "
                         "planner.tau_max in the config")
    implementation = implementation or config.implementation
    target = Path(folder) if folder is not None else default_folder(config)
    started = time.perf_counter()
    plan = plan_experiment(config)
    runs = robustness_runs(tau_bound, quick)
    rows: list[dict] = []
    with sweep_client(workers=workers, scheduler=scheduler) as client:
        setup_s = time.perf_counter() - started
        text = plan_text(plan)
        futures = [client.submit(_simulate_one, config_path, text, implementation, tau_bound,
                                 run, pure=False) for run in runs]
        from distributed import as_completed

        for done, future in enumerate(as_completed(futures), 1):
            rows.append(future.result())
            if progress is not None:
                progress(done, len(runs))
    order = {run: i for i, run in enumerate(runs)}
    rows.sort(key=lambda r: order[RobustnessRun(r["category"], r["parameter"], r["level"],
                                                r["repeat"])])
    scores = _scores(rows)
    wall = time.perf_counter() - started
    summary = {"case": config.name, "passive": "open-loop" if config.replan is None
               else "replan", "plant": implementation, "quick": quick,
               "score": statistics.mean(scores.values()), "categories": scores,
               "runs": len(rows), "wall_s": wall, "setup_s": setup_s,
               "per_run_s": (wall - setup_s) / max(len(rows), 1)}
    with assembled_folder(target, ROBUSTNESS_FILES, "--out") as tmp:
        write_text_atomic(tmp / "robustness.json", json.dumps(summary, indent=2) + "\n")
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
        write_text_atomic(tmp / "runs.csv", buffer.getvalue())
        write_text_atomic(tmp / "robustness.md", format_scores(summary) + "\n")
        _figure(tmp / "robustness.png", rows,
                f"{config.name} ({summary['passive']}): score {summary['score']:.2f}")
    return summary


def format_scores(summary: dict) -> str:
    """The scores as a Markdown table."""
    lines = [f"| {summary['case']} ({summary['passive']}) | score |", "|---|---|"]
    lines += [f"| {name} | {value:.2f} |" for name, value in summary["categories"].items()]
    lines.append(f"| **total** | **{summary['score']:.2f}** |")
    return "\n".join(lines)

