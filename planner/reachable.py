"""The Acrobot's targets reachable from rest (``docs/constraint.md``).

With no gravity q1 is cyclic, so the Acrobot's momentum p1 = m11 dq1 + m12 dq2
stays zero from rest: the passive angle is a function of the active one,

    q1 = q10 - integral_{q20}^{q2} m12(s) / m11(s) ds,

and a target is reachable from rest only on that curve (up to whole turns of q2).
The planner refuses an off-curve target, or, asked to, moves it onto the curve
by at most a stated tolerance and says how far it moved.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.integrate import quad

from ptlum.errors import UsageError
from ptlum.plant import PlantParams, System
from ptlum.plant.dynamics import inertia_coefficients, mass_matrix

from .task import Task

__all__ = ["REACH_TOL", "SNAP_TOLERANCE", "UnreachableTargetError", "acrobot_passive_at_rest",
           "check_reachable", "reachable_task"]

#: An Acrobot target within this distance (rad) of the reachable curve counts as on it.
REACH_TOL = 1e-7
#: The largest |p1| of a moving Acrobot start, relative to the size of its two terms.
MOMENTUM_TOL = 1e-6
#: The largest move of q1d (rad) that snapping a target onto the curve makes unasked.
SNAP_TOLERANCE = 0.05


class UnreachableTargetError(UsageError):
    """An Acrobot target off the curve reachable from rest (the CLI exits 2)."""


def acrobot_passive_at_rest(params: PlantParams, q0, q2) -> float:
    """The Acrobot's q1 when q2 has moved from rest at q0 to q2 and stopped.

    Parameters
    ----------
    params : PlantParams
    q0 : sequence of float
        Initial [q1, q2] (rad).
    q2 : float
        Final active angle (rad).

    Returns
    -------
    float

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> arm = PlantParams(1.0, 1.0, 1.0, 1.0, 0.0833, 0.0833)
    >>> round(acrobot_passive_at_rest(arm, (0.36, 0.92), -0.52), 4)   # Simulation III
    0.7987
    """
    a, b, d = inertia_coefficients(params)

    def ratio(s):
        c = math.cos(s)
        return (d + b * c) / (a + 2.0 * b * c)

    # Split at whole turns so that quad sees a smooth integrand on each piece.
    start, end = float(q0[1]), float(q2)
    edges = np.linspace(start, end, max(2, int(abs(end - start) / math.pi) + 2))
    total = sum(quad(ratio, lo, hi, epsabs=1e-13, epsrel=1e-13, limit=200)[0]
                for lo, hi in zip(edges[:-1], edges[1:], strict=True))
    return float(q0[0]) - total


def _nearest_turns_hint(task: Task, reachable: float) -> str:
    q1d, q2d = task.qd
    # Whole turns of q2 shift the reachable q1 by the integral over one period.
    per_turn = acrobot_passive_at_rest(task.params, (0.0, 0.0), 2.0 * math.pi)
    turns = round((q1d - reachable) / per_turn) if per_turn else 0
    if not turns:
        return ""
    alt_q2 = q2d + 2.0 * math.pi * turns
    alt_q1 = acrobot_passive_at_rest(task.params, task.q0, alt_q2)
    return (f"; with {turns:+d} whole turn(s) of q2, q2d = {alt_q2:.9f} reaches "
            f"q1d = {alt_q1:.9f}")


def check_reachable(task: Task, tol: float = REACH_TOL) -> None:
    """Refuse an Acrobot target that no rest-to-rest motion reaches.

    Parameters
    ----------
    task : Task
        Checked only if the system is the Acrobot.
    tol : float, default REACH_TOL
        Largest accepted distance (rad) between q1d and the reachable q1.

    Raises
    ------
    UnreachableTargetError
        Naming the reachable q1d for the requested q2d and, allowing whole turns of
        q2, the reachable pose nearest to the request.

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> arm = PlantParams(1.0, 1.0, 1.0, 1.0, 0.0833, 0.0833)
    >>> check_reachable(Task("acrobot", arm, (0.36, 0.92), (0.8, -0.52), 3.0))
    Traceback (most recent call last):
    ...
    ptlum.planner.reachable.UnreachableTargetError: task.qd = [0.8, -0.52] is unreachable ...
    """
    if task.system is not System.ACROBOT:
        return
    if task.moving:
        # p1 is conserved (tau1 = 0) and zero only at rest: a start with p1 != 0 can never
        # stop. A measured state must be projected onto p1 = 0 first.
        m = mass_matrix(task.params, task.q0)
        p1 = float(m[0] @ task.dq0)
        scale = float(np.abs(m[0] * task.dq0).sum())
        if abs(p1) > MOMENTUM_TOL * scale:
            raise UnreachableTargetError(
                f"task.dq0 = {list(task.dq0)}: the acrobot cannot come to rest from this "
                f"state: its momentum p1 = {p1:.3e} kg m^2/s is conserved (tau1 = 0) and is "
                f"zero only at rest; use dq1 = {-m[0, 1] / m[0, 0] * task.dq0[1]:.9g} rad/s "
                f"for dq2 = {task.dq0[1]:g}")
    q1d, q2d = task.qd
    reachable = acrobot_passive_at_rest(task.params, task.q0, q2d)
    if abs(reachable - q1d) <= tol:
        return
    raise UnreachableTargetError(
        f"task.qd = [{q1d}, {q2d}] is unreachable for the acrobot from rest: its q1 is fixed "
        f"by q2 (momentum conservation); for q2d = {q2d} the nearest reachable q1d is "
        f"{reachable:.9f} ({abs(reachable - q1d):.2e} rad away)"
        f"{_nearest_turns_hint(task, reachable)}. Set that q1d, or task.snap_to_reachable = "
        f"true to plan for it.")


def reachable_task(task: Task, max_move: float = SNAP_TOLERANCE) -> tuple[Task, float]:
    """The task with the Acrobot's q1d moved onto the reachable curve for its q2d.

    Parameters
    ----------
    task : Task
    max_move : float, default SNAP_TOLERANCE
        The largest move of q1d (rad) accepted; a target farther off the curve is a
        different task, refused unless a larger tolerance is given.

    Returns
    -------
    task : Task
        With the reachable q1d.
    move : float
        How far q1d moved (rad, signed: new minus requested).

    Raises
    ------
    UsageError
        Not an Acrobot, or a move larger than ``max_move``.

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> arm = PlantParams(1.0, 1.0, 1.0, 1.0, 0.0833, 0.0833)
    >>> snapped, move = reachable_task(Task("acrobot", arm, (0.36, 0.92), (0.8, -0.52), 3.0))
    >>> round(snapped.qd[0], 4), f"{move:.2e}"
    (0.7987, '-1.31e-03')
    """
    if task.system is not System.ACROBOT:
        raise UsageError("task.snap_to_reachable applies to the acrobot only")
    q1 = acrobot_passive_at_rest(task.params, task.q0, task.qd[1])
    move = q1 - task.qd[0]
    if not abs(move) <= max_move:
        raise UnreachableTargetError(
            f"task.snap_to_reachable would move q1d by {move:+.4f} rad (from {task.qd[0]} to "
            f"{q1:.6f}), more than task.snap_tolerance = {max_move:g} rad: that is another "
            f"target{_nearest_turns_hint(task, q1)}. Raise task.snap_tolerance to accept it.")
    return replace(task, qd=(q1, task.qd[1])), move
