"""Online identification of the arm from its measured motion: the momentum identities.

Without gravity the dynamics are linear in three base parameters, the constants of
:func:`ptlum.plant.dynamics.inertia_coefficients`,

    theta = (a, b, d),   m11 = a + 2 b cos q2,  m12 = d + b cos q2,  m22 = d.

Lagrange's equations in momentum form, dp/dt = tau + dT/dq + tau_f, integrated from the
start at rest (p = 0 there), give two identities per sample that need only the measured
q, dq and the applied torque, no differentiated acceleration (``docs/identification.md``):

    a dq1 + b cos q2 (2 dq1 + dq2) + d dq2         + b1 (q1 - q10) + cf1 C1 = T1
    b (cos q2 dq1 + S) + d (dq1 + dq2)             + b2 (q2 - q20) + cf2 C2 = T2

with ``T_i`` the integral of the applied torque on joint i, ``S`` the integral of
``sin q2 (dq1^2 + dq1 dq2)``, and ``C_i`` the integral of the smooth Coulomb shape
(:mod:`ptlum.plant.friction`); the friction terms only when friction is identified too.
The passive joint's identity is homogeneous (its T is zero): it fixes the ratios, the
active joint's the scale. Given the passive joint (``passive``), the identifier takes the
ratios from that identity alone, which no actuator drives, and only what it leaves free
from the active joint's: torque the actuator adds unseen then cannot reach them.

:class:`MomentumIdentifier` accumulates the normal equations of both identities sample by
sample (recursive least squares, O(n^2) per sample, with the velocity noise's bias
taken out) and returns an :class:`Estimate` with its covariance. Until the data
determine every parameter to ``max_relative_error`` (no motion yet, or too little), the
estimate is the nominal model, flagged ``identified = False``. With friction, while the
seven are not determined, it fits fewer: (a, b, d) with the active joint's friction
pair, else (a, b, d) alone.

With a ``window`` it also fits the same rows with an unknown offset per identity and per
window (fixed effects), from sums of each window's rows shifted by its first, and takes
that fit when the two disagree: torque the actuator adds unseen is in every row from the
start, and in the windowed fit only where it happened (``docs/identification.md``,
"Torque the identities do not see").

Why one long module: the regressor, the memory's layout, its compiled update and the
fits read one another's rows and offsets; split, each would restate the layout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

from .dynamics import inertia_coefficients
from .friction import FRICTION_NAMES, coulomb_shape_single
from .observer import SECOND_DIFFERENCE_VARIANCE
from .params import PlantParams, require_params

__all__ = ["BASE_PARAMETER_NAMES", "FRICTION_PARAMETER_NAMES", "Estimate",
           "MomentumIdentifier", "momentum_regressor", "equivalent_params",
           "velocity_noise_normal", "velocity_noise_rows"]

#: The base parameters (kg m^2), in the order of ``Estimate.theta``.
BASE_PARAMETER_NAMES = ("a", "b", "d")
#: The friction parameters identified with ``friction=True``: N m s/rad, N m.
FRICTION_PARAMETER_NAMES = FRICTION_NAMES
#: What counts as a large friction parameter, for scaling and relative errors only.
_FRICTION_SCALES = (1e-2, 1e-2, 1e-2, 1e-2)
#: Each joint's friction pair (b_i, cf_i) among the unknowns (a, b, d, b1, b2, cf1, cf2):
#: 0 the shoulder, 1 the elbow.
_PAIR_COLUMNS = ((3, 5), (4, 6))
#: The inertia's columns (a, b, d).
_INERTIA = (0, 1, 2)
#: The columns of each joint's identity (0 the shoulder's: a, b, d, b1, cf1; 1 the
#: elbow's: b, d, b2, cf2), the passive joint's ratios are taken from.
_IDENTITY_COLUMNS = ((0, 1, 2, 3, 5), (1, 2, 4, 6))


def momentum_regressor(q, dq, s, q0, coulomb=None) -> np.ndarray:
    """The rows Y of the momentum identities, Y x = [T1, T2], for samples of a motion.

    Parameters
    ----------
    q, dq : array_like, shape (..., 2)
        Measured angles (rad) and velocities (rad/s).
    s : array_like, shape (...)
        The integral of ``sin q2 (dq1^2 + dq1 dq2)`` from the start (rad^2/s).
    q0 : (float, float)
        The angles at the start, at rest.
    coulomb : array_like, shape (..., 2), optional
        The integrals ``C_i`` of the smooth Coulomb shape (s); with it the rows also
        have the friction columns b1, b2, cf1, cf2.

    Returns
    -------
    ndarray, shape (..., 2, 3) or (..., 2, 7)
        Columns a, b, d (then b1, b2, cf1, cf2); row i is joint i's identity.

    Examples
    --------
    >>> momentum_regressor([0.0, 0.0], [1.0, 0.0], 0.0, (0.0, 0.0)).tolist()
    [[1.0, 2.0, 0.0], [0.0, 1.0, 1.0]]
    """
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    s = np.asarray(s, dtype=float)
    # One sample, as the recursive identifier feeds it at every control step, is built
    # from floats: the same formulas at a tenth of the cost of stacking arrays.
    scalar = q.ndim == 1 and dq.ndim == 1 and s.ndim == 0
    if scalar:
        (q1, q2), (dq1, dq2), s = q.tolist(), dq.tolist(), float(s)
        cos, zero = math.cos, 0.0
    else:
        q1, q2, dq1, dq2 = q[..., 0], q[..., 1], dq[..., 0], dq[..., 1]
        cos, zero = np.cos, np.zeros_like(dq[..., 0])
    c2 = cos(q2)
    rows = [[dq1, c2 * (2.0 * dq1 + dq2), dq2],
            [zero, c2 * dq1 + s, dq1 + dq2]]
    if coulomb is not None:
        coulomb = np.asarray(coulomb, dtype=float)
        c_1, c_2 = (coulomb.tolist() if scalar else (coulomb[..., 0], coulomb[..., 1]))
        rows[0] += [q1 - float(q0[0]), zero, c_1, zero]
        rows[1] += [zero, q2 - float(q0[1]), zero, c_2]
    if scalar:
        return np.array(rows)
    return np.stack([np.stack(np.broadcast_arrays(*row), -1) for row in rows], -2)


def velocity_noise_normal(var1: float, var2: float, samples: float, c_sum: float,
                          c2_sum: float) -> np.ndarray:
    """What white noise on the measured velocities adds to the normal equations of the
    (a, b, d) columns, in expectation (``docs/identification.md``): the sum of E[N^T N]
    over ``samples`` samples, N the noise part of the rows [n1, c (2 n1 + n2), n2] and
    [0, c n1, n1 + n2], with c = cos q2 summed to ``c_sum`` and c^2 to ``c2_sum``.

    Parameters
    ----------
    var1, var2 : float
        The velocities' noise variances (rad^2/s^2).
    samples, c_sum, c2_sum : float

    Returns
    -------
    ndarray, shape (3, 3)

    Examples
    --------
    >>> velocity_noise_normal(1.0, 0.0, 1.0, 1.0, 1.0).tolist()
    [[1.0, 2.0, 0.0], [2.0, 5.0, 1.0], [0.0, 1.0, 1.0]]
    """
    return _noise_share(float(var1), float(var2), float(samples), float(c_sum),
                        float(c2_sum), _UNIT_OUTER, -1)


def velocity_noise_rows(var1: float, var2: float, samples: float, c_sum: float,
                        c2_sum: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`velocity_noise_normal` split into its two identities' shares: joint 1's row
    [n1, c (2 n1 + n2), n2], then joint 2's [0, c n1, n1 + n2].

    Examples
    --------
    >>> first, second = velocity_noise_rows(1.0, 0.0, 1.0, 1.0, 1.0)
    >>> second.tolist()
    [[0.0, 0.0, 0.0], [0.0, 1.0, 1.0], [0.0, 1.0, 1.0]]
    """
    args = (float(var1), float(var2), float(samples), float(c_sum), float(c2_sum))
    return _noise_share(*args, _UNIT_OUTER, 0), _noise_share(*args, _UNIT_OUTER, 1)


