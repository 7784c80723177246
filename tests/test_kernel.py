"""The compiled passive-joint kernel against scipy DOP853 and against the holonomy."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ptlum.experiments.paper import case_names, paper_case
from ptlum.planner import acrobot_passive_at_rest, basis, kernel
from ptlum.planner.task import Task
from ptlum.plant import dynamics

RNG = np.random.default_rng(2024)


def reference_end(task: Task, p) -> np.ndarray:
    """(q_p, dq_p)(tf) by DOP853 at rtol 1e-12, restarted at every breakpoint."""
    rhs, tf = task.constraint_rhs(p), task.tf
    y = np.array([task.q_p0, 0.0])
    edges = basis.breakpoints(p, tf)
    for left, right in zip(edges[:-1], edges[1:], strict=True):
        if right - left > 1e-12:
            y = solve_ivp(rhs, (left, right), y, method="DOP853", rtol=1e-12,
                          atol=1e-12).y[:, -1]
    return y


def _random(task, count):
    lower, upper = basis.bounds(task.tf)
    return lower + (upper - lower) * RNG.random((count, 9))


@pytest.mark.parametrize("name", list(case_names()))
def test_kernel_matches_dop853(name):
    # Issue 3 item 2: within 1e-7 for every preset's Table 3 vector and random vectors of
    # the domain (one per case keeps the suite fast; benchmarks sweep more).
    task = paper_case(name).task
    swarm = np.vstack([paper_case(name).table3, _random(task, 1)])
    result = kernel.evaluate_swarm(task, swarm)
    for row, p in zip(result.residuals, swarm, strict=True):
        q_end, dq_end = reference_end(task, p)
        assert abs(row[1] + task.q_pd - q_end) < 1e-7
        assert abs(row[2] - dq_end) < 1e-7


@pytest.mark.parametrize(("name", "h"), [("sim1_pp", 0.0064), ("sim1_pa", 0.0167),
                                         ("sim2_pp", 0.0027), ("sim2_pa", 0.0164),
                                         ("sim3_pp", 0.0048), ("sim3_pa", 0.0035)])
def test_table3_gives_the_fitness_of_notes(name, h):
    # docs/errata.md prints h to 4 decimals: +-5e-5.
    case = paper_case(name)
    residuals, fitness = kernel.swarm_fitness(case.task, [case.table3])
    assert fitness[0] == pytest.approx(h, abs=5e-5)
    assert fitness[0] == pytest.approx(np.abs(residuals[0]).sum(), rel=1e-15)


@pytest.mark.parametrize("name", ["sim1_pa", "sim3_pa"])
def test_acrobot_passive_angle_follows_the_holonomy(name):
    # From rest p1 = 0, so q1 = q10 - int m12/m11 dq2 at every instant, whatever p.
    case = paper_case(name)
    task = case.task
    for p in np.vstack([case.table3, _random(task, 2)]):
        motion = kernel.passive_trajectory(task, p, np.linspace(0.0, task.tf, 7))
        for q1, q2 in motion.q[1:]:
            assert q1 == pytest.approx(acrobot_passive_at_rest(case.params, case.q0, q2),
                                       abs=1e-9)
        momentum = dynamics.momentum(case.params, motion.q, motion.dq)[:, 0]
        assert np.max(np.abs(momentum)) < 1e-9
        # the passive joint ends at rest whenever the active one does
        assert abs(kernel.swarm_fitness(task, [p])[0][0, 2]) < 1e-9


def test_method_is_sixth_order():
    # Halving the step divides the error by about 2^6 = 64 when the grid keeps the
    # breakpoints (a grid that ignored them would show order 2 to 3).
    task = paper_case("sim2_pp").task
    p = np.array(paper_case("sim2_pp").table3)
    exact = reference_end(task, p)
    errors = [abs(kernel.evaluate_swarm(task, [p], step, max_turn=10.0).residuals[0, 1]
                  + task.q_pd - exact[0]) for step in (0.1, 0.05)]
    assert errors[0] / errors[1] > 30.0


def test_trajectory_agrees_with_swarm_and_inverse_dynamics():
    case = paper_case("sim1_pp")
    task = case.task
    motion = kernel.passive_trajectory(task, case.table3)
    result = kernel.evaluate_swarm(task, [case.table3])
    assert motion.q[-1, 1] == pytest.approx(result.residuals[0, 1] + task.q_pd, abs=1e-8)
    tau = dynamics.inverse_dynamics(case.params, motion.q, motion.dq, motion.ddq)
    assert np.allclose(tau[:, 0], motion.tau_a, atol=1e-10)
    assert np.max(np.abs(tau[:, 1])) < 1e-10          # the passive joint gets no torque
    # docs/errata.md: peak |tau_a| 2.45 N m, passive peak 5.05 rad/s (printed rounded)
    assert np.abs(motion.tau_a).max() == pytest.approx(2.45, abs=0.005)
    assert np.abs(motion.dq[:, 1]).max() == pytest.approx(5.05, abs=0.005)
    assert result.peak_abs_tau_a[0] == pytest.approx(2.45, abs=0.02)


def test_bad_swarms_are_rejected():
    task = paper_case("sim1_pp").task
    with pytest.raises(ValueError, match=r"K \+ K\(K\+1\)/2 entries \(9 for the paper"):
        kernel.evaluate_swarm(task, np.zeros((2, 8)))
    with pytest.raises(ValueError, match="max_step"):
        kernel.evaluate_swarm(task, [paper_case("sim1_pp").table3], max_step=math.nan)


def test_the_kernel_integrates_any_number_of_orders():
    # A K = 5 vector against DOP853 on the plain numpy right-hand side.
    task = paper_case("sim1_pp").task
    family = basis.Family(orders=5, min_ramp=0.1)
    lower, upper = family.bounds(task.tf)
    p = lower + (upper - lower) * np.random.default_rng(11).random(family.n_params)
    p[5:] *= 0.3     # a moderate motion
    result = kernel.evaluate_swarm(task, [p], max_step=1e-3)
    reference = solve_ivp(task.constraint_rhs(p), (0.0, task.tf), [task.q_p0, 0.0],
                          method="DOP853", rtol=1e-12, atol=1e-12,
                          t_eval=[task.tf]).y[:, -1]
    assert result.residuals[0, 1] + task.q_pd == pytest.approx(reference[0], abs=1e-7)
    assert result.residuals[0, 2] == pytest.approx(reference[1], abs=1e-7)
    # The effort is the integral of tau_a^2 of the planned motion.
    motion = kernel.passive_trajectory(task, p, np.linspace(0, task.tf, 30001))
    assert result.effort[0] == pytest.approx(np.trapezoid(motion.tau_a ** 2, motion.t),
                                             rel=1e-4)
