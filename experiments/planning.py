"""Planning an experiment config: the config's task, limits and settings to
:func:`ptlum.planner.plan_task`."""

from __future__ import annotations

from collections.abc import Callable

from ptlum.planner import Plan, plan_task

from .config import ExperimentConfig

__all__ = ["plan_experiment"]


def plan_experiment(config: ExperimentConfig, seed: int | None = None,
                    method: str | None = None, *, allow_unconverged: bool | None = None,
                    callback: Callable[[int, float, int], None] | None = None) -> Plan:
    """Plan the task of a config.

    Parameters
    ----------
    config : ExperimentConfig
    seed, method : optional
        Override the config's ``[planner] seed`` and ``method``; a different method
        keeps only the settings it accepts.
    allow_unconverged : bool, optional
        Override ``[planner] allow_unconverged``.
    callback : callable, optional
        ``callback(iteration, best, evaluations)``.

    Returns
    -------
    Plan

    Examples
    --------
    >>> from ptlum.experiments.paper import paper_case
    >>> plan = plan_experiment(paper_case("sim3_pa").config)
    >>> plan.converged, plan.qd_requested           # snapped onto the reachable curve
    (True, [0.8, -0.52])
    """
    from ptlum.planner.optimize import check_settings

    spec = config.planner
    chosen = spec.method if method is None else method
    settings = dict(spec.settings)
    if chosen != spec.method:
        # Keep what the other method accepts (e.g. the shared tolerance).
        allowed = check_settings(chosen, {}, spec.objective)
        settings = {k: v for k, v in settings.items() if k in allowed}
    return plan_task(
        config.task, chosen, spec.seed if seed is None else seed, settings, spec.tau_max,
        spec.dq_max, objective=spec.objective, family=spec.family,
        snap_to_reachable=config.snap_to_reachable,
        snap_tolerance=config.snap_tolerance,
        allow_unconverged=spec.allow_unconverged if allow_unconverged is None
        else allow_unconverged, callback=callback)
