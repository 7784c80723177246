"""Replay the paper's Table 3 through the corrected model: the proof that the errata hold.

The passive joint is integrated from the underactuated constraint (docs/constraint.md)
with scipy's DOP853 at tight tolerance (ptlum.planner.replay, which shares no code with
the kernel); the planner's compiled kernel is tested against the same reference in its
own tests.
"""

import numpy as np
import pytest

from ptlum.experiments.paper import paper_case
from ptlum.planner.replay import replay

# docs/errata.md, Table 3 replayed: q_a(tf), q_p(tf), dq_p(tf), h, peak |tau_a|.
REPLAY = {
    "sim1_pp": (2.0088, 0.9387, -0.0039, 0.0064, 2.45),
    "sim1_pa": (14.1175, -2.0042, 0.0, 0.0167, 9.59),
    "sim2_pp": (2.0094, 0.9388, -0.0009, 0.0027, 14.87),
    "sim2_pa": (14.1170, -2.0044, 0.0, 0.0164, 39.89),
    "sim3_pp": (0.5673, 1.1492, -0.0013, 0.0048, 20.58),
    "sim3_pa": (-0.5232, 0.7996, 0.0, 0.0035, 0.45),
}


@pytest.mark.parametrize("name", sorted(REPLAY))
def test_table3_lands_where_notes_say(name):
    case = paper_case(name)
    motion = replay(case.task, case.table3)
    a, pas = case.system.active, case.system.passive
    q_a_end, q_p_end, dq_p_end, tau = motion.q[-1, a], motion.q[-1, pas], motion.dq[-1, pas], \
        motion.tau
    expected_qa, expected_qp, expected_dqp, expected_h, expected_tau = REPLAY[name]
    # The table prints 4 decimals: 1e-3 rad is the tolerance, far below the
    # 0.4 rad that the printed m11 erratum or 0.57 rad that sim2_pp's printed J2 gives.
    assert abs(q_a_end - expected_qa) <= 1e-3
    assert abs(q_p_end - expected_qp) <= 1e-3
    assert abs(dq_p_end - expected_dqp) <= 1e-3
    h = abs(q_a_end - case.qd[a]) + abs(q_p_end - case.qd[pas]) + abs(dq_p_end)
    assert abs(h - expected_h) <= 1e-3
    # The passive joint needs no torque along the planned motion (the constraint holds) ...
    assert np.max(np.abs(tau[:, pas])) <= 1e-9
    # ... and the active joint's peak, sampled at 0.5 ms, matches the printed 2 decimals.
    assert abs(np.max(np.abs(tau[:, a])) - expected_tau) <= 0.05
    assert np.max(np.abs(tau[:, a])) < case.tau_bound
