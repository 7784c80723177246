"""Sliding-mode tracking control of the active joint (NOTES section 5).

The law as a pure vectorised function (:func:`sliding_mode_control`), the
controller as a python-control system (:func:`controller_system`), and the
planned reference as a signal (:class:`Reference`, :func:`reference_system`).
"""

from .iosys import MEASUREMENT_NAMES, OUTPUT_NAMES, REFERENCE_NAMES, controller_system
from .law import ControlOutput, sliding_mode_control, sliding_mode_terms
from .reference import Reference, reference_system

__all__ = [
    "sliding_mode_control", "sliding_mode_terms", "ControlOutput", "controller_system",
    "Reference", "reference_system", "REFERENCE_NAMES", "MEASUREMENT_NAMES", "OUTPUT_NAMES",
]
