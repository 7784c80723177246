"""The co-simulation master: a fixed-step closed loop of controller and plant.

At each communication point t_k = k h the master reads the plant's outputs,
evaluates the controller through its python-control system's ``output()``,
holds the torque over [t_k, t_k + h) and steps the plant. The plant is any
object with the interface of :class:`ptlum.plant.NativePlant` (the native stepper,
or an FMU in Co-Simulation or Model Exchange), so nothing else changes when the
implementation does. :class:`CoSimulation` runs the loop in pieces (a live view
paces it against the wall clock); :func:`cosimulate` runs it to the end.
"""

from __future__ import annotations

import math
import time as wallclock
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ptlum.errors import SimulationError, UsageError
from ptlum.smc import OUTPUT_NAMES, REFERENCE_SIGNALS, Reference
from ptlum.smc.replan import CONTROLLER_FEED_OUTPUTS, ESTIMATE_NAMES

if TYPE_CHECKING:
    import control

__all__ = ["CosimResult", "CoSimulation", "cosimulate", "communication_points", "STEP_LIMIT"]

#: Most communication steps in one run (duration / step): 2000 s at 1 ms; the signals
#: of a run this long take about 200 MB.
STEP_LIMIT = 2_000_000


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
    plant : str
        The plant's implementation name.
    replans : list of dict, optional
        With a supervisor: each re-plan (time, accepted, reason, compute time, predicted
        peak torque, ...).
    estimate : dict, optional
        With a supervisor: its model at the end (theta, identified, the friction when
        identified) and the share of the hold's slope it ended on (hold_scale).
    """

    time: np.ndarray
    state: np.ndarray
    control: dict[str, np.ndarray]
    reference: dict[str, np.ndarray]
    disturbance: np.ndarray
    wall_s: float
    plant: str = "native"
    replans: list | None = None
    estimate: dict | None = None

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

    Examples
    --------
    >>> communication_points(0.25, 1.0).tolist()
    [0.0, 0.25, 0.5, 0.75, 1.0]
    """
    if not (step > 0 and math.isfinite(step)):
        raise UsageError(f"simulation.step must be finite and > 0, got {step!r}")
    if not (duration > 0 and math.isfinite(duration)):
        raise UsageError(f"simulation.duration must be finite and > 0, got {duration!r}")
    if step > duration:
        raise UsageError(f"simulation.step ({step}) must not exceed simulation.duration "
                         f"({duration})")
    if duration / step > STEP_LIMIT:
        raise UsageError(f"simulation.duration / simulation.step = {duration / step:.3g} "
                         f"steps; at most {STEP_LIMIT} are allowed")
    n = round(duration / step)
    if n < 1 or abs(n * step - duration) > 1e-9 * duration:
        raise UsageError(f"simulation.duration ({duration}) must be a whole number of "
                         f"simulation.step ({step})")
    return np.arange(n + 1) * step


def _evaluators(system: control.NonlinearIOSystem):
    """A system's output and update as ``f(t, x, u)``, for a loop that calls them at every
    step.

    For a plain ``control.NonlinearIOSystem`` these call its own ``outfcn`` and ``updfcn``
    with its parameters, as its ``output()`` and ``dynamics()`` do, without what those
    add per call for a caller that may pass new parameters and inputs of any shape (a
    copy of the parameter dict and two reshapes: 5.5 against 4.1 us a call, three calls
    per step of a replan run). Any other system (an interconnection, a subclass) keeps its
    public methods."""
    import control  # here, not at the top: its import takes 2.4 s (ptlum.plant's docstring)

    if type(system) is not control.NonlinearIOSystem or system.outfcn is None:
        return system.output, system.dynamics
    outfcn, updfcn = system.outfcn, system.updfcn
    params = dict(system.params)        # what output() would copy at each call

    def output(t, x, u):
        return np.asarray(outfcn(t, x, u, params)).reshape(-1)

    def dynamics(t, x, u):
        return np.asarray(updfcn(t, x, u, params)).reshape(-1)

    return output, (system.dynamics if updfcn is None else dynamics)


def _raise_non_finite(values, what: str, k: int, t: float):
    raise SimulationError(f"non-finite {what} at t = {t:.6g} s (step {k}): "
                          f"{[float(v) for v in values]}")


