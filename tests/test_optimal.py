"""Optimal plans: the least peak torque, effort and time land, keep their bounds and beat the
landed plan; the time scaling they rest on holds; bad settings name the key."""

from dataclasses import replace

import numpy as np
import pytest

from ptlum.errors import UsageError
from ptlum.experiments.paper import paper_case
from ptlum.planner import Family, Limits, PlanningError, Task, kernel, plan_task
from ptlum.planner.optimal import embed, improve, optimal_search, speed_up
from ptlum.planner.replay import replay

CASE = paper_case("sim1_pp")
# Fewer starts than the default: the tests check behaviour, the benchmark the values.
QUICK = {"landed_starts": 3}


@pytest.fixture(scope="module")
def landed():
    return plan_task(CASE.task, tau_max=3.0)


@pytest.fixture(scope="module")
def least_peak():
    # The default multistart: with three starts the family's local optima (0.49, 0.62,
    # 0.75 N m on sim1_pp) are a matter of luck.
    return plan_task(CASE.task, objective="peak_torque")


@pytest.fixture(scope="module")
def least_effort():
    return plan_task(CASE.task, objective="effort", settings=QUICK)


def test_speeding_up_a_motion_scales_its_torque_by_the_square(landed):
    # No gravity: q(w t) solves the same constraint, with w times the velocities and w^2
    # times the accelerations and torques (docs/optimal.md), and lands the same.
    fast, tf = speed_up(landed.p, 1.6, CASE.tf)
    slow_motion = replay(CASE.task, landed.p)
    fast_motion = replay(replace(CASE.task, tf=tf), fast)
    assert tf == pytest.approx(CASE.tf / 1.6)
    assert fast_motion.h < 1e-7 and slow_motion.h < 1e-7
    assert fast_motion.peak_abs_tau_a == pytest.approx(1.6 ** 2 * slow_motion.peak_abs_tau_a,
                                                       rel=1e-6)
    assert np.abs(fast_motion.dq).max() == pytest.approx(1.6 * np.abs(slow_motion.dq).max(),
                                                         rel=1e-6)


def test_embedding_keeps_the_motion(landed):
    family = Family(5, 0.1)
    richer = embed(landed.p, 5, CASE.tf, family)
    t = np.linspace(0.0, CASE.tf, 301)
    assert richer.size == 20
    assert np.allclose(kernel.passive_trajectory(CASE.task, richer, t).q,
                       kernel.passive_trajectory(CASE.task, landed.p, t).q, atol=1e-10)


def test_the_least_peak_lands_and_needs_less_torque_than_a_landed_plan(landed, least_peak):
    assert least_peak.objective == "peak_torque" and least_peak.converged
    assert least_peak.fitness <= 1e-6
    assert least_peak.objective_value == least_peak.peak_abs_tau_a
    # The default landed plan needs 2.68 N m; any local optimum of the family is far lower.
    assert least_peak.peak_abs_tau_a < 0.5 * landed.peak_abs_tau_a
    motion = replay(CASE.task, least_peak.p)
    assert motion.h < 1e-6
    assert motion.peak_abs_tau_a == pytest.approx(least_peak.peak_abs_tau_a, rel=1e-3)


def test_the_least_effort_lands_and_spends_less_than_a_landed_plan(landed, least_effort):
    assert least_effort.fitness <= 1e-6 and least_effort.orders == 3
    motion = replay(CASE.task, least_effort.p)
    assert least_effort.objective_value == pytest.approx(motion.effort, rel=1e-4)
    assert motion.effort < 0.5 * replay(CASE.task, landed.p).effort


def test_each_objective_wins_at_its_own_measure(least_peak, least_effort):
    assert least_peak.peak_abs_tau_a < least_effort.peak_abs_tau_a
    effort_of_peak_plan = replay(CASE.task, least_peak.p).effort
    assert least_effort.objective_value < effort_of_peak_plan


def test_the_acrobot_optima_improve_on_its_landed_plan():
    # The Acrobot lands through its active joint alone (q1 follows q2 from rest); with all
    # three landing rows as equalities the local search could not move, and sim2_pa's
    # least peak stayed above its landed plan (29.2 against 27.2 N m). Now it is far below
    # (17.9 N m and effort 311 against 597, seed 0): require a clear 10 % margin.
    case = paper_case("sim2_pa")
    landed = plan_task(case.task, tau_max=case.tau_bound, snap_to_reachable=True)
    motion = replay(replace(case.task, qd=tuple(landed.qd)), landed.p)
    for objective, measure in (("peak_torque", "peak_abs_tau_a"), ("effort", "effort")):
        plan = plan_task(case.task, objective=objective, snap_to_reachable=True,
                         settings=QUICK)
        best = replay(replace(case.task, qd=tuple(plan.qd)), plan.p)
        assert best.h < 1e-6
        assert getattr(best, measure) < 0.9 * getattr(motion, measure), objective


