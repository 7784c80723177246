"""A planning task: which arm, its parameters, where it starts and where it must stop."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plant import PlantParams, System
from plant.dynamics import inertia_coefficients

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
    >>> from plant import presets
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
