"""Compiled passive-joint kernel: the fitness of a whole swarm in one call.

Given the active joint's motion in closed form (:mod:`planner.basis`), the passive
joint follows the underactuated constraint (``docs/constraint.md``),

    ddq_p = -(M_pa(q) ddq_a + H_p(q, dq)) / M_pp(q),

a two-state ODE in (q_p, dq_p). The kernel integrates it with a fixed-step
explicit Runge-Kutta method of order 6 (Butcher's seven-stage method) on a grid
that contains every breakpoint of the basis (``docs/basis.md``: the jerk of the
active joint jumps there, and a step straddling a jump would drop the method to
order 2 or 3). Between breakpoints each interval is split into equal steps no
longer than ``max_step``.

Why numba: the work is a tight scalar loop per particle (a few hundred steps,
seven stages, six basis functions) that numpy cannot vectorise across particles
without losing the per-particle grid; compiled with ``cache=True`` the code is
built once per machine and loaded from disk by later processes.

Along the way the kernel also records the peak |tau_a| (inverse dynamics at every
grid node) and the peak |dq| of both joints, so that the search can price the
torque and speed limits at no extra integration cost.

Why the module is long (about 1100 lines): the compiled functions must sit in one
module for numba's on-disk cache and inlining; the forward sensitivities (of the end
state, the effort and the peaks) are integrated by the same steps and share their stage
bookkeeping; the model's joint friction and its step rule live in the same functions;
and the Python front (swarm evaluation, sensitivities, trajectories, warm-up) belongs
with them.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numba
import numpy as np

from ptlum.plant.friction import COULOMB_VELOCITY

from . import basis
from .task import Task

__all__ = [
    "DEFAULT_MAX_STEP",
    "REFERENCE_MAX_STEP",
    "DEFAULT_MAX_TURN",
    "SwarmEvaluation",
    "Trajectory",
    "swarm_fitness",
    "evaluate_swarm",
    "Sensitivities",
    "evaluate_sensitivities",
    "passive_trajectory",
    "reference_times",
    "warm_up",
]

#: Largest step of the search grid (s). With the order-6 method and breakpoints on the
#: grid this keeps |q_p(tf)| and |dq_p(tf)| within about 3e-8 of DOP853 at rtol 1e-12 on the
#: paper's cases and on random vectors of the domain (tests/test_kernel.py holds 1e-7).
DEFAULT_MAX_STEP = 0.0125
#: Step used for the reported trajectory and its peak torque and velocities (s).
REFERENCE_MAX_STEP = 1e-3
#: Largest rotation of either joint per step (rad): the steps shrink where the arm is fast,
#: so that the error stays near the same level on every particle.
DEFAULT_MAX_TURN = 0.1

# Butcher's seven-stage sixth-order explicit Runge-Kutta method (Butcher 1964).
# The stage times, for the record: the stepping uses their distinct values, _C_UNIQUE.
_C = np.array([0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0 / 3.0, 0.5, 0.5, 1.0])
_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 3.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 2.0 / 3.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 12.0, 1.0 / 3.0, -1.0 / 12.0, 0.0, 0.0, 0.0],
    [-1.0 / 16.0, 9.0 / 8.0, -3.0 / 16.0, -3.0 / 8.0, 0.0, 0.0],
    [0.0, 9.0 / 8.0, -3.0 / 8.0, -3.0 / 4.0, 0.5, 0.0],
    [9.0 / 44.0, -9.0 / 11.0, 63.0 / 44.0, 18.0 / 11.0, 0.0, -16.0 / 11.0],
])
_B = np.array([11.0 / 120.0, 0.0, 27.0 / 40.0, 27.0 / 40.0, -4.0 / 15.0, -4.0 / 15.0,
               11.0 / 120.0])
# Distinct stage times of the method, and which of them each stage uses.
_C_UNIQUE = np.array([0.0, 1.0 / 3.0, 2.0 / 3.0, 0.5, 1.0])
_STAGE_SOURCE = np.array([0, 1, 2, 1, 3, 3, 4])
# Layout of Task.constants(); the last four are the model's joint friction (0: none).
(_TF, _A_COEF, _B_COEF, _D_COEF, _QA0, _QP0, _QAD, _QPD, _PASSIVE, _DQA0, _DECAY, _DQP0,
 _B_ACTIVE, _CF_ACTIVE, _B_PASSIVE, _CF_PASSIVE) = range(16)
#: The smooth Coulomb law's velocity scale (rad/s), as in ptlum.plant.friction.
_COULOMB_VELOCITY = COULOMB_VELOCITY
#: The shortest step the Coulomb law may ask for (s), so that the steps cannot stall.
_COULOMB_MIN_STEP = 1e-5
#: The least passive acceleration (rad/s^2) the Coulomb step rule assumes near rest.
_COULOMB_LEAST_RATE = 3.0


# The bases are described by two arrays, ``order`` and ``index`` (k and i of each V_ki,
# basis.basis_layout(K)); the vector p holds K plateaus, then one beta per basis.
@numba.njit(cache=True)
def _segment(j, p, tf, order, index):
    """Start s, end e and ramp time T of basis j (``docs/basis.md``)."""
    k = order[j]
    seg = tf / k
    return (index[j] - 1) * seg, index[j] * seg, 0.5 * (seg - p[k - 1])


@numba.njit(cache=True, fastmath=False)
def _active(p, t, tf, order, index):
    """Closed-form (q_a - q_a0, dq_a, ddq_a) at time t (``docs/basis.md``)."""
    area_sum = 0.0
    vel = 0.0
    acc = 0.0
    n_rho = order[-1]
    for j in range(order.shape[0]):
        s, e, ramp = _segment(j, p, tf, order, index)
        rho = p[order[j] - 1]
        beta = p[n_rho + j]
        if t < s:
            continue
        if t <= s + ramp:
            x = math.pi * (t - s) / ramp
            sx = math.sin(x)
            vel += beta * 0.5 * (1.0 - math.cos(x))
            acc += beta * 0.5 * math.pi / ramp * sx
            area_sum += beta * (0.5 * (t - s) - 0.5 * ramp / math.pi * sx)
        elif t < e - ramp:
            vel += beta
            area_sum += beta * (0.5 * ramp + (t - s - ramp))
        elif t <= e:
            y = math.pi * (t - e + ramp) / ramp
            sy = math.sin(y)
            vel += beta * 0.5 * (1.0 + math.cos(y))
            acc -= beta * 0.5 * math.pi / ramp * sy
            area_sum += beta * (0.5 * ramp + rho + 0.5 * (t - e + ramp)
                                + 0.5 * ramp / math.pi * sy)
        else:
            area_sum += beta * (ramp + rho)
    return area_sum, vel, acc


@numba.njit(cache=True)
def _start_term(consts, t):
    """(offset, dq_a, ddq_a) of a moving start's term at time t (basis.start_term); zero
    for a start at rest, so that rest-to-rest motions stay bit for bit what they were."""
    velocity = consts[_DQA0]
    if velocity == 0.0:
        return 0.0, 0.0, 0.0
    decay = consts[_DECAY]
    if t >= decay:
        return 0.5 * velocity * decay, 0.0, 0.0
    x = math.pi * t / decay
    sx = math.sin(x)
    return (velocity * (0.5 * t + 0.5 * decay / math.pi * sx),
            0.5 * velocity * (1.0 + math.cos(x)), -0.5 * velocity * math.pi / decay * sx)


@numba.njit(cache=True)
def _nodes_of(p, consts, order, index):
    """The breakpoints of one vector and, for a moving start, the end of its start term."""
    times = _grid_breakpoints(p, consts[_TF], order, index)
    if consts[_DQA0] == 0.0:
        return times
    return np.sort(np.append(times, min(consts[_DECAY], consts[_TF])))


@numba.njit(cache=True)
def _friction(dq, b, cf):
    """The friction a joint opposes to the motion, b dq + cf tanh(dq / v) (N m), and its
    derivative with respect to dq (``ptlum.plant.friction``)."""
    shape = math.tanh(dq / _COULOMB_VELOCITY)
    return b * dq + cf * shape, b + cf * (1.0 - shape * shape) / _COULOMB_VELOCITY


@numba.njit(cache=True)
def _has_friction(consts):
    return (consts[_B_ACTIVE] != 0.0 or consts[_CF_ACTIVE] != 0.0
            or consts[_B_PASSIVE] != 0.0 or consts[_CF_PASSIVE] != 0.0)


@numba.njit(cache=True)
def _passive_accel(qa, dqa, ddqa, qp, dqp, consts):
    """ddq_p from the underactuated constraint, and the active torque tau_a
    (``docs/model.md``, ``docs/constraint.md``); with the model's joint friction, the
    passive joint's is part of its balance and the active joint's adds to tau_a. Without
    friction the arithmetic is the frictionless one, operation for operation."""
    a = consts[_A_COEF]
    b = consts[_B_COEF]
    d = consts[_D_COEF]
    friction = _has_friction(consts)
    if consts[_PASSIVE] == 1.0:  # Pendubot: q1 active, q2 passive
        c2 = math.cos(qp)
        s2 = math.sin(qp)
        m11 = a + 2.0 * b * c2
        m12 = d + b * c2
        coupling = m12 * ddqa + b * s2 * dqa * dqa
        if friction:
            coupling += _friction(dqp, consts[_B_PASSIVE], consts[_CF_PASSIVE])[0]
        ddqp = -coupling / d
        tau = m11 * ddqa + m12 * ddqp - b * s2 * (dqp * dqp + 2.0 * dqa * dqp)
    else:  # Acrobot: q2 active, q1 passive
        c2 = math.cos(qa)
        s2 = math.sin(qa)
        m11 = a + 2.0 * b * c2
        m12 = d + b * c2
        coupling = m12 * ddqa - b * s2 * (dqa * dqa + 2.0 * dqp * dqa)
        if friction:
            coupling += _friction(dqp, consts[_B_PASSIVE], consts[_CF_PASSIVE])[0]
        ddqp = -coupling / m11
        tau = m12 * ddqp + d * ddqa + b * s2 * dqp * dqp
    if friction:
        tau += _friction(dqa, consts[_B_ACTIVE], consts[_CF_ACTIVE])[0]
    return ddqp, tau


@numba.njit(cache=True)
def _friction_step(consts, max_step):
    """``max_step``, shortened where the passive joint's friction is stiff.

    Near rest the smooth Coulomb law is a viscous one of slope cf / v (v = 0.01 rad/s):
    the passive velocity then decays at a rate up to (b + cf / v) / M_pp, and an explicit
    step must stay below the inverse of that rate to be stable and accurate.
    """
    rate = consts[_B_PASSIVE] + consts[_CF_PASSIVE] / _COULOMB_VELOCITY
    if rate == 0.0:
        return max_step
    a = consts[_A_COEF]
    b = consts[_B_COEF]
    d = consts[_D_COEF]
    inertia = d if consts[_PASSIVE] == 1.0 else a - 2.0 * abs(b)   # the least M_pp
    return min(max_step, inertia / rate)


@numba.njit(cache=True)
def _coulomb_step(max_step, dqp, ddqp, cf_passive):
    """``max_step``, shortened while the passive velocity is near zero under Coulomb
    friction.

    The law's tanh turns over within a few v (0.01 rad/s) of velocity, and a step that
    crosses that turn in one go drops the method's order: near zero, a step may change
    dq_p by about v at most, at the current |ddq_p| or at least _COULOMB_LEAST_RATE (the
    acceleration at the start of a motion, or at a reversal, is no guide to the next
    step's). On the paper's arm this keeps q_p(tf), dq_p(tf) within about 2e-7 of DOP853
    at the default step, for about twice the frictionless cost. Elsewhere, and without
    Coulomb friction, the step is ``max_step``.
    """
    if cf_passive == 0.0:
        return max_step
    rate = max(abs(ddqp), _COULOMB_LEAST_RATE)
    if abs(dqp) > 10.0 * _COULOMB_VELOCITY + rate * max_step:
        return max_step
    return min(max_step, max(_COULOMB_MIN_STEP, _COULOMB_VELOCITY / rate))


@numba.njit(cache=True)
def _grid_breakpoints(p, tf, order, index):
    """Sorted breakpoints of one parameter vector (segment ends and ramp ends)."""
    n_basis = order.shape[0]
    times = np.empty(4 * n_basis + 2)
    n = 0
    for j in range(n_basis):
        s, e, ramp = _segment(j, p, tf, order, index)
        times[n] = s
        times[n + 1] = s + ramp
        times[n + 2] = e - ramp
        times[n + 3] = e
        n += 4
    times[n] = 0.0
    times[n + 1] = tf
    for m in range(times.shape[0]):
        times[m] = min(max(times[m], 0.0), tf)
    return np.sort(times)


@numba.njit(cache=True)
def _interval_setup(p, tf, t0, t1, piece, ramp, seg_start, seg_end, cs, sn, order, index):
    """Which piece of each basis covers the interval [t0, t1] (between two breakpoints
    no basis changes piece), and cos/sin of each ramp's phase at t0."""
    mid = 0.5 * (t0 + t1)
    for j in range(order.shape[0]):
        s, e, T = _segment(j, p, tf, order, index)
        seg_start[j] = s
        seg_end[j] = e
        ramp[j] = T
        if mid < s:
            piece[j] = 0
        elif mid <= s + T:
            piece[j] = 1
            x = math.pi * (t0 - s) / T
            cs[j] = math.cos(x)
            sn[j] = math.sin(x)
        elif mid < e - T:
            piece[j] = 2
        elif mid <= e:
            piece[j] = 3
            y = math.pi * (t0 - e + T) / T
            cs[j] = math.cos(y)
            sn[j] = math.sin(y)
        else:
            piece[j] = 4


@numba.njit(cache=True)
def _basis_partials(kind, beta, T, rho, tau, seg_start, seg_end, c, s):
    """Derivatives of one basis' (offset, dq_a, ddq_a) at time tau with respect to its beta
    and to its order's plateau rho (``docs/optimal.md``); c, s: cos/sin of the ramp's
    phase at tau (ramps only). Returns the beta triple, then the rho triple."""
    if kind == 0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if kind == 2:
        return tau - seg_start - 0.5 * T, 1.0, 0.0, 0.25 * beta, 0.0, 0.0
    if kind == 4:
        return T + rho, 0.0, 0.0, 0.5 * beta, 0.0, 0.0
    # A ramp: the phase grows from 0 to pi over T = (tf/k - rho) / 2, so dT/drho = -1/2.
    if kind == 1:
        x = math.pi * (tau - seg_start) / T
        off_b = 0.5 * (tau - seg_start) - 0.5 * T / math.pi * s
        vel_b = 0.5 * (1.0 - c)
        acc_b = 0.5 * math.pi / T * s
        off_r = beta * (s - x * c) / (4.0 * math.pi)
        vel_r = beta * x * s / (4.0 * T)
        acc_r = beta * math.pi / (4.0 * T * T) * (s + x * c)
    else:
        y = math.pi * (tau - seg_end + T) / T
        off_b = 0.5 * T + rho + 0.5 * (tau - seg_end + T) + 0.5 * T / math.pi * s
        vel_b = 0.5 * (1.0 + c)
        acc_b = -0.5 * math.pi / T * s
        off_r = beta * (0.5 - (s + (math.pi - y) * c) / (4.0 * math.pi))
        vel_r = beta * s * (math.pi - y) / (4.0 * T)
        acc_r = beta * math.pi / (4.0 * T * T) * (c * (math.pi - y) - s)
    return off_b, vel_b, acc_b, off_r, vel_r, acc_r


@numba.njit(cache=True)
def _active_at_stages(p, consts, t, dt, piece, ramp, seg_start, seg_end, cs, sn, rot_c,
                      rot_s, last_dt, start, act, order, dact):
    """Active (offset, dq_a, ddq_a) at the method's distinct stage times into act (5, 3).

    Row 0 (c = 0) is copied from ``start`` (the previous step's c = 1 row). The ramps'
    phases grow linearly in time, so their cos/sin at the stage times follow from those
    at t by rotation; the rotations are recomputed only when dt changes. On return
    cs/sn hold the phases at t + dt. Returns the dt the rotations belong to.

    With a non-empty ``dact`` (5, 3, n) the same rows get the derivatives with respect to
    each parameter; row 0 is the previous step's row 4, except at the first step of an
    interval (``last_dt`` < 0), where a basis may have changed piece and the derivative
    of ddq_a with respect to rho jumps, so it is computed afresh.
    """
    act[0, 0] = start[0]
    act[0, 1] = start[1]
    act[0, 2] = start[2]
    n_basis = order.shape[0]
    n_rho = order[-1]
    gradient = dact.shape[2] > 0
    first_u = 1
    if gradient:
        if last_dt < 0.0:
            first_u = 0
        else:
            dact[0, :, :] = dact[4, :, :]
        for u in range(first_u, 5):
            dact[u, :, :] = 0.0
    if dt != last_dt:
        for j in range(n_basis):
            if piece[j] == 1 or piece[j] == 3:
                for u in range(1, 5):
                    delta = math.pi * _C_UNIQUE[u] * dt / ramp[j]
                    rot_c[j, u] = math.cos(delta)
                    rot_s[j, u] = math.sin(delta)
    for u in range(first_u, 5):
        tau = t + _C_UNIQUE[u] * dt
        area_sum = 0.0
        vel = 0.0
        acc = 0.0
        for j in range(n_basis):
            kind = piece[j]
            if kind == 0:
                continue
            k = order[j]
            beta = p[n_rho + j]
            T = ramp[j]
            c = 0.0
            s = 0.0
            if kind == 2:
                vel += beta
                area_sum += beta * (0.5 * T + (tau - seg_start[j] - T))
            elif kind == 4:
                area_sum += beta * (T + p[k - 1])
            else:
                if u == 0:
                    c = cs[j]
                    s = sn[j]
                else:
                    c = cs[j] * rot_c[j, u] - sn[j] * rot_s[j, u]
                    s = sn[j] * rot_c[j, u] + cs[j] * rot_s[j, u]
                if kind == 1:
                    vel += beta * 0.5 * (1.0 - c)
                    acc += beta * 0.5 * math.pi / T * s
                    area_sum += beta * (0.5 * (tau - seg_start[j]) - 0.5 * T / math.pi * s)
                else:
                    vel += beta * 0.5 * (1.0 + c)
                    acc -= beta * 0.5 * math.pi / T * s
                    area_sum += beta * (0.5 * T + p[k - 1] + 0.5 * (tau - seg_end[j] + T)
                                        + 0.5 * T / math.pi * s)
            if gradient:
                ob, vb, ab, orr, vr, ar = _basis_partials(kind, beta, T, p[k - 1], tau,
                                                          seg_start[j], seg_end[j], c, s)
                dact[u, 0, n_rho + j] = ob
                dact[u, 1, n_rho + j] = vb
                dact[u, 2, n_rho + j] = ab
                dact[u, 0, k - 1] += orr
                dact[u, 1, k - 1] += vr
                dact[u, 2, k - 1] += ar
        if u > 0:
            extra_q, extra_dq, extra_ddq = _start_term(consts, tau)
            act[u, 0] = area_sum + extra_q
            act[u, 1] = vel + extra_dq
            act[u, 2] = acc + extra_ddq
    for j in range(n_basis):
        if piece[j] == 1 or piece[j] == 3:
            c = cs[j] * rot_c[j, 4] - sn[j] * rot_s[j, 4]
            sn[j] = sn[j] * rot_c[j, 4] + cs[j] * rot_s[j, 4]
            cs[j] = c
    return dt


@numba.njit(cache=True)
def _passive_partials(qa, dqa, ddqa, qp, dqp, ddqp, consts):
    """Partial derivatives of ddq_p and of tau_a (through ddq_p too) with respect to
    (q_a, dq_a, ddq_a, q_p, dq_p), at a point where ddq_p is already known."""
    a = consts[_A_COEF]
    b = consts[_B_COEF]
    d = consts[_D_COEF]
    friction = _has_friction(consts)
    if consts[_PASSIVE] == 1.0:  # Pendubot: the passive angle q2 sets the inertia
        c2 = math.cos(qp)
        s2 = math.sin(qp)
        m11 = a + 2.0 * b * c2
        m12 = d + b * c2
        f_qa = 0.0
        f_dqa = -2.0 * b * s2 * dqa / d
        f_ddqa = -m12 / d
        f_qp = (b * s2 * ddqa - b * c2 * dqa * dqa) / d
        f_dqp = 0.0
        if friction:
            f_dqp = -_friction(dqp, consts[_B_PASSIVE], consts[_CF_PASSIVE])[1] / d
        t_qa = 0.0
        t_dqa = -2.0 * b * s2 * dqp
        t_ddqa = m11
        t_qp = (-2.0 * b * s2 * ddqa - b * s2 * ddqp
                - b * c2 * (dqp * dqp + 2.0 * dqa * dqp))
        t_dqp = -2.0 * b * s2 * (dqp + dqa)
    else:  # Acrobot: the active angle q2 sets the inertia
        c2 = math.cos(qa)
        s2 = math.sin(qa)
        m11 = a + 2.0 * b * c2
        m12 = d + b * c2
        coupling = m12 * ddqa - b * s2 * (dqa * dqa + 2.0 * dqp * dqa)
        f_dqp = 2.0 * b * s2 * dqa / m11
        if friction:
            force, slope = _friction(dqp, consts[_B_PASSIVE], consts[_CF_PASSIVE])
            coupling += force
            f_dqp -= slope / m11
        f_qa = (-(-b * s2 * ddqa - b * c2 * (dqa * dqa + 2.0 * dqp * dqa)) * m11
                - coupling * 2.0 * b * s2) / (m11 * m11)
        f_dqa = 2.0 * b * s2 * (dqa + dqp) / m11
        f_ddqa = -m12 / m11
        f_qp = 0.0
        t_qa = -b * s2 * ddqp + b * c2 * dqp * dqp
        t_dqa = 0.0
        t_ddqa = d
        t_qp = 0.0
        t_dqp = 2.0 * b * s2 * dqp
    if friction:
        t_dqa += _friction(dqa, consts[_B_ACTIVE], consts[_CF_ACTIVE])[1]
    # tau_a depends on ddq_p with the factor m12.
    return (f_qa, f_dqa, f_ddqa, f_qp, f_dqp, t_qa + m12 * f_qa, t_dqa + m12 * f_dqa,
            t_ddqa + m12 * f_ddqa, t_qp + m12 * f_qp, t_dqp + m12 * f_dqp)


@numba.njit(cache=True)
def _rk_step(dt, qp, dqp, consts, act, k_q, k_dq, dact, sq, sdq, ks_q, ks_dq):
    """One step of the order-6 method from (q_p, dq_p) with the active motion ``act``.

    With n > 0 parameters (``dact`` (5, 3, n)), the forward sensitivities sq, sdq (n,) of
    (q_p, dq_p) take the same step, in place (stage work arrays ks_q, ks_dq (7, n)).
    """
    qa0 = consts[_QA0]
    n = dact.shape[2]
    for stage in range(7):
        yq = qp
        ydq = dqp
        for m in range(stage):
            yq += dt * _A[stage, m] * k_q[m]
            ydq += dt * _A[stage, m] * k_dq[m]
        u = _STAGE_SOURCE[stage]
        qa = qa0 + act[u, 0]
        ddqp, _ = _passive_accel(qa, act[u, 1], act[u, 2], yq, ydq, consts)
        k_q[stage] = ydq
        k_dq[stage] = ddqp
        if n > 0:
            f_qa, f_dqa, f_ddqa, f_qp, f_dqp, _, _, _, _, _ = _passive_partials(
                qa, act[u, 1], act[u, 2], yq, ydq, ddqp, consts)
            for i in range(n):
                y_q = sq[i]
                y_dq = sdq[i]
                for m in range(stage):
                    y_q += dt * _A[stage, m] * ks_q[m, i]
                    y_dq += dt * _A[stage, m] * ks_dq[m, i]
                ks_q[stage, i] = y_dq
                ks_dq[stage, i] = (f_qp * y_q + f_dqp * y_dq + f_qa * dact[u, 0, i]
                                   + f_dqa * dact[u, 1, i] + f_ddqa * dact[u, 2, i])
    new_q = qp
    new_dq = dqp
    for stage in range(7):
        new_q += dt * _B[stage] * k_q[stage]
        new_dq += dt * _B[stage] * k_dq[stage]
    for i in range(n):
        for stage in range(7):
            sq[i] += dt * _B[stage] * ks_q[stage, i]
            sdq[i] += dt * _B[stage] * ks_dq[stage, i]
    return new_q, new_dq


@numba.njit(cache=True)
def _next_step(t, end, qp_speed, qa_speed, max_step, max_turn):
    """Step length: at most ``max_step`` and at most ``max_turn`` rad of joint rotation
    (the error of a fixed step grows with the speed), shortened to land on ``end``
    without leaving a sliver of a last step."""
    speed = abs(qp_speed) + abs(qa_speed)
    dt = max_step
    if speed * dt > max_turn:
        dt = max_turn / speed
    remaining = end - t
    if remaining <= dt * (1.0 + 1e-9):
        return remaining
    if remaining < 2.0 * dt:
        return 0.5 * remaining
    return dt


@numba.njit(cache=True)
def _torque_sensitivity(act, dact, u, qp, dqp, ddqp, sq, sdq, consts, dtau):
    """d tau_a / dp into ``dtau`` at stage row u of the active motion, the passive state
    (q_p, dq_p, ddq_p) and its sensitivities (sq, sdq) at the same time."""
    _, _, _, _, _, t_qa, t_dqa, t_ddqa, t_qp, t_dqp = _passive_partials(
        consts[_QA0] + act[u, 0], act[u, 1], act[u, 2], qp, dqp, ddqp, consts)
    for i in range(dtau.shape[0]):
        dtau[i] = (t_qa * dact[u, 0, i] + t_dqa * dact[u, 1, i] + t_ddqa * dact[u, 2, i]
                   + t_qp * sq[i] + t_dqp * sdq[i])


@numba.njit(cache=True)
def _integrate(p, consts, nodes, max_step, max_turn, out, order, index, dout, grad):
    """Integrate one particle from 0 through every node (breakpoints included).

    Fills ``out`` (len(nodes), 4) with q_p, dq_p, ddq_p, tau_a at each node (unless
    ``out`` has no rows) and returns (q_p(tf), dq_p(tf), peak |tau_a|, peak |dq_a|,
    peak |dq_p|, effort) over every step's end, the effort being the integral of
    tau_a^2 by the trapezoid rule on the steps.

    With ``grad`` of shape (6, n) the forward sensitivities are integrated alongside:
    ``grad`` gets the derivatives of q_p(tf), dq_p(tf), the effort and the three peaks
    (|tau_a|, |dq_a|, |dq_p|, each at the step end where it is reached) with respect to
    the n parameters, and ``dout`` (len(nodes), 3, n) those of tau_a, dq_a and dq_p at
    the nodes. ``grad`` with no columns: values only, at the cost of the values alone.
    """
    tf = consts[_TF]
    qa0 = consts[_QA0]
    max_step = _friction_step(consts, max_step)
    cf_passive = consts[_CF_PASSIVE]
    record = out.shape[0] > 0
    k_q = np.empty(7)
    k_dq = np.empty(7)
    act = np.empty((5, 3))
    start = np.empty(3)
    n_basis = order.shape[0]
    piece = np.empty(n_basis, dtype=np.int64)
    ramp = np.empty(n_basis)
    seg_start = np.empty(n_basis)
    seg_end = np.empty(n_basis)
    cs = np.zeros(n_basis)
    sn = np.zeros(n_basis)
    rot_c = np.zeros((n_basis, 5))
    rot_s = np.zeros((n_basis, 5))
    n = grad.shape[1]
    dact = np.zeros((5, 3, n))
    sq = np.zeros(n)
    sdq = np.zeros(n)
    ks_q = np.empty((7, n))
    ks_dq = np.empty((7, n))
    dtau = np.zeros(n)  # d tau_a / dp at the current step's end (0 at rest at t = 0)
    deffort = np.zeros(n)
    # The peaks' derivatives: the derivative of |.| where each peak is reached (a peak at
    # the start, where the state does not depend on p, has none).
    dtop = np.zeros((3, n))
    qp = consts[_QP0]
    dqp = consts[_DQP0]
    offset, dqa, ddqa = _active(p, 0.0, tf, order, index)
    extra_q, extra_dq, extra_ddq = _start_term(consts, 0.0)
    offset += extra_q
    dqa += extra_dq
    ddqa += extra_ddq
    start[0] = offset
    start[1] = dqa
    start[2] = ddqa
    ddqp, tau = _passive_accel(qa0 + offset, dqa, ddqa, qp, dqp, consts)
    top_tau = abs(tau)
    top_dqa = abs(dqa)
    top_dqp = abs(dqp)
    effort = 0.0
    if record:
        out[0, 0] = qp
        out[0, 1] = dqp
        out[0, 2] = ddqp
        out[0, 3] = tau
    if n > 0 and record:
        dout[0, :, :] = 0.0
    for m in range(nodes.shape[0] - 1):
        t = nodes[m]
        end = nodes[m + 1]
        if end - t > 1e-12:
            _interval_setup(p, tf, t, end, piece, ramp, seg_start, seg_end, cs, sn, order,
                            index)
            last_dt = -1.0
            while t < end:
                dt = _next_step(t, end, dqp, start[1],
                                _coulomb_step(max_step, dqp, ddqp, cf_passive), max_turn)
                fresh = last_dt < 0.0
                last_dt = _active_at_stages(p, consts, t, dt, piece, ramp, seg_start, seg_end,
                                            cs, sn, rot_c, rot_s, last_dt, start, act, order,
                                            dact)
                if n > 0 and fresh:
                    # The interval's own d tau_a / dp at its start: it jumps at a ramp end,
                    # and the trapezoid over this interval needs the value from the right.
                    _torque_sensitivity(act, dact, 0, qp, dqp, ddqp, sq, sdq, consts, dtau)
                qp, dqp = _rk_step(dt, qp, dqp, consts, act, k_q, k_dq, dact, sq, sdq, ks_q,
                                   ks_dq)
                t = end if end - (t + dt) <= 1e-12 else t + dt
                start[0] = act[4, 0]
                start[1] = act[4, 1]
                start[2] = act[4, 2]
                previous_tau = tau
                ddqp, tau = _passive_accel(qa0 + start[0], start[1], start[2], qp, dqp,
                                           consts)
                effort += 0.5 * dt * (previous_tau * previous_tau + tau * tau)
                new_tau = abs(tau) > top_tau
                new_dqa = abs(start[1]) > top_dqa
                new_dqp = abs(dqp) > top_dqp
                top_tau = max(top_tau, abs(tau))
                top_dqa = max(top_dqa, abs(start[1]))
                top_dqp = max(top_dqp, abs(dqp))
                if n > 0:
                    for i in range(n):
                        deffort[i] += dt * previous_tau * dtau[i]
                    _torque_sensitivity(act, dact, 4, qp, dqp, ddqp, sq, sdq, consts, dtau)
                    for i in range(n):
                        deffort[i] += dt * tau * dtau[i]
                    if new_tau:
                        sign = 1.0 if tau > 0.0 else -1.0
                        for i in range(n):
                            dtop[0, i] = sign * dtau[i]
                    if new_dqa:
                        sign = 1.0 if start[1] > 0.0 else -1.0
                        for i in range(n):
                            dtop[1, i] = sign * dact[4, 1, i]
                    if new_dqp:
                        sign = 1.0 if dqp > 0.0 else -1.0
                        for i in range(n):
                            dtop[2, i] = sign * sdq[i]
        if record:
            out[m + 1, 0] = qp
            out[m + 1, 1] = dqp
            out[m + 1, 2] = ddqp
            out[m + 1, 3] = tau
            if n > 0:
                for i in range(n):
                    dout[m + 1, 0, i] = dtau[i]
                    dout[m + 1, 1, i] = dact[4, 1, i]
                    dout[m + 1, 2, i] = sdq[i]
    for i in range(n):
        grad[0, i] = sq[i]
        grad[1, i] = sdq[i]
        grad[2, i] = deffort[i]
        grad[3, i] = dtop[0, i]
        grad[4, i] = dtop[1, i]
        grad[5, i] = dtop[2, i]
    return qp, dqp, top_tau, top_dqa, top_dqp, effort


@numba.njit(cache=True)
def _swarm(P, consts, max_step, max_turn, residuals, h, peak_tau, peak_dq, effort, order,
           index):
    """Integrate every particle; fill residuals (N,3), h (N,), peaks (N,), (N,2), and
    effort (N,)."""
    passive = int(consts[_PASSIVE])
    active = 1 - passive
    no_record = np.empty((0, 4))
    no_dout = np.empty((0, 3, 0))
    no_grad = np.empty((6, 0))
    for n in range(P.shape[0]):
        p = P[n]
        nodes = _nodes_of(p, consts, order, index)
        qp, dqp, top_tau, top_dqa, top_dqp, work = _integrate(
            p, consts, nodes, max_step, max_turn, no_record, order, index, no_dout, no_grad)
        h[n] = _residuals(p, consts, qp, dqp, residuals[n], order, index)
        peak_tau[n] = top_tau
        peak_dq[n, active] = top_dqa
        peak_dq[n, passive] = top_dqp
        effort[n] = work


@numba.njit(cache=True)
def _merge_nodes(t, breaks):
    """Sorted union of the sample times t and the sorted breakpoints (0 first), with the
    index of each sample time in it; times closer than 1e-12 s count as one."""
    nodes = np.empty(t.shape[0] + breaks.shape[0] + 1)
    pick = np.empty(t.shape[0], dtype=np.int64)
    nodes[0] = 0.0
    n = 1
    i = 0
    j = 0
    while i < t.shape[0] or j < breaks.shape[0]:
        take_t = j >= breaks.shape[0] or (i < t.shape[0] and t[i] <= breaks[j])
        value = t[i] if take_t else breaks[j]
        if value - nodes[n - 1] > 1e-12:
            nodes[n] = value
            n += 1
        if take_t:
            pick[i] = n - 1
            i += 1
        else:
            j += 1
    return nodes[:n], pick


@numba.njit(cache=True)
def _sensitivities(p, consts, t, max_step, max_turn, order, index):
    """Values and forward sensitivities of one vector; samples at the times t."""
    tf = consts[_TF]
    n = p.shape[0]
    nodes, pick = _merge_nodes(t, _nodes_of(p, consts, order, index))
    out = np.empty((nodes.shape[0], 4))
    dout = np.empty((nodes.shape[0], 3, n))
    grad = np.empty((6, n))
    qp, dqp, top_tau, top_dqa, top_dqp, effort = _integrate(p, consts, nodes, max_step,
                                                            max_turn, out, order, index,
                                                            dout, grad)
    peaks = np.array([top_tau, top_dqa, top_dqp])
    residuals = np.empty(3)
    _residuals(p, consts, qp, dqp, residuals, order, index)
    jacobian = np.empty((3, n))
    # q_a(tf) - q_a0 = sum_j beta_j (T_j + rho_k) with T_j = (tf/k - rho_k) / 2.
    n_rho = order[-1]
    jacobian[0, :n_rho] = 0.0
    for j in range(order.shape[0]):
        k = order[j]
        jacobian[0, n_rho + j] = 0.5 * (tf / k + p[k - 1])
        jacobian[0, k - 1] += 0.5 * p[n_rho + j]
    jacobian[1, :] = grad[0, :]
    jacobian[2, :] = grad[1, :]
    samples = np.empty((t.shape[0], 3))
    dsamples = np.empty((t.shape[0], 3, n))
    for m in range(t.shape[0]):
        row = pick[m]
        samples[m, 0] = out[row, 3]
        samples[m, 1] = _active(p, t[m], tf, order, index)[1] + _start_term(consts, t[m])[1]
        samples[m, 2] = out[row, 1]
        dsamples[m] = dout[row]
    return residuals, jacobian, effort, grad[2].copy(), samples, dsamples, peaks, \
        grad[3:].copy()


@numba.njit(cache=True)
def _residuals(p, consts, qp, dqp, row, order, index):
    """Fill ``row`` with the three residuals at tf; return h, their absolute sum."""
    tf = consts[_TF]
    offset, _, _ = _active(p, tf, tf, order, index)
    offset += _start_term(consts, tf)[0]
    row[0] = consts[_QA0] + offset - consts[_QAD]
    row[1] = qp - consts[_QPD]
    row[2] = dqp
    return abs(row[0]) + abs(row[1]) + abs(row[2])


@dataclass(frozen=True)
class SwarmEvaluation:
    """What the kernel returns for a swarm of N parameter vectors.

    Attributes
    ----------
    residuals : ndarray, shape (N, 3)
        [q_a(tf) - q_ad, q_p(tf) - q_pd, dq_p(tf)].
    h : ndarray, shape (N,)
        Fitness, the sum of the absolute residuals (Eq. 13).
    peak_abs_tau_a : ndarray, shape (N,)
        Peak |tau_a| over the search grid's nodes (N m).
    peak_abs_dq : ndarray, shape (N, 2)
        Peak |dq1|, |dq2| over the nodes (rad/s).
    effort : ndarray, shape (N,)
        Integral of tau_a^2 over the motion (N^2 m^2 s), trapezoid rule on the grid.
    """

    residuals: np.ndarray
    h: np.ndarray
    peak_abs_tau_a: np.ndarray
    peak_abs_dq: np.ndarray
    effort: np.ndarray


def _check_steps(max_step, max_turn) -> None:
    for name, value in (("max_step", max_step), ("max_turn", max_turn)):
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be finite and > 0, got {value!r}")


def _as_swarm(task: Task, P) -> np.ndarray:
    P = basis.check_parameters(P, task.tf)
    if P.ndim != 2:
        raise ValueError(f"a swarm must have shape (N, n_params), got {P.shape}")
    return np.ascontiguousarray(P, dtype=np.float64)


def _layout(n_params: int) -> tuple[np.ndarray, np.ndarray]:
    return basis.basis_layout(basis.orders_of(n_params))


def evaluate_swarm(task: Task, P, max_step: float = DEFAULT_MAX_STEP,
                   max_turn: float = DEFAULT_MAX_TURN) -> SwarmEvaluation:
    """Integrate the passive joint for every parameter vector of a swarm.

    Parameters
    ----------
    task : Task
    P : array_like, shape (N, n)
        Parameter vectors [rho1..K, b11, b21, ...] of one K (the paper's: n = 9).
    max_step : float, default DEFAULT_MAX_STEP
        Largest integration step between breakpoints (s).
    max_turn : float, default DEFAULT_MAX_TURN
        Largest joint rotation per step (rad): fast particles take shorter steps.

    Returns
    -------
    SwarmEvaluation

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> task = Task("pendubot", arm, (2.8, 1.9), (2.01, 0.94), 3.0)
    >>> table3 = [1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804]
    >>> result = evaluate_swarm(task, [table3])
    >>> round(float(result.h[0]), 4)
    0.0064
    """
    P = _as_swarm(task, P)
    _check_steps(max_step, max_turn)
    n = P.shape[0]
    residuals = np.empty((n, 3))
    h = np.empty(n)
    peak_tau = np.empty(n)
    peak_dq = np.empty((n, 2))
    effort = np.empty(n)
    _swarm(P, task.constants(), float(max_step), float(max_turn), residuals, h, peak_tau, peak_dq,
           effort, *_layout(P.shape[1]))
    return SwarmEvaluation(residuals, h, peak_tau, peak_dq, effort)


def swarm_fitness(task: Task, P, max_step: float = DEFAULT_MAX_STEP,
                  max_turn: float = DEFAULT_MAX_TURN):
    """Residuals and fitness of a swarm in one compiled call.

    Parameters
    ----------
    task : Task
    P : array_like, shape (N, n)
    max_step : float, default DEFAULT_MAX_STEP
    max_turn : float, default DEFAULT_MAX_TURN

    Returns
    -------
    residuals : ndarray, shape (N, 3)
    h : ndarray, shape (N,)

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> task = Task("acrobot", PlantParams(1.0, 1.0, 1.0, 1.0, 0.0833, 0.0833), (0.36, 0.92),
    ...             (0.8, -0.52), 3.0)   # the paper's Simulation III, Acrobot
    >>> table3 = [1.889, 0.401, 0.061, -0.152, -0.31, -1.02, -0.241, 0.523, 0.081]
    >>> residuals, h = swarm_fitness(task, [table3])
    >>> residuals.shape, round(float(h[0]), 4)
    ((1, 3), 0.0035)
    """
    result = evaluate_swarm(task, P, max_step, max_turn)
    return result.residuals, result.h


@dataclass(frozen=True)
class Trajectory:
    """The planned motion of both joints on a time grid.

    Attributes
    ----------
    t : ndarray, shape (T,)
    q, dq, ddq : ndarray, shape (T, 2)
        Joint angles, velocities, accelerations [joint 1, joint 2].
    tau_a : ndarray, shape (T,)
        Active torque by inverse dynamics (N m); the passive torque is zero.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau_a: np.ndarray


def _nodes_through(task: Task, p: np.ndarray, t: np.ndarray, max_step: float) -> np.ndarray:
    """Integration nodes through 0, the sample times ``t`` and the breakpoints of ``p``
    (a moving start's included), each gap split into equal steps no longer than
    ``max_step``."""
    anchors = np.unique(np.concatenate([[0.0], t, task.breakpoints(p)]))
    # All gaps at once (a Python loop over 5000 sample times costs ~40 ms).
    gaps = np.diff(anchors)
    steps = np.maximum(1, np.ceil(gaps / max_step - 1e-9).astype(np.int64))
    owner = np.repeat(np.arange(gaps.size), steps)
    within = np.arange(owner.size) - np.repeat(np.cumsum(steps) - steps, steps) + 1
    inner = anchors[owner] + gaps[owner] * (within / steps[owner])
    inner[np.cumsum(steps) - 1] = anchors[1:]  # land every anchor exactly
    return np.concatenate([anchors[:1], inner])


def _sample_times(tf: float, t, step: float) -> np.ndarray:
    """``t`` checked (finite, non-decreasing, within [0, tf]), or a grid of ``step``."""
    if t is None:
        return np.linspace(0.0, tf, int(math.ceil(tf / step - 1e-9)) + 1)
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise ValueError("sample times must be a finite, non-decreasing 1-D array")
    if t.size and (t[0] < 0.0 or t[-1] > tf):
        raise ValueError(f"sample times must lie in [0, tf = {tf}]")
    return t


@dataclass(frozen=True)
class Sensitivities:
    """One vector's values and their derivatives (:func:`evaluate_sensitivities`).

    Attributes
    ----------
    residuals : ndarray, shape (3,)
        [q_a(tf) - q_ad, q_p(tf) - q_pd, dq_p(tf)].
    residuals_jacobian : ndarray, shape (3, n)
    effort : float
        Integral of tau_a^2 (N^2 m^2 s), trapezoid rule on the steps.
    effort_gradient : ndarray, shape (n,)
    peak_abs_tau_a : float
        Peak |tau_a| over every step's end (N m).
    t : ndarray, shape (S,)
        The sample times (s).
    tau_a, dq_a, dq_p : ndarray, shape (S,)
        Active torque (N m) and joint velocities (rad/s) at the sample times.
    tau_a_jacobian, dq_a_jacobian, dq_p_jacobian : ndarray, shape (S, n)
    peaks : ndarray, shape (3,)
        Peak |tau_a|, |dq_a|, |dq_p| over every step's end (the search's limits).
    peaks_jacobian : ndarray, shape (3, n)
        Their derivatives, at the step end where each is reached (one-sided where two
        step ends tie).
    """

    residuals: np.ndarray
    residuals_jacobian: np.ndarray
    effort: float
    effort_gradient: np.ndarray
    peak_abs_tau_a: float
    t: np.ndarray
    tau_a: np.ndarray
    dq_a: np.ndarray
    dq_p: np.ndarray
    tau_a_jacobian: np.ndarray
    dq_a_jacobian: np.ndarray
    dq_p_jacobian: np.ndarray
    peaks: np.ndarray
    peaks_jacobian: np.ndarray


def evaluate_sensitivities(task: Task, p, t=None, max_step: float = DEFAULT_MAX_STEP,
                           max_turn: float = DEFAULT_MAX_TURN) -> Sensitivities:
    """Residuals, effort and samples of one vector, with their derivatives.

    The forward sensitivities of the passive state with respect to every parameter are
    integrated with the state, by the same order-6 steps (``docs/optimal.md``): the
    derivatives cost about two evaluations, where finite differences cost n + 1. They
    are the derivatives of the exact motion, which the grid's values follow within its
    integration error.

    Parameters
    ----------
    task : Task
    p : array_like, shape (n,)
        A parameter vector of any K.
    t : array_like, shape (S,), optional
        Sample times in [0, tf] (grid nodes); default a grid of step ``max_step``.
    max_step, max_turn : float
        As in :func:`evaluate_swarm`.

    Returns
    -------
    Sensitivities

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> task = Task("pendubot", arm, (2.8, 1.9), (2.01, 0.94), 3.0)
    >>> table3 = [1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804]
    >>> result = evaluate_sensitivities(task, table3)
    >>> result.residuals_jacobian.shape, result.tau_a_jacobian.shape
    ((3, 9), (241, 9))
    """
    _check_steps(max_step, max_turn)
    p = np.ascontiguousarray(basis.check_parameters(p, task.tf), dtype=np.float64)
    if p.ndim != 1:
        raise ValueError("evaluate_sensitivities takes one parameter vector")
    tf = task.tf
    t = np.ascontiguousarray(_sample_times(tf, t, max_step))
    (residuals, jacobian, effort, effort_gradient, samples, dsamples, peaks,
     peaks_jacobian) = _sensitivities(p, task.constants(), t, float(max_step),
                                      float(max_turn), *_layout(p.shape[0]))
    return Sensitivities(residuals, jacobian, float(effort), effort_gradient, float(peaks[0]), t,
                         samples[:, 0], samples[:, 1], samples[:, 2], dsamples[:, 0],
                         dsamples[:, 1], dsamples[:, 2], peaks, peaks_jacobian)


def reference_times(p, tf: float, task: Task | None = None) -> np.ndarray:
    """The times where a plan is measured: the 1 ms reference grid and every breakpoint
    (with ``task``, a moving start's too: :meth:`Task.breakpoints`).

    The torque has a kink at a breakpoint (the jerk jumps there), and its peak is often
    one; a grid alone would miss it by up to a percent with short ramps.

    Examples
    --------
    >>> table3 = [1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804]
    >>> reference_times(table3, 3.0).size      # 3001 grid times and 1 breakpoint off it
    3002
    """
    grid = np.linspace(0.0, tf, int(math.ceil(tf / REFERENCE_MAX_STEP - 1e-9)) + 1)
    return np.union1d(grid, basis.breakpoints(p, tf) if task is None else task.breakpoints(p))


def passive_trajectory(task: Task, p, t=None, max_step: float = REFERENCE_MAX_STEP,
                       max_turn: float = DEFAULT_MAX_TURN) -> Trajectory:
    """Both joints' motion for one parameter vector, sampled at the times ``t``.

    The integration grid is the union of ``t``, the breakpoints and a subdivision
    no coarser than ``max_step``, so the samples are as accurate as the grid.

    Parameters
    ----------
    task : Task
    p : array_like, shape (n,)
        A parameter vector of any K.
    t : array_like, shape (T,), optional
        Sample times in [0, tf], increasing; default a grid of step ``max_step``.
    max_step : float, default REFERENCE_MAX_STEP
    max_turn : float, default DEFAULT_MAX_TURN
        Largest joint rotation per integration step (rad).

    Returns
    -------
    Trajectory

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> task = Task("pendubot", arm, (2.8, 1.9), (2.01, 0.94), 3.0)
    >>> table3 = [1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804]
    >>> motion = passive_trajectory(task, table3)
    >>> round(float(motion.q[-1, 1]), 4)
    0.9387
    """
    _check_steps(max_step, max_turn)
    p = basis.check_parameters(p, task.tf)
    if p.ndim != 1:
        raise ValueError("passive_trajectory takes one parameter vector")
    tf = task.tf
    t = _sample_times(tf, t, max_step)
    nodes = _nodes_through(task, p, t, max_step)
    out = np.empty((nodes.size, 4))
    _integrate(np.ascontiguousarray(p), task.constants(), nodes, float(max_step),
               float(max_turn), out, *_layout(p.shape[0]), np.empty((0, 3, 0)), np.empty((6, 0)))
    pick = np.searchsorted(nodes, t)
    sampled = out[pick]
    active, passive = task.system.active, task.system.passive
    q = np.empty((t.size, 2))
    dq = np.empty((t.size, 2))
    ddq = np.empty((t.size, 2))
    q[:, active], dq[:, active], ddq[:, active] = task.active_motion(p, t, checked=True)
    q[:, passive] = sampled[:, 0]
    dq[:, passive] = sampled[:, 1]
    ddq[:, passive] = sampled[:, 2]
    return Trajectory(t, q, dq, ddq, sampled[:, 3].copy())


_compile_seconds: float | None = None


def warm_up() -> float:
    """Compile (or load from the on-disk cache) every kernel; return the seconds it took.

    Returns
    -------
    float
        Wall time of the first calls; a later call in the same process returns the
        time measured the first time.

    Examples
    --------
    >>> warm_up() >= 0.0
    True
    """
    global _compile_seconds
    if _compile_seconds is None:
        from ptlum.plant import PlantParams

        start = time.perf_counter()
        # Any arm and any vector of the domain compile the same machine code.
        arm = PlantParams(1.0, 1.0, 1.0, 1.0, 0.1, 0.1)
        for system in ("pendubot", "acrobot"):
            task = Task(system, arm, (0.0, 0.0), (1.0, 1.0), 3.0)
            p = np.mean(basis.bounds(task.tf), axis=0)
            evaluate_swarm(task, [p])
            passive_trajectory(task, p, [0.0, task.tf], max_step=0.5)
        _compile_seconds = time.perf_counter() - start
    return _compile_seconds

