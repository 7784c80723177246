"""The plant as a python-control nonlinear input/output system."""

from __future__ import annotations

import control
import numpy as np

from .params import PlantParams
from .stepper import actuated_torque, state_derivative
from .system import System

__all__ = ["plant_system", "STATE_NAMES", "INPUT_NAMES"]

STATE_NAMES = ("q1", "q2", "dq1", "dq2")
INPUT_NAMES = ("tau1", "tau2")
_FIELDS = ("m1", "m2", "L1", "L2", "J1", "J2")


def plant_system(params: PlantParams, system: System | None, name: str = "plant",
                 prefix: str = "plant_") -> control.NonlinearIOSystem:
    """Build the arm as a ``control.nlsys`` with named signals.

    States q1, q2, dq1, dq2; inputs tau1, tau2 (the passive joint's entry is
    ignored); outputs equal the states. The six physical parameters are exposed
    as ``prefix + field`` (default ``plant_m1`` ...): ``control.interconnect``
    merges the parameters of all subsystems into one dictionary without
    warning, so unprefixed names would collide with a controller's own model.

    Parameters
    ----------
    params : PlantParams
        Default values of the physical parameters.
    system : System or None
        Which joint is passive (``None``: fully actuated).
    name : str, default "plant"
        System name inside an interconnection.
    prefix : str, default "plant_"
        Prefix of the parameter names.

    Returns
    -------
    control.NonlinearIOSystem

    Examples
    --------
    >>> import numpy as np, control
    >>> from ptlum.plant import plant_system, presets
    >>> case = presets["sim1_pa"]
    >>> arm = plant_system(case.params, case.system)
    >>> arm.input_labels, arm.output_labels
    (['tau1', 'tau2'], ['q1', 'q2', 'dq1', 'dq2'])
    >>> response = control.input_output_response(arm, [0, 1], np.zeros((2, 2)), [0, 0, 1, 0])
    """
    names = {f: prefix + f for f in _FIELDS}
    cache: dict = {}

    def model(p) -> PlantParams:
        # Validating PlantParams on every right-hand side would dominate the cost.
        key = tuple(p[k] for k in names.values())
        if key not in cache:
            cache.clear()
            cache[key] = PlantParams(*key)
        return cache[key]

    def updfcn(t, x, u, p):
        return state_derivative(model(p), x, actuated_torque(system, u))

    def outfcn(t, x, u, p):
        return np.asarray(x, dtype=float)

    return control.nlsys(
        updfcn, outfcn, name=name, inputs=list(INPUT_NAMES), outputs=list(STATE_NAMES),
        states=list(STATE_NAMES),
        params={key: getattr(params, f) for f, key in names.items()},
    )