class CoSimulation:
    """A closed loop that advances on request; :func:`cosimulate` runs one to the end.

    Parameters
    ----------
    plant, controller, reference, q0, step, duration, dq0, disturbance, supervisor
        As for :func:`cosimulate`.

    Attributes
    ----------
    time : ndarray, shape (n + 1,)
        The communication points.
    done : int
        How many points have been evaluated (the rows of :meth:`result` filled).

    Examples
    --------
    >>> from ptlum.plant import NativePlant, PlantParams
    >>> from ptlum.smc import Reference, SMCGains, controller_system
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> table3 = [1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804]
    >>> loop = CoSimulation(NativePlant("pendubot", arm),
    ...                     controller_system("pendubot", arm, SMCGains(0.2, 1.0, 1.3, 0.01)),
    ...                     Reference("pendubot", table3, 3.0, (2.8, 1.9)), (2.8, 1.9),
    ...                     duration=0.01)
    >>> loop.advance(5), loop.advance(100), loop.finished
    (5, 11, True)
    """

    def __init__(self, plant, controller: control.NonlinearIOSystem, reference: Reference,
                 q0, step: float = 1e-3, duration: float = 5.0, dq0=(0.0, 0.0),
                 disturbance: np.ndarray | None = None,
                 supervisor: control.NonlinearIOSystem | None = None):
        self.time = time = communication_points(step, duration)
        self.step = step
        self._supervisor = supervisor
        if supervisor is None:
            signals = (*reference.active(time), *reference.passive(time))
        else:
            # The reference is the supervisor's, known only as the loop runs.
            signals = tuple(np.full(len(time), np.nan) for _ in REFERENCE_SIGNALS)
            self._supervisor_state = np.array(supervisor.initial_state, dtype=float)
            # With an observer the controller is given its estimate, not the measurement.
            # (A supervisor without one gives NaN.)
            labels = list(supervisor.output_labels)
            self._estimated = labels.index(ESTIMATE_NAMES[0]) \
                if ESTIMATE_NAMES[0] in labels else None
            if self._estimated is not None and not math.isfinite(supervisor.output(
                    0.0, self._supervisor_state, np.zeros(6))[self._estimated]):
                self._estimated = None
        self._reference = dict(zip(REFERENCE_SIGNALS, signals, strict=True))
        self._references = np.column_stack(signals[:3])
        if disturbance is None:
            disturbance = np.zeros((len(time), 2))
        disturbance = np.asarray(disturbance, dtype=float)
        if disturbance.shape != (len(time), 2):
            raise UsageError(f"disturbance must have shape {(len(time), 2)}, got "
                             f"{disturbance.shape}")
        self._disturbance = disturbance
        self._states = np.empty((len(time), 4))
        self._outputs = np.empty((len(time), len(OUTPUT_NAMES)))
        self._plant, self._controller = plant, controller
        self.done = 0
        self.wall_s = 0.0
        self._stopped: str | None = None
        plant.reset(q0, dq0, 0.0)
        self._x = plant.state
        # Behind an imperfect plant (ptlum.plant.ImperfectPlant) the controller sees what
        # the sensors measure; the record, and so the summary, keeps the true state.
        self._truth = plant if hasattr(type(plant), "true_state") else None

    @property
    def finished(self) -> bool:
        """Every communication point has been evaluated."""
        return self.done == len(self.time)

    def advance(self, until: int) -> int:
        """Evaluate the points up to index ``until`` (excluded); return how many are done.

        With a supervisor, at each point its outputs give the controller its reference
        and its model, then its state takes the measurement and the torque applied from
        that point on.

        Raises
        ------
        SimulationError
            At the first step where a state or torque is not finite, or when the
            plant reports an error (its message is kept). The rows evaluated before it
            stay in :meth:`result`; the loop cannot advance any further.
        """
        if self._stopped is not None:
            raise SimulationError(f"the co-simulation stopped at step {self.done}: "
                                  f"{self._stopped}")
        time, states, outputs = self.time, self._states, self._outputs
        references, disturbance = self._references, self._disturbance
        has_disturbance = bool(np.any(disturbance))
        plant, step = self._plant, self.step
        output, _ = _evaluators(self._controller)
        truth, supervisor = self._truth, self._supervisor
        last = len(time) - 1
        first, stop = self.done, min(until, last + 1)
        x, done = self._x, first
        # The controller's inputs: the reference, the measurement and, with a supervisor,
        # the model and the hold's inputs it hands on.
        model_outputs = CONTROLLER_FEED_OUTPUTS
        measured = np.empty(7 if supervisor is None else
                            7 + model_outputs.stop - model_outputs.start)
        estimated = None
        if supervisor is not None:
            xs, fed = self._supervisor_state, np.empty(6)
            supervisor_output, supervisor_update = _evaluators(supervisor)
            estimated = self._estimated
            signals = [self._reference[name] for name in REFERENCE_SIGNALS]
        started = wallclock.perf_counter()
        try:
            # A sum is finite only if every term is: one test per step instead of four;
            # inf - inf makes the NaN that the test looks for, so numpy need not warn.
            with np.errstate(invalid="ignore", over="ignore"):
                for k in range(first, stop):
                    t = float(time[k])   # a Python float: the per-step code is faster on it
                    if not math.isfinite(x[0] + x[1] + x[2] + x[3]):
                        _raise_non_finite(x, "plant state", k, t)
                    if supervisor is None:
                        measured[:3] = references[k]
                    else:
                        fed[:4] = x          # the estimate it outputs is corrected by x
                        ys = supervisor_output(t, xs, fed)
                        for i, values in enumerate(signals):
                            values[k] = ys[i]
                        measured[:3] = ys[:3]
                        measured[7:] = ys[model_outputs]
                    if estimated is not None and k > 0:   # (no estimate before a sample)
                        measured[3:7] = ys[estimated: estimated + 4]
                    else:
                        measured[3:7] = x
                    y = output(t, (), measured)
                    if not math.isfinite(y[0] + y[1]):
                        _raise_non_finite(y[:2], "torque", k, t)
                    states[k] = x if truth is None else truth.true_state
                    outputs[k] = y
                    done = k + 1
                    if supervisor is not None:
                        fed[4:] = y[:2]
                        xs = supervisor_update(t, xs, fed)
                    if k < last:
                        x = plant.step(step, y[:2],
                                       disturbance[k] if has_disturbance else None)
        except BaseException as exc:
            self._stopped = str(exc) or type(exc).__name__
            raise
        finally:
            self.wall_s += wallclock.perf_counter() - started
            self._x, self.done = x, done
            if supervisor is not None:
                self._supervisor_state = xs
        return self.done

    def supervisor_outputs(self) -> np.ndarray:
        """The supervisor's outputs from its current state (its model, its reference)."""
        return np.asarray(self._supervisor.output(self.time[self.done - 1],
                                                  self._supervisor_state, np.zeros(6)))

    def result(self, first: int = 0) -> CosimResult:
        """The signals of the points evaluated so far, from index ``first`` on."""
        n = self.done
        return CosimResult(
            time=self.time[first:n], state=self._states[first:n],
            control={name: self._outputs[first:n, i].copy()
                     for i, name in enumerate(OUTPUT_NAMES)},
            reference={name: values[first:n] for name, values in self._reference.items()},
            disturbance=self._disturbance[first:n], wall_s=self.wall_s,
            plant=getattr(self._plant, "implementation", type(self._plant).__name__))


