"""A brake: a motion that brings a moving passive joint to rest, wherever it stops.

A push leaves the Pendubot's passive joint moving. Holding the active joint still does
not stop it: in the gravity-free arm, with the active joint at rest, the passive joint
coasts at constant speed (``docs/replanning.md``, "A brake"). Landing it at the target
from there asks three conditions of the active motion (both angles and the passive
velocity at tf), and from a fast passive joint the re-plans' search often finds no such
motion within the torque bound. Bringing it to rest asks one, its velocity at the end,
so a one-parameter family does: one swing of the active joint, the last basis function
of one order (a smooth bump on the order's last segment, so that it starts late enough
for the passive joint to turn to where the swing brakes it), its amplitude found by a
root search. The arm at rest off its target is then what a recovery from rest lands.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import brentq

from . import basis, kernel
from .basis import Family
from .task import Task

__all__ = ["Brake", "plan_brake", "BRAKE_DURATIONS", "BRAKE_BETA_MAX"]

#: The brakes' lengths tried (s), shortest first. From the target of sim1_pp at rest with
#: the elbow at 0.3-3 rad/s, the shortest brake within 0.85 of its 3 N m took 0.4-1.9 s
#: (docs/replanning.md, "A brake").
BRAKE_DURATIONS = tuple(round(0.4 + 0.1 * i, 1) for i in range(17))
#: The swing's largest velocity (rad/s): twice the re-plans' beta bound. The optimal-control
#: oracle's motions after a push swing the Pendubot's shoulder at 5-9 rad/s; with the
#: re-plans' 4 rad/s, sim1_pp's elbow at 1.2 rad/s or faster found no brake from q2 = 0
#: or 0.94 rad.
BRAKE_BETA_MAX = 8.0
#: The amplitudes sampled for a sign change of the end velocity, per order and length.
_SAMPLES = 33


@dataclass(frozen=True)
class Brake:
    """A motion that brings the passive joint to rest.

    Attributes
    ----------
    task : Task
        The motion's task: the given start, ``tf`` the brake's length, the start term
        lasting all of it. Its ``qd`` is the given task's (the target), which the brake
        does not reach.
    vector : ndarray
        The family's parameter vector: plateaus at ``basis.RHO_MIN``, one beta non-zero.
    peak_abs_tau_a : float
        Its peak |tau_a| predicted by the task's model (N m).
    q_end : tuple of float
        Where both joints stop (rad).
    """

    task: Task
    vector: np.ndarray
    peak_abs_tau_a: float
    q_end: tuple[float, float]


def _swing_index(family: Family, order: int) -> int:
    """The vector's index of the beta of order ``order``'s last basis function."""
    return family.orders + order * (order + 1) // 2 - 1


def plan_brake(task: Task, family: Family, tau_max: float | None = None, *,
               durations=BRAKE_DURATIONS, beta_max: float = BRAKE_BETA_MAX,
               slack: float = 0.0) -> Brake | None:
    """The shortest brake within ``tau_max``: the passive joint at rest at its end.

    For each length in ``durations`` (shortest first) and each order k of ``family``
    whose last segment holds a ramp pair, the amplitude of the order's last basis
    function that leaves the passive joint at rest is found by a sign change on a grid
    in [-beta_max, beta_max] and Brent's method; the active joint's measured velocity
    decays over the whole brake (:func:`basis.start_term`). Of a length's brakes within
    ``tau_max`` the one of least peak torque is taken; with ``slack``, the brakes of every
    length up to ``slack`` longer than the shortest are compared, and the one that stops
    nearest the task's target (the larger of the two joints' distances) is taken.

    Parameters
    ----------
    task : Task
        The start (``q0``, ``dq0``), the model and its friction; its ``tf`` and ``decay``
        are replaced by each length's.
    family : Family
        The vectors' family (its orders and shortest ramp).
    tau_max : float, optional
        Bound on the predicted peak |tau_a| (N m); None: no bound.
    durations : sequence of float, default BRAKE_DURATIONS
        Lengths tried (s), in order.
    beta_max : float, default BRAKE_BETA_MAX
        The swing's largest velocity (rad/s).
    slack : float, default 0
        How much longer than the shortest brake (s) one that stops nearer may be.

    Returns
    -------
    Brake or None
        None when no length holds a brake within ``tau_max``. The Acrobot's passive
        shoulder keeps its momentum whatever the elbow does, so only a shoulder already
        at zero momentum can be braked there.

    Examples
    --------
    sim1_pp's elbow pushed to 1.2 rad/s at q2 = 2 rad, the shoulder at rest:

    >>> from ptlum.plant import PlantParams
    >>> from ptlum.planner import Family
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> pushed = Task("pendubot", arm, (2.01, 2.0), (2.01, 0.94), 1.0, dq0=(0.0, 1.2))
    >>> brake = plan_brake(pushed, Family(orders=3, min_ramp=0.1), tau_max=2.55)
    >>> brake.task.tf, brake.peak_abs_tau_a < 2.55
    (0.6, True)
    >>> end = kernel.passive_trajectory(brake.task, brake.vector, [brake.task.tf])
    >>> bool(abs(end.dq[0, 1]) < 1e-8)
    True
    """
    amplitudes = np.linspace(-beta_max, beta_max, _SAMPLES)
    still = np.zeros(family.n_params)
    still[:family.orders] = basis.RHO_MIN
    found: list[Brake] = []
    for duration in durations:
        if found and duration > found[0].task.tf + slack + 1e-9:
            break
        moving = replace(task, tf=float(duration), decay=float(duration))
        orders = [k for k in range(1, family.orders + 1)
                  if duration / k >= 2.0 * family.min_ramp + basis.RHO_MIN]
        if not orders:
            continue
        swarm = np.repeat(still[None, :], len(orders) * _SAMPLES, axis=0)
        for j, k in enumerate(orders):
            swarm[j * _SAMPLES:(j + 1) * _SAMPLES, _swing_index(family, k)] = amplitudes
        speeds = kernel.evaluate_swarm(moving, swarm).residuals[:, 2]
        best = None
        for j, k in enumerate(orders):
            index = _swing_index(family, k)
            row = speeds[j * _SAMPLES:(j + 1) * _SAMPLES]
            for i in np.flatnonzero(np.sign(row[:-1]) * np.sign(row[1:]) < 0):
                beta = brentq(_end_speed, amplitudes[i], amplitudes[i + 1],
                              args=(moving, still, index), xtol=1e-12)
                vector = _swing(still, index, beta)
                peak = float(kernel.evaluate_swarm(moving, vector[None, :]).peak_abs_tau_a[0])
                if (tau_max is None or peak <= tau_max) and (best is None or peak < best[0]):
                    best = (peak, vector)
        if best is not None:
            end = kernel.passive_trajectory(moving, best[1], [moving.tf])
            found.append(Brake(moving, best[1], best[0],
                               (float(end.q[0, 0]), float(end.q[0, 1]))))
    if not found:
        return None
    return min(found, key=lambda brake: max(abs(a - b) for a, b in zip(brake.q_end, task.qd,
                                                                         strict=True)))


def _swing(still: np.ndarray, index: int, beta: float) -> np.ndarray:
    vector = still.copy()
    vector[index] = beta
    return vector


def _end_speed(beta: float, moving: Task, still: np.ndarray, index: int) -> float:
    """The passive joint's velocity at the end of the swing of amplitude ``beta``."""
    swarm = _swing(still, index, beta)[None, :]
    return float(kernel.evaluate_swarm(moving, swarm).residuals[0, 2])
