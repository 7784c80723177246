"""Fixed-step RK4 integration of the plant, the native twin of the FMU's solver.

Over one communication interval ``h`` the commanded torque is held constant and
the interval is split into ``n = ceil(h / max_step)`` equal substeps, so every
communication point is landed exactly. The FMU (``fmu/src``) implements the
same arithmetic, so the two agree to rounding; a test holds them equal.

Joint friction (:class:`~ptlum.plant.friction.Friction`, the law of
:mod:`ptlum.plant.friction`) is added to the torque the joints feel inside the
dynamics, at every RK4 stage and on both joints. Without it (``None`` or all
coefficients 0) not one operation is added: the arithmetic is the frictionless one.

One state at a time (a co-simulation's step) runs compiled (numba): the formulas are the
plant's own (:func:`~ptlum.plant.dynamics.model_entries`,
:func:`~ptlum.plant.friction.joint_friction`, :func:`solve_single`), compiled as they
are, in the same order, so the numbers are those of Python floats, bit for bit. A 1 ms
step of :class:`NativePlant` cost about 17 us in Python, compiled about 10 (the compiled
stages 2.6 us; the rest is the call's checks and conversions).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .dynamics import forward_dynamics, inertia_coefficients, model_entries
from .friction import Friction, joint_friction, require_friction
from .params import PlantParams, require_params
from .system import System, require_system

__all__ = ["substeps", "actuated_torque", "state_derivative", "rk4_step", "NativePlant"]

# ceil(h / max_step) with a guard against a quotient such as 0.003 / 0.001 =
# 2.9999999999999996 or 3.0000000000000004: a ratio within 1e-9 of a whole
# number counts as that number. The FMU uses the same rule.
_WHOLE_TOLERANCE = 1e-9


def substeps(h: float, max_step: float) -> int:
    """Number of equal RK4 substeps for a communication interval ``h``.

    Parameters
    ----------
    h : float
        Communication interval (s), > 0.
    max_step : float
        Largest allowed internal step (s), > 0.

    Returns
    -------
    int
        ``ceil(h / max_step)``, at least 1, with quotients within 1e-9 of a
        whole number rounded to it.
    """
    ratio = h / max_step
    nearest = round(ratio)
    if abs(ratio - nearest) <= _WHOLE_TOLERANCE * max(1.0, nearest):
        return max(1, int(nearest))
    return max(1, math.ceil(ratio))


def actuated_torque(system: System | None, tau, tau_dist=None) -> np.ndarray:
    """The torque the joints feel: the command with the passive entry forced to
    zero, plus an external disturbance (which acts on any joint, passive or not).

    Parameters
    ----------
    system : System or None
        ``None`` means fully actuated (no entry is zeroed).
    tau : array_like, shape (..., 2)
        Commanded joint torques (N m).
    tau_dist : array_like, shape (..., 2), optional
        External disturbance torques (N m), added after the passive entry is zeroed.

    Returns
    -------
    ndarray, shape (..., 2)
    """
    applied = np.array(tau, dtype=float, copy=True)
    if system is not None:
        applied[..., system.passive] = 0.0
    if tau_dist is not None:
        applied = applied + np.asarray(tau_dist, dtype=float)
    return applied


def state_derivative(params: PlantParams, x, tau, friction: Friction | None = None
                     ) -> np.ndarray:
    """d/dt [q1, q2, dq1, dq2] for the torque ``tau`` that the joints feel.

    Parameters
    ----------
    params : PlantParams
    x : array_like, shape (..., 4)
        State [q1, q2, dq1, dq2].
    tau : array_like, shape (..., 2)
    friction : Friction, optional
        Joint friction, added to ``tau`` at the state's velocities (default none).

    Returns
    -------
    ndarray, shape (..., 4)
    """
    x = np.asarray(x, dtype=float)
    q, dq = x[..., :2], x[..., 2:]
    if friction is not None and not friction.is_zero:
        tau = np.asarray(tau, dtype=float) + friction.torque(dq)
    return np.concatenate([dq, forward_dynamics(params, q, dq, tau)], axis=-1)


def _substep_plan(h: float, max_step: float) -> tuple[int, float]:
    """(n, h / n) of :func:`substeps`, with ``h`` and ``max_step`` checked."""
    if not (h > 0.0 and math.isfinite(h)):
        raise ValueError(f"communication interval h must be finite and > 0, got {h!r}")
    if not (max_step > 0.0 and math.isfinite(max_step)):
        raise ValueError(f"max_step must be finite and > 0, got {max_step!r}")
    n = substeps(h, max_step)
    return n, h / n


def _felt_friction(friction: Friction | None) -> Friction | None:
    """None for no friction or an all-zero one: the frictionless arithmetic, not a
    friction of +-0."""
    return None if friction is None or friction.is_zero else friction


def rk4_step(system: System | None, params: PlantParams, x, tau, h: float,
             max_step: float, tau_dist=None, friction: Friction | None = None) -> np.ndarray:
    """Advance the state by one communication interval with the torque held.

    Parameters
    ----------
    system : System or None
        Which joint is passive; its commanded torque is ignored.
    params : PlantParams
    x : array_like, shape (..., 4)
        State at the start of the interval.
    tau : array_like, shape (..., 2)
        Commanded torque, held over the interval.
    h : float
        Communication interval (s).
    max_step : float
        Largest internal step (s).
    tau_dist : array_like, shape (..., 2), optional
        External disturbance torque, held over the interval.
    friction : Friction, optional
        Joint friction, felt at every RK4 stage on both joints (default none).

    Returns
    -------
    ndarray, shape (..., 4)
        State at the end of the interval.
    """
    n, dt = _substep_plan(h, max_step)
    if friction is not None:
        friction = _felt_friction(require_friction(friction, "rk4_step"))
    applied = actuated_torque(system, tau, tau_dist)
    x = np.array(x, dtype=float, copy=True)
    if x.shape == (4,) and applied.shape == (2,):
        a, b, d = inertia_coefficients(params)
        return _rk4_single(a, b, d, x, float(applied[0]), float(applied[1]), dt, n,
                           _friction_array(friction))
    for _ in range(n):
        k1 = state_derivative(params, x, applied, friction)
        k2 = state_derivative(params, x + 0.5 * dt * k1, applied, friction)
        k3 = state_derivative(params, x + 0.5 * dt * k2, applied, friction)
        k4 = state_derivative(params, x + dt * k3, applied, friction)
        x = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def solve_single(m11, m12, m22, h1, h2, tau1, tau2):
    """(ddq1, ddq2) of one state from M ddq = tau - h, on floats: the one place the
    single-state solve is written (compiled here and by the observer)."""
    r1, r2 = tau1 - h1, tau2 - h2
    det = m11 * m22 - m12 * m12
    return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


#: The compiled twins of model_entries and joint_friction, for compiled callers here and
#: in the controller's and the supervisor's per-step code (with compiled_cos and
#: compiled_sin as the trigonometry model_entries takes).
compiled_model_entries = numba.njit(cache=True)(model_entries)
compiled_joint_friction = numba.njit(cache=True)(joint_friction)
_solve = numba.njit(cache=True)(solve_single)
#: No friction, for the compiled functions (which take (b1, b2, cf1, cf2) as an array).
_NO_FRICTION_ARRAY = np.zeros(0)


def _friction_array(friction: Friction | None) -> np.ndarray:
    """(b1, b2, cf1, cf2) for the compiled functions; empty for none."""
    if friction is None:
        return _NO_FRICTION_ARRAY
    return np.array([friction.b1, friction.b2, friction.cf1, friction.cf2])


@numba.njit(cache=True)
def compiled_cos(x):
    return math.cos(x)


@numba.njit(cache=True)
def compiled_sin(x):
    return math.sin(x)


@numba.njit(cache=True)
def single_acceleration(a, b, d, q2, dq1, dq2, tau1, tau2, friction):
    """(ddq1, ddq2) of one state, compiled: friction (b1, b2, cf1, cf2) added to the
    torque in model.c's order, r_i = (tau_i + friction_i) - h_i, or none (empty)."""
    m11, m12, m22, h1, h2 = compiled_model_entries((a, b, d), q2, dq1, dq2, compiled_cos,
                                                    compiled_sin)
    if friction.size:
        tau1 = tau1 + compiled_joint_friction(dq1, friction[0], friction[2])
        tau2 = tau2 + compiled_joint_friction(dq2, friction[1], friction[3])
    return _solve(m11, m12, m22, h1, h2, tau1, tau2)


