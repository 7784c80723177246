"""Plans from a moving state (a re-plan mid-motion): the active joint starts at its
measured velocity, the passive joint from its measured angle and velocity, and the plan
still lands; rest-to-rest plans are untouched."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import quad

from ptlum.errors import UsageError
from ptlum.experiments.paper import paper_case
from ptlum.planner import PlanningError, basis, kernel, plan_task
from ptlum.planner.reachable import UnreachableTargetError
from ptlum.planner.replay import replay
from ptlum.planner.task import Task


def _midway(case: str, at: float = 1.0):
    """The case's landed plan, and the state its planned motion passes at ``at`` s: the
    task of re-planning the remaining 3 - at seconds from there."""
    paper = paper_case(case)
    plan = plan_task(paper.task, tau_max=paper.tau_bound,
                     snap_to_reachable=paper.config.snap_to_reachable)
    task = replace(paper.task, qd=tuple(plan.qd))
    motion = kernel.passive_trajectory(task, plan.p, [at])
    return replace(task, q0=tuple(motion.q[0]), dq0=tuple(motion.dq[0]), tf=3.0 - at), paper


def test_the_start_term_integrates_to_its_displacement():
    offset, dq, ddq = basis.start_term(np.array([0.0, 0.1, 0.3, 0.5]), 1.7, 0.3)
    assert dq[0] == 1.7 and ddq[0] == 0.0 and dq[-1] == 0.0
    for t, q in zip([0.1, 0.3, 0.5], offset[1:], strict=True):
        # quad, told where the term ends (its kink), integrates the velocity to 1e-12.
        area = quad(lambda s: float(basis.start_term([s], 1.7, 0.3)[1][0]), 0.0, t,
                    points=[0.3] if t > 0.3 else None, epsabs=1e-13)[0]
        assert q == pytest.approx(area, abs=1e-12)


@pytest.mark.parametrize("case", ["sim1_pp", "sim3_pp", "sim1_pa"])
def test_a_plan_from_a_moving_state_lands(case):
    moving, paper = _midway(case)
    assert moving.moving and abs(moving.dq_a0) > 0.3
    plan = plan_task(moving, tau_max=paper.tau_bound)
    assert plan.converged and plan.fitness <= 1e-6
    # An independent integrator (DOP853, the plant's inverse dynamics) agrees that it
    # starts at the measured state and lands.
    motion = replay(moving, plan.p)
    assert motion.h < 1e-6
    assert motion.dq[0].tolist() == pytest.approx(list(moving.dq0), abs=1e-12)
    assert motion.q[0].tolist() == pytest.approx(list(moving.q0), abs=1e-12)
    assert motion.peak_abs_tau_a <= paper.tau_bound * (1 + 1e-3)


def test_the_kernel_integrates_a_moving_start_as_the_reference_integrator_does():
    moving, _ = _midway("sim1_pp")
    plan = plan_task(moving, tau_max=3.0)
    t = np.linspace(0.0, moving.tf, 201)
    compiled = kernel.passive_trajectory(moving, plan.p, t)
    reference = replay(moving, plan.p, samples=201)
    assert np.abs(compiled.q - reference.q).max() < 1e-7
    assert np.abs(compiled.tau_a - reference.tau[:, 0]).max() < 1e-5


def test_an_acrobot_start_with_momentum_cannot_stop_and_is_refused():
    moving, _ = _midway("sim1_pa")
    pushed = replace(moving, dq0=(moving.dq0[0] + 0.1, moving.dq0[1]))
    with pytest.raises(UnreachableTargetError, match="momentum p1 .* conserved"):
        plan_task(pushed)


@pytest.mark.parametrize(("kwargs", "culprit"), [
    ({"dq0": (0.0, np.inf)}, "dq0"), ({"dq0": (1.0,)}, "dq0"),
    ({"decay": 0.0}, "decay"), ({"decay": 5.0}, "decay")])
def test_bad_moving_starts_name_the_culprit(kwargs, culprit):
    arm = paper_case("sim1_pp").params
    with pytest.raises(ValueError, match=culprit):
        Task("pendubot", arm, (2.8, 1.9), (2.01, 0.94), 3.0, **kwargs)


def test_moving_the_betas_onto_a_displacement_is_the_nearest_point_within_the_bounds():
    family = basis.Family(orders=3, min_ramp=0.1)
    lower, upper = family.bounds(2.0)
    rng = np.random.default_rng(4)
    pool = lower + (upper - lower) * rng.random((200, lower.size))
    points, reached = basis.with_displacement(pool, 2.0, 1.3, family)
    ends = np.array([basis.position(p, [2.0], 2.0)[0] for p in points[reached]])
    assert reached.mean() > 0.9 and np.abs(ends - 1.3).max() < 1e-12
    assert np.all(points >= lower) and np.all(points <= upper)
    assert np.array_equal(points[:, :3], pool[:, :3])          # the rhos are kept
    # Nearest: no other point of the same rhos on the hyperplane within the bounds is
    # closer (random such points, made by moving random betas onto it).
    for i in np.flatnonzero(reached)[:20]:
        others = np.repeat(pool[i:i + 1], 50, axis=0)
        others[:, 3:] = lower[3:] + (upper[3:] - lower[3:]) * rng.random((50, 6))
        others, ok = basis.with_displacement(others, 2.0, 1.3, family)
        nearest = np.linalg.norm(points[i] - pool[i])
        assert np.all(np.linalg.norm(others[ok] - pool[i], axis=1) >= nearest - 1e-12)
    # Beyond what the betas can reach with those rhos: flagged.
    _, beyond = basis.with_displacement(pool[:5], 2.0, 100.0, family)
    assert not beyond.any()


def test_the_acrobot_projection_lands_a_moving_start_within_the_bound():
    moving, paper = _midway("sim1_pa")
    snapped = dict(snap_to_reachable=True, snap_tolerance=np.inf,
                   family=basis.Family(orders=3, min_ramp=0.1))
    bound = 0.85 * paper.tau_bound
    plan = plan_task(moving, method="projection", tau_max=bound, **snapped)
    assert plan.converged and plan.fitness <= 1e-6 and plan.peak_abs_tau_a <= bound
    # Any motion that lands q2 lands q1 on the curve: the first batch of 64 random
    # points sufficed, where the polish spends hundreds of evaluations.
    assert plan.evaluations <= 64
    assert plan_task(moving, tau_max=bound, **snapped).evaluations > 64
    motion = replay(replace(moving, qd=tuple(plan.qd)), plan.p)
    assert motion.h < 1e-6 and motion.peak_abs_tau_a <= bound * (1 + 1e-3)


def test_the_projection_without_its_polish_returns_the_least_excess():
    """With starts = 0 a projection none of whose points keeps the bound polishes none:
    it returns the landing motion of least excess, for the caller to take or refuse."""
    moving, paper = _midway("sim1_pa")
    snapped = dict(snap_to_reachable=True, snap_tolerance=np.inf,
                   family=basis.Family(orders=3, min_ramp=0.1))
    bound = 1.0                 # N m: no motion of the remaining 2 s keeps it
    with pytest.raises(PlanningError, match="no plan within tau_max") as unpolished:
        plan_task(moving, method="projection", tau_max=bound, settings={"starts": 0},
                  **snapped)
    plan = unpolished.value.plan
    assert plan.converged and plan.fitness <= 1e-6 and plan.peak_abs_tau_a > bound
    # The whole pool of 256 points was drawn, and nothing after it.
    assert plan.evaluations <= 256
    motion = replay(replace(moving, qd=tuple(plan.qd)), plan.p)
    assert motion.h < 1e-6
    with pytest.raises(PlanningError) as polished:
        plan_task(moving, method="projection", tau_max=bound, settings={"starts": 1},
                  **snapped)
    assert polished.value.plan.evaluations > plan.evaluations
    # The least: the same pool (same seed) has no motion within 0.1 % below its peak,
    # or the projection would have taken that one.
    with pytest.raises(PlanningError) as below:
        plan_task(moving, method="projection", tau_max=plan.peak_abs_tau_a * 0.999,
                  settings={"starts": 0}, **snapped)
    assert below.value.plan.peak_abs_tau_a == plan.peak_abs_tau_a


def test_a_projection_with_no_reachable_point_is_a_planning_error():
    """A re-plan after a stop can ask the active joint for more than the family can move
    it in the time left: no projected point exists, and without a polish there is no plan
    at all. That is a PlanningError (the re-plan is refused), not a crash."""
    moving, paper = _midway("sim1_pa", at=2.3)
    family = basis.Family(orders=3, min_ramp=0.1)
    far = replace(moving, qd=(moving.qd[0], moving.q0[1] + 40.0))  # 40 rad in 0.7 s
    _, reached = basis.with_displacement(
        np.random.default_rng(0).uniform(*family.bounds(far.tf), size=(64, family.n_params)),
        far.tf, far.q_ad - far.q_a0, family)
    assert not reached.any()
    with pytest.raises(PlanningError, match="takes the active joint to its target"):
        plan_task(far, method="projection", settings={"starts": 0}, family=family,
                  snap_to_reachable=True, snap_tolerance=np.inf)


def test_the_projection_refuses_the_pendubot():
    moving, paper = _midway("sim1_pp")
    with pytest.raises(UsageError, match="Acrobot only"):
        plan_task(moving, method="projection", tau_max=paper.tau_bound)