def cosimulate(plant, controller: control.NonlinearIOSystem, reference: Reference, q0,
               step: float = 1e-3, duration: float = 5.0, dq0=(0.0, 0.0),
               disturbance: np.ndarray | None = None,
               supervisor: control.NonlinearIOSystem | None = None) -> CosimResult:
    """Run the closed loop with a fixed communication step.

    Parameters
    ----------
    plant : NativePlant or an FMU plant
        Anything with ``reset(q0, dq0, t0)``, ``step(h, tau, tau_dist)`` and ``state``.
    controller : control.NonlinearIOSystem
        Static system with inputs ``q_a_ref, dq_a_ref, ddq_a_ref, q1, q2, dq1, dq2``
        and outputs ``tau1, tau2, S, e, de`` (:func:`ptlum.smc.controller_system`).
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
    supervisor : control.NonlinearIOSystem, optional
        A discrete-time system that re-plans as the loop runs
        (:func:`ptlum.smc.replan.supervisor_system`): its outputs are then the
        reference, the controller's model and its hold's inputs (a controller built with
        ``model_inputs=True, friction_inputs=True, hold_input=True``), and ``reference``
        is not used.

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
    >>> from ptlum.plant import NativePlant, PlantParams
    >>> from ptlum.smc import Reference, SMCGains, controller_system
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> table3 = [1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804]
    >>> run = cosimulate(NativePlant("pendubot", arm),
    ...                  controller_system("pendubot", arm, SMCGains(0.2, 1.0, 1.3, 0.01)),
    ...                  Reference("pendubot", table3, 3.0, (2.8, 1.9)), (2.8, 1.9),
    ...                  duration=0.01)
    >>> run.state.shape
    (11, 4)
    """
    loop = CoSimulation(plant, controller, reference, q0, step, duration, dq0, disturbance,
                        supervisor)
    loop.advance(len(loop.time))
    return loop.result()