@numba.njit(cache=True)
def _rk4_single(a, b, d, x, tau1, tau2, dt, n, friction):
    """The RK4 substeps of :func:`rk4_step` for one state, in the FMU's arithmetic order."""
    half = 0.5 * dt
    sixth = dt / 6.0
    x = x.copy()
    k = np.empty((4, 4))
    stage = np.empty(4)
    for _ in range(n):
        for j in range(4):
            if j == 0:
                stage[:] = x
            else:
                weight = dt if j == 3 else half
                for i in range(4):
                    stage[i] = x[i] + weight * k[j - 1, i]
            k[j, 0], k[j, 1] = stage[2], stage[3]
            k[j, 2], k[j, 3] = single_acceleration(a, b, d, stage[1], stage[2], stage[3],
                                                   tau1, tau2, friction)
        for i in range(4):
            x[i] = x[i] + sixth * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])
    return x


class NativePlant:
    """The plant as a stateful stepper: the native implementation.

    The FMU adapters in :mod:`ptlum.fmu` have the same interface (``reset``,
    ``step``, ``state``, ``time``, ``close``), so a co-simulation swaps one for
    the other by a config value.

    Parameters
    ----------
    system : System, str or None
        Which joint is passive (``None``: fully actuated).
    params : PlantParams
    max_step : float, default 1e-3
        Largest internal RK4 step (s).
    friction : Friction, optional
        Viscous and Coulomb friction of the joints (default: none,
        :data:`~ptlum.plant.friction.NO_FRICTION`).

    Raises
    ------
    TypeError
        ``system`` or ``params`` of the wrong kind (e.g. given in the other order),
        or ``friction`` neither a Friction nor None.

    Examples
    --------
    >>> from ptlum.plant import NativePlant, PlantParams
    >>> arm = NativePlant("pendubot", PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267))
    >>> arm.reset((2.8, 1.9))
    >>> arm.step(1e-3, [0.1, 5.0]).shape   # the passive joint's 5.0 is ignored
    (4,)
    """

    implementation = "native"

    def __init__(self, system: System | str | None, params: PlantParams,
                 max_step: float = 1e-3, friction: Friction | None = None):
        self.system = require_system(system, "NativePlant", optional=True)
        self.params = require_params(params, "NativePlant")
        #: The joints' friction (:data:`~ptlum.plant.friction.NO_FRICTION` when not given).
        self.friction = require_friction(friction, "NativePlant")
        if not (max_step > 0.0 and math.isfinite(max_step)):
            raise ValueError(f"max_step must be finite and > 0, got {max_step!r}")
        self.max_step = float(max_step)
        self._x = np.zeros(4)
        self._t = 0.0
        self._prepared = None

    def _single_step_constants(self, h: float) -> tuple:
        """What :func:`rk4_step` derives from the plant and ``h`` at every call, once:
        (params, friction, h, max_step) as the key, then the arguments of _rk4_single."""
        prepared = self._prepared
        if prepared is None or prepared[0] is not self.params or \
                prepared[1] is not self.friction or prepared[2] != h or \
                prepared[3] != self.max_step:
            n, dt = _substep_plan(h, self.max_step)
            prepared = self._prepared = (
                self.params, self.friction, h, self.max_step, inertia_coefficients(self.params),
                dt, n, _friction_array(_felt_friction(self.friction)))
        return prepared

    def reset(self, q0, dq0=(0.0, 0.0), t0: float = 0.0) -> None:
        """Set the initial state (angles in rad, velocities in rad/s) and time."""
        x = np.concatenate([np.asarray(q0, dtype=float), np.asarray(dq0, dtype=float)])
        if x.shape != (4,) or not np.all(np.isfinite(x)):
            raise ValueError(f"initial state must be 4 finite numbers, got {x.tolist()}")
        self._x = x
        self._t = float(t0)

    def step(self, h: float, tau, tau_dist=None) -> np.ndarray:
        """Advance by ``h`` with ``tau`` (and an optional disturbance) held; return the state."""
        # rk4_step's own path for one state, with what it would derive at every call
        # derived once: 4.1 against 6.6 us a step at 1 ms. (Checked first, as rk4_step
        # checks h before the torque.)
        *_, (a, b, d), dt, n, friction = self._single_step_constants(h)
        applied = actuated_torque(self.system, tau, tau_dist)
        if applied.shape == (2,):
            self._x = _rk4_single(a, b, d, self._x, float(applied[0]), float(applied[1]),
                                  dt, n, friction)
        else:
            self._x = rk4_step(self.system, self.params, self._x, tau, h, self.max_step,
                               tau_dist, self.friction)
        self._t += h
        return self._x.copy()

    @property
    def state(self) -> np.ndarray:
        """Current state [q1, q2, dq1, dq2]."""
        return self._x.copy()

    @property
    def time(self) -> float:
        """Current simulation time (s)."""
        return self._t

    def close(self) -> None:
        """Release resources (nothing to release natively; kept for the interface)."""

    def __enter__(self) -> NativePlant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
