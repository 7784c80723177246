"""Plans from a moving state (a re-plan mid-motion): the active joint starts at its
measured velocity, the passive joint from its measured angle and velocity, and the plan
still lands; rest-to-rest plans are untouched."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import quad

from ptlum.experiments.paper import paper_case
from ptlum.planner import basis, kernel, plan_task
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
