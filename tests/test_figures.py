"""The run figure: a readable PNG, written atomically, from arrays or from a log."""

from __future__ import annotations

import matplotlib
import matplotlib.image
import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.text import Text

from ptlum.experiments.logs import read_run_log, write_run_log
from ptlum.experiments.paper import paper_case
from ptlum.experiments.planning import plan_experiment
from ptlum.experiments.reports.run_figure import LOG_FLOOR, plot_log, plot_run
from ptlum.experiments.run import simulate
from ptlum.plant import NativePlant, System

CASE = paper_case("sim1_pa")   # an Acrobot: joint 2 active, so the panels swap roles


@pytest.fixture(scope="module")
def run():
    arm = NativePlant(CASE.system, CASE.params)
    arm.reset(CASE.q0)
    time = np.arange(301) * 1e-2
    tau2 = 2.0 * np.sin(np.pi * time / 3.0)
    state = np.empty((time.size, 4))
    state[0] = arm.state
    for k in range(time.size - 1):
        state[k + 1] = arm.step(1e-2, [0.0, tau2[k]])
    tau = np.column_stack([np.zeros_like(tau2), tau2])
    reference = {"q_a_ref": state[:, 1] + 0.01, "dq_a_ref": state[:, 3],
                 "ddq_a_ref": np.gradient(state[:, 3], time),
                 "q_p": state[:, 0] - 0.02, "dq_p": state[:, 2] * 1.05}
    return time, state, tau, reference


