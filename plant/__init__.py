"""Native model of the planar two-link underactuated arm (Pendubot, Acrobot).

The rigid-body model of ``docs/model.md`` (:mod:`ptlum.plant.dynamics`), its
parameters (:class:`PlantParams`), the underactuated structure (:class:`System`),
the names of its signals (:mod:`ptlum.plant.signals`), joint friction
(:class:`Friction`, :mod:`ptlum.plant.friction`), a fixed-step RK4 stepper
(:class:`NativePlant`) that the FMU twins, and the model as a python-control
system (:func:`plant_system`). Factories take ``(system, params, ...)``.

python-control is imported where a system is built (:func:`plant_system` here, the
controller, reference, identifier, supervisor and loop factories of :mod:`ptlum.smc`, the
co-simulation), not when a package loads: its import takes about 2.4 s on a 2-core
machine (scipy.signal, matplotlib), which a command that only plans or checks its input
need not pay (``ptlum plan`` 2.0-2.4 s against 3.7-4.8 s).

Examples
--------
>>> from ptlum.plant import NativePlant, PlantParams, System
>>> arm = NativePlant(System.PENDUBOT, PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267))
>>> arm.reset((2.8, 1.9))
>>> arm.step(1e-3, [0.1, 0.0]).round(6).tolist()
[2.8, 1.9, 0.000758, -0.000528]
"""

from . import dynamics
from .friction import NO_FRICTION, Friction, friction_torque
from .imperfect import Imperfections, ImperfectPlant, Pulse, random_pulses
from .iosys import plant_system
from .params import PlantParams, require_params
from .signals import (
    DISTURBANCE_NAMES,
    PARAMETER_NAMES,
    PARAMETER_UNITS,
    STATE_NAMES,
    TORQUE_NAMES,
)
from .stepper import NativePlant, actuated_torque, rk4_step, substeps
from .system import System, require_system

__all__ = [
    "PlantParams", "System", "dynamics", "NativePlant", "rk4_step", "substeps",
    "actuated_torque", "plant_system", "require_system", "require_params", "STATE_NAMES",
    "TORQUE_NAMES", "DISTURBANCE_NAMES", "PARAMETER_NAMES", "PARAMETER_UNITS",
    "Friction", "NO_FRICTION", "friction_torque",
    "Imperfections", "ImperfectPlant", "Pulse", "random_pulses",
]
