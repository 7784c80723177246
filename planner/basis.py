"""Sinusoidal-trapezoid basis functions of the active joint's velocity (``docs/basis.md``).

For order k in {1 .. K} and i in {1..k}, basis V_ki lives on the segment
[s, e] = [(i-1) tf/k, i tf/k]: a half-cosine ramp of duration T_k = (tf/k - rho_k)/2
up to 1, a plateau of length rho_k, a half-cosine ramp back to 0. The active
joint's velocity is the sum of the K(K+1)/2 bases, each times its beta; the paper
uses K = 3:

    dq_a(t) = b11 V11 + b21 V21 + b22 V22 + b31 V31 + b32 V32 + b33 V33

with the parameter vector p = [rho1 .. rhoK, b11, b21, b22, b31, ...] (K plateaus,
then the betas order by order): for K = 3, [rho1, rho2, rho3, b11, b21, b22, b31,
b32, b33]. A vector's length fixes its K (9 for 3, 14 for 4, 20 for 5). dq_a and
ddq_a are continuous; the jerk jumps at the ramp ends (the breakpoints).

The search domain (:class:`Family`) adds what the vector does not say: the shortest
ramp (the paper's 0.25 s, from rho_k <= tf/k - 0.5) and the bound on the betas.

Every function takes a batch of parameter vectors, shape (..., n), and a batch of
times, shape (T,), and returns shape (..., T).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "start_term",
    "with_displacement",
    "N_PARAMS",
    "MIN_TF",
    "BASIS_ORDER",
    "BASIS_INDEX",
    "Family",
    "PAPER_FAMILY",
    "orders_of",
    "basis_layout",
    "bounds",
    "velocity",
    "acceleration",
    "position",
    "evaluate",
    "breakpoints",
    "displacement_gradient",
    "check_parameters",
    "fit_velocity",
]

#: The paper's domain: rho_k >= RHO_MIN, ramps of at least MIN_RAMP, betas in +-BETA_MAX.
RHO_MIN, MIN_RAMP, BETA_MAX = 0.01, 0.25, 4.0


@functools.cache
def basis_layout(orders: int) -> tuple[np.ndarray, np.ndarray]:
    """Order k and index i of each basis V_ki, in the order of the betas.

    Examples
    --------
    >>> basis_layout(3)[0].tolist(), basis_layout(3)[1].tolist()
    ([1, 2, 2, 3, 3, 3], [1, 1, 2, 1, 2, 3])
    """
    order = np.array([k for k in range(1, orders + 1) for _ in range(k)], dtype=np.int64)
    index = np.array([i for k in range(1, orders + 1) for i in range(1, k + 1)], dtype=np.int64)
    order.flags.writeable = index.flags.writeable = False
    return order, index


def orders_of(n_params: int) -> int:
    """The K of a parameter vector of length ``n_params`` = K + K(K+1)/2.

    Examples
    --------
    >>> orders_of(9), orders_of(20)
    (3, 5)
    """
    orders = round((math.sqrt(9 + 8 * n_params) - 3) / 2)
    if orders < 1 or orders + orders * (orders + 1) // 2 != n_params:
        raise ValueError(f"a parameter vector has K + K(K+1)/2 entries (9 for the paper's "
                         f"K = 3, 14, 20, ...), got {n_params}")
    return orders


#: The paper's three orders.
N_PARAMS = 9
BASIS_ORDER, BASIS_INDEX = basis_layout(3)


@dataclass(frozen=True)
class Family:
    """The planner's search domain: how many orders, the shortest ramp, the beta bound.

    Parameters
    ----------
    orders : int, default 3
        K: the bases of orders 1..K (the paper's 3).
    min_ramp : float, default 0.25
        Shortest ramp (s): rho_k <= tf/k - 2 min_ramp (the paper's tf/k - 0.5).
    beta_max : float, default 4.0
        Bound on every beta (rad/s).

    Examples
    --------
    >>> Family(orders=5, min_ramp=0.1).n_params, round(Family().min_tf, 2)
    (20, 1.53)
    """

    orders: int = 3
    min_ramp: float = MIN_RAMP
    beta_max: float = BETA_MAX

    def __post_init__(self) -> None:
        if isinstance(self.orders, bool) or not isinstance(self.orders, int | np.integer) \
                or self.orders < 1:
            raise ValueError(f"orders must be an integer >= 1, got {self.orders!r}")
        for name in ("min_ramp", "beta_max"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0 < value < math.inf):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")

    @property
    def n_params(self) -> int:
        return self.orders + self.orders * (self.orders + 1) // 2

    @property
    def min_tf(self) -> float:
        """The shortest tf (s) for which every order's plateau range is non-empty."""
        return self.orders * (2.0 * self.min_ramp + RHO_MIN)

    def check_tf(self, tf: float) -> None:
        """ValueError naming the limit when ``tf`` is too short for this family."""
        # A relative 1e-9 of slack: a motion sped up to the family's shortest time lands
        # on min_tf up to rounding.
        if not (math.isfinite(tf) and tf > self.min_tf * (1.0 - 1e-9)):
            raise ValueError(
                f"tf = {tf} s is too short for {self.orders} orders with ramps of at least "
                f"{self.min_ramp:g} s: it must exceed K (2 min_ramp + {RHO_MIN}) = "
                f"{self.min_tf:.4g} s; use fewer orders or a shorter min_ramp")

    def bounds(self, tf: float) -> tuple[np.ndarray, np.ndarray]:
        """rho_k in [RHO_MIN, tf/k - 2 min_ramp], every beta in [-beta_max, beta_max].

        Returns
        -------
        lower, upper : ndarray, shape (n_params,)
        """
        self.check_tf(tf)
        k = np.arange(1, self.orders + 1, dtype=float)
        n_beta = self.n_params - self.orders
        upper_rho = tf / k - 2.0 * self.min_ramp
        lower = np.concatenate([np.full(self.orders, RHO_MIN), np.full(n_beta, -self.beta_max)])
        upper = np.concatenate([upper_rho, np.full(n_beta, self.beta_max)])
        return lower, upper


#: The paper's family: K = 3, ramps of at least 0.25 s, betas within +-4.
PAPER_FAMILY = Family()
#: The shortest motion time (s) of the paper's family (tf/3 - 0.5 > 0.01).
MIN_TF = PAPER_FAMILY.min_tf


def bounds(tf: float, family: Family = PAPER_FAMILY) -> tuple[np.ndarray, np.ndarray]:
    """The search domain of ``family`` (default the paper's) for motion time ``tf``.

    Parameters
    ----------
    tf : float
        Motion time (s); must exceed ``family.min_tf`` (1.53 s for the paper's).
    family : Family, optional

    Returns
    -------
    lower, upper : ndarray, shape (n_params,)
    """
    return family.bounds(tf)


def check_parameters(p, tf: float) -> np.ndarray:
    """Validate a batch of parameter vectors: a K's length, finite, 0 <= rho_k < tf/k.

    Returns
    -------
    ndarray
        ``p`` as a float array.
    """
    p = np.asarray(p, dtype=float)
    if p.ndim == 0:
        raise ValueError("a parameter vector must be an array")
    orders = orders_of(p.shape[-1])
    if not np.all(np.isfinite(p)):
        raise ValueError("parameter vectors must be finite")
    rho = p[..., :orders]
    if np.any(rho < 0.0) or np.any(rho >= tf / np.arange(1, orders + 1)):
        raise ValueError(f"plateau times rho_k must lie in [0, tf/k) for tf = {tf}")
    return p


def _geometry(p: np.ndarray, tf: float):
    """Segment start s, end e (shape (n_basis,)) and ramp time T (shape (..., n_basis))."""
    order, index = basis_layout(orders_of(p.shape[-1]))
    k = order.astype(float)
    i = index.astype(float)
    start = (i - 1.0) * tf / k
    end = i * tf / k
    ramp = 0.5 * (tf / k - p[..., order - 1])
    return start, end, ramp


def _pieces(p, t, tf, checked=False):
    if not checked:
        p = check_parameters(p, tf)
    t = np.asarray(t, dtype=float)
    start, end, ramp = _geometry(p, tf)
    # (..., n_basis, T): time since the segment started and since the down-ramp started.
    ramp_ = ramp[..., None]
    rel_up = t - start[:, None]
    rel_down = t - (end[:, None] - ramp_)
    up = (rel_up >= 0.0) & (rel_up <= ramp_)
    plateau = (rel_up > ramp_) & (rel_down < 0.0)
    down = (rel_down >= 0.0) & (t <= end[:, None])
    after = t > end[:, None]
    return p, ramp_, rel_up, rel_down, up, plateau, down, after


def _combine(p, per_basis):
    return np.einsum("...j,...jt->...t", p[..., orders_of(p.shape[-1]):], per_basis)


def velocity(p, t, tf: float) -> np.ndarray:
    """Active joint velocity dq_a(t) (rad/s).

    Parameters
    ----------
    p : array_like, shape (..., n)
        Parameter vectors of any K (n = K + K(K+1)/2).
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
    p : array_like, shape (..., n)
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


def displacement_gradient(p, tf: float) -> np.ndarray:
    """Derivative of the whole displacement q_a(tf) - q_a0 with respect to ``p``.

    The displacement is sum_ki beta_ki (tf/k + rho_k) / 2, linear in each beta and in
    each rho.

    Parameters
    ----------
    p : array_like, shape (n,)
    tf : float

    Returns
    -------
    ndarray, shape (n,)

    Examples
    --------
    >>> displacement_gradient([1.0, 0.5, 0.01, 1.0, 0, 0, 0, 0, 0], 3.0)[[0, 3]].tolist()
    [0.5, 2.0]
    """
    p = check_parameters(p, tf)
    if p.ndim != 1:
        raise ValueError("displacement_gradient takes one parameter vector")
    orders = orders_of(p.size)
    order, _ = basis_layout(orders)
    beta = p[orders:]
    gradient = np.empty(p.size)
    gradient[orders:] = 0.5 * (tf / order + p[order - 1])
    gradient[:orders] = 0.5 * np.bincount(order - 1, weights=beta, minlength=orders)
    return gradient


def with_displacement(P, tf: float, displacement: float,
                      family: Family = PAPER_FAMILY) -> tuple[np.ndarray, np.ndarray]:
    """The points nearest to ``P`` whose bases move the active joint by ``displacement``.

    The displacement, sum_ki beta_ki (tf/k + rho_k) / 2, is linear in the betas once the
    rhos are fixed, with positive weights w_ki = (tf/k + rho_k) / 2. So the betas nearest
    to a point's (Euclidean) on that hyperplane within the family's beta bound are
    ``clip(beta + lam w, -beta_max, beta_max)``, the constrained projection's optimality
    condition, with ``lam`` the root of a nondecreasing piecewise-linear function of it
    (found by bisection to the last bit). The rhos are kept.

    Parameters
    ----------
    P : array_like, shape (N, n)
        Parameter vectors of ``family`` (rhos within its bounds).
    tf : float
    displacement : float
        What the bases' sum must move the active joint by (rad).
    family : Family, default the paper's

    Returns
    -------
    points : ndarray, shape (N, n)
    reached : ndarray of bool, shape (N,)
        False where no betas within the bound give the displacement with those rhos
        (the row then has the betas at the bound nearest to it).

    Examples
    --------
    >>> points, reached = with_displacement([[1.0, 0.5, 0.1, 0, 0, 0, 0, 0, 0]], 3.0, 2.0)
    >>> bool(reached[0]), round(float(position(points[0], [3.0], 3.0)[0]), 12)
    (True, 2.0)
    """
    P = check_parameters(np.atleast_2d(P), tf)
    orders = family.orders
    if P.shape[1] != family.n_params:
        raise ValueError(f"points of {P.shape[1]} parameters, the family has "
                         f"{family.n_params}")
    order, _ = basis_layout(orders)
    beta = P[:, orders:]
    weight = 0.5 * (tf / order + P[:, order - 1])
    bound = family.beta_max

    def moved(lam):
        return np.clip(beta + lam[:, None] * weight, -bound, bound)

    def reached_by(lam):
        return np.sum(weight * moved(lam), axis=1)

    # Between these every beta moves from -bound to +bound.
    low = np.min((-bound - beta) / weight, axis=1)
    high = np.max((bound - beta) / weight, axis=1)
    reached = (reached_by(low) <= displacement) & (displacement <= reached_by(high))
    for _ in range(_BISECTIONS):
        middle = 0.5 * (low + high)
        short = reached_by(middle) < displacement
        low, high = np.where(short, middle, low), np.where(short, high, middle)
    points = P.copy()
    points[:, orders:] = moved(0.5 * (low + high))
    return points, reached


#: Halvings of the bracket of lam: from a bracket of order 10 to below 1e-16 of it.
_BISECTIONS = 64


def start_term(t, velocity: float, decay: float):
    """The term that lets a motion start moving: ``velocity (1 + cos(pi t / decay)) / 2``
    on [0, decay], zero after (``docs/basis.md``).

    Added to the basis sum, it starts the active joint at the measured ``velocity`` with
    zero acceleration and hands over to the bases, which all start at rest, within
    ``decay`` seconds; ``decay`` is a breakpoint of the motion.

    Parameters
    ----------
    t : array_like, shape (T,)
    velocity : float
        The active joint's velocity at t = 0 (rad/s).
    decay : float
        How long the term lasts (s), > 0.

    Returns
    -------
    offset, dq, ddq : ndarray, shape (T,)
        Its displacement since 0 (rad), velocity and acceleration.

    Examples
    --------
    >>> offset, dq, ddq = start_term([0.0, 0.5, 1.0], 2.0, 1.0)
    >>> dq.tolist(), float(offset[-1])          # the displacement ends at velocity decay / 2
    ([2.0, 1.0, 0.0], 1.0)
    """
    t = np.asarray(t, dtype=float)
    inside = t < decay
    x = np.pi * np.minimum(t, decay) / decay
    offset = np.where(inside, velocity * (0.5 * t + 0.5 * decay / np.pi * np.sin(x)),
                      0.5 * velocity * decay)
    dq = np.where(inside, 0.5 * velocity * (1.0 + np.cos(x)), 0.0)
    ddq = np.where(inside, -0.5 * velocity * np.pi / decay * np.sin(x), 0.0)
    return offset, dq, ddq


def fit_velocity(t, dq, tf: float, family: Family = PAPER_FAMILY, rho=None) -> np.ndarray:
    """The vector of ``family`` whose velocity is nearest a given profile, in least squares.

    For given plateaus the velocity is linear in the betas, so they are one linear
    least-squares solve (clipped to the family's bound). A re-plan starts its search from
    the rest of the motion it replaces, refitted on its own, shorter window: the old
    vector itself describes another motion there.

    Parameters
    ----------
    t : array_like, shape (T,)
        Times in [0, tf] (s).
    dq : array_like, shape (T,)
        The velocity to fit (rad/s).
    tf : float
        The fitted motion's time (s).
    family : Family, default the paper's
    rho : array_like, shape (K,), optional
        The plateaus; by default each order's in the middle of its range.

    Returns
    -------
    ndarray, shape (family.n_params,)

    Examples
    --------
    >>> import numpy as np
    >>> table3 = np.array([1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804])
    >>> t = np.linspace(0.0, 3.0, 301)
    >>> fitted = fit_velocity(t, velocity(table3, t, 3.0), 3.0, rho=table3[:3])
    >>> bool(np.allclose(fitted, table3))
    True
    """
    t = np.asarray(t, dtype=float)
    lower, upper = family.bounds(tf)
    orders = family.orders
    rho = 0.5 * (lower[:orders] + upper[:orders]) if rho is None else \
        np.clip(np.asarray(rho, dtype=float), lower[:orders], upper[:orders])
    n_beta = family.n_params - orders
    # One vector per basis, its beta 1 and the others 0: the columns of the design matrix.
    unit = np.concatenate([np.broadcast_to(rho, (n_beta, orders)), np.eye(n_beta)], axis=1)
    design = velocity(unit, t, tf).T
    beta, *_ = np.linalg.lstsq(design, np.asarray(dq, dtype=float), rcond=None)
    return np.concatenate([rho, np.clip(beta, lower[orders:], upper[orders:])])


def breakpoints(p, tf: float) -> np.ndarray:
    """Times where the jerk of dq_a may jump: every segment end and ramp end.

    Parameters
    ----------
    p : array_like, shape (n,)
    tf : float

    Returns
    -------
    ndarray
        Sorted unique times in [0, tf], 0 and tf included.
    """
    p = check_parameters(p, tf)
    if p.ndim != 1:
        raise ValueError("breakpoints takes one parameter vector")
    start, end, ramp = _geometry(p, tf)
    times = np.concatenate([start, start + ramp, end - ramp, end, [0.0, tf]])
    return np.unique(np.clip(times, 0.0, tf))
