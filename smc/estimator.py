"""The online identifier as a discrete-time python-control system.

Whatever state the closed loop gains stays inside python-control systems: the
identifier's memory (running integrals and normal equations of
:class:`ptlum.plant.identification.MomentumIdentifier`) is the state vector of a
discrete-time ``control.nlsys``, advanced once per control step by the identifier's own
pure update, so that the system and the class cannot disagree.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ptlum.plant import STATE_NAMES, TORQUE_NAMES, PlantParams, require_params
from ptlum.plant.identification import (
    BASE_PARAMETER_NAMES,
    FRICTION_PARAMETER_NAMES,
    MomentumIdentifier,
)

if TYPE_CHECKING:
    import control

__all__ = ["identifier_system", "identifier_output_names"]


def identifier_output_names(friction: bool = False) -> tuple[str, ...]:
    """The outputs of :func:`identifier_system`: ``theta_a, theta_b, theta_d`` (kg m^2),
    then ``b1, b2, cf1, cf2`` with friction, then ``identified`` (1 or 0).

    Examples
    --------
    >>> identifier_output_names()
    ('theta_a', 'theta_b', 'theta_d', 'identified')
    """
    names = tuple(f"theta_{n}" for n in BASE_PARAMETER_NAMES)
    return names + (FRICTION_PARAMETER_NAMES if friction else ()) + ("identified",)


def identifier_system(nominal: PlantParams, q0, dt: float, *, friction: bool = False,
                      max_relative_error: float = 0.01, max_condition: float = 1e8,
                      window: float = 0.0, consistency: float = 0.02,
                      passive: int | None = None,
                      name: str = "identifier") -> control.NonlinearIOSystem:
    """Build the identifier as a discrete-time ``control.nlsys`` with sample time ``dt``.

    At step k it takes the measured state at t_k and the torque applied from t_k on;
    its state then holds every sample up to t_k, each paired with the torque applied
    over the interval before it. The first step only records the torque: the start is at
    rest at ``q0``, where the identities begin. The outputs at step k are the estimate
    from the samples before t_k (:meth:`MomentumIdentifier.estimate_of`): the nominal
    model, with ``identified = 0``, until the data determine it.

    Parameters
    ----------
    nominal : PlantParams
        The model before any data.
    q0 : (float, float)
        The angles at the start, at rest.
    dt : float
        The control step (s), > 0.
    friction : bool, default False
        Identify b1, b2, cf1, cf2 too.
    max_relative_error, max_condition, window, consistency : float
        As :class:`~ptlum.plant.identification.MomentumIdentifier`.
    passive : {0, 1}, optional
        The passive joint, whose identity alone then gives the arm's ratios (as
        :class:`~ptlum.plant.identification.MomentumIdentifier`).
    name : str, default "identifier"

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``q1, q2, dq1, dq2, tau1, tau2``; outputs :func:`identifier_output_names`.

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> sys = identifier_system(arm, (2.8, 1.9), 1e-3)
    >>> sys.isdtime(), sys.ninputs, sys.noutputs
    (True, 6, 4)
    >>> float(sys.output(0, np.zeros(sys.nstates), np.zeros(6))[-1])   # nothing seen yet
    0.0
    """
    nominal = require_params(nominal, "identifier_system", "nominal")
    if not (isinstance(dt, int | float) and np.isfinite(dt) and dt > 0):
        raise ValueError(f"identifier_system: dt must be a finite number > 0, got {dt!r}")
    identifier = MomentumIdentifier(nominal, q0, friction=friction,
                                    max_relative_error=max_relative_error,
                                    max_condition=max_condition, window=window,
                                    consistency=consistency, passive=passive)
    size = identifier.state_size
    # The identifier's memory, then the torque applied since the last step, then 1 once
    # a first step has been taken.
    memory, torque, primed = slice(0, size), slice(size, size + 2), size + 2

    def updfcn(t, x, u, params):
        x = np.array(x, dtype=float)
        if x[primed]:
            x[memory] = identifier.advanced(x[memory], dt, u[0:2], u[2:4], x[torque])
        x[torque] = u[4:6]
        x[primed] = 1.0
        return x

    def outfcn(t, x, u, params):
        estimate = identifier.estimate_of(np.asarray(x[memory], dtype=float))
        friction_values = [] if estimate.friction is None else list(estimate.friction)
        return [*estimate.theta, *friction_values, float(estimate.identified)]

    import control  # here, not at the top: its import takes 2.4 s (ptlum.plant's docstring)

    return control.nlsys(
        updfcn, outfcn, name=name, dt=dt, states=size + 3,
        inputs=list(STATE_NAMES + TORQUE_NAMES),
        outputs=list(identifier_output_names(friction)))
