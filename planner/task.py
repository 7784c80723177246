"""A planning task: which arm, its parameters, where it starts and where it must stop."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ptlum.plant import PlantParams, System, require_params, require_system
from ptlum.plant.dynamics import bias, inertia_coefficients, mass_matrix
from ptlum.plant.friction import NO_FRICTION, Friction, friction_torque, require_friction

from . import basis

__all__ = ["Task", "DEFAULT_START_DECAY"]

#: How long a moving start's velocity takes to hand over to the bases (s), at most tf / 2:
#: the paper's shortest ramp.
DEFAULT_START_DECAY = 0.25


@dataclass(frozen=True)
class Task:
    """A motion of the active joint that must bring both joints to rest at the target.

    It starts at rest unless ``dq0`` says otherwise: a re-plan starts from the measured,
    moving state, and then the active joint's velocity starts at ``dq0[a]`` through
    :func:`basis.start_term` and the passive joint from ``q0[p]``, ``dq0[p]``. The time
    axis is the motion's own, 0 at its start.

    Parameters
    ----------
    system : System or str
        Which joint is passive ("pendubot" or "acrobot").
    params : PlantParams
        Physical parameters of the arm.
    q0, qd : tuple of float
        Initial and target joint angles [q1, q2] (rad); velocities are zero at both ends.
    tf : float
        Motion time (s).
    dq0 : tuple of float, default (0, 0)
        Initial joint velocities [dq1, dq2] (rad/s).
    decay : float, optional
        How long the initial active velocity takes to hand over to the bases (s); default
        ``min(DEFAULT_START_DECAY, tf / 2)``. Only used when the start moves.
    friction : Friction, optional
        The joint friction the plan accounts for (default none): the passive joint's
        enters the constraint, the active joint's the torque (:mod:`ptlum.plant.friction`).

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> task = Task("pendubot", arm, (2.8, 1.9), (2.01, 0.94), 3.0)
    >>> task.q_a0, task.q_pd
    (2.8, 0.94)
    """

    system: System
    params: PlantParams
    q0: tuple[float, float]
    qd: tuple[float, float]
    tf: float
    dq0: tuple[float, float] = (0.0, 0.0)
    decay: float | None = None
    friction: Friction = NO_FRICTION

    def __post_init__(self) -> None:
        object.__setattr__(self, "system", require_system(self.system, "Task"))
        require_params(self.params, "Task")
        object.__setattr__(self, "friction", require_friction(self.friction, "Task"))
        for name in ("q0", "qd", "dq0"):
            value = tuple(float(v) for v in np.asarray(getattr(self, name), dtype=float).ravel())
            if len(value) != 2 or not all(math.isfinite(v) for v in value):
                kind = "velocities" if name == "dq0" else "angles"
                raise ValueError(f"Task.{name} must be two finite {kind}, got {value!r}")
            object.__setattr__(self, name, value)
        tf = float(self.tf)
        # How short tf may be depends on the planner's family (basis.Family.check_tf).
        if not (math.isfinite(tf) and tf > 0.0):
            raise ValueError(f"Task.tf must be finite and > 0 s, got {tf!r}")
        object.__setattr__(self, "tf", tf)
        if self.decay is not None:
            decay = float(self.decay)
            if not (math.isfinite(decay) and 0.0 < decay <= tf):
                raise ValueError(f"Task.decay must be in (0, tf = {tf:g}] s, got {decay!r}")
            object.__setattr__(self, "decay", decay)

    @property
    def start_decay(self) -> float:
        """How long the initial active velocity lasts (s): ``decay``, or by default
        ``min(DEFAULT_START_DECAY, tf / 2)``."""
        return min(DEFAULT_START_DECAY, 0.5 * self.tf) if self.decay is None else self.decay

    @property
    def moving(self) -> bool:
        """Whether the motion starts moving (a re-plan), not at rest."""
        return self.dq0 != (0.0, 0.0)

    @property
    def dq_a0(self) -> float:
        """Initial velocity of the active joint (rad/s)."""
        return self.dq0[self.system.active]

    @property
    def dq_p0(self) -> float:
        """Initial velocity of the passive joint (rad/s)."""
        return self.dq0[self.system.passive]

    def active_motion(self, p, t, checked: bool = False):
        """q_a, dq_a, ddq_a of vector ``p`` at times ``t``: the bases plus, for a moving
        start, :func:`basis.start_term`.

        Parameters
        ----------
        p : array_like, shape (n,)
        t : array_like, shape (T,)
        checked : bool, default False
            ``p`` was validated already.

        Returns
        -------
        q_a, dq_a, ddq_a : ndarray, shape (T,)
        """
        q, dq, ddq = basis.evaluate(p, t, self.tf, self.q_a0, checked=checked)
        if self.dq_a0 != 0.0:
            offset, dq_start, ddq_start = basis.start_term(t, self.dq_a0, self.start_decay)
            q, dq, ddq = q + offset, dq + dq_start, ddq + ddq_start
        return q, dq, ddq

    def breakpoints(self, p) -> np.ndarray:
        """The breakpoints of vector ``p`` (:func:`basis.breakpoints`) and, for a moving
        start, the end of its start term."""
        times = basis.breakpoints(p, self.tf)
        return np.union1d(times, [self.start_decay]) if self.dq_a0 != 0.0 else times

    @property
    def q_a0(self) -> float:
        """Initial angle of the active joint (rad)."""
        return self.q0[self.system.active]

    @property
    def q_p0(self) -> float:
        """Initial angle of the passive joint (rad)."""
        return self.q0[self.system.passive]

    @property
    def q_ad(self) -> float:
        """Target angle of the active joint (rad)."""
        return self.qd[self.system.active]

    @property
    def q_pd(self) -> float:
        """Target angle of the passive joint (rad)."""
        return self.qd[self.system.passive]

    def constants(self) -> np.ndarray:
        """The numbers the compiled kernel needs, packed as
        [tf, a, b, d, q_a0, q_p0, q_ad, q_pd, passive index, dq_a0, decay, dq_p0,
        b_a, cf_a, b_p, cf_p] (the last four the active and passive joints' friction)."""
        a, b, d = inertia_coefficients(self.params)
        active, passive = self.system.active, self.system.passive
        viscous, coulomb = self.friction.b, self.friction.cf
        return np.array([self.tf, a, b, d, self.q_a0, self.q_p0, self.q_ad, self.q_pd,
                         float(passive), self.dq_a0, self.start_decay, self.dq_p0,
                         viscous[active], coulomb[active], viscous[passive],
                         coulomb[passive]])

    def constraint_rhs(self, p):
        """The underactuated constraint as a first-order ODE for scipy's ``solve_ivp``.

        A plain numpy twin of the compiled kernel, one sample at a time: the
        reference the kernel is tested against and the baseline it is benchmarked
        against (``docs/constraint.md``: ddq_p = -(M_pa ddq_a + H_p - tau_f,p) / M_pp, the
        friction tau_f,p 0 unless the task has some).

        Parameters
        ----------
        p : array_like, shape (n,)
            The basis parameters driving the active joint.

        Returns
        -------
        callable
            ``rhs(t, [q_p, dq_p]) -> [dq_p, ddq_p]``.

        Examples
        --------
        >>> from ptlum.plant import PlantParams
        >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
        >>> task = Task("pendubot", arm, (2.8, 1.9), (2.01, 0.94), 3.0)
        >>> rhs = task.constraint_rhs([1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005,
        ...                            1.804])   # the paper's Table 3 for Simulation I
        >>> rhs(0.0, [task.q_p0, 0.0]) == [0.0, 0.0]   # the arm starts at rest
        True
        """
        p = np.asarray(p, dtype=float)
        active, passive = self.system.active, self.system.passive

        def rhs(t, y):
            q_a, dq_a, ddq_a = self.active_motion(p, [t], checked=True)
            q, dq = np.empty(2), np.empty(2)
            q[active], dq[active] = q_a[0], dq_a[0]
            q[passive], dq[passive] = y
            mass = mass_matrix(self.params, q)
            h = bias(self.params, q, dq) - friction_torque(dq, self.friction.b,
                                                           self.friction.cf)
            ddq_p = -(mass[passive, active] * ddq_a[0] + h[passive]) / mass[passive, passive]
            return [float(y[1]), float(ddq_p)]

        return rhs
