"""Joint friction: viscous and smooth Coulomb, the one law every part of ptlum uses.

On joint i, with velocity dq_i,

    tau_f,i = -b_i dq_i - cf_i tanh(dq_i / COULOMB_VELOCITY)

``b_i`` in N m s/rad, ``cf_i`` in N m. The tanh is Coulomb's sign law made smooth
(an integrator with a fixed step cannot stop on a discontinuity, and a measured velocity
is never exactly zero); below about ``COULOMB_VELOCITY`` the law is viscous, with slope
``cf_i / COULOMB_VELOCITY``. See ``docs/identification.md``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["COULOMB_VELOCITY", "friction_torque", "coulomb_shape"]

#: The velocity scale of the smooth Coulomb law (rad/s): tanh(dq / COULOMB_VELOCITY).
COULOMB_VELOCITY = 1e-2


def coulomb_shape(dq) -> np.ndarray:
    """tanh(dq / COULOMB_VELOCITY): the smooth sign of each velocity.

    Parameters
    ----------
    dq : array_like

    Returns
    -------
    ndarray, the shape of ``dq``

    Examples
    --------
    >>> coulomb_shape([0.0, 1.0, -1.0]).round(6).tolist()
    [0.0, 1.0, -1.0]
    """
    return np.tanh(np.asarray(dq, dtype=float) / COULOMB_VELOCITY)


def friction_torque(dq, b=(0.0, 0.0), cf=(0.0, 0.0)) -> np.ndarray:
    """The friction torque on each joint (N m).

    Parameters
    ----------
    dq : array_like, shape (..., 2)
        Joint velocities (rad/s).
    b : (float, float), default no viscous friction
        Viscous coefficients (N m s/rad).
    cf : (float, float), default no Coulomb friction
        Coulomb levels (N m).

    Returns
    -------
    ndarray, shape (..., 2)

    Examples
    --------
    >>> friction_torque([0.5, -2.0], b=(0.01, 0.02), cf=(0.1, 0.0)).round(4).tolist()
    [-0.105, 0.04]
    """
    dq = np.asarray(dq, dtype=float)
    return -np.asarray(b, dtype=float) * dq - np.asarray(cf, dtype=float) * coulomb_shape(dq)
