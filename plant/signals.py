"""The names of the arm's signals and parameters: the one list each, shared by the
python-control systems, the FMU adapters, the logs and the configs."""

from __future__ import annotations

__all__ = ["STATE_NAMES", "TORQUE_NAMES", "DISTURBANCE_NAMES", "PARAMETER_NAMES",
           "PARAMETER_UNITS"]

#: The state [q1, q2, dq1, dq2] (rad, rad/s): the plant's states and outputs.
STATE_NAMES = ("q1", "q2", "dq1", "dq2")
#: Commanded joint torques (N m): the plant's inputs.
TORQUE_NAMES = ("tau1", "tau2")
#: External disturbance torques (N m), acting on any joint (the FMU's extra inputs).
DISTURBANCE_NAMES = ("tau1_dist", "tau2_dist")
#: The six physical parameters, in :class:`PlantParams` order, with their units.
PARAMETER_UNITS = {"m1": "kg", "m2": "kg", "L1": "m", "L2": "m", "J1": "kg m^2",
                   "J2": "kg m^2"}
PARAMETER_NAMES = tuple(PARAMETER_UNITS)
