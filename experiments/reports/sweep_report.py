"""A sweep's report: the printed summary and two figures.

* ``terminal_error.png``: terminal error (log scale) against each drawn column, the
  success threshold as a line, samples that did not complete as crosses on the top
  edge; a sweep that draws nothing (disturbance only) gets a histogram instead.
* ``success_rate.png``: success rate against the size of the perturbation, per drawn
  column (|relative error| in % or |absolute error| in its unit, 5 bins from 0 to the
  spread) and, with several columns, against the largest perturbation as a fraction
  of its spread; the rate is in percent.

Each figure has one legend, to the right of its panels, so it hides no point; x
ticks are few and short enough not to run into each other. Figures are drawn on bare
Agg figures (no pyplot state) and written atomically.
"""

from __future__ import annotations

import math
import os
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator, ScalarFormatter

from ptlum.atomic import atomic_path

from ..sweeps.config import SweepConfig

__all__ = ["sweep_statistics", "format_summary", "plot_terminal_error", "plot_success_rate",
           "write_report", "QUANTILES"]

#: Quantiles of the terminal error in the summary.
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)
_BINS = 5


def sweep_statistics(rows: Sequence[dict]) -> dict:
    """Counts, success rate and terminal-error quantiles of a table's rows.

    Parameters
    ----------
    rows : sequence of dict
        Rows as :func:`ptlum.experiments.sweeps.table.read_results` returns them.

    Returns
    -------
    dict
        ``samples``, ``completed``, ``failed``, ``successes``, ``success_rate``
        (successes over all samples, failed ones included; NaN without rows),
        ``quantiles`` ({q: terminal error} over completed samples), ``max``, and
        ``failures`` (Counter of failure reasons).

    Examples
    --------
    >>> rows = [{"completed": True, "success": True, "terminal_error": 1e-3, "failure": ""},
    ...         {"completed": False, "success": False, "terminal_error": None,
    ...          "failure": "SimulationError: diverged"}]
    >>> stats = sweep_statistics(rows)
    >>> stats["success_rate"], stats["failed"]
    (0.5, 1)
    """
    errors = np.array([row["terminal_error"] for row in rows if row["completed"]], dtype=float)
    successes = sum(bool(row["success"]) for row in rows)
    return {
        "samples": len(rows),
        "completed": int(errors.size),
        "failed": len(rows) - int(errors.size),
        "successes": successes,
        "success_rate": successes / len(rows) if rows else math.nan,
        "quantiles": ({q: float(np.quantile(errors, q)) for q in QUANTILES}
                      if errors.size else {}),
        "max": float(errors.max()) if errors.size else math.nan,
        "failures": Counter(row["failure"] for row in rows if not row["completed"]),
    }


def format_summary(sweep: SweepConfig, rows: Sequence[dict], *, ran: int | None = None,
                   wall_s: float | None = None) -> str:
    """The summary ``ptlum sweep`` prints.

    Parameters
    ----------
    sweep : SweepConfig
    rows : sequence of dict
        The whole table.
    ran : int, optional
        How many samples this invocation ran.
    wall_s : float, optional

    Returns
    -------
    str

    Examples
    --------
    >>> from ptlum.experiments.sweeps.config import example_sweep, load_sweep
    >>> sweep = load_sweep(example_sweep("sim1_pp_mass"))
    >>> print(format_summary(sweep, []).splitlines()[0])
    sim1_pp_mass (fmu-cs): 0 samples, 0 completed, 0 failed; success n/a at terminal error <= 0.01
    """
    stats = sweep_statistics(rows)
    rate = (f"{100 * stats['success_rate']:.1f} % ({stats['successes']}/{stats['samples']})"
            if stats["samples"] else "n/a")
    lines = [f"{sweep.name} ({sweep.implementation}): {stats['samples']} samples, "
             f"{stats['completed']} completed, {stats['failed']} failed; success {rate} at "
             f"terminal error <= {sweep.success_threshold:g}"]
    if stats["quantiles"]:
        quantiles = ", ".join(f"{'median' if q == 0.5 else f'{100 * q:g} %'} {v:.3e}"
                              for q, v in stats["quantiles"].items())
        lines.append(f"  terminal error (completed): {quantiles}, max {stats['max']:.3e}")
    for reason, count in stats["failures"].most_common(3):
        lines.append(f"  failed {count} x: {reason}")
    if ran is not None:
        timing = f" in {wall_s:.1f} s" if wall_s is not None else ""
        lines.append(f"  ran {ran} of {stats['samples']} samples{timing}")
    return "\n".join(lines)


def _save(figure: Figure, path: str | os.PathLike) -> Path:
    FigureCanvasAgg(figure)
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format="png")
    return Path(path)


def _grid(count: int) -> tuple[int, int]:
    columns = min(3, count)
    return math.ceil(count / columns), columns


def _figure(nrows: int, ncols: int, panel_height: float) -> Figure:
    # Room on the right for the figure's legend, and a width that fits the title.
    return Figure(figsize=(max(4.2 * ncols + 1.8, 7.5), panel_height * nrows), dpi=110,
                  layout="constrained")


