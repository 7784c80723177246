"""A planning task: which arm, its parameters, where it starts and where it must stop."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ptlum.plant import PlantParams, System, require_params, require_system
from ptlum.plant.dynamics import bias, inertia_coefficients, mass_matrix

from . import basis

__all__ = ["Task"]


@dataclass(frozen=True)
class Task:
    """Rest-to-rest motion of the active joint that must also bring the passive joint to rest.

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

    def __post_init__(self) -> None:
        object.__setattr__(self, "system", require_system(self.system, "Task"))
        require_params(self.params, "Task")
        for name in ("q0", "qd"):
            value = tuple(float(v) for v in np.asarray(getattr(self, name), dtype=float).ravel())
            if len(value) != 2 or not all(math.isfinite(v) for v in value):
                raise ValueError(f"Task.{name} must be two finite angles, got {value!r}")
            object.__setattr__(self, name, value)
        tf = float(self.tf)
        # How short tf may be depends on the planner's family (basis.Family.check_tf).
        if not (math.isfinite(tf) and tf > 0.0):
            raise ValueError(f"Task.tf must be finite and > 0 s, got {tf!r}")
        object.__setattr__(self, "tf", tf)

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
        [tf, a, b, d, q_a0, q_p0, q_ad, q_pd, passive index]."""
        a, b, d = inertia_coefficients(self.params)
        return np.array([self.tf, a, b, d, self.q_a0, self.q_p0, self.q_ad, self.q_pd,
                         float(self.system.passive)])

    def constraint_rhs(self, p):
        """The underactuated constraint as a first-order ODE for scipy's ``solve_ivp``.

        A plain numpy twin of the compiled kernel, one sample at a time: the
        reference the kernel is tested against and the baseline it is benchmarked
        against (``docs/constraint.md``: ddq_p = -(M_pa ddq_a + H_p) / M_pp).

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
        active, passive, tf, q_a0 = self.system.active, self.system.passive, self.tf, self.q_a0

        def rhs(t, y):
            q_a, dq_a, ddq_a = basis.evaluate(p, [t], tf, q_a0, checked=True)
            q, dq = np.empty(2), np.empty(2)
            q[active], dq[active] = q_a[0], dq_a[0]
            q[passive], dq[passive] = y
            mass = mass_matrix(self.params, q)
            h = bias(self.params, q, dq)
            ddq_p = -(mass[passive, active] * ddq_a[0] + h[passive]) / mass[passive, passive]
            return [float(y[1]), float(ddq_p)]

        return rhs
