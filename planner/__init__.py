"""Offline planning of the active joint's velocity as a superposition of basis functions.

:mod:`planner.basis` (the closed-form basis), :mod:`planner.kernel` (the compiled
passive-joint kernel), :mod:`planner.optimize` (PSO, CMA-ES, DE, least-squares polish)
and :mod:`planner.plans` (plans, their file format, limits and reachability).

Examples
--------
>>> from ptlum.plant import presets
>>> from ptlum.planner import Task, plan_task
>>> case = presets["sim2_pp"]
>>> result = plan_task(Task.from_preset(case), tau_max=case.tau_bound, seed=0)
>>> result.fitness <= 1e-6
True
"""

from . import basis, kernel, optimize
from .optimize import DEFAULT_METHOD, METHODS, Limits
from .plans import (
    Plan,
    PlanningError,
    UnreachableTargetError,
    acrobot_passive_at_rest,
    check_reachable,
    load_plan,
    plan,
    plan_from_dict,
    plan_task,
    plan_text,
    reachable_task,
    save_plan,
)
from .task import Task

__all__ = [
    "basis", "kernel", "optimize", "Task", "Limits", "METHODS", "DEFAULT_METHOD", "Plan",
    "PlanningError", "UnreachableTargetError", "plan_task", "plan_text", "plan", "save_plan",
    "load_plan",
    "plan_from_dict", "check_reachable", "reachable_task", "acrobot_passive_at_rest",
]
