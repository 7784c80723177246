"""Offline planning of the active joint's velocity as a superposition of basis functions.

:mod:`~ptlum.planner.basis` (the closed-form basis), :mod:`~ptlum.planner.kernel`
(the compiled passive-joint kernel), :mod:`~ptlum.planner.optimize` (PSO, CMA-ES, DE,
least-squares polish), :mod:`~ptlum.planner.optimal` (the least peak torque, effort or
time), :mod:`~ptlum.planner.reachable` (the Acrobot's reachable
targets), :mod:`~ptlum.planner.brake` (a motion that brings a moving passive joint to rest),
:mod:`~ptlum.planner.planning` (:func:`plan_task`, the front door) and
:mod:`~ptlum.planner.plans` (plans and their file format).

Examples
--------
>>> from ptlum.plant import PlantParams
>>> from ptlum.planner import Task, plan_task
>>> arm = PlantParams(0.5, 1.0, 1.0, 1.5, 0.0417, 0.1875)        # Simulation II
>>> result = plan_task(Task("pendubot", arm, (2.8, 1.9), (2.01, 0.94), 3.0), tau_max=15.0)
>>> result.fitness <= 1e-6
True
"""

from . import basis, kernel, optimal, optimize
from .basis import PAPER_FAMILY, Family
from .optimal import OBJECTIVES
from .optimize import DEFAULT_METHOD, METHODS, Limits
from .planning import PlanningError, plan_task
from .plans import Plan, load_plan, plan_from_dict, plan_text, save_plan
from .reachable import (
    SNAP_TOLERANCE,
    UnreachableTargetError,
    acrobot_passive_at_rest,
    check_reachable,
    reachable_task,
)
from .task import Task

__all__ = [
    "basis", "kernel", "optimize", "optimal", "Task", "Limits", "METHODS", "DEFAULT_METHOD",
    "OBJECTIVES", "Family", "PAPER_FAMILY", "Plan",
    "PlanningError", "UnreachableTargetError", "plan_task", "plan_text", "save_plan",
    "load_plan", "plan_from_dict", "check_reachable", "reachable_task",
    "acrobot_passive_at_rest", "SNAP_TOLERANCE",
]
