"""A planning task: which arm, its parameters, where it starts and where it must stop."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ptlum.plant import PlantParams, System
from ptlum.plant.dynamics import bias, inertia_coefficients, mass_matrix

from . import basis

__all__ = ["Task"]


@dataclass(frozen=True)
class Task:
    """Rest-to-rest motion of the active joint that must also bring the passive joint to rest.

    Parameters
    ----------
    system : System
        Which joint is passive.
    params : PlantParams
        Physical parameters of the arm.
    q0, qd : tuple of float
        Initial and target joint angles [q1, q2] (rad); velocities are zero at both ends.
    tf : float
        Motion time (s).

    Examples
    --------
    >>> from ptlum.plant import presets
    >>> case = presets["sim1_pp"]
    >>> task = Task(case.system, case.params, case.q0, case.qd, case.tf)
    >>> task.q_a0, task.q_pd
    (2.8, 0.94)
    """

    system: System
    params: PlantParams
    q0: tuple[float, float]
    qd: tuple[float, float]
    tf: float

    def __post_init__(self) -> None:
        if not isinstance(self.system, System):
            raise ValueError(f"Task.system must be a System, got {self.system!r}")
        if not isinstance(self.params, PlantParams):
            raise ValueError(f"Task.params must be a PlantParams, got {self.params!r}")
        for name in ("q0", "qd"):
            value = tuple(float(v) for v in np.asarray(getattr(self, name), dtype=float).ravel())
            if len(value) != 2 or not all(math.isfinite(v) for v in value):
                raise ValueError(f"Task.{name} must be two finite angles, got {value!r}")
            object.__setattr__(self, name, value)
        tf = float(self.tf)
        if not (math.isfinite(tf) and tf / 3.0 - 0.5 > 0.01):
            raise ValueError(f"Task.tf must be finite and > 1.53 s (basis domain), got {tf!r}")
        object.__setattr__(self, "tf", tf)

    @classmethod
    def from_preset(cls, preset) -> Task:
        """The task of one of :data:`plant.presets`."""
        return cls(preset.system, preset.params, preset.q0, preset.qd, preset.tf)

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
        against (NOTES section 2: ddq_p = -(M_pa ddq_a + H_p) / M_pp).

        Parameters
        ----------
        p : array_like, shape (9,)
            The basis parameters driving the active joint.

        Returns
        -------
        callable
            ``rhs(t, [q_p, dq_p]) -> [dq_p, ddq_p]``.

        Examples
        --------
        >>> from ptlum.plant import presets
        >>> task = Task.from_preset(presets["sim1_pp"])
        >>> rhs = task.constraint_rhs(presets["sim1_pp"].table3)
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
