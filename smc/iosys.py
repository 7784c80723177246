"""The sliding-mode controller as a static python-control system."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ptlum.plant import (
    PARAMETER_NAMES,
    STATE_NAMES,
    TORQUE_NAMES,
    PlantParams,
    System,
    require_params,
    require_system,
)
from ptlum.plant.dynamics import inertia_coefficients
from ptlum.plant.identification import FRICTION_PARAMETER_NAMES

from .law import SMCGains, _controller_output

if TYPE_CHECKING:
    import control

__all__ = ["controller_system", "REFERENCE_NAMES", "MEASUREMENT_NAMES", "OUTPUT_NAMES",
           "GAIN_NAMES", "MODEL_INPUT_NAMES", "FRICTION_INPUT_NAMES", "HOLD_INPUT_NAMES"]

#: The reference inputs: the active joint's planned angle, velocity and acceleration.
REFERENCE_NAMES = ("q_a_ref", "dq_a_ref", "ddq_a_ref")
#: The measured inputs: the plant's state.
MEASUREMENT_NAMES = STATE_NAMES
#: The outputs: the torques the plant takes, then S, e, de for logging.
OUTPUT_NAMES = TORQUE_NAMES + ("S", "e", "de")
GAIN_NAMES = ("mu", "phi", "eps", "zeta")
#: The model inputs of a controller whose model follows an estimate: the base parameters
#: (a, b, d) of :func:`ptlum.plant.dynamics.inertia_coefficients` (kg m^2).
MODEL_INPUT_NAMES = ("theta_a", "theta_b", "theta_d")
#: The friction inputs of such a controller, named as the identifier's outputs
#: (:func:`ptlum.smc.identifier_output_names`): b1, b2 (N m s/rad), cf1, cf2 (N m).
FRICTION_INPUT_NAMES = FRICTION_PARAMETER_NAMES
#: The hold inputs of such a controller (:func:`ptlum.smc.law.switching_gain`): the share
#: in (0, 1] of its hold's slope above phi, and the estimate's velocity gain in (0, 1],
#: which sets how firmly it holds.
HOLD_INPUT_NAMES = ("hold_scale", "velocity_gain")


def controller_system(system: System | str, model: PlantParams, gains: SMCGains, *,
                      name: str = "smc", prefix: str = "smc_",
                      model_inputs: bool = False, friction_inputs: bool = False,
                      hold_input: bool = False) -> control.NonlinearIOSystem:
    """Build the controller as a static ``control.nlsys`` (no states).

    Inputs ``q_a_ref, dq_a_ref, ddq_a_ref, q1, q2, dq1, dq2``; outputs
    ``tau1, tau2`` (the passive entry exactly 0) and, for logging, ``S, e, de``.
    Gains and the controller's model are parameters named ``prefix + name``
    (``smc_mu`` ... ``smc_J2``), so that ``control.interconnect``, which merges
    every subsystem's parameters into one dictionary silently, cannot confuse
    them with the plant's ``plant_m1`` ...

    Parameters
    ----------
    system : System or str
    model : PlantParams
        The controller's model of the arm.
    gains : SMCGains
    name : str, default "smc"
    prefix : str, default "smc_"
    model_inputs : bool, default False
        Take the model as inputs ``theta_a, theta_b, theta_d`` after the measurements
        (an online estimate, :func:`ptlum.smc.identifier_system`), instead of from
        ``model``, which then only names the parameters.
    friction_inputs : bool, default False
        With ``model_inputs``, take the model's joint friction too, as inputs
        ``b1, b2, cf1, cf2`` after the model's (:mod:`ptlum.smc.law`: the law then
        compensates it; zeros, no friction).
    hold_input : bool, default False
        Take the share of the hold's slope (``gains.hold``) and the estimate's velocity
        gain as the inputs ``hold_scale, velocity_gain``, last: the supervisor lowers the
        first where the held loop oscillates, and the second is its observer's. Without a
        hold they are taken and do nothing, so that any controller fits the supervisor.

    Returns
    -------
    control.NonlinearIOSystem

    Raises
    ------
    TypeError
        An argument of the wrong kind (e.g. the gains where the model belongs).

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> from ptlum.smc import SMCGains
    >>> smc = controller_system("pendubot", PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267),
    ...                         SMCGains(mu=0.2, phi=1.0, eps=1.3, zeta=0.01))
    >>> y = smc.output(0.0, [], [2.8, 0.0, 0.0, 2.8, 1.9, 0.0, 0.0])
    >>> y.tolist()[1:3]
    [0.0, 0.0]
    """
    system = require_system(system, "controller_system")
    model = require_params(model, "controller_system", "model")
    if friction_inputs and not model_inputs:
        raise ValueError("controller_system: friction_inputs needs model_inputs")
    if not isinstance(gains, SMCGains):
        raise TypeError(f"controller_system: argument 'gains' must be a ptlum.smc.SMCGains, "
                        f"got {gains!r} (the arguments are (system, model, gains))")
    gain_keys = [prefix + g for g in GAIN_NAMES]
    model_keys = [prefix + f for f in PARAMETER_NAMES]
    keys = gain_keys + model_keys
    active = system.active
    cache: dict = {}

    def constants(p) -> np.ndarray:
        # Rebuilding (and validating) PlantParams and SMCGains on every call would cost
        # more than the law itself; the model only changes when the parameters do.
        key = tuple([p[k] for k in keys]) + (p.get(prefix + "hold"), p.get(prefix + "hold_mu"))
        if key not in cache:
            cache.clear()
            held = SMCGains(*key[:4], hold=key[-2], hold_mu=key[-1])
            cache[key] = np.array([held.mu, held.phi, held.eps, held.zeta,
                                   math.nan if held.hold is None else held.hold,
                                   math.nan if held.hold_mu is None else held.hold_mu,
                                   *inertia_coefficients(PlantParams(*key[4:-2]))])
        return cache[key]

    def outfcn(t, x, u, p):
        return _controller_output(float(t), np.asarray(u, dtype=float), constants(p), active,
                                  model_inputs, friction_inputs, hold_input)

    params = {k: getattr(gains, g) for k, g in zip(gain_keys, GAIN_NAMES, strict=True)}
    for name in ("hold", "hold_mu"):
        if getattr(gains, name) is not None:
            params[prefix + name] = getattr(gains, name)
    params.update({k: getattr(model, f) for k, f in zip(model_keys, PARAMETER_NAMES,
                                                        strict=True)})
    inputs = REFERENCE_NAMES + MEASUREMENT_NAMES + (MODEL_INPUT_NAMES if model_inputs else ()) \
        + (FRICTION_INPUT_NAMES if friction_inputs else ()) \
        + (HOLD_INPUT_NAMES if hold_input else ())
    import control  # here, not at the top: its import takes 2.4 s (ptlum.plant's docstring)

    return control.nlsys(None, outfcn, name=name, inputs=list(inputs),
                         outputs=list(OUTPUT_NAMES), params=params)
