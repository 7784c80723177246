"""Optimisers: the paper's PSO update, bounds, determinism, settings."""

import numpy as np
import pytest

from ptlum.experiments.paper import paper_case
from ptlum.planner import basis, kernel
from ptlum.planner import optimize as opt

TASK = paper_case("sim1_pp").task
LOWER, UPPER = basis.bounds(TASK.tf)
SMALL = {
    "pso": {"particles": 12, "iterations": 4},
    "cmaes": {"popsize": 8, "iterations": 4},
    "de": {"popsize": 2, "iterations": 3},
    "polish": {"starts": 2, "max_nfev": 4, "candidates": 2},
    "pso+polish": {"particles": 8, "iterations": 2, "starts": 1, "max_nfev": 4},
    "cmaes+polish": {"popsize": 6, "iterations": 2, "starts": 1, "max_nfev": 4},
    "de+polish": {"popsize": 1, "iterations": 2, "starts": 1, "max_nfev": 4},
}


@pytest.mark.parametrize("method", list(SMALL))
def test_every_evaluated_point_is_within_bounds_and_seeds_repeat(method, monkeypatch):
    seen = []
    original = kernel.evaluate_swarm

    def recording(task, P, *args, **kwargs):
        seen.append(np.array(P, copy=True))
        return original(task, P, *args, **kwargs)

    monkeypatch.setattr(kernel, "evaluate_swarm", recording)
    first = opt.optimize(TASK, method, 5, SMALL[method])
    points = np.vstack(seen)
    assert np.all(points >= LOWER) and np.all(points <= UPPER)
    assert first.evaluations == points.shape[0]
    np.random.seed(123)  # noqa: NPY002 -- disturb the legacy global state on purpose:
    np.random.rand(7)  # noqa: NPY002 -- the methods must not depend on it
    again = opt.optimize(TASK, method, 5, SMALL[method])
    assert again.p.tobytes() == first.p.tobytes()
    assert again.score == first.score and again.history == first.history
    other = opt.optimize(TASK, method, 6, SMALL[method])
    assert other.p.tobytes() != first.p.tobytes()


def test_pso_is_the_papers_update_rule():
    # A replica of Eq. 14 with the same generator draws must land on the same gbest.
    settings = {"particles": 5, "iterations": 3, "w": 0.8, "c1": 1.5, "c2": 1.5,
                "h_min": 0.0}
    result = opt.optimize(TASK, "pso", 9, settings)

    rng = np.random.default_rng(9)
    x = LOWER + (UPPER - LOWER) * rng.random((5, 9))
    v = np.zeros_like(x)
    score = kernel.swarm_fitness(TASK, x, 0.03)[1]
    pbest, pscore = x.copy(), score.copy()
    for _ in range(3):
        g = np.argmin(pscore)
        r1, r2 = rng.random((5, 9)), rng.random((5, 9))
        v = 0.8 * v + 1.5 * r1 * (pbest - x) + 1.5 * r2 * (pbest[g] - x)
        x = np.clip(x + v, LOWER, UPPER)
        score = kernel.swarm_fitness(TASK, x, 0.03)[1]
        better = score < pscore
        pbest[better], pscore[better] = x[better], score[better]
    assert result.p.tobytes() == pbest[np.argmin(pscore)].tobytes()
    assert result.evaluations == 5 * 4


def test_pso_defaults_are_the_papers():
    assert opt.DEFAULT_SETTINGS["pso"] == {"particles": 100, "iterations": 100, "w": 0.8,
                                           "c1": 1.5, "c2": 1.5, "h_min": 5e-4}


def test_pso_stops_at_h_min():
    result = opt.optimize(TASK, "pso", 0, {"particles": 6, "iterations": 50, "h_min": 10.0})
    assert result.evaluations == 6  # the initial swarm already beats h_min = 10


def test_polish_reaches_far_below_the_papers_h_min():
    result = opt.optimize(TASK, "polish", 0)
    residuals, h = kernel.swarm_fitness(TASK, [result.p])
    assert h[0] < 1e-9


def test_limits_are_priced_into_the_score():
    limits = opt.Limits(tau_max=1.0)
    objective = opt.Objective(TASK, limits, 0.03)
    table3 = np.array([paper_case("sim1_pp").table3])
    result = objective.evaluate(table3)
    excess = result.peak_abs_tau_a[0] / 0.99 - 1.0      # 2.45 N m against 1 N m
    assert objective(table3)[0] == pytest.approx(result.h[0] + excess, rel=1e-12)


@pytest.mark.parametrize(("method", "settings", "match"), [
    ("pso", {"particles": 0}, "particles"),
    ("pso", {"particles": 2.5}, "particles"),
    ("pso", {"w": float("nan")}, "'w'"),
    ("pso", {"starts": 3}, "unknown setting 'starts'"),
    ("cmaes", {"sigma0": -1.0}, "sigma0"),
    ("simulated-annealing", {}, "unknown method"),
])
def test_bad_settings_name_the_culprit(method, settings, match):
    with pytest.raises(ValueError, match=match):
        opt.check_settings(method, settings)


def test_method_names_resolve():
    assert opt.resolve_method("default") == opt.resolve_method(opt.DEFAULT_METHOD)
    assert opt.resolve_method("pso") == ("pso", False)
    assert opt.resolve_method("de+polish") == ("de", True)
