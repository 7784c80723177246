"""Rigid-body dynamics of the planar two-link arm (``docs/model.md``).

    M(q) ddq + H(q, dq) = tau

with, for l_i = L_i / 2 and J_i about each centre of mass,

    m11 = J1 + J2 + m1 l1^2 + m2 (L1^2 + l2^2) + 2 m2 L1 l2 cos q2
    m12 = m21 = J2 + m2 (l2^2 + L1 l2 cos q2)
    m22 = J2 + m2 l2^2
    h1 = -m2 L1 l2 sin q2 (dq2^2 + 2 dq1 dq2)
    h2 =  m2 L1 l2 sin q2 dq1^2

The paper prints ``L2^2`` in m11; that is erratum E1 (``docs/errata.md``), corrected here.

Every function broadcasts over leading batch dimensions: ``q`` and ``dq`` have
shape ``(..., 2)``. Only numpy; no loop over samples.
"""

from __future__ import annotations

import numpy as np

from .params import PlantParams

__all__ = [
    "mass_matrix",
    "bias",
    "forward_dynamics",
    "inverse_dynamics",
    "kinetic_energy",
    "momentum",
    "inertia_coefficients",
    "model_entries",
]


def inertia_coefficients(params: PlantParams) -> tuple[float, float, float]:
    """The constants (a, b, d) with m11 = a + 2 b cos q2, m12 = d + b cos q2, m22 = d.

    Parameters
    ----------
    params : PlantParams

    Returns
    -------
    a, b, d : float
    """
    l1, l2 = params.l1, params.l2
    a = params.J1 + params.J2 + params.m1 * l1**2 + params.m2 * (params.L1**2 + l2**2)
    b = params.m2 * params.L1 * l2
    d = params.J2 + params.m2 * l2**2
    return a, b, d


def model_entries(coefficients, q2, dq1, dq2, cos=np.cos, sin=np.sin):
    """The entries m11, m12, m22, h1, h2 from the constants of :func:`inertia_coefficients`.

    The one place the formulas of M and H are written. It takes plain floats
    (with ``cos=math.cos, sin=math.sin``) as well as arrays, so that a
    controller evaluated one sample at a time avoids numpy's per-call cost.

    Parameters
    ----------
    coefficients : tuple of float
        (a, b, d) of :func:`inertia_coefficients`.
    q2, dq1, dq2 : float or ndarray
    cos, sin : callable, default numpy's

    Returns
    -------
    m11, m12, m22, h1, h2 : float or ndarray

    Examples
    --------
    >>> import math
    >>> from ptlum.plant import PlantParams
    >>> c = inertia_coefficients(PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267))
    >>> m11, m12, m22, h1, h2 = model_entries(c, 0.0, 1.0, 0.0, math.cos, math.sin)
    >>> h1 == h2 == 0.0
    True
    """
    a, b, d = coefficients
    c2, bs2 = cos(q2), b * sin(q2)
    return (a + 2.0 * b * c2, d + b * c2, d + 0.0 * c2,
            -bs2 * (dq2 * dq2 + 2.0 * dq1 * dq2), bs2 * dq1 * dq1)


def _entries(params: PlantParams, q: np.ndarray):
    m11, m12, m22, _, _ = model_entries(inertia_coefficients(params), q[..., 1], 0.0, 0.0)
    return m11, m12, m22


def mass_matrix(params: PlantParams, q) -> np.ndarray:
    """Inertia matrix M(q).

    Parameters
    ----------
    params : PlantParams
    q : array_like, shape (..., 2)
        Joint angles in rad.

    Returns
    -------
    ndarray, shape (..., 2, 2)

    Examples
    --------
    >>> import numpy as np
    >>> from ptlum.plant import PlantParams
    >>> mass_matrix(PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267), np.zeros(2)).shape
    (2, 2)
    """
    q = np.asarray(q, dtype=float)
    m11, m12, m22 = _entries(params, q)
    return np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], -2)


def bias(params: PlantParams, q, dq) -> np.ndarray:
    """Coriolis and centrifugal vector H(q, dq) of Eq. 2.

    Parameters
    ----------
    params : PlantParams
    q, dq : array_like, shape (..., 2)

    Returns
    -------
    ndarray, shape (..., 2)
    """
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    _, _, _, h1, h2 = model_entries(inertia_coefficients(params), q[..., 1], dq[..., 0],
                                    dq[..., 1])
    return np.stack([h1, h2], -1)


def forward_dynamics(params: PlantParams, q, dq, tau) -> np.ndarray:
    """Joint accelerations ddq = M(q)^-1 (tau - H(q, dq)).

    Parameters
    ----------
    params : PlantParams
    q, dq, tau : array_like, shape (..., 2)

    Returns
    -------
    ndarray, shape (..., 2)
    """
    q = np.asarray(q, dtype=float)
    m11, m12, m22 = _entries(params, q)
    rhs = np.asarray(tau, dtype=float) - bias(params, q, dq)
    det = m11 * m22 - m12 * m12
    r1, r2 = rhs[..., 0], rhs[..., 1]
    return np.stack([(m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det], -1)


def inverse_dynamics(params: PlantParams, q, dq, ddq) -> np.ndarray:
    """Joint torques tau = M(q) ddq + H(q, dq).

    Parameters
    ----------
    params : PlantParams
    q, dq, ddq : array_like, shape (..., 2)

    Returns
    -------
    ndarray, shape (..., 2)
    """
    q = np.asarray(q, dtype=float)
    ddq = np.asarray(ddq, dtype=float)
    m11, m12, m22 = _entries(params, q)
    h = bias(params, q, dq)
    ddq1, ddq2 = ddq[..., 0], ddq[..., 1]
    return np.stack([m11 * ddq1 + m12 * ddq2, m12 * ddq1 + m22 * ddq2], -1) + h


def kinetic_energy(params: PlantParams, q, dq) -> np.ndarray:
    """Kinetic energy dq^T M(q) dq / 2 (J); the only energy, since the plane is horizontal.

    Parameters
    ----------
    params : PlantParams
    q, dq : array_like, shape (..., 2)

    Returns
    -------
    ndarray, shape (...)
    """
    dq = np.asarray(dq, dtype=float)
    p = momentum(params, q, dq)
    return 0.5 * np.sum(p * dq, axis=-1)


def momentum(params: PlantParams, q, dq) -> np.ndarray:
    """Generalised momentum p = M(q) dq.

    With no gravity q1 is cyclic, so p[0] is conserved whenever tau1 = 0
    (the Acrobot).

    Parameters
    ----------
    params : PlantParams
    q, dq : array_like, shape (..., 2)

    Returns
    -------
    ndarray, shape (..., 2)
    """
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    m11, m12, m22 = _entries(params, q)
    dq1, dq2 = dq[..., 0], dq[..., 1]
    return np.stack([m11 * dq1 + m12 * dq2, m12 * dq1 + m22 * dq2], -1)