def equivalent_params(nominal: PlantParams, theta) -> PlantParams:
    """An arm with the base parameters ``theta``: the nominal one adjusted where possible.

    The dynamics depend on the six parameters only through theta, so this arm moves
    exactly like any other with the same theta: it is what a model that takes
    :class:`PlantParams` (the planner, the controller) is given.

    First choice: the nominal m1, L1 and L2, with m2 = b / (L1 l2), J2 = d - m2 l2^2 and
    J1 = a - J2 - m1 l1^2 - m2 (L1^2 + l2^2). Those inertias are small differences of
    large terms and go negative for a plausible theta (a 10 % longer link 1), so failing
    that, an arm built from theta alone: J2 = gamma d, m2 l2^2 = (1 - gamma) d with the
    nominal l2, L1 from b, and the rest of a split evenly between J1 and m1 l1^2. It
    exists whenever the inertia matrix is positive definite (a d - d^2 - b^2 > 0), with
    gamma = (1 - b^2 / (d (a - d))) / 2.

    Parameters
    ----------
    nominal : PlantParams
    theta : (float, float, float)
        (a, b, d) in kg m^2.

    Returns
    -------
    PlantParams

    Raises
    ------
    ValueError
        theta is not the inertia of any arm (its inertia matrix is not positive definite
        for every q2).

    Examples
    --------
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> same = equivalent_params(arm, inertia_coefficients(arm))
    >>> round(same.m2, 12), round(same.J1, 12), round(same.J2, 12)
    (0.5, 0.0042, 0.0267)
    >>> longer = PlantParams(0.2, 0.5, 0.55, 0.8, 0.0042, 0.0267)   # J1 would be < 0
    >>> theta = inertia_coefficients(longer)
    >>> np.allclose(inertia_coefficients(equivalent_params(arm, theta)), theta)
    True
    """
    nominal = require_params(nominal, "equivalent_params", "nominal")
    a, b, d = (float(v) for v in theta)
    l1, l2 = nominal.l1, nominal.l2
    if not (a > 0 and b > 0 and d > 0 and a * d - d * d - b * b > 0):
        raise ValueError(f"theta = ({a:.6g}, {b:.6g}, {d:.6g}) is not the inertia of an arm: "
                         f"it needs a, b, d > 0 and a d - d^2 - b^2 > 0")
    m2 = b / (nominal.L1 * l2)
    J2 = d - m2 * l2 ** 2
    J1 = a - J2 - nominal.m1 * l1 ** 2 - m2 * (nominal.L1 ** 2 + l2 ** 2)
    if J1 > 0 and J2 > 0:
        return replace(nominal, m2=m2, J1=J1, J2=J2)
    gamma = 0.5 * (1.0 - b * b / (d * (a - d)))
    m2 = (1.0 - gamma) * d / l2 ** 2
    L1 = b / (m2 * l2)
    rest = a - d - m2 * L1 ** 2
    return replace(nominal, m1=0.5 * rest / (0.5 * L1) ** 2, m2=m2, L1=L1, J1=0.5 * rest,
                   J2=gamma * d)


@dataclass(frozen=True)
class Estimate:
    """What :meth:`MomentumIdentifier.estimate` returns.

    Attributes
    ----------
    theta : ndarray, shape (3,)
        (a, b, d), kg m^2: identified, or the nominal model's while ``identified`` is False.
    friction : ndarray, shape (4,) or None
        (b1, b2, cf1, cf2) when friction is identified (zeros while
        ``friction_identified`` is False), None when it is not asked for.
    covariance : ndarray, shape (n, n)
        Of all the parameters, from the residual variance of the fit (inf while the data
        do not determine them). The identities' residuals are correlated in time, so
        read it as an excitation measure more than as a confidence region.
    relative_error : ndarray, shape (n,)
        Standard deviations, relative to the nominal theta and to 0.01 for friction.
    condition : float
        Condition number of the scaled normal equations (inf before any motion).
    identified : bool
        theta's relative errors within ``max_relative_error`` and the condition number
        within ``max_condition``.
    samples : int
        Samples accumulated.
    friction_identified : bool
        With friction: the friction's relative errors within ``max_relative_error`` too,
        all four, or the active joint's pair with the passive joint's at 0 and its
        relative errors inf (``MomentumIdentifier``'s ``friction``). When neither is
        determined (noise, little motion) but (a, b, d) alone are, ``theta`` is their fit
        without friction and this is False.
    windowed : bool
        The estimate is the fit with an offset per window, taken because the fit from the
        start disagreed with it (``MomentumIdentifier``'s ``window``).
    """

    theta: np.ndarray
    friction: np.ndarray | None
    covariance: np.ndarray
    relative_error: np.ndarray
    condition: float
    identified: bool
    samples: int
    friction_identified: bool = False
    windowed: bool = False

    def params(self, nominal: PlantParams) -> PlantParams:
        """The estimate as an arm (:func:`equivalent_params`); the nominal arm itself while
        not identified."""
        return nominal if not self.identified else equivalent_params(nominal, self.theta)


