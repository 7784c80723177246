"""Sliding-mode tracking control of the active joint (``docs/controller.md``).

The law as a pure vectorised function (:func:`sliding_mode_control`) with its gains
(:class:`SMCGains`), the controller as a python-control system
(:func:`controller_system`), the planned reference as a signal (:class:`Reference`,
:func:`reference_system`, :func:`reference_from_plan`), and the closed loop as one
python-control system (:func:`closed_loop_system`); the online identifier of the arm as a
discrete-time python-control system (:func:`identifier_system`).
"""

from .estimator import identifier_output_names, identifier_system
from .iosys import (
    GAIN_NAMES,
    MEASUREMENT_NAMES,
    OUTPUT_NAMES,
    REFERENCE_NAMES,
    controller_system,
)
from .law import (
    ControlOutput,
    SMCGains,
    sliding_mode_control,
    sliding_mode_terms,
    surface_slope,
    switching_gain,
)
from .loop import closed_loop_system
from .reference import (
    PLANNED_PASSIVE_NAMES,
    REFERENCE_SIGNALS,
    Reference,
    reference_from_plan,
    reference_system,
)

__all__ = [
    "SMCGains", "sliding_mode_control", "sliding_mode_terms", "switching_gain", "surface_slope",
    "ControlOutput",
    "controller_system", "Reference", "reference_system", "reference_from_plan",
    "closed_loop_system", "REFERENCE_NAMES", "MEASUREMENT_NAMES", "OUTPUT_NAMES",
    "GAIN_NAMES", "PLANNED_PASSIVE_NAMES", "REFERENCE_SIGNALS", "identifier_system",
    "identifier_output_names",
]
