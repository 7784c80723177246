"""The closed loop without the zero-order hold: the co-simulation's yardstick.

:func:`continuous_response` simulates reference, controller and plant as one
python-control system (:func:`ptlum.smc.closed_loop_system`) with an adaptive
solver; the difference to the co-simulation is the hold's first-order error.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ptlum.plant import PlantParams, System, plant_system
from ptlum.smc import Reference, closed_loop_system

if TYPE_CHECKING:
    import control

__all__ = ["continuous_response"]


def continuous_response(system: System, params: PlantParams,
                        controller: control.NonlinearIOSystem, reference: Reference, q0,
                        time: np.ndarray, dq0=(0.0, 0.0), rtol: float = 1e-9,
                        atol: float = 1e-11) -> np.ndarray:
    """The same loop as :func:`~ptlum.experiments.cosim.cosimulate`, without the hold.

    Parameters
    ----------
    system : System
    params : PlantParams
        The plant's parameters.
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
    loop = closed_loop_system(plant_system(system, params), controller, reference)
    x0 = np.concatenate([np.asarray(q0, dtype=float), np.asarray(dq0, dtype=float)])
    import control  # here, not at the top: its import takes 2.4 s (ptlum.plant's docstring)

    response = control.input_output_response(
        loop, time, 0.0, x0, solve_ivp_method="DOP853",
        solve_ivp_kwargs={"rtol": rtol, "atol": atol})
    return np.asarray(response.states).T