def _legend(figure: Figure, handles: Sequence, **kwargs) -> None:
    """One legend for the whole figure, right of every panel (clear of the title)."""
    figure.legend(handles=list(handles), loc="outside right center", fontsize="small",
                  **kwargs)


def _readable_x(axes) -> None:
    """At most 5 x ticks with short labels: no overlap on a 4-inch panel."""
    axes.xaxis.set_major_locator(MaxNLocator(nbins=4, steps=[1, 2, 2.5, 5, 10],
                                             min_n_ticks=3))
    formatter = ScalarFormatter(useOffset=False)
    formatter.set_powerlimits((-3, 4))
    axes.xaxis.set_major_formatter(formatter)


def _column_label(sweep: SweepConfig, column: str) -> str:
    entry = next(e for e in sweep.vary if column in e.columns)
    return f"{column} ({entry.unit})"


def plot_terminal_error(path: str | os.PathLike, sweep: SweepConfig,
                        rows: Sequence[dict]) -> Path:
    """Terminal error against each drawn column (or its histogram), to a PNG.

    The error axis is logarithmic; errors of exactly 0 are drawn at 1e-12. Samples
    that did not complete are crosses on the top edge. The legend is the figure's,
    to the right of the panels, so it hides no point.

    Parameters
    ----------
    path : path-like
    sweep : SweepConfig
    rows : sequence of dict

    Returns
    -------
    Path

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from ptlum.experiments.sweeps.config import example_sweep, load_sweep
    >>> sweep = load_sweep(example_sweep("sim1_pp_mass"))
    >>> rows = [{"sample": 0, "plant.m1": 0.21, "plant.m2": 0.48, "completed": True,
    ...          "success": True, "terminal_error": 2e-3, "failure": ""}]
    >>> plot_terminal_error(pathlib.Path(tempfile.mkdtemp()) / "t.png", sweep, rows).suffix
    '.png'
    """
    columns = sweep.columns
    completed = [row for row in rows if row["completed"]]
    failed = [row for row in rows if not row["completed"]]
    errors = np.array([row["terminal_error"] for row in completed], dtype=float)
    # Error 0 cannot sit on a log axis; floor it far below anything that matters.
    errors = np.maximum(errors, 1e-12)
    threshold = sweep.success_threshold
    top = max(float(errors.max()) * 3 if errors.size else 1.0, threshold * 10)
    title = f"{sweep.name}: terminal error, {len(rows)} samples ({sweep.implementation})"
    threshold_style = {"color": "0.3", "linestyle": "--", "linewidth": 0.9}
    if not columns:
        figure = _figure(1, 1, 3.8)
        figure.suptitle(title)
        axes = figure.add_subplot(1, 1, 1)
        low = min(float(errors.min()) if errors.size else threshold, threshold) / 2
        high = max(float(errors.max()) if errors.size else threshold, threshold) * 2
        bins = np.geomspace(low, high, 31)
        handles = []
        if errors.size:
            handles.append(axes.hist(errors, bins=bins, color="#1f77b4",
                                     label="completed samples")[2][0])
        handles.append(axes.axvline(threshold, label=f"success threshold ({threshold:g})",
                                    **threshold_style))
        axes.set_xscale("log")
        axes.set_xlim(low, high)
        axes.set_xlabel("terminal error")
        axes.set_ylabel("samples")
        axes.yaxis.set_major_locator(MaxNLocator(integer=True))
        axes.grid(alpha=0.3)
        _legend(figure, handles, title=f"{len(failed)} did not complete" if failed else None)
        return _save(figure, path)
    ok = np.array([bool(row["success"]) for row in completed], dtype=bool)
    nrows, ncols = _grid(len(columns))
    figure = _figure(nrows, ncols, 3.4)
    figure.suptitle(title)
    handles = {}
    for k, column in enumerate(columns):
        axes = figure.add_subplot(nrows, ncols, k + 1)
        x = np.array([row[column] for row in completed], dtype=float)
        handles["success"] = axes.scatter(x[ok], errors[ok], s=10, color="#2ca02c",
                                          label=f"success ({int(ok.sum())})", zorder=3)
        handles["miss"] = axes.scatter(x[~ok], errors[~ok], s=10, color="#d62728",
                                       label=f"miss ({int((~ok).sum())})", zorder=3)
        if failed:
            handles["failed"] = axes.scatter(
                [row[column] for row in failed], [top] * len(failed), marker="x", color="k",
                label=f"did not complete ({len(failed)}),\ndrawn on the top edge", zorder=3)
        entry = next(e for e in sweep.vary if column in e.columns)
        handles["nominal"] = axes.axvline(entry.nominals[entry.columns.index(column)],
                                          color="0.6", linewidth=0.8, label="nominal")
        handles["threshold"] = axes.axhline(threshold, label=f"success threshold "
                                            f"({threshold:g})", **threshold_style)
        axes.set_yscale("log")
        axes.set_ylim(top=top * 1.6)
        _readable_x(axes)
        axes.set_xlabel(_column_label(sweep, column))
        axes.set_ylabel("terminal error")
        axes.grid(alpha=0.3)
    _legend(figure, handles.values())
    return _save(figure, path)


