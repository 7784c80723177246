"""The re-plan's search: warm starts, and the polish on the kernel's sensitivities."""

import numpy as np
import pytest

from ptlum.experiments.paper import paper_case
from ptlum.planner import kernel, plan_task
from ptlum.planner.optimize import optimize
from ptlum.planner.task import Task
from ptlum.smc.replan import REPLAN_FAMILY

ARM = paper_case("sim1_pp").params
# A re-plan's task: sim1_pp's target from a moving state, 2 s left.
MOVING = Task("pendubot", ARM, (2.6, 1.6), (2.01, 0.94), 2.0, dq0=(-0.4, 0.6))


@pytest.fixture(scope="module")
def landed():
    return plan_task(MOVING, tau_max=2.55, family=REPLAN_FAMILY)


def test_the_peak_torques_derivative_matches_central_differences(landed):
    exact = kernel.evaluate_sensitivities(MOVING, landed.p, [MOVING.tf])
    step = 1e-6
    numeric = np.empty(landed.p.size)
    for i in range(landed.p.size):
        up, down = landed.p.copy(), landed.p.copy()
        up[i] += step
        down[i] -= step
        numeric[i] = (kernel.evaluate_sensitivities(MOVING, up, [MOVING.tf]).peaks[0]
                      - kernel.evaluate_sensitivities(MOVING, down, [MOVING.tf]).peaks[0]) \
            / (2 * step)
    # The peak sits at a grid node (a breakpoint): a smooth function of p there
    # (measured 3e-10 to 1e-8 against entries up to 9).
    assert np.abs(exact.peaks_jacobian[0] - numeric).max() < 1e-6
    assert exact.peaks[0] == pytest.approx(
        kernel.evaluate_swarm(MOVING, landed.p[None]).peak_abs_tau_a[0], rel=1e-12)


def test_a_landing_warm_start_saves_the_random_pool(landed):
    from ptlum.planner.optimize import Limits

    limits = Limits(tau_max=2.55)
    cold = optimize(MOVING, limits=limits, family=REPLAN_FAMILY)
    # A point near the landed plan (a re-plan's previous motion is such a point).
    near = landed.p + 0.01 * np.random.default_rng(0).standard_normal(landed.p.size)
    warm = optimize(MOVING, limits=limits, family=REPLAN_FAMILY, initial=[near],
                    jacobian="sensitivities")
    assert warm.score < 1e-9
    # The cold search draws its pool of 320 points first; the warm one polishes once.
    assert cold.evaluations > 320 > 5 * warm.evaluations


def test_a_warm_start_that_fails_falls_back_to_the_pool():
    from ptlum.planner.optimize import Limits

    limits = Limits(tau_max=2.55)
    lower, upper = REPLAN_FAMILY.bounds(MOVING.tf)
    hopeless = upper + 1.0                       # clipped onto a corner of the domain
    result = optimize(MOVING, limits=limits, family=REPLAN_FAMILY, initial=[hopeless],
                      jacobian="sensitivities")
    assert result.score < 1e-9 and result.evaluations > 320


def test_both_jacobians_land_a_moving_task_and_a_bad_one_is_refused():
    from ptlum.errors import UsageError

    for jacobian in ("differences", "sensitivities"):
        plan = plan_task(MOVING, tau_max=2.55, family=REPLAN_FAMILY, jacobian=jacobian)
        assert plan.converged and plan.peak_abs_tau_a <= 2.55
    with pytest.raises(UsageError, match="unknown jacobian 'exact'"):
        plan_task(MOVING, tau_max=2.55, family=REPLAN_FAMILY, jacobian="exact")


def test_the_rest_of_a_motion_refitted_is_a_warm_start_that_lands():
    """The last re-plan of sim1_pp (1 s left): the plan from rest itself, read as a vector
    of the shorter window, is another motion (its polish fails and the pool is drawn,
    978 evaluations); the rest of it refitted in the re-plan family lands after its polish
    (measured 22 evaluations). Both from the plan's own state at 2 s, the model exact."""
    from ptlum.planner import basis
    from ptlum.planner.optimize import Limits

    config = paper_case("sim1_pp").config
    task = config.task
    p = np.array(paper_case("sim1_pp").table3)
    at = kernel.passive_trajectory(task, p, np.array([2.0]))
    moving = Task("pendubot", ARM, tuple(at.q[0]), task.qd, 1.0, dq0=tuple(at.dq[0]))
    times = np.arange(0.0, 1.0, 0.01)
    rest = task.active_motion(p, 2.0 + times)[1]
    start = basis.start_term(times, moving.dq_a0, moving.start_decay)[1]
    refit = basis.fit_velocity(times, rest - start, 1.0, REPLAN_FAMILY)
    # What it fits: the rest of the motion, within 0.1 rad/s rms.
    fitted = moving.active_motion(refit, times)[1]
    assert np.sqrt(np.mean((fitted - rest) ** 2)) < 0.1
    limits = Limits(tau_max=2.55)
    warm = optimize(moving, limits=limits, family=REPLAN_FAMILY, initial=[refit],
                    jacobian="sensitivities")
    assert warm.score < 1e-6 and warm.evaluations < 100


def test_a_search_beyond_its_limits_says_what_it_found():
    from ptlum.planner import PlanningError

    with pytest.raises(PlanningError, match="no plan within tau_max = 1") as caught:
        plan_task(MOVING, tau_max=1.0, family=REPLAN_FAMILY)
    best = caught.value.plan
    assert best is not None and best.peak_abs_tau_a > 1.0 and best.tau_max == 1.0
