"""The sliding-mode control law with an exponential reaching law (``docs/controller.md``).

    e = q_a - q_a_ref,   de = dq_a - dq_a_ref,   S = mu e + de
    dS/dt = -phi S - eps S / (|S| + zeta)                       (reaching law)
    tau_a = [ (-phi S - eps S/(|S| + zeta) - mu de + ddq_a_ref) det M - f_a ] / m_pp

with f1 = -m22 h1 + m12 h2 and f2 = m21 h1 - m11 h2, so that
ddq_a = (f_a + m_pp tau_a) / det M when the passive torque is zero. A model with joint
friction (:mod:`ptlum.plant.friction`) moves it into the bias, h_i + b_i dq_i +
cf_i tanh(dq_i / v), so that the law compensates the friction of both joints. (The paper
prints lambda where 1/lambda = det M belongs: erratum E6, ``docs/errata.md``.) The passive
joint's torque is exactly zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np
from numba.extending import register_jitable

from ptlum.plant import PlantParams, System, require_params, require_system
from ptlum.plant.dynamics import inertia_coefficients, model_entries
from ptlum.plant.friction import joint_friction
from ptlum.plant.stepper import (
    compiled_cos,
    compiled_joint_friction,
    compiled_model_entries,
    compiled_sin,
)

__all__ = ["SMCGains", "ControlOutput", "sliding_mode_control", "sliding_mode_terms",
           "switching_gain", "surface_slope"]


@dataclass(frozen=True, slots=True)
class SMCGains:
    """Gains of the sliding-mode controller (``docs/controller.md``).

    Parameters
    ----------
    mu : float
        Slope of the sliding surface S = mu e + de (1/s), > 0; 1/mu is the time
        constant with which e decays once S is in its boundary layer.
    phi : float
        Proportional term of the exponential reaching law (1/s), > 0.
    eps : float
        Switching term (rad/s^2), >= 0, smoothed by ``zeta``.
    zeta : float
        Boundary-layer width of the switching term (rad/s), > 0.
    hold : float, optional
        The law's gain near S = 0 while it holds the target (1/s), > ``phi``; None (the
        default): the law is the same at rest as in motion. Holding, the switching
        term's gain becomes (hold - phi) zeta, so that the reaching law's slope at S = 0,
        phi + eps / zeta, is ``hold``, and it still saturates (:func:`switching_gain`).
    hold_mu : float, optional
        The surface's slope while the law holds the target (1/s), > 0; needs ``hold``.
        None (the default): ``mu`` at rest too. Held on the surface, an error of the
        active joint left by the motion decays like exp(-mu t): at the paper's 0.2 1/s,
        0.06 rad left at 3 s is still 0.02 rad at 8 s (:func:`surface_slope`).

    Raises
    ------
    ValueError
        A gain that is not a finite number in its range; the message names it.

    Examples
    --------
    >>> SMCGains(mu=0.2, phi=1.0, eps=1.3, zeta=0.01).mu
    0.2
    """

    mu: float
    phi: float
    eps: float
    zeta: float
    hold: float | None = None
    hold_mu: float | None = None

    def __post_init__(self) -> None:
        for name in ("mu", "phi", "eps", "zeta", "hold", "hold_mu"):
            value = getattr(self, name)
            if name in ("hold", "hold_mu") and value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value) or value < 0 or (value == 0 and name != "eps"):
                bound = ">= 0" if name == "eps" else "> 0"
                raise ValueError(f"SMCGains.{name} must be a finite number {bound}, "
                                 f"got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.hold is not None and self.hold <= self.phi:
            raise ValueError(f"SMCGains.hold must be above phi = {self.phi:g}, got "
                             f"{self.hold:g}")
        if self.hold_mu is not None and self.hold is None:
            raise ValueError("SMCGains.hold_mu needs hold: it is the surface's slope while "
                             "the law holds the target")


class ControlOutput(NamedTuple):
    """What the law returns: torque (..., 2) and the sliding variable with its parts."""

    tau: np.ndarray
    S: np.ndarray
    e: np.ndarray
    de: np.ndarray


@register_jitable
def holding_share(velocity_gain: float) -> float:
    """The share g of the deadbeat slope that leaves the held velocity the least variance
    when the estimate takes ``velocity_gain`` (K) of each change at once: r g^2 + g - 1 = 0
    with r = (1 - K) / K, the ratio of the estimate's error to the disturbance a
    steady-state filter of that gain assumes (``docs/controller.md``, "Holding the
    target"). 1 at K = 1, 0.62 at 0.5, 0.28 at 0.1.

    Examples
    --------
    >>> holding_share(1.0), round(holding_share(0.5), 3)
    (1.0, 0.618)
    """
    k = min(max(float(velocity_gain), 1e-12), 1.0)
    r = (1.0 - k) / k
    return 1.0 if r == 0.0 else (math.sqrt(1.0 + 4.0 * r) - 1.0) / (2.0 * r)


#: What _holds takes as a scalar without asking numpy (numpy's float64 is a float).
_SCALARS = (int, float)


@register_jitable
def _holding(t, dq_ref, ddq_ref):
    """The hold's condition, written once: after t = 0, the reference at rest (its
    velocity and acceleration exactly 0). On floats, on arrays, and compiled
    (:func:`_controller_output`)."""
    return (t > 0) & (dq_ref == 0.0) & (ddq_ref == 0.0)


def _holds(t, dq_ref, ddq_ref):
    """Where the law holds the target (:func:`_holding`). A bool for scalars, else an
    array."""
    # isinstance first: np.ndim costs about 1 us a call (three of them were half of
    # switching_gain's 7 us when the per-step controller was Python).
    if (isinstance(t, _SCALARS) and isinstance(dq_ref, _SCALARS)
            and isinstance(ddq_ref, _SCALARS)) or \
            (np.ndim(t) == 0 and np.ndim(dq_ref) == 0 and np.ndim(ddq_ref) == 0):
        return bool(_holding(t, dq_ref, ddq_ref))
    return _holding(np.asarray(t), np.asarray(dq_ref), np.asarray(ddq_ref))


def surface_slope(gains: SMCGains, t, dq_ref, ddq_ref):
    """The sliding surface's slope: ``gains.hold_mu`` where the law holds the target (as in
    :func:`switching_gain`), else ``mu``.

    Why: held on the surface S = mu e + de = 0, the active joint's error decays like
    exp(-mu t), and the paper's mu = 0.2 1/s leaves what a disturbed motion ends with
    nearly in place for the rest of a run (sim1_pa under torque noise: 0.06 rad at 3 s,
    0.017 at 8 s). The switching term's saturation (:func:`switching_gain`) bounds the
    torque with which a steeper surface takes over (``docs/controller.md``).

    Examples
    --------
    >>> gains = SMCGains(mu=0.2, phi=1.0, eps=1.3, zeta=0.01, hold=601.0, hold_mu=2.0)
    >>> surface_slope(gains, 3.5, 0.0, 0.0), surface_slope(gains, 1.0, 0.1, 0.0)
    (2.0, 0.2)
    """
    if gains.hold_mu is None:
        return gains.mu
    holding = _holds(t, dq_ref, ddq_ref)
    if isinstance(holding, bool):
        return gains.hold_mu if holding else gains.mu
    return np.where(holding, gains.hold_mu, gains.mu)


def switching_gain(gains: SMCGains, t, dq_ref, ddq_ref, scale=1.0, velocity_gain=1.0):
    """The switching term's gain: ``eps``, or (hold - phi) zeta where the law holds the
    target (``gains.hold`` set, t > 0 and the reference at rest: its velocity and
    acceleration exactly 0, as a plan's are from its tf on; at t = 0 a plan from rest is
    at rest too, before it starts).

    Two inputs lower the hold. ``velocity_gain``, the estimate's (K, the observer's), by
    :func:`holding_share`, but not below ``eps``: a sensor the filter trusts little would
    have the law act on noise, and the hold never holds less than the law it replaces.
    ``scale`` in (0, 1], then, on all of it: the supervisor halves it where the hold
    makes the loop oscillate (:func:`ptlum.smc.replan.supervisor_system`).

    Why at rest and why saturating: holding, the only disturbance is what the model lacks
    (torque noise above all), and the slope at S = 0 sets how many steps its kicks
    persist: 131 1/s (the paper's gains) left sim1_pp's velocities jittering at 3-3.5 times
    what one step's kick gives (``docs/controller.md``, "Holding the target"). A higher
    proportional term instead would also multiply a large S, left by the end of a motion,
    into a torque spike (5 N m on sim1_pp at 600 1/s).

    Works on floats and on arrays alike, as :func:`sliding_mode_terms` does.

    Examples
    --------
    >>> gains = SMCGains(mu=0.2, phi=1.0, eps=1.3, zeta=0.01, hold=601.0)
    >>> switching_gain(gains, 3.5, 0.0, 0.0), switching_gain(gains, 1.0, 0.1, 0.0)
    (6.0, 1.3)
    >>> round(switching_gain(gains, 3.5, 0.0, 0.0, velocity_gain=0.5), 3)   # 0.618 of it
    3.708
    """
    if gains.hold is None:
        return gains.eps
    holding = _holds(t, dq_ref, ddq_ref)
    if holding is False:
        return gains.eps            # (first: the per-step controller calls it on floats)
    holding_eps = _holding_eps(gains.hold, gains.phi, gains.zeta, gains.eps, scale,
                               velocity_gain)
    if holding is True:
        return holding_eps
    return np.where(holding, holding_eps, gains.eps)


@register_jitable
def _holding_eps(hold, phi, zeta, eps, scale, velocity_gain):
    """The switching term's gain while the law holds (:func:`switching_gain`), on floats;
    also what the compiled law takes (:func:`_controller_output`)."""
    full = (hold - phi) * zeta
    return scale * max(holding_share(velocity_gain) * full, min(eps, full))


def sliding_mode_terms(coefficients, active: int, q1, q2, dq1, dq2, q_ref, dq_ref, ddq_ref,
                       mu, phi, eps, zeta, cos=np.cos, sin=np.sin, absolute=np.abs,
                       friction=None):
    """The law on raw numbers: (tau_a, S, e, de).

    Works on plain floats (pass ``math.cos``, ``math.sin``, ``abs``) and on
    arrays alike; :func:`sliding_mode_control` calls it, and the python-control system
    its compiled part (:func:`_controller_output`), so the law is written once.

    Parameters
    ----------
    coefficients : tuple of float
        (a, b, d) of :func:`plant.dynamics.inertia_coefficients` for the
        controller's own model.
    active : int
        0-based index of the active joint.
    q1, q2, dq1, dq2 : float or ndarray
        Measured state.
    q_ref, dq_ref, ddq_ref : float or ndarray
        Reference angle, velocity and acceleration of the active joint.
    mu, phi, eps, zeta : float
        Gains.
    cos, sin, absolute : callable
    friction : (b1, b2, cf1, cf2), optional
        The model's joint friction (N m s/rad, N m), with a float state only (the law of
        :func:`ptlum.plant.friction.joint_friction`); None or all zero: none, and then
        the arithmetic is the frictionless law's, operation for operation.

    Returns
    -------
    tau_a, S, e, de : float or ndarray
    """
    m11, m12, m22, h1, h2 = model_entries(coefficients, q2, dq1, dq2, cos, sin)
    if friction is not None and any(friction):
        b1, b2, cf1, cf2 = friction
        # The friction torque opposes the motion; in the bias it is subtracted.
        h1 = h1 - joint_friction(dq1, b1, cf1)
        h2 = h2 - joint_friction(dq2, b2, cf2)
    return _law_terms(m11, m12, m22, h1, h2, active, q1, q2, dq1, dq2, q_ref, dq_ref,
                      ddq_ref, mu, phi, eps, zeta, absolute)


def _law_terms(m11, m12, m22, h1, h2, active, q1, q2, dq1, dq2, q_ref, dq_ref, ddq_ref, mu,
               phi, eps, zeta, absolute):
    """:func:`sliding_mode_terms` from the model's entries on: the one place the law's
    arithmetic is written (compiled too, :func:`_controller_output`)."""
    det = m11 * m22 - m12 * m12
    if active == 0:
        e, de = q1 - q_ref, dq1 - dq_ref
        f_active, m_passive = -m22 * h1 + m12 * h2, m22
    else:
        e, de = q2 - q_ref, dq2 - dq_ref
        f_active, m_passive = m12 * h1 - m11 * h2, m11
    s = mu * e + de
    reaching = -phi * s - eps * s / (absolute(s) + zeta)
    tau_a = ((reaching - mu * de + ddq_ref) * det - f_active) / m_passive
    return tau_a, s, e, de


_law_terms_compiled = numba.njit(cache=True)(_law_terms)


@numba.njit(cache=True)
def _abs(x):
    return abs(x)


@numba.njit(cache=True)
def _controller_output(t, u, constants, active, model_inputs, friction_inputs, hold_input):
    """The controller's outputs [tau1, tau2, S, e, de] at one sample, compiled: the law of
    :func:`sliding_mode_terms` with the hold of :func:`switching_gain` and
    :func:`surface_slope`, on the inputs ``u`` of :func:`ptlum.smc.controller_system`.

    Why compiled: the closed loop evaluates the law at every control step, and on Python
    floats it cost about 8 us a step of a replan run's 110 (the operations, and so the
    torques, are the same, bit for bit).

    ``constants``: mu, phi, eps, zeta, hold and hold_mu (NaN for None), then the model's
    (a, b, d), used unless ``model_inputs``."""
    mu, phi, eps, zeta = constants[0], constants[1], constants[2], constants[3]
    hold, hold_mu = constants[4], constants[5]
    a, b, d = constants[6], constants[7], constants[8]
    q_ref, dq_ref, ddq_ref = u[0], u[1], u[2]
    q1, q2, dq1, dq2 = u[3], u[4], u[5], u[6]
    if not math.isnan(hold) and _holding(t, dq_ref, ddq_ref):
        scale, gain = (u[u.size - 2], u[u.size - 1]) if hold_input else (1.0, 1.0)
        eps = _holding_eps(hold, phi, zeta, eps, scale, gain)
        if not math.isnan(hold_mu):
            mu = hold_mu
    if model_inputs:
        a, b, d = u[7], u[8], u[9]
    m11, m12, m22, h1, h2 = compiled_model_entries((a, b, d), q2, dq1, dq2, compiled_cos,
                                                   compiled_sin)
    if friction_inputs and (u[10] != 0.0 or u[11] != 0.0 or u[12] != 0.0 or u[13] != 0.0):
        h1 = h1 - compiled_joint_friction(dq1, u[10], u[12])
        h2 = h2 - compiled_joint_friction(dq2, u[11], u[13])
    tau_a, s, e, de = _law_terms_compiled(m11, m12, m22, h1, h2, active, q1, q2, dq1, dq2,
                                          q_ref, dq_ref, ddq_ref, mu, phi, eps, zeta, _abs)
    out = np.zeros(5)
    out[active] = tau_a
    out[2], out[3], out[4] = s, e, de
    return out


def sliding_mode_control(system: System | str, model: PlantParams, gains: SMCGains, state,
                         reference, t=None) -> ControlOutput:
    """Evaluate the control law, vectorised over leading dimensions.

    Parameters
    ----------
    system : System or str
        Which joint is passive.
    model : PlantParams
        The controller's own model of the arm (it may differ from the plant's:
        that is how model error is studied).
    gains : SMCGains
        mu, phi, eps, zeta.
    state : array_like, shape (..., 4)
        Measured [q1, q2, dq1, dq2].
    reference : array_like, shape (..., 3)
        [q_a_ref, dq_a_ref, ddq_a_ref] of the active joint.
    t : float or array_like, optional
        The time of each state (s), broadcast with them: with ``gains.hold`` the law
        holds the target where the reference is at rest after t = 0
        (:func:`switching_gain`); None: every state is after the start.

    Returns
    -------
    ControlOutput
        ``tau`` of shape (..., 2) with the passive entry exactly 0, and S, e, de.

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> gains = SMCGains(mu=0.2, phi=1.0, eps=1.3, zeta=0.01)
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> out = sliding_mode_control("pendubot", arm, gains, [2.8, 1.9, 0.0, 0.0], [2.8, 0.0, 0.0])
    >>> float(out.S), float(out.tau[1])
    (0.0, 0.0)
    """
    system = require_system(system, "sliding_mode_control")
    model = require_params(model, "sliding_mode_control", "model")
    state = np.asarray(state, dtype=float)
    reference = np.asarray(reference, dtype=float)
    if state.shape[-1:] != (4,) or reference.shape[-1:] != (3,):
        raise ValueError("state must have shape (..., 4) and reference shape (..., 3)")
    t = np.inf if t is None else t
    tau_a, s, e, de = sliding_mode_terms(
        inertia_coefficients(model), system.active, *np.moveaxis(state, -1, 0),
        *np.moveaxis(reference, -1, 0),
        surface_slope(gains, t, reference[..., 1], reference[..., 2]), gains.phi,
        switching_gain(gains, t, reference[..., 1], reference[..., 2]), gains.zeta)
    tau = np.zeros(np.broadcast(tau_a).shape + (2,))
    tau[..., system.active] = tau_a
    return ControlOutput(tau, s, e, de)