def _binned_rate(size: np.ndarray, success: np.ndarray, limit: float):
    edges = np.linspace(0.0, limit, _BINS + 1)
    which = np.clip(np.digitize(size, edges[1:-1]), 0, _BINS - 1)
    centres, rates, counts = [], [], []
    for b in range(_BINS):
        members = which == b
        if members.any():
            centres.append(0.5 * (edges[b] + edges[b + 1]))
            rates.append(float(success[members].mean()))
            counts.append(int(members.sum()))
    return np.array(centres), np.array(rates), counts


def plot_success_rate(path: str | os.PathLike, sweep: SweepConfig,
                      rows: Sequence[dict]) -> Path | None:
    """Success rate against perturbation size, per drawn column; None without columns.

    The rate is in percent (0-100 %), each bin's point labelled with its sample
    count; the legend is the figure's, to the right of the panels.

    Parameters
    ----------
    path : path-like
    sweep : SweepConfig
    rows : sequence of dict

    Returns
    -------
    Path or None

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from ptlum.experiments.sweeps.config import example_sweep, load_sweep
    >>> sweep = load_sweep(example_sweep("sim1_pp_mass"))
    >>> rows = [{"sample": i, "plant.m1": 0.2 + 0.002 * i, "plant.m2": 0.5 - 0.004 * i,
    ...          "completed": True, "success": i < 5, "terminal_error": 1e-3 * (1 + i),
    ...          "failure": ""} for i in range(10)]
    >>> plot_success_rate(pathlib.Path(tempfile.mkdtemp()) / "s.png", sweep, rows).name
    's.png'
    """
    panels = []
    success = np.array([bool(row["success"]) for row in rows], dtype=bool)
    scaled = []
    for entry in sweep.vary:
        for column, nominal in zip(entry.columns, entry.nominals, strict=True):
            values = np.array([row[column] for row in rows], dtype=float)
            size = np.abs(entry.perturbation(values, nominal))
            spread = entry.spread
            if entry.kind == "relative":
                size, spread, label = 100 * size, 100 * spread, f"|{column} error| (%)"
            else:
                label = f"|{column} error| ({entry.unit})"
            panels.append((label, size, spread))
            if spread > 0:
                scaled.append(size / spread)
    if not panels or not rows:
        return None
    if len(scaled) > 1:
        panels.append(("largest |error| / spread", np.max(scaled, axis=0), 1.0))
    nrows, ncols = _grid(len(panels))
    figure = _figure(nrows, ncols, 3.2)
    figure.suptitle(f"{sweep.name}: success rate (terminal error <= "
                    f"{sweep.success_threshold:g}), {len(rows)} samples")
    handle = None
    for k, (label, size, spread) in enumerate(panels):
        axes = figure.add_subplot(nrows, ncols, k + 1)
        if spread > 0:
            centres, rates, counts = _binned_rate(size, success, spread)
            (handle,) = axes.plot(centres, 100 * rates, marker="o", color="#1f77b4",
                                  label=f"success rate of each of {_BINS} bins\n"
                                        "(n: samples in the bin)")
            for x, y, n in zip(centres, rates, counts, strict=True):
                axes.annotate(f"n={n}", (x, 100 * y), textcoords="offset points",
                              xytext=(0, 6), ha="center", fontsize="x-small",
                              bbox={"boxstyle": "square,pad=0.1", "facecolor": "white",
                                    "edgecolor": "none", "alpha": 0.8})
            axes.set_xlim(0.0, spread)
        else:   # a zero spread: every sample sits at zero
            (handle,) = axes.plot([0.0], [100 * float(success.mean())], marker="o",
                                  color="#1f77b4", label="success rate")
        # Room above 100 % for the bins' counts.
        axes.set_ylim(-5, 118)
        axes.set_yticks([0, 25, 50, 75, 100])
        _readable_x(axes)
        axes.set_xlabel(label)
        axes.set_ylabel("success rate (%)")
        axes.grid(alpha=0.3)
    _legend(figure, [handle])
    return _save(figure, path)


def write_report(sweep: SweepConfig, rows: Sequence[dict],
                 folder: str | os.PathLike) -> dict[str, Path]:
    """Write the report's PNGs into ``folder``; return them by role.

    Examples
    --------
    >>> import tempfile
    >>> from ptlum.experiments.sweeps.config import example_sweep, load_sweep
    >>> sweep = load_sweep(example_sweep("sim1_pp_mass"))
    >>> sorted(write_report(sweep, [], tempfile.mkdtemp()))
    ['terminal_error']
    """
    folder = Path(folder)
    figures = {"terminal_error": plot_terminal_error(folder / "terminal_error.png", sweep,
                                                     rows)}
    rate = plot_success_rate(folder / "success_rate.png", sweep, rows)
    if rate is not None:
        figures["success_rate"] = rate
    return figures
