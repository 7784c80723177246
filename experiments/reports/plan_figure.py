"""Plans side by side: the active torque and velocity of several plans of one task.

For comparing objectives (``docs/optimal.md``): each plan's planned motion (the kernel's
reference grid) as one line in two panels over time, the active torque with the bound,
and the active joint's velocity. Plans of different motion times share the time axis,
so the least time shows as the shortest line. Drawn on a bare Figure (Agg canvas), as
:mod:`~ptlum.experiments.reports.run_figure`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ptlum.atomic import atomic_path
from ptlum.planner import Plan, kernel
from ptlum.planner.plans import objective_text

__all__ = ["plot_plans"]

_COLORS = ("0.35", "#1f77b4", "#2ca02c", "#d62728", "#9467bd", "#ff7f0e")
_BOUND_STYLE = {"color": "0.45", "linestyle": ":", "linewidth": 1.0}


def plot_plans(path_png: str | os.PathLike, plans: Sequence[Plan],
               labels: Sequence[str] | None = None, *, title: str | None = None,
               tau_bound: float | None = None) -> Path:
    """Draw the active torque and velocity of ``plans`` to a PNG, atomically.

    Parameters
    ----------
    path_png : path-like
    plans : sequence of Plan
        Plans of one system (their active joint is the one drawn).
    labels : sequence of str, optional
        One per plan; default each plan's objective and value.
    title : str, optional
    tau_bound : float, optional
        Drawn as dotted lines at +-tau_bound.

    Returns
    -------
    Path
        The PNG written.

    Examples
    --------
    >>> import tempfile
    >>> from ptlum.experiments.paper import paper_case
    >>> from ptlum.experiments.planning import plan_experiment
    >>> plan = plan_experiment(paper_case("sim3_pa").config)
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     plot_plans(f"{folder}/plans.png", [plan]).name
    'plans.png'
    """
    if not plans:
        raise ValueError("plot_plans needs at least one plan")
    systems = {plan.system for plan in plans}
    if len(systems) > 1:
        raise ValueError(f"plans of one system only, got {', '.join(sorted(systems))}")
    labels = list(labels) if labels is not None else [_label(plan) for plan in plans]
    if len(labels) != len(plans):
        raise ValueError(f"{len(labels)} labels for {len(plans)} plans")
    active = plans[0].task.system.active
    figure = Figure(figsize=(9.0, 5.6), layout="constrained")
    FigureCanvasAgg(figure)
    torque, velocity = figure.subplots(2, 1, sharex=True)
    for i, (plan, label) in enumerate(zip(plans, labels, strict=True)):
        motion = kernel.passive_trajectory(plan.task, plan.p,
                                           kernel.reference_times(plan.p, plan.tf))
        color = _COLORS[i % len(_COLORS)]
        torque.plot(motion.t, motion.tau_a, color=color, linewidth=1.5, label=label)
        velocity.plot(motion.t, motion.dq[:, active], color=color, linewidth=1.5)
    if tau_bound is not None:
        torque.axhline(tau_bound, label=f"+-tau_max = {tau_bound:g} N m", **_BOUND_STYLE)
        torque.axhline(-tau_bound, **_BOUND_STYLE)
    joint = active + 1
    torque.set_ylabel(f"tau{joint} (N m)")
    velocity.set_ylabel(f"dq{joint} (rad/s)")
    velocity.set_xlabel("t (s)")
    for axis in (torque, velocity):
        axis.grid(True, color="0.9")
        axis.axhline(0.0, color="0.7", linewidth=0.8)
    torque.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                  fontsize=8, framealpha=0.9)
    if title:
        figure.suptitle(title)
    path_png = Path(path_png)
    with atomic_path(path_png) as tmp:
        figure.savefig(tmp, dpi=110, format="png")
    return path_png


def _label(plan: Plan) -> str:
    family = f"K = {plan.orders}"
    if plan.objective == "land":
        return f"lands ({family}, peak {plan.peak_abs_tau_a:.3g} N m)"
    return f"{objective_text(plan)} ({family})"
