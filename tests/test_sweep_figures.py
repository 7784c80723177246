"""The sweep report's figures: readable ticks, nothing clipped, legends off the data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.ticker import LogFormatter

from ptlum.experiments.reports.sweep_report import write_report
from ptlum.experiments.sweeps.config import example_sweep, load_sweep


def rows_for(sweep, count: int = 48, seed: int = 1) -> list[dict]:
    """Hand-made rows: uniform draws, errors growing with the perturbation, some misses
    and two samples that did not complete."""
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(count):
        row, size = {"sample": i}, 0.0
        for entry in sweep.vary:
            for column, nominal in zip(entry.columns, entry.nominals, strict=True):
                u = rng.uniform(-1, 1)
                row[column] = nominal + u * entry.half_width(nominal)
                size = max(size, abs(u))
        error = 10 ** (-3.5 + 2.5 * size + 0.3 * rng.standard_normal())
        done = i not in (3, 17)
        row.update(completed=done, success=done and error <= sweep.success_threshold,
                   terminal_error=error if done else None,
                   failure="" if done else "SimulationError: diverged")
        rows.append(row)
    return rows


@pytest.fixture
def drawn(monkeypatch):
    """The figures saved during the test, by file stem (saved under ``.<name>.*.part``)."""
    figures = {}
    original = Figure.savefig

    def keep(figure, fname, *args, **kwargs):
        figures[Path(fname).name.lstrip(".").split(".")[0]] = figure
        return original(figure, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    return figures


def assert_readable(figure: Figure) -> None:
    """Nothing drawn outside the figure, the tick labels of an axis well apart, and the
    legends off every panel."""
    renderer = figure.canvas.get_renderer()
    tight, whole = figure.get_tightbbox(renderer), figure.bbox_inches
    assert (tight.x0 >= -1e-6 and tight.y0 >= -1e-6 and tight.x1 <= whole.x1 + 1e-6
            and tight.y1 <= whole.y1 + 1e-6), (tight, whole)
    for text in figure.texts:   # the suptitle
        box = text.get_window_extent(renderer)
        assert figure.bbox.x0 <= box.x0 and box.x1 <= figure.bbox.x1, text
    for ax in figure.axes:
        for axis, ticks, (low, high) in ((0, ax.get_xticks(), sorted(ax.get_xlim())),
                                          (1, ax.get_yticks(), sorted(ax.get_ylim()))):
            labels = ax.get_xticklabels() if axis == 0 else ax.get_yticklabels()
            boxes = sorted((label.get_window_extent(renderer) for tick, label
                            in zip(ticks, labels, strict=True)
                            if low <= tick <= high and label.get_text()),
                           key=lambda b: b.x0 if axis == 0 else b.y0)
            assert len(boxes) >= 2, ax
            # Apart by at least 0.4 em, not merely not touching.
            gap = 0.4 * labels[0].get_fontsize() * figure.dpi / 72
            for a, b in zip(boxes, boxes[1:], strict=False):
                assert (b.x0 - a.x1 if axis == 0 else b.y0 - a.y1) >= gap, (ax, a, b)
        for text in ax.texts:   # the bins' counts stay in their panel
            box, inside = text.get_window_extent(renderer), ax.get_window_extent(renderer)
            assert inside.y0 <= box.y0 and box.y1 <= inside.y1, text
    assert figure.legends and not any(ax.get_legend() for ax in figure.axes)
    for legend in figure.legends:
        box = legend.get_window_extent(renderer)
        for ax in figure.axes:
            assert not box.overlaps(ax.get_window_extent(renderer)), (legend, ax)
        for text in legend.get_texts():
            assert figure.bbox.x1 >= text.get_window_extent(renderer).x1


@pytest.mark.parametrize("name", ["sim1_pp_mass", "sim1_pp_combined"])
def test_sweep_figures_are_readable(name, tmp_path, drawn):
    sweep = load_sweep(example_sweep(name), implementation="native")
    rows = rows_for(sweep)
    assert sorted(write_report(sweep, rows, tmp_path)) == ["success_rate", "terminal_error"]
    terminal, rate = drawn["terminal_error"], drawn["success_rate"]
    assert len(terminal.axes) == len(sweep.columns)
    for figure in (terminal, rate):
        assert_readable(figure)
    for ax in terminal.axes:
        assert ax.get_yscale() == "log"
        assert isinstance(ax.yaxis.get_major_formatter(), LogFormatter)
    entries = [t.get_text() for t in terminal.legends[0].get_texts()]
    assert "success threshold (0.01)" in entries and "nominal" in entries
    assert any(entry.startswith("did not complete (2)") for entry in entries)
    for ax in rate.axes:
        assert ax.get_ylabel() == "success rate (%)"
        assert list(ax.get_yticks()) == [0, 25, 50, 75, 100]
        low, high = ax.get_ylim()
        assert low < 0 and high > 100
        heights = np.concatenate([line.get_ydata() for line in ax.lines])
        assert np.all((heights >= 0) & (heights <= 100))


def test_a_sweep_without_columns_gets_a_log_histogram(tmp_path, drawn):
    sweep = load_sweep(example_sweep("sim1_pp_disturbance"), implementation="native")
    rows = rows_for(sweep)
    assert sorted(write_report(sweep, rows, tmp_path)) == ["terminal_error"]
    figure = drawn["terminal_error"]
    (ax,) = figure.axes
    assert ax.get_xscale() == "log" and ax.get_ylabel() == "samples"
    assert_readable(figure)
    assert figure.legends[0].get_title().get_text() == "2 did not complete"
