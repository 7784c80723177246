"""An independent replay of a planned motion: a check that shares no code with the kernel.

:func:`replay` integrates the passive joint from the underactuated constraint with
scipy's DOP853 at tight tolerances (``docs/constraint.md``), takes the active joint's
motion from the closed-form basis, and prices the torque by the plant model's inverse
dynamics (:func:`ptlum.plant.dynamics.inverse_dynamics`, plus the task's joint friction,
:mod:`ptlum.plant.friction`). The compiled kernel, its grid
and its order-6 method are not involved, so agreement is evidence for both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ptlum.plant import dynamics

from . import basis
from .task import Task

__all__ = ["Replay", "replay"]


@dataclass(frozen=True)
class Replay:
    """A replayed motion and what it achieves.

    Attributes
    ----------
    t : ndarray, shape (T,)
    q, dq, ddq : ndarray, shape (T, 2)
    tau : ndarray, shape (T, 2)
        Joint torques by inverse dynamics (N m); the passive column is ~0.
    residuals : ndarray, shape (3,)
        [q_a(tf) - q_ad, q_p(tf) - q_pd, dq_p(tf)].
    h : float
    peak_abs_tau_a : float
    effort : float
        Integral of tau_a^2 by the trapezoid rule on ``t`` (N^2 m^2 s).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    residuals: np.ndarray
    h: float
    peak_abs_tau_a: float
    effort: float


def replay(task: Task, p, samples: int = 6001, rtol: float = 1e-11,
           atol: float = 1e-12) -> Replay:
    """Replay the motion of parameter vector ``p`` for ``task`` independently.

    Parameters
    ----------
    task : Task
    p : array_like, shape (n,)
        A parameter vector of any K, for motion time ``task.tf``.
    samples : int, default 6001
        Sample times, evenly spaced over [0, tf] (0.5 ms for tf = 3 s).
    rtol, atol : float
        DOP853's tolerances.

    Returns
    -------
    Replay

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> task = Task("pendubot", arm, (2.8, 1.9), (2.01, 0.94), 3.0)
    >>> table3 = [1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804]
    >>> round(replay(task, table3).h, 4)
    0.0064
    """
    p = basis.check_parameters(p, task.tf)
    a, pas, tf = task.system.active, task.system.passive, task.tf
    # DOP853's error control finds the jerk jumps itself; the step bound keeps it from
    # stepping over a short ramp unseen.
    solution = solve_ivp(task.constraint_rhs(p), (0.0, tf), [task.q_p0, task.dq_p0],
                         method="DOP853", rtol=rtol, atol=atol, dense_output=True,
                         max_step=0.01)
    t = np.linspace(0.0, tf, samples)
    q_p, dq_p = solution.sol(t)
    q, dq, ddq = (np.empty((t.size, 2)) for _ in range(3))
    q[:, a], dq[:, a], ddq[:, a] = task.active_motion(p, t, checked=True)
    q[:, pas], dq[:, pas] = q_p, dq_p
    mass = dynamics.mass_matrix(task.params, q)
    bias = dynamics.bias(task.params, q, dq)
    # The task's joint friction resists the motion: the passive joint's balance and the
    # active torque carry it (none: the frictionless arithmetic).
    resisting = 0.0 if task.friction.is_zero else -task.friction.torque(dq)
    bias = bias + resisting
    ddq[:, pas] = -(mass[:, pas, a] * ddq[:, a] + bias[:, pas]) / mass[:, pas, pas]
    tau = dynamics.inverse_dynamics(task.params, q, dq, ddq) + resisting
    residuals = np.array([q[-1, a] - task.q_ad, q_p[-1] - task.q_pd, dq_p[-1]])
    return Replay(t, q, dq, ddq, tau, residuals, float(np.abs(residuals).sum()),
                  float(np.abs(tau[:, a]).max()), float(np.trapezoid(tau[:, a] ** 2, t)))