@pytest.fixture
def drawn(monkeypatch):
    """The figures saved during the test, drawn (their renderer holds the layout)."""
    figures = []
    original = Figure.savefig

    def keep(figure, *args, **kwargs):
        figures.append(figure)
        return original(figure, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    return figures


def assert_nothing_clipped(figure: Figure) -> None:
    """Every drawn text (titles, labels, tick labels, annotations, legends) lies inside
    the figure, and every legend lies off every panel's data area."""
    renderer = figure.canvas.get_renderer()
    whole = figure.bbox
    tight = figure.get_tightbbox(renderer)   # what was drawn, tick labels included (inch)
    assert tight.x0 >= -1e-6 and tight.y0 >= -1e-6, tight
    assert tight.x1 <= figure.bbox_inches.x1 + 1e-6, tight
    assert tight.y1 <= figure.bbox_inches.y1 + 1e-6, tight
    ticks = {id(label) for ax in figure.axes for axis in (ax.xaxis, ax.yaxis)
             for tick in axis.get_major_ticks() + axis.get_minor_ticks()
             for label in (tick.label1, tick.label2)}
    texts = [t for t in figure.findobj(Text)
             if t.get_visible() and t.get_text().strip() and id(t) not in ticks]
    assert texts
    for text in texts:
        box = text.get_window_extent(renderer)
        assert (box.x0 >= whole.x0 - 0.5 and box.x1 <= whole.x1 + 0.5
                and box.y0 >= whole.y0 - 0.5 and box.y1 <= whole.y1 + 0.5), text
    legends = [ax.get_legend() for ax in figure.axes if ax.get_legend()] + figure.legends
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for ax in figure.axes:
            assert not box.overlaps(ax.get_window_extent(renderer)), (legend, ax)


def test_plot_run_writes_a_png_and_nothing_else(run, tmp_path):
    time, state, tau, reference = run
    out = plot_run(tmp_path / "run.png", time, state, tau, reference, CASE.qd, CASE.system,
                   CASE.tf, tau_bound=CASE.tau_bound)
    assert out == tmp_path / "run.png"
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    height, width, _ = matplotlib.image.imread(out).shape
    assert width > 600 and height > 600
    assert [p.name for p in tmp_path.iterdir()] == ["run.png"]


def test_the_panels_show_targets_and_the_dashed_passive_plan(run, tmp_path, drawn):
    time, state, tau, reference = run
    plot_run(tmp_path / "run.png", time, state, tau, reference, CASE.qd, "acrobot", CASE.tf)
    angles, velocities, torque, error = drawn[0].axes
    dashed = [line.get_label() for line in angles.lines + velocities.lines
              if line.get_linestyle() == "--"]
    assert dashed == ["$q_1$ planned", r"$\dot q_1$ planned"]   # joint 1 is passive
    targets = sorted(line.get_ydata()[0] for line in angles.lines if line.get_linestyle() == ":"
                     and line.get_label().startswith("_"))
    assert targets == sorted(CASE.qd)
    labels = sorted(t.get_text() for t in angles.texts)
    assert labels == [f"$q_{{{j + 1}d}}$ = {CASE.qd[j]:.3f}" for j in (0, 1)]
    assert torque.lines[0].get_label().startswith(r"$\tau_2$")
    assert not torque.collections   # no bound given: no bound lines
    assert error.get_yscale() == "log"


def test_the_reference_and_plan_lie_under_the_measured_curves(run, tmp_path, drawn):
    time, state, tau, reference = run
    plot_run(tmp_path / "run.png", time, state, tau, reference, CASE.qd, CASE.system, CASE.tf)
    angles, velocities = drawn[0].axes[:2]
    for ax, prefix in ((angles, "q"), (velocities, r"\dot q")):
        line = {line.get_label(): line for line in ax.lines}
        measured_a, measured_p = line[f"${prefix}_2$ (active)"], line[f"${prefix}_1$ (passive)"]
        for under, over in ((line[f"${prefix}_2$ reference"], measured_a),
                            (line[f"${prefix}_1$ planned"], measured_p)):
            assert under.get_zorder() < over.get_zorder()
            assert under.get_linewidth() > over.get_linewidth()
            assert under.get_alpha() < 1 and over.get_alpha() in (None, 1)
            assert under.get_color() == over.get_color()   # the same joint, a lighter band
        legend = [t.get_text() for t in ax.get_legend().get_texts()]
        assert f"${prefix}_2$ reference" in legend and f"${prefix}_1$ planned" in legend


@pytest.mark.parametrize("label", [None, "tau_max (config)"])
def test_the_bound_lines_carry_the_given_label(run, tmp_path, drawn, label):
    time, state, tau, reference = run
    extra = {} if label is None else {"bound_label": label}
    plot_run(tmp_path / "run.png", time, state, tau, reference, CASE.qd, CASE.system, CASE.tf,
             tau_bound=CASE.tau_bound, **extra)
    torque = drawn[0].axes[2]
    (bound,) = [c for c in torque.collections if isinstance(c, LineCollection)]
    assert bound.get_label() == (label or "tau_max")
    assert sorted(segment[0, 1] for segment in bound.get_segments()) == [-CASE.tau_bound,
                                                                       CASE.tau_bound]
    assert (label or "tau_max") in [t.get_text() for t in torque.get_legend().get_texts()]


def test_the_error_panel_draws_e_and_s_on_a_log_axis_without_zeros(run, tmp_path, drawn):
    time, state, tau, reference = run
    e = 1e-3 * np.exp(-time)
    e[0], e[5] = 0.0, np.nan
    control = {"e": -e, "S": np.zeros(time.size), "de": np.zeros(time.size)}
    plot_run(tmp_path / "run.png", time, state, tau, reference, CASE.qd, CASE.system, CASE.tf,
             control=control)
    error = drawn[0].axes[3]
    assert error.get_yscale() == "log"
    e_line, s_line = error.lines[:2]
    assert e_line.get_label().startswith("$|e|$") and s_line.get_label() == r"$|S|$ (rad/s)"
    y = np.asarray(e_line.get_ydata())
    assert np.isnan(y[5]) and y[0] == pytest.approx(LOG_FLOOR * 1e-3)   # NaN left out, 0 floored
    np.testing.assert_allclose(y[6:], e[6:])
    assert np.all(np.asarray(s_line.get_ydata()) > 0)
    # Without control: |e| from the state and the reference, and no S.
    plot_run(tmp_path / "run.png", time, state, tau, reference, CASE.qd, CASE.system, CASE.tf)
    (line,) = [line for line in drawn[1].axes[3].lines if not line.get_label().startswith("_")]
    np.testing.assert_allclose(line.get_ydata(), 0.01, rtol=1e-9)
    # Without either, the panel is still there and says why it is empty.
    plot_run(tmp_path / "run.png", time, state, tau, {}, CASE.qd, CASE.system, CASE.tf)
    error = drawn[2].axes[3]
    assert error.get_yscale() == "log" and "not drawn" in error.texts[0].get_text()


@pytest.mark.parametrize("name", ["sim1_pp", "sim1_pa"])
def test_no_text_is_clipped_and_legends_hide_no_data(name, tmp_path, drawn):
    config = paper_case(name).config
    plan = plan_experiment(config)
    result = simulate(config, plan)
    plot_run(tmp_path / "run.png", result.time, result.state, result.tau, result.reference,
             plan.qd, config.system, plan.tf, title=f"{name} (native)",
             tau_bound=config.paper.tau_bound, bound_label="paper's bound",
             control=result.control)
    figure = drawn[0]
    assert len(figure.axes) == 4
    assert_nothing_clipped(figure)
    renderer = figure.canvas.get_renderer()
    angles = figure.axes[0]
    inside = angles.get_window_extent(renderer)
    boxes = [t.get_window_extent(renderer) for t in angles.texts]
    for box in boxes:   # the target labels (q2d = 14.1 for the Acrobot) stay in their axes
        assert inside.x0 <= box.x0 and box.x1 <= inside.x1
        assert inside.y0 <= box.y0 and box.y1 <= inside.y1
    assert not boxes[0].overlaps(boxes[1])


def test_missing_or_nan_plans_are_left_out(run, tmp_path):
    time, state, tau, _ = run
    nan = np.full(time.size, np.nan)
    plot_run(tmp_path / "run.png", time, state, tau, {"q_p": nan, "dq_p": nan}, CASE.qd,
             System.ACROBOT, CASE.tf)
    assert (tmp_path / "run.png").stat().st_size > 10_000


def test_bad_shapes_and_failed_saves_leave_no_file(run, tmp_path, monkeypatch):
    time, state, tau, reference = run
    with pytest.raises(ValueError, match="state must be"):
        plot_run(tmp_path / "run.png", time, state[:-1], tau, reference, CASE.qd, CASE.system,
                 CASE.tf)

    def fail(*args, **kwargs):
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(Figure, "savefig", fail)
    with pytest.raises(OSError):
        plot_run(tmp_path / "run.png", time, state, tau, reference, CASE.qd, CASE.system,
                 CASE.tf)
    assert list(tmp_path.iterdir()) == []


def test_plot_log_draws_the_run_in_a_log(run, tmp_path, drawn):
    time, state, tau, reference = run
    control = {"tau1": tau[:, 0], "tau2": tau[:, 1], "S": np.full(time.size, 2e-3),
               "e": np.zeros(time.size), "de": np.zeros(time.size)}
    path = write_run_log(tmp_path / "log.mcap", time=time, state=state, control=control,
                         reference=reference, params=CASE.params, target=CASE.qd, tf=CASE.tf,
                         system=CASE.system, metadata={"case": CASE.name,
                                                       "plant_implementation": "native"})
    out = plot_log(tmp_path / "run.png", read_run_log(path), tau_bound=CASE.tau_bound,
                   bound_label="paper's bound")
    assert out.read_bytes()[:4] == b"\x89PNG"
    angles, _, torque, error = drawn[0].axes
    assert [c.get_label() for c in torque.collections] == ["paper's bound"]
    s_line = next(line for line in error.lines if line.get_label() == r"$|S|$ (rad/s)")
    np.testing.assert_allclose(s_line.get_ydata(), 2e-3)   # the log's S, not a recomputation
    assert drawn[0].get_suptitle() == f"{CASE.name} (acrobot, native)"


def test_a_log_s_figure_draws_the_bound_its_run_drew(tmp_path, monkeypatch):
    from ptlum.experiments.reports import run_figure
    from ptlum.experiments.run import run_experiment

    outcome = run_experiment(CASE.config, "native", folder=tmp_path / "run", figure=False,
                             continuous=False)
    seen = {}
    monkeypatch.setattr(run_figure, "plot_run", lambda *a, **k: seen.update(k))
    run_figure.plot_log(tmp_path / "x.png", read_run_log(outcome.files["log"]))
    assert (seen["tau_bound"], seen["bound_label"]) == (CASE.tau_bound, "paper's bound")