def test_the_least_time_is_shorter_and_keeps_the_torque_bound():
    plan = plan_task(CASE.task, objective="time", tau_max=3.0, settings=QUICK,
                     family=Family(4, 0.1))
    assert plan.tf < CASE.tf and plan.objective_value == plan.tf
    motion = replay(replace(CASE.task, tf=plan.tf), plan.p)
    assert motion.h < 1e-6 and motion.peak_abs_tau_a <= 3.0 * (1 + 1e-3)
    # It is the family's: ramps of at least min_ramp and betas within beta_max at its tf.
    lower, upper = Family(4, 0.1).bounds(plan.tf)
    assert np.all(plan.p >= lower - 1e-12) and np.all(plan.p <= upper + 1e-12)


def test_the_same_seed_gives_the_same_optimum_bit_for_bit():
    first = optimal_search(CASE.task, "effort", seed=5, settings=QUICK)
    again = optimal_search(CASE.task, "effort", seed=5, settings=QUICK)
    assert np.array_equal(first.p, again.p) and first.value == again.value


def test_improve_lowers_a_landed_plans_peak_and_lands(landed):
    best = improve(CASE.task, "peak_torque", landed.p)
    assert best.converged and best.starts == 1
    motion = replay(CASE.task, best.p)
    # Landed as tightly as the multistart's optima (the polish's h_tol, 1e-9), by a check
    # that shares no code with the kernel (its own integration error is ~1e-8).
    assert motion.h < 1e-6
    assert best.value < landed.peak_abs_tau_a
    assert motion.peak_abs_tau_a == pytest.approx(best.value, rel=1e-2)


def test_improve_follows_a_recovery_from_rest_as_the_push_grows():
    # The continuation of benchmarks/study_recovery_library.py: the least-peak recovery
    # from the target at rest with the elbow at 0.1 rad/s, the start of one at 0.15 rad/s.
    family, limits = Family(4, 0.1, 8.0), Limits(tau_max=3.0)
    qd = CASE.task.qd

    def at(v):
        return Task("pendubot", CASE.task.params, qd, qd, 2.0, dq0=(0.0, v))

    first = optimal_search(at(0.1), "peak_torque", family=family, limits=limits,
                           settings=QUICK)
    nearby = improve(at(0.15), "peak_torque", first.p, family, limits)
    assert first.value <= 3.0 and nearby.value <= 3.0
    motion = replay(at(0.15), nearby.p)
    assert np.abs(motion.residuals).max() < 1e-6
    assert np.abs(motion.dq[0]).tolist() == pytest.approx([0.0, 0.15])


def test_improve_reports_a_start_that_does_not_land():
    # From rest with every beta zero nothing moves, and in 5 SLSQP iterations the arm
    # cannot be brought 1.9 - 0.94 rad: not landed, said so, value inf.
    p = np.zeros(9)
    p[:3] = 0.05
    best = improve(CASE.task, "peak_torque", p, iterations=5)
    assert not best.converged and best.value == np.inf
    assert best.message.startswith("did not land: h = ")


@pytest.mark.parametrize(("kwargs", "culprit"), [
    ({"objective": "least"}, "unknown objective 'least'"),
    ({"objective": "time"}, "needs tau_max"),
    ({"p": np.zeros(5)}, "the family's 9 parameters"),
    ({"iterations": 0}, "iterations must be an integer >= 1"),
])
def test_improve_refuses_bad_arguments(kwargs, culprit):
    arguments = {"task": CASE.task, "objective": "peak_torque",
                 "p": [1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804]}
    with pytest.raises(ValueError, match=culprit):
        improve(**{**arguments, **kwargs})


def test_a_richer_family_plans_and_its_plan_file_holds_it(tmp_path):
    from ptlum.planner import load_plan, save_plan
    from ptlum.smc import reference_from_plan

    plan = plan_task(CASE.task, objective="effort", family=Family(5, 0.1), settings=QUICK)
    assert (len(plan.rho), len(plan.beta), plan.min_ramp) == (5, 15, 0.1)
    path = save_plan(plan, tmp_path / "k5.json")
    again = load_plan(path)
    assert np.array_equal(again.p, plan.p) and again.family == Family(5, 0.1)
    reference = reference_from_plan(again)
    q, _, _ = reference.active([CASE.tf])
    assert q[0] == pytest.approx(CASE.qd[0], abs=1e-6)


def test_no_plan_within_the_bound_names_the_best_h_and_peak():
    with pytest.raises(PlanningError, match=r"tau_max = 0.05 N m \(best plan needs .*best h"):
        plan_task(CASE.task, objective="effort", tau_max=0.05, settings=QUICK)


@pytest.mark.parametrize(("kwargs", "culprit"), [
    ({"objective": "fastest"}, "unknown objective 'fastest'"),
    ({"objective": "time"}, "needs tau_max"),
    ({"objective": "effort", "method": "pso"}, "method 'pso' searches for objective 'land'"),
    ({"family": Family(6, 0.25)}, r"too short for 6 orders .* must exceed"),
    ({"objective": "effort", "settings": {"refine": 9}}, "'refine' .* at most 'landed_starts'"),
])
def test_bad_planner_arguments_name_the_culprit(kwargs, culprit):
    with pytest.raises(UsageError, match=culprit):
        plan_task(CASE.task, **kwargs)
