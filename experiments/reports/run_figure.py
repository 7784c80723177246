"""A run's figure, after the paper's Figures 4-9: angles, velocities, torque.

Three panels over time: joint angles with the target angles as horizontal
lines, joint velocities with the planned passive trajectory dashed, and the
active joint's torque. Drawn on a bare :class:`matplotlib.figure.Figure`
(the Agg canvas, no pyplot state), so it works without a display and does
not change the caller's matplotlib backend.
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

__all__ = ["plot_run", "plot_log"]

_JOINT_COLORS = ("#1f77b4", "#d62728")   # joint 1 blue, joint 2 red, in every panel
_TARGET_STYLE = {"color": "0.45", "linestyle": ":", "linewidth": 1.0}


def plot_run(path_png: str | os.PathLike, time, state, tau,
             reference: Mapping[str, Sequence[float]], target: Sequence[float],
             system: System | str, tf: float, *, title: str | None = None,
             tau_bound: float | None = None) -> Path:
    """Draw a run's angles, velocities and torque to a PNG, atomically.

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
        ``q_a_ref``, ``dq_a_ref`` (the active joint's reference, drawn dotted)
        and ``q_p``, ``dq_p`` (the planned passive trajectory, drawn dashed);
        any may be missing or NaN (not drawn). Other keys are ignored.
    target : (float, float)
        Target angles (q1d, q2d) in rad, drawn as horizontal lines.
    system : System or str
        Which joint is active; it names the curves and picks the torque.
    tf : float
        Planned motion time (s), marked by a vertical line.
    title : str, optional
        Figure title; default names the system.
    tau_bound : float, optional
        A claimed bound on |tau_a| (N m), drawn as two horizontal lines.

    Returns
    -------
    Path
        ``path_png``.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> from ptlum.plant import System
    >>> t = np.linspace(0, 5, 501); x = np.zeros((501, 4)); x[:, 0] = np.minimum(t, 3) / 3
    >>> out = plot_run(pathlib.Path(tempfile.mkdtemp()) / "run.png", t, x, np.zeros((501, 2)),
    ...                {"q_a_ref": x[:, 0]}, (1.0, 0.0), System.PENDUBOT, 3.0)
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

    def series(name: str) -> np.ndarray | None:
        values = reference.get(name)
        if values is None:
            return None
        values = np.asarray(values, dtype=float)
        return values if values.shape == time.shape and np.isfinite(values).any() else None

    figure = Figure(figsize=(8.0, 8.2), dpi=110, layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(3, 1, sharex=True)
    role = {a: "active", p: "passive"}

    # (a) angles, with the targets and the plan
    ax = axes[0]
    for j in (0, 1):
        ax.plot(time, state[:, j], color=_JOINT_COLORS[j], linewidth=1.6,
                label=f"$q_{j + 1}$ ({role[j]})")
        ax.axhline(target[j], **_TARGET_STYLE)
        ax.annotate(f"$q_{{{j + 1}d}}$ = {target[j]:.3f}", xy=(time[-1], target[j]),
                    xytext=(-4, 3), textcoords="offset points", ha="right", fontsize=8,
                    color="0.35")
    if (q_a_ref := series("q_a_ref")) is not None:
        ax.plot(time, q_a_ref, color=_JOINT_COLORS[a], linestyle=":", linewidth=1.4,
                label=f"$q_{a + 1}$ reference")
    if (q_p := series("q_p")) is not None:
        ax.plot(time, q_p, color=_JOINT_COLORS[p], linestyle="--", linewidth=1.2,
                label=f"$q_{p + 1}$ planned")
    ax.set_ylabel("angle (rad)")

    # (b) velocities, with the planned passive velocity dashed
    ax = axes[1]
    for j in (0, 1):
        ax.plot(time, state[:, 2 + j], color=_JOINT_COLORS[j], linewidth=1.6,
                label=rf"$\dot q_{j + 1}$ ({role[j]})")
    if (dq_a_ref := series("dq_a_ref")) is not None:
        ax.plot(time, dq_a_ref, color=_JOINT_COLORS[a], linestyle=":", linewidth=1.4,
                label=rf"$\dot q_{a + 1}$ reference")
    if (dq_p := series("dq_p")) is not None:
        ax.plot(time, dq_p, color=_JOINT_COLORS[p], linestyle="--", linewidth=1.2,
                label=rf"$\dot q_{p + 1}$ planned")
    ax.axhline(0.0, **_TARGET_STYLE)
    ax.set_ylabel("velocity (rad/s)")

    # (c) the active joint's torque
    ax = axes[2]
    ax.plot(time, tau[:, a], color=_JOINT_COLORS[a], linewidth=1.4,
            label=rf"$\tau_{a + 1}$ (peak |$\tau$| = {np.nanmax(np.abs(tau[:, a])):.3g} N m)")
    if tau_bound is not None:
        for sign in (1, -1):
            ax.axhline(sign * tau_bound, color="0.45", linestyle="--", linewidth=1.0,
                       label="claimed bound" if sign > 0 else None)
    ax.set_ylabel("torque (N m)")
    ax.set_xlabel("time (s)")

    for ax in axes:
        ax.axvline(tf, color="0.6", linewidth=0.9, linestyle="-.")
        ax.grid(True, linewidth=0.4, alpha=0.5)
        ax.legend(loc="best", fontsize=8, framealpha=0.85)
    axes[0].annotate(f"$t_f$ = {tf:g} s", xy=(tf, 1.0), xycoords=("data", "axes fraction"),
                     xytext=(3, -10), textcoords="offset points", fontsize=8, color="0.35")
    axes[0].set_xlim(time[0], time[-1])
    figure.suptitle(title or f"{system.value.capitalize()}: joint {a + 1} actuated, "
                    f"joint {p + 1} passive")
    with atomic_path(path_png) as tmp:
        # The temporary name ends in .part: say the format.
        figure.savefig(tmp, format="png")
    return Path(path_png)


def plot_log(path_png: str | os.PathLike, log, *, tau_bound: float | None = None) -> Path:
    """Draw the figure of the run recorded in a log.

    Parameters
    ----------
    path_png : path-like
    log : RunLog
        From :func:`ptlum.experiments.logs.read_run_log`; needs its ptlum topics
        and the ``target``, ``tf`` and ``system`` metadata.
    tau_bound : float, optional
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
    return plot_run(path_png, log.time, log.state, log.tau, log.reference, log.target,
                    log.system, log.tf, title=title, tau_bound=tau_bound)
