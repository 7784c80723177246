"""The planned reference as a signal: the active joint's trajectory, and the passive plan."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ptlum.planner import Plan, basis
from ptlum.plant import System, require_system

from .iosys import REFERENCE_NAMES

if TYPE_CHECKING:
    import control

__all__ = ["Reference", "reference_system", "reference_from_plan", "PLANNED_PASSIVE_NAMES",
           "REFERENCE_SIGNALS"]

#: The planned passive trajectory that a reference carries along (for plots and logs).
PLANNED_PASSIVE_NAMES = ("q_p", "dq_p")
#: Every signal of a reference: the active joint's, then the planned passive one.
REFERENCE_SIGNALS = REFERENCE_NAMES + PLANNED_PASSIVE_NAMES

PassiveTrajectory = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


class Reference:
    """The active joint's reference from a parameter vector of the basis.

    Before ``tf`` the reference is the basis motion (q_a, dq_a, ddq_a); from
    ``tf`` on it holds q_a(tf) at rest. The planned passive trajectory, when
    given, is carried along for plotting and logging; past ``tf`` it continues
    with the velocity it has at ``tf`` (with the active joint at rest the
    passive joint of a gravity-free arm moves at constant speed).

    Parameters
    ----------
    system : System or str
    parameters : array_like, shape (n,)
        [rho1..K, b11, b21, b22, ...]: the paper's nine for K = 3, any K.
    tf : float
        Motion time (s).
    q0 : array_like, shape (2,)
        Initial angles; the active entry anchors q_a.
    passive : callable, optional
        ``passive(t) -> (q_p, dq_p)`` for times in [0, tf], e.g. the planner's
        passive-joint trajectory.

    Examples
    --------
    >>> table3 = [1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804]
    >>> ref = Reference("pendubot", table3, 3.0, (2.8, 1.9))
    >>> q, dq, ddq = ref.active([0.0, 5.0])
    >>> float(q[0]), float(dq[1]), float(ddq[1])
    (2.8, 0.0, 0.0)
    """

    def __init__(self, system: System, parameters, tf: float, q0,
                 passive: PassiveTrajectory | None = None):
        self.system = require_system(system, "Reference")
        self.parameters = basis.check_parameters(parameters, tf)
        self.tf = float(tf)
        self.q0 = np.asarray(q0, dtype=float)
        self._passive = passive

    def active(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_a_ref, dq_a_ref, ddq_a_ref at times ``t`` (shape (T,) each)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        held = np.minimum(t, self.tf)
        moving = t < self.tf
        q, dq, ddq = basis.evaluate(self.parameters, held, self.tf,
                                    self.q0[self.system.active], checked=True)
        return q, np.where(moving, dq, 0.0), np.where(moving, ddq, 0.0)

    def passive(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Planned q_p, dq_p at times ``t``; NaN when no passive trajectory was given."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self._passive is None:
            return np.full_like(t, np.nan), np.full_like(t, np.nan)
        q, dq = self._passive(np.minimum(t, self.tf))
        q, dq = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
        q = q + np.where(t > self.tf, dq * (t - self.tf), 0.0)
        return q, dq


def reference_system(reference: Reference, name: str = "reference") -> control.NonlinearIOSystem:
    """The reference as a python-control signal source (no inputs, no states).

    Outputs ``q_a_ref, dq_a_ref, ddq_a_ref`` as functions of time, for
    ``control.interconnect`` with the controller and the plant.

    Parameters
    ----------
    reference : Reference
    name : str, default "reference"

    Returns
    -------
    control.NonlinearIOSystem
    """

    last: dict[float, np.ndarray] = {}

    def outfcn(t, x, u, p):
        # python-control evaluates static subsystems several times per
        # right-hand side while it resolves the interconnection: remember the last t.
        if t not in last:
            last.clear()
            last[t] = np.array([v[0] for v in reference.active(t)])
        return last[t]

    import control  # here, not at the top: its import takes 2.4 s (ptlum.plant's docstring)

    return control.nlsys(None, outfcn, name=name, inputs=0, outputs=list(REFERENCE_NAMES))


def reference_from_plan(plan: Plan) -> Reference:
    """The controller's reference for a plan, with the planned passive trajectory.

    Parameters
    ----------
    plan : Plan

    Returns
    -------
    Reference

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> from ptlum.planner import Task, plan_task
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> plan = plan_task(Task("pendubot", arm, (2.8, 1.9), (2.01, 0.94), 3.0))
    >>> q_p, dq_p = reference_from_plan(plan).passive([3.0])
    >>> bool(abs(q_p[0] - 0.94) < 1e-6 and abs(dq_p[0]) < 1e-6)
    True
    """
    system = System(plan.system)

    def passive(t):
        motion = plan.trajectory(t)
        return motion.q[:, system.passive], motion.dq[:, system.passive]

    return Reference(system, plan.p, plan.tf, plan.q0, passive=passive)
