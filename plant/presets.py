"""The six cases of the paper, under the corrected values of NOTES section 6.

Corrections against the printed paper (each verified by replaying Table 3):
``sim2_pp`` uses J2 = m2 L2^2 / 12 = 0.1875 (printed 0.5625); ``sim3_pp`` runs on
Simulation II's structure (the text says Simulation I's); ``sim3_pa`` targets
q2d = -0.520 (printed 0.520).

The experiment configs ``experiments/paper/*.toml`` restate these values for
users to read and edit; a test holds the two equal.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

from .params import PlantParams
from .system import System

__all__ = ["Preset", "SMCGains", "presets", "PAPER_H_MIN"]

#: The paper's PSO stopping threshold on the fitness h (Section 5).
PAPER_H_MIN = 5e-4


@dataclass(frozen=True, slots=True)
class SMCGains:
    """Gains of the sliding-mode controller (NOTES section 5).

    Parameters
    ----------
    mu : float
        Slope of the sliding surface S = mu e + de.
    phi : float
        Proportional term of the exponential reaching law.
    eps : float
        Switching term, smoothed by ``zeta``.
    zeta : float
        Boundary-layer width of the switching term.
    """

    mu: float
    phi: float
    eps: float
    zeta: float


@dataclass(frozen=True, slots=True)
class Preset:
    """One case of the paper: structure, task and controller gains.

    Attributes
    ----------
    name : str
    system : System
    params : PlantParams
    q0, qd : tuple of float
        Initial and target joint angles (rad); velocities are zero at both ends.
    tf : float
        Planned motion time (s).
    gains : SMCGains
    tau_bound : float
        The paper's claimed bound on the peak active torque (N m).
    table3 : tuple of float
        The paper's planned parameter vector [rho1..3, b11, b21, b22, b31, b32, b33]
        (Table 3, rows 4-9 are the betas).
    """

    name: str
    system: System
    params: PlantParams
    q0: tuple[float, float]
    qd: tuple[float, float]
    tf: float
    gains: SMCGains
    tau_bound: float
    table3: tuple[float, ...]


_SIM1_PP = PlantParams(m1=0.2, m2=0.5, L1=0.5, L2=0.8, J1=0.0042, J2=0.0267)
_SIM2_PP = PlantParams(m1=0.5, m2=1.0, L1=1.0, L2=1.5, J1=0.0417, J2=0.1875)
_SIM1_PA = PlantParams(m1=1.0, m2=1.0, L1=1.0, L2=1.0, J1=0.0833, J2=0.0833)
_SIM2_PA = PlantParams(m1=1.5, m2=1.5, L1=2.0, L2=2.0, J1=0.5, J2=0.5)

_PP, _PA = System.PENDUBOT, System.ACROBOT

presets: MappingProxyType[str, Preset] = MappingProxyType({
    p.name: p
    for p in (
        Preset("sim1_pp", _PP, _SIM1_PP, (2.80, 1.90), (2.010, 0.940), 3.0,
               SMCGains(0.20, 1.00, 1.30, 0.01), 3.0,
               (1.428, 0.860, 0.010, 1.206, -2.670, -2.211, 0.742, 2.005, 1.804)),
        Preset("sim1_pa", _PA, _SIM1_PA, (0.00, 0.00), (-1.999, 14.106), 3.0,
               SMCGains(0.25, 1.10, 1.25, 0.01), 10.0,
               (1.886, 0.890, 0.385, 3.894, 2.468, -1.976, 2.134, 3.015, 0.651)),
        Preset("sim2_pp", _PP, _SIM2_PP, (2.80, 1.90), (2.010, 0.940), 3.0,
               SMCGains(0.22, 1.15, 1.10, 0.01), 15.0,
               (0.153, 0.830, 0.227, -2.268, 0.238, 3.202, -0.626, 2.304, -3.671)),
        Preset("sim2_pa", _PA, _SIM2_PA, (0.00, 0.00), (-1.999, 14.106), 3.0,
               SMCGains(0.15, 1.20, 1.28, 0.01), 40.0,
               (0.751, 0.903, 0.369, 3.857, 0.955, 1.600, 0.995, 2.534, 2.042)),
        Preset("sim3_pp", _PP, _SIM2_PP, (1.05, 2.14), (0.570, 1.150), 3.0,
               SMCGains(0.25, 1.24, 1.20, 0.01), 25.0,
               (0.930, 0.246, 0.345, 1.789, 1.561, -1.568, -3.608, -2.094, -0.234)),
        Preset("sim3_pa", _PA, _SIM1_PA, (0.36, 0.92), (0.800, -0.520), 3.0,
               SMCGains(0.23, 1.16, 1.22, 0.01), 3.0,
               (1.889, 0.401, 0.061, -0.152, -0.310, -1.020, -0.241, 0.523, 0.081)),
    )
})
