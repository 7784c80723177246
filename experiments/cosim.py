"""The co-simulation master, and the continuous reference run it is measured against.

At each communication point t_k = k h the master reads the plant's outputs,
evaluates the controller through its python-control system's ``output()``,
holds the torque over [t_k, t_k + h) and steps the plant. The plant is any
object with the interface of :class:`plant.NativePlant` (the native stepper, or
an FMU in Co-Simulation or Model Exchange), so nothing else changes when the
implementation does.
"""

from __future__ import annotations

import math
import time as wallclock
from collections.abc import Callable
from dataclasses import dataclass, field

import control
import numpy as np

from ptlum.errors import SimulationError, UsageError
from ptlum.plant import STATE_NAMES, PlantParams, System, plant_system
from ptlum.smc import OUTPUT_NAMES, REFERENCE_NAMES, Reference, reference_system

__all__ = ["CosimResult", "cosimulate", "continuous_response", "communication_points"]


@dataclass
class CosimResult:
    """Sampled signals of a co-simulation, one entry per communication point.

    Attributes
    ----------
    time : ndarray, shape (T,)
    state : ndarray, shape (T, 4)
        [q1, q2, dq1, dq2] read from the plant at each point.
    control : dict of ndarray
        ``tau1, tau2, S, e, de``: the controller's output at each point (the
        torque then held over the next interval).
    reference : dict of ndarray
        ``q_a_ref, dq_a_ref, ddq_a_ref`` and the planned passive ``q_p, dq_p``.
    disturbance : ndarray, shape (T, 2)
        External torque added to the plant over each interval (zeros if none).
    wall_s : float
        Seconds spent in the closed loop alone.
    """

    time: np.ndarray
    state: np.ndarray
    control: dict[str, np.ndarray]
    reference: dict[str, np.ndarray]
    disturbance: np.ndarray
    wall_s: float
    plant: str = "native"
    extra: dict = field(default_factory=dict)

    @property
    def tau(self) -> np.ndarray:
        """Applied torques, shape (T, 2)."""
        return np.column_stack([self.control["tau1"], self.control["tau2"]])


def communication_points(step: float, duration: float) -> np.ndarray:
    """The grid t_k = k h, k = 0..n with n h = duration (duration must be a whole number of steps).

    Parameters
    ----------
    step, duration : float

    Returns
    -------
    ndarray, shape (n + 1,)
    """
    if not (step > 0 and math.isfinite(step)):
        raise UsageError(f"simulation.step must be finite and > 0, got {step!r}")
    if not (duration > 0 and math.isfinite(duration)):
        raise UsageError(f"simulation.duration must be finite and > 0, got {duration!r}")
    n = round(duration / step)
    if n < 1 or abs(n * step - duration) > 1e-9 * duration:
        raise UsageError(f"simulation.duration ({duration}) must be a whole number of steps "
                         f"({step})")
    return np.arange(n + 1) * step


def _raise_non_finite(values, what: str, k: int, t: float):
    raise SimulationError(f"non-finite {what} at t = {t:.6g} s (step {k}): "
                          f"{[float(v) for v in values]}")


