"""Replay the paper's Table 3 through the corrected model: the proof that the errata hold.

The passive joint is integrated from the underactuated constraint (docs/constraint.md)
with scipy's DOP853 at tight tolerance; the planner's compiled kernel is tested
against the same reference in its own tests.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ptlum.experiments.paper import paper_case
from ptlum.planner import basis
from ptlum.plant import dynamics

# docs/errata.md, Table 3 replayed: q_a(tf), q_p(tf), dq_p(tf), h, peak |tau_a|.
REPLAY = {
    "sim1_pp": (2.0088, 0.9387, -0.0039, 0.0064, 2.45),
    "sim1_pa": (14.1175, -2.0042, 0.0, 0.0167, 9.59),
    "sim2_pp": (2.0094, 0.9388, -0.0009, 0.0027, 14.87),
    "sim2_pa": (14.1170, -2.0044, 0.0, 0.0164, 39.89),
    "sim3_pp": (0.5673, 1.1492, -0.0013, 0.0048, 20.58),
    "sim3_pa": (-0.5232, 0.7996, 0.0, 0.0035, 0.45),
}


def replay(case, samples=6001):
    p = np.asarray(case.table3)
    a, pas, tf = case.system.active, case.system.passive, case.tf

    def active(t):
        t = np.atleast_1d(t)
        return (basis.position(p, t, tf, case.q0[a]), basis.velocity(p, t, tf),
                basis.acceleration(p, t, tf))

    def joint_arrays(t, q_p, dq_p):
        q_a, dq_a, ddq_a = active(t)
        q = np.empty((len(q_a), 2))
        dq = np.empty_like(q)
        q[:, a], q[:, pas], dq[:, a], dq[:, pas] = q_a, q_p, dq_a, dq_p
        return q, dq, ddq_a

    def passive_acceleration(q, dq, ddq_a):
        mass = dynamics.mass_matrix(case.params, q)
        h = dynamics.bias(case.params, q, dq)
        return -(mass[:, pas, a] * ddq_a + h[:, pas]) / mass[:, pas, pas]

    rhs = case.task.constraint_rhs(p)
    solution = solve_ivp(rhs, (0.0, tf), [case.q0[pas], 0.0], method="DOP853", rtol=1e-11,
                         atol=1e-12, dense_output=True, max_step=0.01)
    t = np.linspace(0.0, tf, samples)
    q_p, dq_p = solution.sol(t)
    q, dq, ddq_a = joint_arrays(t, q_p, dq_p)
    ddq = np.empty_like(q)
    ddq[:, a], ddq[:, pas] = ddq_a, passive_acceleration(q, dq, ddq_a)
    tau = dynamics.inverse_dynamics(case.params, q, dq, ddq)
    return q[-1, a], q_p[-1], dq_p[-1], tau


@pytest.mark.parametrize("name", sorted(REPLAY))
def test_table3_lands_where_notes_say(name):
    case = paper_case(name)
    q_a_end, q_p_end, dq_p_end, tau = replay(case)
    expected_qa, expected_qp, expected_dqp, expected_h, expected_tau = REPLAY[name]
    a, pas = case.system.active, case.system.passive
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
