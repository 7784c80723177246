"""The plant as a python-control nonlinear input/output system."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .params import PlantParams, require_params
from .signals import PARAMETER_NAMES, STATE_NAMES, TORQUE_NAMES
from .stepper import actuated_torque, state_derivative
from .system import System, require_system

if TYPE_CHECKING:
    import control

__all__ = ["plant_system"]


def plant_system(system: System | str | None, params: PlantParams, *, name: str = "plant",
                 prefix: str = "plant_") -> control.NonlinearIOSystem:
    """Build the arm as a ``control.nlsys`` with named signals.

    States q1, q2, dq1, dq2; inputs tau1, tau2 (the passive joint's entry is
    ignored); outputs equal the states. The six physical parameters are exposed
    as ``prefix + field`` (default ``plant_m1`` ...): ``control.interconnect``
    merges the parameters of all subsystems into one dictionary without
    warning, so unprefixed names would collide with a controller's own model.

    Parameters
    ----------
    system : System, str or None
        Which joint is passive (``None``: fully actuated).
    params : PlantParams
        Default values of the physical parameters.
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
    >>> from ptlum.plant import PlantParams, plant_system
    >>> arm = plant_system("acrobot", PlantParams(1.0, 1.0, 1.0, 1.0, 0.0833, 0.0833))
    >>> arm.input_labels, arm.output_labels
    (['tau1', 'tau2'], ['q1', 'q2', 'dq1', 'dq2'])
    >>> response = control.input_output_response(arm, [0, 1], np.zeros((2, 2)), [0, 0, 1, 0])
    """
    system = require_system(system, "plant_system", optional=True)
    params = require_params(params, "plant_system")
    names = {f: prefix + f for f in PARAMETER_NAMES}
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

    import control  # here, not at the top: its import takes 2.4 s (ptlum.plant's docstring)

    return control.nlsys(
        updfcn, outfcn, name=name, inputs=list(TORQUE_NAMES), outputs=list(STATE_NAMES),
        states=list(STATE_NAMES),
        params={key: getattr(params, f) for f, key in names.items()},
    )
