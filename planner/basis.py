"""Sinusoidal-trapezoid basis functions of the active joint's velocity (``docs/basis.md``).

For order k in {1, 2, 3} and i in {1..k}, basis V_ki lives on the segment
[s, e] = [(i-1) tf/k, i tf/k]: a half-cosine ramp of duration T_k = (tf/k - rho_k)/2
up to 1, a plateau of length rho_k, a half-cosine ramp back to 0. The active
joint's velocity is

    dq_a(t) = b11 V11 + b21 V21 + b22 V22 + b31 V31 + b32 V32 + b33 V33

with the parameter vector p = [rho1, rho2, rho3, b11, b21, b22, b31, b32, b33].
dq_a and ddq_a are continuous; the jerk jumps at the ramp ends (the breakpoints).

Every function takes a batch of parameter vectors, shape (..., 9), and a batch of
times, shape (T,), and returns shape (..., T).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "N_PARAMS",
    "MIN_TF",
    "BASIS_ORDER",
    "BASIS_INDEX",
    "bounds",
    "velocity",
    "acceleration",
    "position",
    "evaluate",
    "breakpoints",
    "check_parameters",
]

N_PARAMS = 9
#: Order k and index i of each of the six basis functions, in the order of the betas.
BASIS_ORDER = np.array([1, 2, 2, 3, 3, 3])
BASIS_INDEX = np.array([1, 1, 2, 1, 2, 3])
#: The paper's search domain: rho_k in [RHO_MIN, tf/k - RAMP_TIME], betas in +-BETA_MAX.
RHO_MIN, RAMP_TIME, BETA_MAX = 0.01, 0.5, 4.0
#: The shortest motion time (s) for which every rho range is non-empty (tf/3 - 0.5 > 0.01).
MIN_TF = 3 * (RAMP_TIME + RHO_MIN)


def bounds(tf: float) -> tuple[np.ndarray, np.ndarray]:
    """The paper's search domain: rho_k in [0.01, tf/k - 0.5], every beta in [-4, 4].

    Parameters
    ----------
    tf : float
        Motion time (s); must exceed :data:`MIN_TF` (1.53 s) so that every rho range
        is non-empty.

    Returns
    -------
    lower, upper : ndarray, shape (9,)
    """
    if not tf > MIN_TF:
        raise ValueError(f"tf = {tf} s is too short for the basis: it must exceed "
                         f"{MIN_TF:.2f} s (tf/3 - {RAMP_TIME} > {RHO_MIN})")
    upper_rho = tf / np.array([1.0, 2.0, 3.0]) - RAMP_TIME
    lower = np.concatenate([np.full(3, RHO_MIN), np.full(6, -BETA_MAX)])
    upper = np.concatenate([upper_rho, np.full(6, BETA_MAX)])
    return lower, upper


def check_parameters(p, tf: float) -> np.ndarray:
    """Validate a batch of parameter vectors: shape (..., 9), finite, 0 < rho_k < tf/k.

    Returns
    -------
    ndarray
        ``p`` as a float array.
    """
    p = np.asarray(p, dtype=float)
    if p.shape[-1:] != (N_PARAMS,):
        raise ValueError(f"parameter vectors must have {N_PARAMS} entries, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("parameter vectors must be finite")
    rho = p[..., :3]
    if np.any(rho < 0.0) or np.any(rho >= tf / np.array([1.0, 2.0, 3.0])):
        raise ValueError(f"plateau times rho_k must lie in [0, tf/k) for tf = {tf}")
    return p


def _geometry(p: np.ndarray, tf: float):
    """Segment start s, end e (shape (6,)) and ramp time T (shape (..., 6))."""
    k = BASIS_ORDER.astype(float)
    i = BASIS_INDEX.astype(float)
    start = (i - 1.0) * tf / k
    end = i * tf / k
    ramp = 0.5 * (tf / k - p[..., BASIS_ORDER - 1])
    return start, end, ramp


def _pieces(p, t, tf, checked=False):
    if not checked:
        p = check_parameters(p, tf)
    t = np.asarray(t, dtype=float)
    start, end, ramp = _geometry(p, tf)
    # (..., 6, T): time since the segment started and since the down-ramp started.
    ramp_ = ramp[..., None]
    rel_up = t - start[:, None]
    rel_down = t - (end[:, None] - ramp_)
    up = (rel_up >= 0.0) & (rel_up <= ramp_)
    plateau = (rel_up > ramp_) & (rel_down < 0.0)
    down = (rel_down >= 0.0) & (t <= end[:, None])
    after = t > end[:, None]
    return p, ramp_, rel_up, rel_down, up, plateau, down, after


def _combine(p, per_basis):
    return np.einsum("...j,...jt->...t", p[..., 3:], per_basis)


def velocity(p, t, tf: float) -> np.ndarray:
    """Active joint velocity dq_a(t) (rad/s).

    Parameters
    ----------
    p : array_like, shape (..., 9)
    t : array_like, shape (T,)
    tf : float

    Returns
    -------
    ndarray, shape (..., T)

    Examples
    --------
    >>> import numpy as np
    >>> table3 = [1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804]
    >>> velocity(table3, [0.0, 3.0], 3.0)
    array([0., 0.])
    """
    return _velocity(_pieces(p, t, tf))


def acceleration(p, t, tf: float) -> np.ndarray:
    """Active joint acceleration ddq_a(t) (rad/s^2); shapes as :func:`velocity`."""
    return _acceleration(_pieces(p, t, tf))


def position(p, t, tf: float, q0: float = 0.0) -> np.ndarray:
    """Active joint angle q_a(t) = q0 + integral of dq_a, in closed form (rad).

    Each V_ki integrates to (tf/k + rho_k)/2 over its segment.
    """
    return q0 + _displacement(_pieces(p, t, tf))


def evaluate(p, t, tf: float, q0: float = 0.0, checked: bool = False):
    """q_a, dq_a and ddq_a at once, sharing the piecewise bookkeeping.

    Parameters
    ----------
    p : array_like, shape (..., 9)
    t : array_like, shape (T,)
    tf : float
    q0 : float
    checked : bool, default False
        Skip validating ``p`` (the caller validated it once already).

    Returns
    -------
    q, dq, ddq : ndarray, shape (..., T)
    """
    pieces = _pieces(p, t, tf, checked)
    return q0 + _displacement(pieces), _velocity(pieces), _acceleration(pieces)


def _velocity(pieces):
    p, ramp, rel_up, rel_down, up, plateau, down, _ = pieces
    v = np.where(up, 0.5 * (1.0 - np.cos(np.pi * rel_up / ramp)), 0.0)
    v = np.where(plateau, 1.0, v)
    v = np.where(down, 0.5 * (1.0 + np.cos(np.pi * rel_down / ramp)), v)
    return _combine(p, v)


def _acceleration(pieces):
    p, ramp, rel_up, rel_down, up, _, down, _ = pieces
    rate = 0.5 * np.pi / ramp
    a = np.where(up, rate * np.sin(np.pi * rel_up / ramp), 0.0)
    a = np.where(down, -rate * np.sin(np.pi * rel_down / ramp), a)
    return _combine(p, a)


def _displacement(pieces):
    p, ramp, rel_up, rel_down, up, plateau, down, after = pieces
    half = 0.5 * ramp
    width = 1.0 / np.pi * ramp
    # Integral of each basis from its segment start to t, piece by piece.
    area_up = 0.5 * rel_up - 0.5 * width * np.sin(np.pi * rel_up / ramp)
    area_plateau = half + (rel_up - ramp)
    plateau_len = rel_up - rel_down - ramp  # = e - s - 2T, the plateau's length
    area_down = (half + plateau_len + 0.5 * rel_down
                 + 0.5 * width * np.sin(np.pi * rel_down / ramp))
    total = 2.0 * half + plateau_len
    area = np.where(up, area_up, 0.0)
    area = np.where(plateau, area_plateau, area)
    area = np.where(down, area_down, area)
    area = np.where(after, total, area)
    return _combine(p, area)


def breakpoints(p, tf: float) -> np.ndarray:
    """Times where the jerk of dq_a may jump: every segment end and ramp end.

    Parameters
    ----------
    p : array_like, shape (9,)
    tf : float

    Returns
    -------
    ndarray
        Sorted unique times in [0, tf], 0 and tf included.
    """
    p = check_parameters(p, tf)
    if p.ndim != 1:
        raise ValueError("breakpoints takes one parameter vector of shape (9,)")
    start, end, ramp = _geometry(p, tf)
    times = np.concatenate([start, start + ramp, end - ramp, end, [0.0, tf]])
    return np.unique(np.clip(times, 0.0, tf))