class MomentumIdentifier:
    """Recursive least squares on the momentum identities, from a start at rest.

    Parameters
    ----------
    nominal : PlantParams
        The model believed before any data: scales the unknowns, and is the estimate until
        the data determine it.
    q0 : (float, float)
        The angles at the start, where the arm is at rest.
    friction : bool, default False
        Identify b1, b2, cf1, cf2 too. While the data do not determine all seven
        parameters, (a, b, d) with the active joint's pair (b_i, cf_i) are fitted when
        ``passive`` is given and they are determined (the passive joint's pair then
        reads 0, its relative errors inf), else (a, b, d) alone (the normal equations'
        leading block), so asking for friction never leaves the nominal model in place
        longer. A joint that turns mostly one way keeps its own pair nearly collinear.
    max_relative_error : float, default 0.01
        The largest relative standard deviation of any parameter for the estimate to be
        taken.
    max_condition : float, default 1e8
        The largest condition number of the scaled normal equations.
    bias_compensated : bool, default True
        Take the velocity noise's share out of the normal equations (bias-compensated
        least squares, ``docs/identification.md``), with the noise measured from the
        velocities' second differences; False is plain least squares, which noise on dq
        pulls towards zero (-0.9 to -1.8 % on the Pendubot at 0.01 rad/s).
    window : float, default 0.0
        Also fit the identities with an unknown offset per identity and per window of
        this many seconds (fixed effects: each window's mean taken out of its rows and
        right-hand sides), and take that fit when the two disagree. Torque the actuator
        adds unseen (noise, a push) is in every row from the start, but only in the
        windows it falls in. 0: the fit from the start only.
    consistency : float, default 0.02
        With a window: the largest relative gap between the two fits' (a, b, d) (or 3 of
        the windowed fit's relative standard deviations, if more) at which the fit from
        the start is kept; beyond it, or when only the windowed fit determines theta,
        the estimate is the windowed fit, flagged ``Estimate.windowed``.
    passive : {0, 1}, optional
        The passive joint (0 the shoulder, 1 the elbow). Given, theta's ratios come from
        the passive joint's identity alone and only its scale (with a for the Pendubot)
        from the active joint's: no actuator drives the passive joint, so torque the
        actuator adds unseen (noise, a lag) leaves that identity exact, and the passive
        joint's motion depends on those ratios alone (``docs/identification.md``). They
        replace those of the fit of both identities only where the two differ by more
        than 0.15 % (b / d or a / d): under sensor noise alone they agree, and the fit
        of both is the less noisy. None: both identities fitted together. Either way
        whether theta is identified, and its covariance, are those of the fit of both.
    lags : int, default 0
        Also keep the torque integrals of 1 .. ``lags`` steps ago, for
        :meth:`delay_residuals` and the estimate paired with a late sensor
        (``docs/identification.md``, "A late sensor"); 0 keeps none.

    Examples
    --------
    A noise-free motion of the true arm, stepped by the native plant:

    >>> from ptlum.plant import NativePlant, PlantParams
    >>> true = PlantParams(0.22, 0.46, 0.5, 0.8, 0.0046, 0.0250)
    >>> nominal = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> arm = NativePlant("pendubot", true)
    >>> arm.reset((2.8, 1.9))
    >>> identifier = MomentumIdentifier(nominal, (2.8, 1.9))
    >>> for k in range(1000):
    ...     tau = (0.3 * np.sin(6.0 * k * 1e-3), 0.0)
    ...     x = arm.step(1e-3, tau)
    ...     identifier.update(1e-3, x[:2], x[2:], tau)
    >>> estimate = identifier.estimate()
    >>> estimate.identified, np.allclose(estimate.theta, inertia_coefficients(true), rtol=1e-5)
    (True, True)
    """

    def __init__(self, nominal: PlantParams, q0, friction: bool = False,
                 max_relative_error: float = 0.01, max_condition: float = 1e8,
                 bias_compensated: bool = True, window: float = 0.0,
                 consistency: float = 0.02, passive: int | None = None, lags: int = 0):
        self.nominal = require_params(nominal, "MomentumIdentifier", "nominal")
        self.q0 = np.array(q0, dtype=float)
        if self.q0.shape != (2,) or not np.all(np.isfinite(self.q0)):
            raise ValueError(f"q0 must be two finite angles, got {q0!r}")
        for name, value in (("max_relative_error", max_relative_error),
                            ("max_condition", max_condition)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        for name, value in (("window", window), ("consistency", consistency)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if passive not in (None, 0, 1) or isinstance(passive, bool):
            raise ValueError(f"passive must be 0, 1 or None, got {passive!r}")
        if isinstance(lags, bool) or not isinstance(lags, int) or lags < 0:
            raise ValueError(f"lags must be an integer >= 0, got {lags!r}")
        self.lags = lags
        self.passive = passive
        self.window = float(window)
        self.consistency = float(consistency)
        self.friction = bool(friction)
        self.bias_compensated = bool(bias_compensated)
        self.max_relative_error = float(max_relative_error)
        self.max_condition = float(max_condition)
        self._theta0 = np.array(inertia_coefficients(self.nominal))
        scales = list(self._theta0) + (list(_FRICTION_SCALES) if self.friction else [])
        self._scale = np.array(scales)
        self.n = n = self._scale.size
        # The whole memory in one flat vector, so that a discrete-time python-control
        # system can hold it as its state (ptlum.smc.identifier_system): the running
        # integrals since the start (of the applied torque, exact under a zero-order
        # hold; of sin q2 (dq1^2 + dq1 dq2) and of the Coulomb shape by the trapezoid
        # rule), the last integrands (zero at rest), then the normal equations of the
        # scaled unknowns (sum Y^T Y, sum Y^T T, sum T^2, rows, samples).
        # Then what the velocity noise's bias needs (kept only when bias_compensated): the
        # last two measured velocities, the sum of their squared second differences, and
        # the sums of cos q2 and cos^2 q2 over the samples.
        # With a window, the windowed fit's memory last (empty without one): the current
        # window's first rows and right-hand sides, then its sums of the rows shifted by
        # them (shifted, so that taking the window's mean out loses no digits), and the
        # folded normal equations of the windows done (module docstring).
        # With lags, the right-hand sides' last lags + 1 values and, per lag of 1 .. lags
        # steps, the sums sum Y^T T and sum T^2 with T that many steps older: the rows of
        # a sensor that late belong to the torque integrals of then (delay_residuals).
        w, on = (n, 1) if self.window > 0 else (0, 0)
        names = [("torque", 2), ("s", 1), ("coulomb", 2), ("last_g", 1), ("last_shape", 2),
                 ("normal", n * n), ("moment", n), ("square", 1), ("rows", 1),
                 ("samples", 1), ("dq_history", 4), ("second", 2), ("cos_sums", 2),
                 ("w_first", 2 * w + 2 * on), ("w_sum", 2 * w + 2 * on),
                 ("w_normal", w * w), ("w_moment", w), ("w_square", on), ("w_count", on),
                 ("w_time", on), ("w_cos", 2 * on), ("fe_normal", w * w), ("fe_moment", w),
                 ("fe_square", on), ("fe_rows", on), ("fe_noise", 3 * on),
                 ("passive_normal", n * n if passive is not None else 0),
                 ("t_ring", 2 * (lags + 1) if lags else 0), ("lag_moment", n * lags),
                 ("lag_square", lags)]
        self._slices, offset = {}, 0
        for name, size in names:
            self._slices[name] = slice(offset, offset + size)
            offset += size
        self.state_size = offset
        self._starts = np.array([self._slices[name].start for name in _KERNEL_FIELDS])
        self._q01, self._q02 = (float(v) for v in self.q0)
        self._history = self._slices["dq_history"]
        self.state = self.initial_state()

    @property
    def samples(self) -> int:
        """Samples accumulated in :attr:`state`."""
        return int(self.state[self._slices["samples"]][0])

    def initial_state(self) -> np.ndarray:
        """The memory before any sample: the arm at rest at ``q0``."""
        return np.zeros(self.state_size)

    def update(self, h: float, q, dq, tau) -> None:
        """Add one sample: the state measured at the end of an interval of ``h`` s over
        which the applied torque ``tau`` (N m, both joints, the passive one 0) was held."""
        self.state = self.advanced(self.state, h, q, dq, tau)

    def estimate(self) -> Estimate:
        """The current estimate (the nominal model until the data determine it)."""
        return self.estimate_of(self.state)

    def advanced(self, state: np.ndarray, h: float, q, dq, tau) -> np.ndarray:
        """The memory ``state`` after one more sample (see :meth:`update`); pure."""
        if not (math.isfinite(h) and h > 0):
            raise ValueError(f"h must be a finite number > 0, got {h!r}")
        state = np.asarray(state, dtype=float)
        dq1, dq2 = float(dq[0]), float(dq[1])
        return add_sample(state, float(h), float(q[0]), float(q[1]), dq1, dq2,
                          float(tau[0]), float(tau[1]), *self.squares_of(state, dq1, dq2),
                          *self.sample_constants)

    def squares_of(self, state, dq1: float, dq2: float) -> tuple[float, float]:
        """The squared second differences of the velocities that :func:`add_sample` takes
        with the sample ``dq1, dq2`` (zeros unless :attr:`bias_compensated`).

        Here, in Python: its x ** 2 is libm's pow, which rounds about 1 square in 1300
        otherwise than x * x does, and compiled code cannot call it (LLVM makes it x * x).
        So the memory stays bit for bit what it was, and with it every closed-loop result."""
        if not self.bias_compensated:
            return 0.0, 0.0
        older1, older2, old1, old2 = state[self._history].tolist()
        return (dq1 - 2.0 * old1 + older1) ** 2, (dq2 - 2.0 * old2 + older2) ** 2

    @property
    def sample_constants(self) -> tuple:
        """What :func:`add_sample` takes after the squares: the identifier's settings."""
        return (self._scale, self._q01, self._q02, self._starts, self.friction,
                self.bias_compensated, self.window, -1 if self.passive is None else
                self.passive, self.lags)

    def estimate_of(self, state: np.ndarray, lag: int = 0) -> Estimate:
        """The estimate from the memory ``state``; pure. ``lag`` (steps, at most
        ``lags``): the measurements are that many steps late, and the
        fit from the start pairs them with the torque integrals of then
        (:meth:`delay_residuals`)."""
        start, windowed = self.fits_of(state, lag)
        if windowed is None or not windowed.identified:
            return start
        if start.identified:
            # Sensor noise scatters the windowed fit more than the start's: a gap within
            # 3 of its standard deviations is no evidence of unseen torque either.
            gap = np.abs(start.theta - windowed.theta) / self._theta0
            spread = 3.0 * float(np.max(windowed.relative_error[:3]))
            if float(np.max(gap)) <= max(self.consistency, spread):
                return start
        return replace(windowed, windowed=True)

    def fits_of(self, state: np.ndarray, lag: int = 0) -> tuple[Estimate, Estimate | None]:
        """Both fits of the memory ``state``: the rows from the start (with the torque
        integrals ``lag`` steps older), and with a ``window`` the windowed fit (None
        without one); pure. :meth:`estimate_of` chooses between them."""
        if isinstance(lag, bool) or not isinstance(lag, int | np.integer) or \
                not 0 <= lag <= self.lags:
            raise ValueError(f"lag must be an integer in [0, {self.lags}] (lags), got "
                             f"{lag!r}")
        state = np.ascontiguousarray(state, dtype=float)
        samples = int(state[self._slices["samples"]][0])
        constants = self._fit_constants
        start = self._result(*_start_fit(state, self._starts, int(lag), *constants), samples)
        if self.window <= 0:
            return start, None
        return start, self._result(*_windowed_fit(state, self._starts, *constants), samples)

    @property
    def _fit_constants(self) -> tuple:
        """What the compiled fits take after the memory: the identifier's settings."""
        return (self._scale, self._theta0, -1 if self.passive is None else self.passive,
                self.bias_compensated, self.max_condition, self.max_relative_error)

    def delay_residuals(self, state: np.ndarray) -> np.ndarray | None:
        """The fit's residual sum of squares (scaled, the velocity noise's bias taken
        out of the solve as in the estimate) with the torque integrals 0, 1 .. ``lags``
        steps older, or None while the data do not determine the unknowns. A sensor
        ``D`` steps late makes the rows those of ``D`` steps ago, which only the torque
        integrals of then fit: the residual is least at lag ``D`` (docs/identification.md,
        "A late sensor").

        A lag counts only once three quarters of the samples have torque integrals that
        old; before, its residual is inf. Before the start the integrals are zero, and a
        fit to a right-hand side that is mostly zero is near perfect with theta near zero
        (sim3_pp under sensor noise, 40-70 samples: lags 30-50 left under 1e-3 of lag 0's
        residual).

        With friction, while its columns are not yet determined, the residuals are those
        of (a, b, d) alone, as the estimate then is: a sensor's delay shows in the
        inertia's rows from the first motion on, the friction's need velocity reversals
        (sim3_pp 10 ms late with friction: without this the delay was found only at the
        third re-plan)."""
        return _delay_fit(np.ascontiguousarray(state, dtype=float), self._starts, self._scale,
                          self.lags, self.bias_compensated, self.max_condition)

    def _result(self, values, covariance, relative, condition, identified,
                friction_identified, samples) -> Estimate:
        """The Estimate of a compiled fit's (values, covariance, relative errors,
        condition, identified, friction identified), its samples ``samples``."""
        return Estimate(theta=np.array(values[:3]),
                        friction=np.array(values[3:]) if self.friction else None,
                        covariance=covariance, relative_error=relative,
                        condition=condition, identified=identified, samples=samples,
                        friction_identified=friction_identified)


#: How far (relative) the passive identity's ratios b / d and a / d may lie from those of
#: the fit of both identities before they replace it. Under sensor noise alone the two
#: agree to about 0.1 % and the fit of both is the less noisy; unseen torque moves the
#: fit of both's by 0.1-2 %, the passive identity's not at all.
_RATIO_CONSISTENCY = 1.5e-3
#: _solved_fit's arguments when there is no passive identity to take ratios from.
_NO_BLOCK = np.zeros((0, 0))
_NO_COLUMNS = np.zeros(0, dtype=np.int64)


@numba.njit(cache=True)
def _solved_fit(raw, noise, moment, square, rows, max_condition, max_relative_error,
                with_ratio, alone, alone_noise, positions, inertia, others):
    """The fit of :func:`_fit_columns` in the scaled unknowns: (values,
    covariance, relative errors, condition, identified); NaN values and inf covariance
    when the normal equations do not determine the unknowns.

    Why compiled: the closed loop asks for the estimate every 10 ms, each up to three
    fits, and on these 3x3 to 7x7 systems numpy's per-call checks are most of a fit's
    cost: 22-25 us a fit against 7-10 compiled (the Python wrapper included), an
    estimate 147 us against 81. The LAPACK calls are the same routines (numpy's inv is a
    solve against the identity, so it is one here) and the sums run in numpy's order:
    every result is bit for bit numpy's.

    With ``with_ratio`` and an identified fit, the values are those with the passive
    identity's ratios (``alone``, its normal equations, less ``alone_noise``) where these
    differ from the fit of both's by more than _RATIO_CONSISTENCY: the direction of its
    columns (``positions``; ``inertia`` among them are a, b, d) that leaves its own rows
    least (its smallest eigenvector, the identity being homogeneous), then that
    direction's scale and the other columns (``others``) from the active identity,
    whose normal equations are both's less the passive's. When the passive identity
    singles out no direction, the fit of both's."""
    m = moment.size
    normal = raw - noise
    eigenvalues = np.linalg.eigvalsh(normal)
    condition = eigenvalues[-1] / eigenvalues[0] if eigenvalues[0] > 0 else np.inf
    if rows <= m or condition > max_condition:
        return (np.full(m, np.nan), np.full((m, m), np.inf), np.full(m, np.inf),
                condition, False)
    x = np.linalg.solve(normal, moment)
    residual = square - (2.0 * x) @ moment + (x @ raw) @ x
    residual = 0.0 if 0.0 > residual else residual   # Python's max(residual, 0.0)
    covariance = residual / (rows - m) * np.linalg.solve(normal, np.eye(m))
    relative = np.sqrt(np.diag(covariance))
    identified = bool(np.all(relative <= max_relative_error))
    # The values of a fit that is not identified are never taken (the nominal model or
    # the fallback to (a, b, d) is), so its ratio fit would be wasted: with friction, the
    # seven-parameter fit is rarely identified under sensor noise.
    if not (with_ratio and identified):
        return x, covariance, relative, condition, identified
    own_all = alone - alone_noise
    k = positions.size
    own = np.empty((k, k))
    for i in range(k):
        for j in range(k):
            own[i, j] = own_all[positions[i], positions[j]]
    values, vectors = np.linalg.eigh(own)
    if not values[1] > 0 or values[-1] > max_condition * values[1]:
        return x, covariance, relative, condition, identified
    direction = vectors[:, 0].copy()
    lean = 0.0
    for i in inertia:
        lean += direction[i]
    direction = direction * math.copysign(1.0, lean)
    basis = np.zeros((m, 1 + others.size))
    for i in range(k):
        basis[positions[i], 0] = direction[i]
    for i in range(others.size):
        basis[others[i], 1 + i] = 1.0
    active = normal - own_all
    try:
        z = np.linalg.solve(basis.T @ active @ basis, basis.T @ moment)
    except Exception:  # numba's LinAlgError (a singular system): catchable only so
        return x, covariance, relative, condition, identified
    ratio = basis @ z
    if _ratio_gap(ratio, x) > _RATIO_CONSISTENCY:
        x = ratio
    return x, covariance, relative, condition, identified


@numba.njit(cache=True)
def _ratio_gap(x, y) -> float:
    """The largest relative difference of b / d and a / d between two scaled fits."""
    if not (x[2] > 0 and y[2] > 0):
        return math.inf
    if y[0] == 0 or y[1] == 0:
        return math.inf
    first = abs((x[0] / x[2]) / (y[0] / y[2]) - 1.0)
    second = abs((x[1] / x[2]) / (y[1] / y[2]) - 1.0)
    return second if second > first else first      # Python's max, NaN included


@numba.njit(cache=True)
def _well_conditioned(normal, max_condition) -> bool:
    """Normal equations that determine their unknowns: positive definite, with a
    condition number at most ``max_condition``."""
    eigenvalues = np.linalg.eigvalsh(normal)
    return eigenvalues[0] > 0 and eigenvalues[-1] <= max_condition * eigenvalues[0]


@numba.njit(cache=True)
def _lag_residuals(normal, corrected, moments, squares, max_condition):
    """The residual sums of squares of :meth:`MomentumIdentifier.delay_residuals`, one
    per column of ``moments`` (the right-hand sides of the lags; ``squares`` their sums
    of squares), solved with ``corrected`` (``normal`` less the velocity noise's share),
    or with their (a, b, d) block when the whole do not determine their unknowns; None
    when neither does. Compiled for the reason :func:`_solved_fit` is (every 10 ms of
    a closed loop), summed in numpy's order: bit for bit numpy's."""
    if not _well_conditioned(corrected, max_condition):
        if normal.shape[0] == 3 or not _well_conditioned(corrected[:3, :3].copy(),
                                                           max_condition):
            return None
        normal, corrected = normal[:3, :3].copy(), corrected[:3, :3].copy()
        moments = moments[:3].copy()
    x = np.linalg.solve(corrected, moments)
    fitted = normal @ x
    residuals = np.empty(squares.size)
    for j in range(squares.size):
        along, back = x[0, j] * moments[0, j], x[0, j] * fitted[0, j]
        for i in range(1, x.shape[0]):
            along += x[i, j] * moments[i, j]
            back += x[i, j] * fitted[i, j]
        value = squares[j] - 2.0 * along + back
        residuals[j] = 0.0 if value < 0.0 else value   # np.maximum(value, 0.0)
    return residuals


#: ``outer`` for the shares unscaled (times 1.0 is exact).
_UNIT_OUTER = np.ones((3, 3))


@numba.njit(cache=True)
def _noise_share(var1, var2, samples, c_sum, c2_sum, outer, joint):
    """:func:`velocity_noise_normal` (``joint`` -1) or joint ``joint``'s share of it
    (:func:`velocity_noise_rows`), times ``outer`` (the (a, b, d) scales' outer product).

    The one place these formulas are written; the public functions call it with a unit
    ``outer``. The whole share is written out, not summed from the rows': in this order
    it rounds as the identifier always has, so the closed loop's results stay bit for bit
    (a test holds it to the formulas as first written)."""
    share = np.zeros((3, 3))
    if joint == -1:
        share[0, 0] = var1 * samples
        share[0, 1] = share[1, 0] = 2.0 * var1 * c_sum
        share[1, 1] = (5.0 * var1 + var2) * c2_sum
        share[1, 2] = share[2, 1] = (var1 + var2) * c_sum
        share[2, 2] = (var1 + 2.0 * var2) * samples
    elif joint == 0:
        share[0, 0] = var1 * samples
        share[0, 1] = share[1, 0] = 2.0 * var1 * c_sum
        share[1, 1] = (4.0 * var1 + var2) * c2_sum
        share[1, 2] = share[2, 1] = var2 * c_sum
        share[2, 2] = var2 * samples
    else:
        share[1, 1] = var1 * c2_sum
        share[1, 2] = share[2, 1] = var1 * c_sum
        share[2, 2] = (var1 + var2) * samples
    return share * outer


@numba.njit(cache=True)
def _noise_inputs(state, starts, scale):
    """What :func:`_noise_share` takes from the memory ``state``: the velocity sensors'
    noise variances (rad^2/s^2), from the mean squared second difference of the measured
    velocities (6 sigma^2 for white noise, as the observer reads its sensors; a motion's
    own second difference at 1 ms steps is 1e-4 of that at 0.01 rad/s), the samples, the
    sums of cos q2 and cos^2 q2 over them, and the (a, b, d) scales' outer product."""
    (_, _, _, _, _, normal_at, moment_at, square_at, rows_at, samples_at, _, second,
     cos_sums) = starts[:_WINDOW_FIELDS]
    samples = int(state[samples_at])
    var1 = var2 = 0.0
    if samples >= 3:
        spread = SECOND_DIFFERENCE_VARIANCE * (samples - 2)
        var1, var2 = state[second] / spread, state[second + 1] / spread
    return (var1, var2, samples, state[cos_sums], state[cos_sums + 1],
            np.outer(scale[:3], scale[:3]))


@numba.njit(cache=True)
def _start_fit(state, starts, lag, scale, theta0, passive, bias_compensated, max_condition,
               max_relative_error):
    """The fit from the start of :meth:`MomentumIdentifier.fits_of`, from the memory
    ``state`` (its fields at ``starts``) with the torque integrals ``lag`` steps older:
    (values, covariance, relative errors, condition, identified, friction identified),
    in the unknowns' units (:func:`_estimate_fit`).

    Why compiled: the closed loop asks for the estimate every 10 ms, and in Python the
    slicing, noise shares and sub-blocks around the compiled fits cost twice the fits:
    an estimate took 45 us, 16 of them in the fits, and takes 20 compiled (sim1_pp's
    memories; in a closed loop, caches cold, 66 us against 30). Every step is the
    Python's, in its order: the results are its, bit for bit
    (``tests/test_identification_compiled.py``)."""
    n = scale.size
    (_, _, _, _, _, normal_at, moment_at, square_at, rows_at, samples_at, _, second,
     cos_sums) = starts[:_WINDOW_FIELDS]
    _, lag_moment, lag_square = starts[_LAG_FIELDS:]
    normal = state[normal_at: normal_at + n * n].reshape((n, n))
    if lag == 0:
        moment, square = state[moment_at: moment_at + n], state[square_at]
    else:
        at = lag_moment + (lag - 1) * n
        moment, square = state[at: at + n], state[lag_square + lag - 1]
    noise = np.zeros((3, 3))
    share = np.zeros((3, 3))
    alone = normal        # unread without a passive identity, as is share
    if bias_compensated:
        var1, var2, samples, c_sum, c2_sum, outer = _noise_inputs(state, starts, scale)
        noise = _noise_share(var1, var2, samples, c_sum, c2_sum, outer, -1)
        if passive >= 0:  # for the passive identity, its row's share of the same
            share = _noise_share(var1, var2, samples, c_sum, c2_sum, outer, passive)
    if passive >= 0:
        at = starts[_PASSIVE_FIELD]
        alone = state[at: at + n * n].reshape((n, n))
    return _estimate_fit(normal, moment, square, int(state[rows_at]), noise, alone, share,
                         passive >= 0, scale, theta0, passive, max_condition,
                         max_relative_error)


@numba.njit(cache=True)
def _windowed_fit(state, starts, scale, theta0, passive, bias_compensated, max_condition,
                  max_relative_error):
    """The windowed fit of :meth:`MomentumIdentifier.fits_of`, as :func:`_start_fit`
    returns it: the windows done and the current one, which the estimate may be asked
    for half-way through."""
    n = scale.size
    fe_normal, fe_moment, fe_square, fe_rows, fe_noise = starts[
        _WINDOW_DONE_FIELDS:_PASSIVE_FIELD]
    normal, moment, square, rows, shares = _window_block(state, starts, n)
    normal = normal + state[fe_normal: fe_normal + n * n].reshape((n, n))
    moment = moment + state[fe_moment: fe_moment + n]
    square += state[fe_square]
    rows += state[fe_rows]
    noise = np.zeros((3, 3))
    if bias_compensated:
        var1, var2, _, _, _, outer = _noise_inputs(state, starts, scale)
        total = shares + state[fe_noise: fe_noise + 3]
        noise = _noise_share(var1, var2, total[0], total[1], total[2], outer, -1)
    # No passive identity: the two blocks after noise are unread.
    return _estimate_fit(normal, moment, square, int(rows), noise, normal, noise, False,
                         scale, theta0, passive, max_condition, max_relative_error)


@numba.njit(cache=True)
def _estimate_fit(normal, moment, square, rows, noise3, alone, alone3, with_alone, scale,
                  theta0, passive, max_condition, max_relative_error):
    """The estimate from normal equations (of the scaled unknowns) and the velocity
    noise's share of their (a, b, d) block; with ``with_alone``, the passive identity's
    own normal equations ``alone`` and noise share ``alone3``, for its ratios: (values,
    covariance, relative errors, condition, identified, friction identified), values
    the nominal model's while not identified.

    The sets of unknowns it may fit (the columns' indices): all n; with friction and the
    passive joint given (``passive`` >= 0), (a, b, d) with the active joint's pair (b_i,
    cf_i); with friction, (a, b, d). A joint that has not yet reversed leaves its own
    pair nearly collinear (q_i - q_i0 and the integral of its Coulomb shape both grow
    with the motion), which keeps all seven undetermined while the other joint's pair
    may be determined (MomentumIdentifier, friction). Only the active joint's: its
    columns are zero in the passive identity's rows, so a push on the passive joint,
    which the identities do not see, cannot pass for its friction."""
    n = moment.size
    noise = np.zeros((n, n))
    noise[:3, :3] = noise3
    alone_noise = np.zeros((n, n))
    alone_noise[:3, :3] = alone3
    values, covariance, relative, condition, identified = _fit_columns(
        normal, moment, square, rows, noise, alone, alone_noise, with_alone, np.arange(n),
        scale, passive, max_condition, max_relative_error)
    if identified and n > 3:
        return values, covariance, relative, condition, True, True
    if n > 3 and passive >= 0:
        # The seven are not determined: (a, b, d) with the active joint's friction
        # pair, the passive joint's taken as 0 (its relative errors inf) until the
        # data tell its viscous and Coulomb parts apart.
        columns = np.array(_INERTIA + _PAIR_COLUMNS[1 - passive])
        fit, block, spread, _, determined = _fit_columns(
            normal, moment, square, rows, noise, alone, alone_noise, with_alone, columns,
            scale, passive, max_condition, max_relative_error)
        if determined:
            values = np.zeros(n)
            covariance, errors = np.full((n, n), np.inf), np.full(n, np.inf)
            for i in range(columns.size):
                values[columns[i]] = fit[i]
                errors[columns[i]] = spread[i]
                for j in range(columns.size):
                    covariance[columns[i], columns[j]] = block[i, j]
            return values, covariance, errors, condition, True, True
    if n > 3:
        # Neither: (a, b, d) alone, from the leading block.
        theta, block, spread, _, determined = _fit_columns(
            normal, moment, square, rows, noise, alone, alone_noise, with_alone,
            np.array(_INERTIA), scale, passive, max_condition, max_relative_error)
        if determined:
            covariance = np.full((n, n), np.inf)
            covariance[:3, :3] = block
            values = np.zeros(n)
            values[:3] = theta
            errors = relative.copy()
            errors[:3] = spread
            return values, covariance, errors, condition, True, False
    if not identified:
        values = np.zeros(n)
        values[:3] = theta0
    return values, covariance, relative, condition, identified, False


@numba.njit(cache=True)
def _fit_columns(normal, moment, square, rows, noise, alone, alone_noise, with_alone,
                 columns, scale, passive, max_condition, max_relative_error):
    """The least-squares fit of the unknowns ``columns`` (their indices) from the normal
    equations of all n: (values, covariance, relative errors, condition, identified), in
    the unknowns' units. ``noise`` is what the sensors' noise adds to ``normal``: taken
    out of the solve (bias-compensated least squares), not out of the residual, which
    the noise does scatter. With ``with_alone`` (the passive identity's normal equations
    ``alone`` and noise share) the values of an identified fit are the passive
    identity's ratios (:func:`_solved_fit`) where they differ from the fit of both's;
    the rest is the fit of both identities'."""
    m = columns.size
    if m == moment.size:       # all of them: the blocks as they are
        raw, own_noise, rhs, own = normal, noise, moment, alone
        share = alone_noise
    else:
        raw, own_noise = np.empty((m, m)), np.empty((m, m))
        own, share = np.empty((m, m)), np.empty((m, m))
        rhs = np.empty(m)
        for i in range(m):
            rhs[i] = moment[columns[i]]
            for j in range(m):
                raw[i, j] = normal[columns[i], columns[j]]
                own_noise[i, j] = noise[columns[i], columns[j]]
                own[i, j] = alone[columns[i], columns[j]]
                share[i, j] = alone_noise[columns[i], columns[j]]
    # The passive identity's columns: the elbow's b, d (then b2, cf2), the shoulder's a,
    # b, d (then b1, cf1), as positions in the set; which of them are inertia; and the
    # set's positions it lacks.
    positions = inertia = others = np.zeros(0, dtype=np.int64)
    if with_alone:
        identity = np.array(_IDENTITY_COLUMNS[1]) if passive == 1 else \
            np.array(_IDENTITY_COLUMNS[0])
        inside = np.zeros(m, dtype=np.bool_)
        for i in range(m):
            for column in identity:
                inside[i] = inside[i] or columns[i] == column
        positions = np.flatnonzero(inside)
        inertia = np.flatnonzero(columns[positions] < 3)
        others = np.flatnonzero(~inside)
    else:
        own = share = np.zeros((0, 0))
    values, covariance, relative, condition, identified = _solved_fit(
        raw, own_noise, rhs, square, rows, max_condition, max_relative_error, with_alone,
        own, share, positions, inertia, others)
    scales = scale[columns]
    return values * scales, covariance * np.outer(scales, scales), relative, condition, \
        identified


@numba.njit(cache=True)
def _delay_fit(state, starts, scale, lags, bias_compensated, max_condition):
    """:meth:`MomentumIdentifier.delay_residuals` of the memory ``state`` (its fields at
    ``starts``): the residuals per lag 0 .. ``lags`` (:func:`_lag_residuals`), inf for
    the lags not yet old enough, or None. Compiled for the reason :func:`_start_fit`
    is: 20 us, 7 of them in _lag_residuals, against 10 (in a closed loop 29 against
    12)."""
    n = scale.size
    (_, _, _, _, _, normal_at, moment_at, square_at, rows_at, samples_at, _, second,
     cos_sums) = starts[:_WINDOW_FIELDS]
    _, lag_moment, lag_square = starts[_LAG_FIELDS:]
    normal = state[normal_at: normal_at + n * n].reshape((n, n))
    corrected = normal.copy()
    if bias_compensated:
        var1, var2, samples, c_sum, c2_sum, outer = _noise_inputs(state, starts, scale)
        corrected[:3, :3] -= _noise_share(var1, var2, samples, c_sum, c2_sum, outer, -1)
    moments = np.empty((n, lags + 1))
    squares = np.empty(lags + 1)
    moments[:, 0] = state[moment_at: moment_at + n]
    squares[0] = state[square_at]
    for lag in range(lags):
        moments[:, 1 + lag] = state[lag_moment + lag * n: lag_moment + (lag + 1) * n]
        squares[1 + lag] = state[lag_square + lag]
    residuals = _lag_residuals(normal, corrected, moments, squares, max_condition)
    if residuals is None:
        return None
    residuals[int(state[samples_at]) // 4 + 1:] = np.inf
    return residuals


@intrinsic
def _fused_multiply_add(typingctx, a, b, c):
    """a b + c rounded once (LLVM's fma): how numpy's 2-row matrix product sums, which
    the identifier's memory kept before it was compiled (checked exact on 10^4 samples
    of 3 and 7 columns; a test holds the compiled memory equal to one built by numpy)."""
    signature = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, sig, args):
        return builder.fma(*args)

    return signature, codegen


_coulomb_shape = numba.njit(cache=True)(coulomb_shape_single)
#: The memory's fields, in the order :func:`add_sample` takes their offsets.
_KERNEL_FIELDS = ("torque", "s", "coulomb", "last_g", "last_shape", "normal", "moment",
                  "square", "rows", "samples", "dq_history", "second", "cos_sums",
                  "w_first", "w_sum", "w_normal", "w_moment", "w_square", "w_count",
                  "w_time", "w_cos", "fe_normal", "fe_moment", "fe_square", "fe_rows",
                  "fe_noise", "passive_normal", "t_ring", "lag_moment", "lag_square")
#: Where in _KERNEL_FIELDS the windowed fit's fields start, where those of the window in
#: progress end, and the passive identity's sums (the kernels unpack by these).
_WINDOW_FIELDS = _KERNEL_FIELDS.index("w_first")
_WINDOW_DONE_FIELDS = _KERNEL_FIELDS.index("fe_normal")
_PASSIVE_FIELD = _KERNEL_FIELDS.index("passive_normal")
_LAG_FIELDS = _KERNEL_FIELDS.index("t_ring")


@numba.njit(cache=True)
def add_sample(state, h, q1, q2, dq1, dq2, tau1, tau2, square1, square2, scale, q01, q02,
               starts, friction, bias_compensated, window, passive, lags):
    """One sample added to a copy of the memory (:meth:`MomentumIdentifier.advanced`),
    compiled: a compiled caller (the supervisor's step, :mod:`ptlum.smc.routine`) takes it
    with :meth:`MomentumIdentifier.squares_of` and
    :attr:`MomentumIdentifier.sample_constants`.

    Why compiled: the closed loop adds a sample at every control step, and on Python
    floats and small arrays this cost about 50 us of the supervisor's 220 us per step.
    The arithmetic is that of :func:`momentum_regressor` and the trapezoid rule, in the
    same order, bit for bit: the normal equations' Y^T Y as numpy's matrix product
    (OpenBLAS) rounds it, row 1's product fused onto row 0's (:func:`_fused_multiply_add`)."""
    (torque, s, coulomb, last_g, last_shape, normal, moment, square, rows, samples,
     history, second, cos_sums) = starts[:_WINDOW_FIELDS]
    x = state.copy()
    x[torque] += h * tau1
    x[torque + 1] += h * tau2
    noise1 = 0.0
    if bias_compensated:
        count = int(x[samples])
        if count >= 2:                # (squares_of: why they come from the caller)
            x[second] += square1
            x[second + 1] += square2
        x[history], x[history + 1] = x[history + 2], x[history + 3]
        x[history + 2], x[history + 3] = dq1, dq2
        # sin q2 dq1^2 has the mean sin q2 sigma1^2 on noisy velocities: taken out as it
        # is integrated, with the noise measured so far (zero before three samples).
        if count >= 3:
            noise1 = x[second] / (SECOND_DIFFERENCE_VARIANCE * (count - 2))
    g = math.sin(q2) * (dq1 * dq1 - noise1 + dq1 * dq2)
    x[s] += 0.5 * h * (x[last_g] + g)
    x[last_g] = g
    c2 = math.cos(q2)
    n = scale.size
    first = np.zeros(n)
    other = np.zeros(n)
    first[0], first[1], first[2] = dq1, c2 * (2.0 * dq1 + dq2), dq2
    other[1], other[2] = c2 * dq1 + x[s], dq1 + dq2
    if friction:
        for i in range(2):
            shape = _coulomb_shape(dq1 if i == 0 else dq2)
            x[coulomb + i] += 0.5 * h * (x[last_shape + i] + shape)
            x[last_shape + i] = shape
        first[3], first[5] = q1 - q01, x[coulomb]
        other[4], other[6] = q2 - q02, x[coulomb + 1]
    t1, t2 = x[torque], x[torque + 1]
    for i in range(n):
        first[i] *= scale[i]
        other[i] *= scale[i]
    for i in range(n):
        for j in range(n):
            x[normal + i * n + j] += _fused_multiply_add(other[i], other[j],
                                                         first[i] * first[j])
        x[moment + i] += first[i] * t1 + other[i] * t2
    x[square] += t1 * t1 + t2 * t2
    x[rows] += 2.0
    x[samples] += 1.0
    if bias_compensated:
        x[cos_sums] += c2
        x[cos_sums + 1] += c2 * c2
    if window > 0.0:
        _add_to_window(x, starts, first, other, t1, t2, c2, h, window)
    if passive >= 0:                  # the passive joint's identity alone, its own sums
        row = other if passive == 1 else first
        passive_normal = starts[_PASSIVE_FIELD]
        for i in range(n):
            for j in range(n):
                x[passive_normal + i * n + j] += row[i] * row[j]
    if lags > 0:                      # the sums with the right-hand sides of lags ago
        t_ring, lag_moment, lag_square = starts[_LAG_FIELDS:]
        size = lags + 1
        count = int(x[samples]) - 1   # this sample's index
        x[t_ring + 2 * (count % size)] = t1
        x[t_ring + 2 * (count % size) + 1] = t2
        for lag in range(1, min(lags, count) + 1):
            at = t_ring + 2 * ((count - lag) % size)
            old1, old2 = x[at], x[at + 1]
            for i in range(n):
                x[lag_moment + (lag - 1) * n + i] += first[i] * old1 + other[i] * old2
            x[lag_square + lag - 1] += old1 * old1 + old2 * old2
    return x


@numba.njit(cache=True)
def _add_to_window(x, starts, first, other, t1, t2, c2, h, window):
    """One sample's scaled rows into the current window's shifted sums; a window of
    ``window`` s complete is folded into the windowed fit's normal equations."""
    (w_first, w_sum, w_normal, w_moment, w_square, w_count, w_time, w_cos, fe_normal,
     fe_moment, fe_square, fe_rows, fe_noise) = starts[_WINDOW_FIELDS:_PASSIVE_FIELD]
    n = first.size
    if x[w_count] == 0.0:
        for i in range(n):
            x[w_first + i] = first[i]
            x[w_first + n + i] = other[i]
        x[w_first + 2 * n] = t1
        x[w_first + 2 * n + 1] = t2
    e0 = t1 - x[w_first + 2 * n]
    e1 = t2 - x[w_first + 2 * n + 1]
    d0 = np.empty(n)
    d1 = np.empty(n)
    for i in range(n):
        d0[i] = first[i] - x[w_first + i]
        d1[i] = other[i] - x[w_first + n + i]
        x[w_sum + i] += d0[i]
        x[w_sum + n + i] += d1[i]
    x[w_sum + 2 * n] += e0
    x[w_sum + 2 * n + 1] += e1
    for i in range(n):
        for j in range(n):
            x[w_normal + i * n + j] += d0[i] * d0[j] + d1[i] * d1[j]
        x[w_moment + i] += d0[i] * e0 + d1[i] * e1
    x[w_square] += e0 * e0 + e1 * e1
    x[w_count] += 1.0
    x[w_time] += h
    x[w_cos] += c2
    x[w_cos + 1] += c2 * c2
    if x[w_time] >= window - 0.5 * h:
        block_normal, block_moment, block_square, block_rows, block_noise = \
            _window_block(x, starts, n)
        for i in range(n):
            for j in range(n):
                x[fe_normal + i * n + j] += block_normal[i, j]
            x[fe_moment + i] += block_moment[i]
        x[fe_square] += block_square
        x[fe_rows] += block_rows
        for i in range(3):
            x[fe_noise + i] += block_noise[i]
        x[w_first: w_cos + 2] = 0.0


@numba.njit(cache=True)
def _window_block(x, starts, n):
    """What the current window adds to the windowed fit, its mean taken out of each
    identity's rows and right-hand side: (normal, moment, square, rows, noise), noise the
    (samples, sum cos q2, sum cos^2 q2) that scale the velocity noise's share, times
    1 - 1/K for a window of K samples (the mean takes that much of white noise out)."""
    (w_first, w_sum, w_normal, w_moment, w_square, w_count, w_time,
     w_cos) = starts[_WINDOW_FIELDS:_WINDOW_DONE_FIELDS]
    count = x[w_count]
    normal = np.zeros((n, n))
    moment = np.zeros(n)
    noise = np.zeros(3)
    if count < 2.0:
        return normal, moment, 0.0, 0.0, noise
    s0 = x[w_sum: w_sum + n]
    s1 = x[w_sum + n: w_sum + 2 * n]
    e0, e1 = x[w_sum + 2 * n], x[w_sum + 2 * n + 1]
    for i in range(n):
        for j in range(n):
            normal[i, j] = x[w_normal + i * n + j] - (s0[i] * s0[j] + s1[i] * s1[j]) / count
        moment[i] = x[w_moment + i] - (s0[i] * e0 + s1[i] * e1) / count
    square = x[w_square] - (e0 * e0 + e1 * e1) / count
    kept = 1.0 - 1.0 / count
    noise[0], noise[1], noise[2] = kept * count, kept * x[w_cos], kept * x[w_cos + 1]
    return normal, moment, square, 2.0 * count - 2.0, noise
