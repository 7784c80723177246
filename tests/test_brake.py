"""The brake (ptlum.planner.brake): a swing of the active joint that leaves a moving passive
joint at rest, checked by the independent replay (DOP853, no code shared with the kernel)."""

import numpy as np
import pytest

from ptlum.planner import Family, Task
from ptlum.planner.brake import plan_brake
from ptlum.planner.replay import replay
from ptlum.plant import PlantParams

SIM1 = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
FAMILY = Family(orders=3, min_ramp=0.1)
TARGET = (2.01, 0.94)
#: sim1_pp's torque margin: 0.85 of its 3 N m, what the supervisor holds a brake to.
MARGIN = 2.55


@pytest.mark.parametrize("q0, dq0", [
    ((2.01, 2.0), (0.0, 1.2)),          # pushed at rest: the elbow coasting
    ((2.01, 0.94), (0.0, -0.6)),
    ((1.5, 0.3), (1.0, 1.5)),           # pushed in motion: the shoulder moving too
])
def test_a_brake_leaves_both_joints_at_rest(q0, dq0):
    pushed = Task("pendubot", SIM1, q0, TARGET, 1.0, dq0=dq0)
    brake = plan_brake(pushed, FAMILY, tau_max=MARGIN)
    assert brake is not None
    replayed = replay(brake.task, brake.vector)
    # The kernel's root is at |dq_p| < 1e-9 on its own grid; the replay's tolerance
    # (rtol 1e-11) leaves the two within 1e-7 of each other.
    assert abs(replayed.dq[-1, 1]) < 1e-6
    assert replayed.dq[-1, 0] == 0.0 and np.abs(replayed.dq[0] - dq0).max() < 1e-12
    # Where it says the joints stop, and the torque it says (the replay's grid is finer
    # than the kernel's nodes, so its peak may be slightly higher).
    assert np.abs(replayed.q[-1] - brake.q_end).max() < 1e-6
    assert replayed.peak_abs_tau_a <= MARGIN * 1.01
    assert brake.peak_abs_tau_a <= MARGIN


def test_slack_takes_a_brake_that_stops_nearer_the_target():
    pushed = Task("pendubot", SIM1, (2.01, 0.94), TARGET, 1.0, dq0=(0.0, 1.2))
    shortest = plan_brake(pushed, FAMILY, tau_max=MARGIN)
    nearer = plan_brake(pushed, FAMILY, tau_max=MARGIN, slack=0.3)

    def distance(brake):
        return np.abs(np.subtract(brake.q_end, TARGET)).max()

    assert distance(nearer) <= distance(shortest)
    assert shortest.task.tf <= nearer.task.tf <= shortest.task.tf + 0.3 + 1e-9


def test_no_brake_where_none_exists():
    # Within a torque bound no swing can meet.
    pushed = Task("pendubot", SIM1, (2.01, 2.0), TARGET, 1.0, dq0=(0.0, 1.2))
    assert plan_brake(pushed, FAMILY, tau_max=0.05) is None
    # The Acrobot's passive shoulder keeps its momentum p1 = m11 dq1 + m12 dq2 whatever the
    # elbow does, so a shoulder moving with the elbow at rest (p1 != 0) cannot be stopped.
    arm = PlantParams(1.0, 1.0, 1.0, 1.0, 0.0833, 0.0833)
    coasting = Task("acrobot", arm, (0.36, 0.92), (0.8, -0.52), 1.0, dq0=(0.5, 0.0))
    assert plan_brake(coasting, FAMILY) is None
