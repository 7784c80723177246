"""Native model of the planar two-link underactuated arm (Pendubot, Acrobot).

The rigid-body model of NOTES section 1 (:mod:`plant.dynamics`), its
parameters (:class:`PlantParams`), the underactuated structure
(:class:`System`), the paper's six cases (:data:`presets`), a fixed-step RK4
stepper (:class:`NativePlant`) that the FMU twins, and the model as a
python-control system (:func:`plant_system`).
"""

from . import dynamics
from .iosys import INPUT_NAMES, STATE_NAMES, plant_system
from .params import PlantParams
from .presets import PAPER_H_MIN, Preset, SMCGains, presets
from .stepper import NativePlant, actuated_torque, rk4_step, substeps
from .system import System

__all__ = [
    "PlantParams", "System", "dynamics", "presets", "Preset", "SMCGains", "PAPER_H_MIN",
    "NativePlant", "rk4_step", "substeps", "actuated_torque", "plant_system",
    "STATE_NAMES", "INPUT_NAMES",
]
