"""The sliding-mode controller as a static python-control system."""

from __future__ import annotations

import math

import control

from ptlum.plant import PlantParams, SMCGains, System
from ptlum.plant.dynamics import inertia_coefficients

from .law import sliding_mode_terms

__all__ = ["controller_system", "REFERENCE_NAMES", "MEASUREMENT_NAMES", "OUTPUT_NAMES"]

REFERENCE_NAMES = ("q_a_ref", "dq_a_ref", "ddq_a_ref")
MEASUREMENT_NAMES = ("q1", "q2", "dq1", "dq2")
OUTPUT_NAMES = ("tau1", "tau2", "S", "e", "de")
_GAINS = ("mu", "phi", "eps", "zeta")
_MODEL = ("m1", "m2", "L1", "L2", "J1", "J2")


def controller_system(system: System, gains: SMCGains, model: PlantParams,
                      name: str = "smc", prefix: str = "smc_") -> control.NonlinearIOSystem:
    """Build the controller as a static ``control.nlsys`` (no states).

    Inputs ``q_a_ref, dq_a_ref, ddq_a_ref, q1, q2, dq1, dq2``; outputs
    ``tau1, tau2`` (the passive entry exactly 0) and, for logging, ``S, e, de``.
    Gains and the controller's model are parameters named ``prefix + name``
    (``smc_mu`` ... ``smc_J2``), so that ``control.interconnect``, which merges
    every subsystem's parameters into one dictionary silently, cannot confuse
    them with the plant's ``plant_m1`` ...

    Parameters
    ----------
    system : System
    gains : SMCGains
    model : PlantParams
        The controller's model of the arm.
    name : str, default "smc"
    prefix : str, default "smc_"

    Returns
    -------
    control.NonlinearIOSystem

    Examples
    --------
    >>> from ptlum.plant import presets
    >>> case = presets["sim1_pp"]
    >>> smc = controller_system(case.system, case.gains, case.params)
    >>> y = smc.output(0.0, [], [case.q0[0], 0.0, 0.0, *case.q0, 0.0, 0.0])
    >>> y.tolist()[1:3]
    [0.0, 0.0]
    """
    gain_keys = [prefix + g for g in _GAINS]
    model_keys = [prefix + f for f in _MODEL]
    keys = gain_keys + model_keys
    active = system.active
    cache: dict = {}

    def constants(p) -> tuple:
        # Rebuilding (and validating) PlantParams on every call would cost more
        # than the law itself; the model only changes when the parameters do.
        key = tuple([p[k] for k in keys])
        if key not in cache:
            cache.clear()
            cache[key] = (inertia_coefficients(PlantParams(*key[4:])), *key[:4])
        return cache[key]

    def outfcn(t, x, u, p):
        coefficients, mu, phi, eps, zeta = constants(p)
        tau_a, s, e, de = sliding_mode_terms(
            coefficients, active, float(u[3]), float(u[4]), float(u[5]), float(u[6]),
            float(u[0]), float(u[1]), float(u[2]), mu, phi, eps, zeta,
            cos=math.cos, sin=math.sin, absolute=abs)
        out = [0.0, 0.0, s, e, de]
        out[active] = tau_a
        return out

    params = dict(zip(gain_keys, (gains.mu, gains.phi, gains.eps, gains.zeta), strict=True))
    params.update({k: getattr(model, f) for k, f in zip(model_keys, _MODEL, strict=True)})
    return control.nlsys(
        None, outfcn, name=name, inputs=list(REFERENCE_NAMES + MEASUREMENT_NAMES),
        outputs=list(OUTPUT_NAMES), params=params)
