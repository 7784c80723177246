"""A run's figure, after the paper's Figures 4-9: angles, velocities, torque, tracking error.

Four panels over time: joint angles with the target angles as horizontal
lines, joint velocities, the active joint's torque with its bound, and the
active joint's tracking error |e| with the sliding variable |S| on a log
scale. The active reference and the planned passive trajectory are drawn as
wide translucent bands *under* the measured lines, so that both stay visible
where they coincide. Legends sit to the right of the panels, off the data.
Drawn on a bare :class:`matplotlib.figure.Figure` (the Agg canvas, no pyplot
state), so it works without a display and does not change the caller's
matplotlib backend.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ptlum.atomic import atomic_path
from ptlum.plant import System

__all__ = ["plot_run", "plot_log", "torque_bound", "LOG_FLOOR"]

_JOINT_COLORS = ("#1f77b4", "#d62728")   # joint 1 blue, joint 2 red, in every panel
_S_COLOR = "#6a3d9a"
_TARGET_STYLE = {"color": "0.45", "linestyle": ":", "linewidth": 1.0}
# Measured curves on top; the reference and the plan as light bands beneath them.
_MEASURED_STYLE = {"linewidth": 1.5, "zorder": 3.0}
_REFERENCE_STYLE = {"linestyle": "-", "linewidth": 5.0, "alpha": 0.3, "zorder": 2.0,
                    "solid_capstyle": "butt"}
_PLANNED_STYLE = {"linestyle": "--", "linewidth": 4.0, "alpha": 0.35, "zorder": 2.0,
                  "dash_capstyle": "butt"}
_LEGEND = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0,
           "fontsize": 8, "framealpha": 0.9}
#: On the log panel, values below this fraction of the panel's peak (zeros included)
#: are drawn at that floor.
LOG_FLOOR = 1e-12
# Room kept above the upper target line and below the lower one for their labels,
# as a fraction of the angle panel's height.
_LABEL_ROOM = 0.13


def plot_run(path_png: str | os.PathLike, time, state, tau,
             reference: Mapping[str, Sequence[float]], target: Sequence[float],
             system: System | str, tf: float, *, title: str | None = None,
             tau_bound: float | None = None, bound_label: str = "tau_max",
             control: Mapping[str, Sequence[float]] | None = None) -> Path:
    """Draw a run's angles, velocities, torque and tracking error to a PNG, atomically.

    Parameters
    ----------
    path_png : path-like
        Destination, e.g. ``<run folder>/run.png``.
    time : array_like, shape (T,)
        Simulation time (s).
    state : array_like, shape (T, 4)
        [q1, q2, dq1, dq2].
    tau : array_like, shape (T, 2)
        [tau1, tau2] (N m); the passive joint's entry is not drawn.
    reference : mapping
        ``q_a_ref``, ``dq_a_ref`` (the active joint's reference) and ``q_p``,
        ``dq_p`` (the planned passive trajectory, dashed), each drawn as a wide
        light band under the measured curve; any may be missing or NaN (not
        drawn). Other keys are ignored.
    target : (float, float)
        Target angles (q1d, q2d) in rad, drawn as labelled horizontal lines; the
        angle axis is widened so that the labels stay inside it.
    system : System or str
        Which joint is active; it names the curves and picks the torque.
    tf : float
        Planned motion time (s), marked by a vertical line.
    title : str, optional
        Figure title; default names the system.
    tau_bound : float, optional
        A bound on |tau_a| (N m), drawn as two horizontal lines.
    bound_label : str, optional
        The bound's legend label: say whose bound it is, e.g. ``"paper's bound"``
        or ``"tau_max (config)"``.
    control : mapping, optional
        The controller's signals, of which ``e`` (q_a - q_a_ref, rad) and ``S``
        (the sliding variable, rad/s) are drawn in the last panel. Without
        ``e``, |e| is computed from ``state`` and ``reference["q_a_ref"]``;
        without ``S``, |S| is left out. On that log-scaled panel NaN are left
        out (gaps) and values below ``LOG_FLOOR`` times the panel's peak, zeros
        included, are drawn at that floor.

    Returns
    -------
    Path
        ``path_png``.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> from ptlum.plant import System
    >>> t = np.linspace(0, 5, 501); x = np.zeros((501, 4)); x[:, 0] = np.minimum(t, 3) / 3
    >>> ref = {"q_a_ref": x[:, 0] + 1e-3 * np.exp(-t)}
    >>> out = plot_run(pathlib.Path(tempfile.mkdtemp()) / "run.png", t, x, np.zeros((501, 2)),
    ...                ref, (1.0, 0.0), System.PENDUBOT, 3.0, tau_bound=2.0,
    ...                bound_label="tau_max (config)")
    >>> out.read_bytes()[:4]
    b'\\x89PNG'
    """
    system = System.parse(system) if isinstance(system, str) else system
    time = np.asarray(time, dtype=float)
    state = np.asarray(state, dtype=float)
    tau = np.asarray(tau, dtype=float)
    if state.shape != (time.size, 4) or tau.shape != (time.size, 2):
        raise ValueError(f"state must be (T, 4) and tau (T, 2) for T = {time.size}; got "
                         f"{state.shape} and {tau.shape}")
    a, p = system.active, system.passive

    def series(source: Mapping | None, name: str) -> np.ndarray | None:
        values = None if source is None else source.get(name)
        if values is None:
            return None
        values = np.asarray(values, dtype=float)
        return values if values.shape == time.shape and np.isfinite(values).any() else None

    figure = Figure(figsize=(10.0, 10.5), dpi=110, layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(4, 1, sharex=True, height_ratios=(1.15, 1.0, 1.0, 0.9))
    role = {a: "active", p: "passive"}

    # (a) angles, with the targets and the plan
    ax = axes[0]
    for j in (0, 1):
        ax.plot(time, state[:, j], color=_JOINT_COLORS[j], label=f"$q_{j + 1}$ ({role[j]})",
                **_MEASURED_STYLE)
        ax.axhline(target[j], **_TARGET_STYLE)
    if (q_a_ref := series(reference, "q_a_ref")) is not None:
        ax.plot(time, q_a_ref, color=_JOINT_COLORS[a], label=f"$q_{a + 1}$ reference",
                **_REFERENCE_STYLE)
    if (q_p := series(reference, "q_p")) is not None:
        ax.plot(time, q_p, color=_JOINT_COLORS[p], label=f"$q_{p + 1}$ planned",
                **_PLANNED_STYLE)
    ax.set_ylabel("angle (rad)")
    _label_targets(ax, target, time[-1])

    # (b) velocities, with the reference and the planned passive velocity
    ax = axes[1]
    for j in (0, 1):
        ax.plot(time, state[:, 2 + j], color=_JOINT_COLORS[j],
                label=rf"$\dot q_{j + 1}$ ({role[j]})", **_MEASURED_STYLE)
    if (dq_a_ref := series(reference, "dq_a_ref")) is not None:
        ax.plot(time, dq_a_ref, color=_JOINT_COLORS[a], label=rf"$\dot q_{a + 1}$ reference",
                **_REFERENCE_STYLE)
    if (dq_p := series(reference, "dq_p")) is not None:
        ax.plot(time, dq_p, color=_JOINT_COLORS[p], label=rf"$\dot q_{p + 1}$ planned",
                **_PLANNED_STYLE)
    ax.axhline(0.0, **_TARGET_STYLE)
    ax.set_ylabel("velocity (rad/s)")

    # (c) the active joint's torque and its bound
    ax = axes[2]
    peak = np.nanmax(np.abs(tau[:, a])) if np.isfinite(tau[:, a]).any() else np.nan
    ax.plot(time, tau[:, a], color=_JOINT_COLORS[a],
            label=f"$\\tau_{a + 1}$\n(peak |$\\tau_{a + 1}$| = {peak:.3g} N m)",
            **_MEASURED_STYLE)
    if tau_bound is not None:
        # One artist for both lines: one legend entry, one label.
        ax.hlines([tau_bound, -tau_bound], time[0], time[-1], colors="0.4",
                  linestyles="--", linewidth=1.0, label=bound_label, zorder=2.0)
    ax.set_ylabel("torque (N m)")

    # (d) tracking error and sliding variable, log scale
    ax = axes[3]
    e = series(control, "e")
    if e is None and q_a_ref is not None:
        e = state[:, a] - q_a_ref
    s = series(control, "S")
    curves = [(e, _JOINT_COLORS[a], rf"$|e|$ = |$q_{a + 1} - q_{{{a + 1}}}^{{ref}}$| (rad)"),
              (s, _S_COLOR, r"$|S|$ (rad/s)")]
    curves = [(np.abs(v), c, label) for v, c, label in curves if v is not None]
    ax.set_yscale("log")
    if curves:
        top = max(np.nanmax(v) for v, _, _ in curves)
        floor = LOG_FLOOR * top if top > 0 else LOG_FLOOR
        for values, color, label in curves:
            ax.plot(time, np.maximum(values, floor), color=color, label=label,
                    **_MEASURED_STYLE)
    else:
        ax.text(0.5, 0.5, "no reference or controller signals: tracking error not drawn",
                transform=ax.transAxes, ha="center", va="center", fontsize=8, color="0.35")
        ax.set_ylim(LOG_FLOOR, 1.0)
    ax.set_ylabel("tracking error")
    ax.set_xlabel("time (s)")

    for k, ax in enumerate(axes):
        ax.axvline(tf, color="0.6", linewidth=0.9, linestyle="-.", zorder=1.5,
                   label=f"$t_f$ = {tf:g} s" if k == 0 else None)
        ax.grid(True, linewidth=0.4, alpha=0.5)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(**_LEGEND)
    axes[0].set_xlim(time[0], time[-1])
    figure.suptitle(title or f"{system.value.capitalize()}: joint {a + 1} actuated, "
                    f"joint {p + 1} passive")
    with atomic_path(path_png) as tmp:
        # The temporary name ends in .part: say the format.
        figure.savefig(tmp, format="png")
    return Path(path_png)


def _label_targets(ax, target: Sequence[float], t_end: float) -> None:
    """Label the target lines at the right end: the upper one above its line, the
    lower one below, the y range widened so that both labels stay inside the axes."""
    order = sorted((0, 1), key=lambda j: target[j])
    low, high = target[order[0]], target[order[1]]
    lo, hi = ax.get_ylim()
    for _ in range(4):   # the room is a fraction of the widened range: iterate
        room = _LABEL_ROOM * (hi - lo)
        lo, hi = min(lo, low - room), max(hi, high + room)
    ax.set_ylim(lo, hi)
    for j, above in ((order[1], True), (order[0], False)):
        ax.annotate(f"$q_{{{j + 1}d}}$ = {target[j]:.3f}", xy=(t_end, target[j]),
                    xytext=(-4, 3 if above else -3), textcoords="offset points", ha="right",
                    va="bottom" if above else "top", fontsize=8, color="0.35",
                    annotation_clip=False)


def torque_bound(config) -> tuple[float | None, str]:
    """The bound a run's figure draws, and its label: the paper's claimed bound for one
    of its cases, else the config's own ``[planner] tau_max`` (or none).

    Parameters
    ----------
    config : ExperimentConfig

    Returns
    -------
    bound : float or None
    label : str
    """
    if config.paper is not None:
        return config.paper.tau_bound, "paper's bound"
    return config.planner.tau_max, "tau_max (config)"


def plot_log(path_png: str | os.PathLike, log, *, tau_bound: float | None = None,
             bound_label: str = "tau_max") -> Path:
    """Draw the figure of the run recorded in a log.

    Parameters
    ----------
    path_png : path-like
    log : RunLog
        From :func:`ptlum.experiments.logs.read_run_log`; needs its ptlum topics
        and the ``target``, ``tf`` and ``system`` metadata. Its control topic
        gives the tracking error and sliding variable of the last panel.
    tau_bound : float, optional
        As for :func:`plot_run`; default the bound of the config the log carries
        (:func:`torque_bound`), as ``run.png`` drew it.
    bound_label : str, optional
        As for :func:`plot_run`.

    Returns
    -------
    Path
        ``path_png``.
    """
    info = log.info
    title = None
    if "case" in info:
        title = (f"{info['case']} ({log.system.value}, "
                 f"{info.get('plant_implementation', 'plant')})")
    if tau_bound is None and info.get("config"):
        from ptlum.errors import UsageError

        from ..config import config_from_text

        try:
            tau_bound, bound_label = torque_bound(config_from_text(info["config"]))
        except UsageError:      # a config this ptlum cannot read: no bound drawn
            pass
    return plot_run(path_png, log.time, log.state, log.tau, log.reference, log.target,
                    log.system, log.tf, title=title, tau_bound=tau_bound,
                    bound_label=bound_label, control=log.control)
