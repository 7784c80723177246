"""The run figure: a readable PNG, written atomically, from arrays or from a log."""

from __future__ import annotations

import matplotlib
import matplotlib.image
import numpy as np
import pytest
from matplotlib.figure import Figure

from ptlum.experiments.logs import read_run_log, write_run_log
from ptlum.experiments.paper import paper_case
from ptlum.experiments.reports.run_figure import plot_log, plot_run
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


def test_plot_run_writes_a_png_and_nothing_else(run, tmp_path):
    time, state, tau, reference = run
    out = plot_run(tmp_path / "run.png", time, state, tau, reference, CASE.qd, CASE.system,
                   CASE.tf, tau_bound=CASE.tau_bound)
    assert out == tmp_path / "run.png"
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    height, width, _ = matplotlib.image.imread(out).shape
    assert width > 600 and height > 600
    assert [p.name for p in tmp_path.iterdir()] == ["run.png"]


def test_the_panels_show_targets_and_the_dashed_passive_plan(run, tmp_path, monkeypatch):
    time, state, tau, reference = run
    drawn = []
    original = Figure.savefig

    def keep(figure, *args, **kwargs):
        drawn.append(figure)
        return original(figure, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    plot_run(tmp_path / "run.png", time, state, tau, reference, CASE.qd, "acrobot", CASE.tf)
    angles, velocities, torque = drawn[0].axes
    dashed = [line.get_label() for line in angles.lines + velocities.lines
              if line.get_linestyle() == "--"]
    assert dashed == ["$q_1$ planned", r"$\dot q_1$ planned"]   # joint 1 is passive
    targets = sorted(line.get_ydata()[0] for line in angles.lines if line.get_linestyle() == ":"
                     and line.get_label().startswith("_"))
    assert targets == sorted(CASE.qd)
    assert torque.lines[0].get_label().startswith(r"$\tau_2$")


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


def test_plot_log_draws_the_run_in_a_log(run, tmp_path):
    time, state, tau, reference = run
    control = {"tau1": tau[:, 0], "tau2": tau[:, 1], "S": np.zeros(time.size),
               "e": np.zeros(time.size), "de": np.zeros(time.size)}
    path = write_run_log(tmp_path / "log.mcap", time=time, state=state, control=control,
                         reference=reference, params=CASE.params, target=CASE.qd, tf=CASE.tf,
                         system=CASE.system, metadata={"case": CASE.name,
                                                       "plant_implementation": "native"})
    out = plot_log(tmp_path / "run.png", read_run_log(path), tau_bound=CASE.tau_bound)
    assert out.read_bytes()[:4] == b"\x89PNG"