def cosimulate(plant, controller: control.NonlinearIOSystem, reference: Reference, q0,
               step: float = 1e-3, duration: float = 5.0, dq0=(0.0, 0.0),
               disturbance: np.ndarray | None = None,
               progress: Callable[[int, int], None] | None = None) -> CosimResult:
    """Run the closed loop with a fixed communication step.

    Parameters
    ----------
    plant : NativePlant or an FMU plant
        Anything with ``reset(q0, dq0, t0)``, ``step(h, tau, tau_dist)`` and ``state``.
    controller : control.NonlinearIOSystem
        Static system with inputs ``q_a_ref, dq_a_ref, ddq_a_ref, q1, q2, dq1, dq2``
        and outputs ``tau1, tau2, S, e, de`` (:func:`smc.controller_system`).
    reference : Reference
    q0 : array_like, shape (2,)
        Initial angles (rad).
    step : float, default 1e-3
        Communication step h (s).
    duration : float, default 5.0
        Simulated time (s), a whole number of steps.
    dq0 : array_like, shape (2,), default (0, 0)
    disturbance : ndarray, shape (T, 2), optional
        External torque held over each interval (one row per communication point).
    progress : callable, optional
        ``progress(k, n)`` called every 100 steps.

    Returns
    -------
    CosimResult

    Raises
    ------
    SimulationError
        At the first step where a state or torque is not finite, or when the
        plant reports an error (its message is kept).

    Examples
    --------
    >>> from ptlum.plant import NativePlant, presets
    >>> from ptlum.smc import Reference, controller_system
    >>> case = presets["sim1_pp"]
    >>> ref = Reference(case.system, case.table3, case.tf, case.q0)
    >>> smc = controller_system(case.system, case.gains, case.params)
    >>> run = cosimulate(NativePlant(case.params, case.system), smc, ref, case.q0,
    ...                  duration=0.01)
    >>> run.state.shape
    (11, 4)
    """
    time = communication_points(step, duration)
    n = len(time) - 1
    q_ref, dq_ref, ddq_ref = reference.active(time)
    q_p, dq_p = reference.passive(time)
    if disturbance is None:
        disturbance = np.zeros((len(time), 2))
    disturbance = np.asarray(disturbance, dtype=float)
    if disturbance.shape != (len(time), 2):
        raise UsageError(f"disturbance must have shape {(len(time), 2)}, got {disturbance.shape}")
    states = np.empty((len(time), 4))
    outputs = np.empty((len(time), len(OUTPUT_NAMES)))
    references = np.column_stack([q_ref, dq_ref, ddq_ref])
    measured = np.empty(7)
    has_disturbance = bool(np.any(disturbance))
    plant.reset(q0, dq0, 0.0)
    x = plant.state
    started = wallclock.perf_counter()
    for k in range(n + 1):
        t = time[k]
        # A sum is finite only if every term is: one test per step instead of four.
        if not math.isfinite(x[0] + x[1] + x[2] + x[3]):
            _raise_non_finite(x, "plant state", k, t)
        measured[:3] = references[k]
        measured[3:] = x
        y = controller.output(t, (), measured)
        if not math.isfinite(y[0] + y[1]):
            _raise_non_finite(y[:2], "torque", k, t)
        states[k] = x
        outputs[k] = y
        if k == n:
            break
        x = plant.step(step, y[:2], disturbance[k] if has_disturbance else None)
        if progress is not None and k % 100 == 0:
            progress(k, n)
    wall_s = wallclock.perf_counter() - started
    return CosimResult(
        time=time, state=states,
        control={name: outputs[:, i].copy() for i, name in enumerate(OUTPUT_NAMES)},
        reference={"q_a_ref": q_ref, "dq_a_ref": dq_ref, "ddq_a_ref": ddq_ref,
                   "q_p": q_p, "dq_p": dq_p},
        disturbance=disturbance, wall_s=wall_s,
        plant=getattr(plant, "implementation", type(plant).__name__))


def continuous_response(params: PlantParams, system: System,
                        controller: control.NonlinearIOSystem, reference: Reference, q0,
                        time: np.ndarray, dq0=(0.0, 0.0), rtol: float = 1e-9,
                        atol: float = 1e-11) -> np.ndarray:
    """The same loop without the zero-order hold: ``control.interconnect`` of
    reference, controller and plant, simulated by ``control.input_output_response``.

    Parameters
    ----------
    params : PlantParams
        The plant's parameters.
    system : System
    controller : control.NonlinearIOSystem
    reference : Reference
    q0 : array_like, shape (2,)
    time : ndarray, shape (T,)
        Times at which to report the state.
    dq0 : array_like, shape (2,)
    rtol, atol : float
        Tolerances of the adaptive solver (DOP853).

    Returns
    -------
    ndarray, shape (T, 4)
    """
    arm = plant_system(params, system)
    source = reference_system(reference)
    connections = [[f"smc.{name}", f"reference.{name}"] for name in REFERENCE_NAMES]
    connections += [[f"smc.{name}", f"plant.{name}"] for name in STATE_NAMES]
    connections += [["plant.tau1", "smc.tau1"], ["plant.tau2", "smc.tau2"]]
    loop = control.interconnect(
        [source, controller, arm], connections=connections, inplist=[],
        outlist=[f"plant.{name}" for name in STATE_NAMES], name="closed_loop",
        ignore_outputs=[f"smc.{name}" for name in OUTPUT_NAMES[2:]])
    x0 = np.concatenate([np.asarray(q0, dtype=float), np.asarray(dq0, dtype=float)])
    response = control.input_output_response(
        loop, time, 0.0, x0, solve_ivp_method="DOP853",
        solve_ivp_kwargs={"rtol": rtol, "atol": atol})
    return np.asarray(response.states).T
