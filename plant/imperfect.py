"""The imperfections of a real arm, as a wrapper around any plant.

A real arm is measured by noisy, delayed sensors and driven by an actuator that
neither follows its command at once nor exactly, and someone may push it.
:class:`ImperfectPlant` adds these to any plant with the interface of
:class:`~ptlum.plant.NativePlant` (the native stepper, an FMU, a foreign FMU), so an
experiment adds them without touching the plant. :class:`Imperfections` says which
and how much; its defaults are a perfect arm, and then the wrapper is exact (it
returns what the inner plant returns, bit for bit). ``docs/imperfections.md`` gives
the formulas.
"""

from __future__ import annotations

import math
import numbers
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

# A delay of 0.003 s at h = 0.001 s is 2.9999999999999996 steps: a ratio within
# 1e-9 of a whole number counts as that number (the stepper's substeps() rule, and its
# tolerance).
from .stepper import _WHOLE_TOLERANCE

__all__ = ["Pulse", "Imperfections", "ImperfectPlant", "random_pulses", "delay_steps"]


class Pulse(NamedTuple):
    """One Gaussian torque pulse: ``amplitude * exp(-(t - center)**2 / (2 sigma**2))``.

    Attributes
    ----------
    joint : int
        1 or 2 (the joint it pushes; the passive joint may be pushed too).
    center : float
        Time of the peak (s).
    sigma : float
        Width (s), > 0.
    amplitude : float
        Peak torque (N m), either sign.
    """

    joint: int
    center: float
    sigma: float
    amplitude: float

    def impulse(self, start: float = -math.inf, end: float = math.inf) -> float:
        """The pulse's impulse over ``[start, end]`` (N m s): ``amplitude sigma
        sqrt(2 pi)`` over all time.

        Examples
        --------
        A pulse centred at 0 s, over all time and from 0 s on:

        >>> pulse = Pulse(2, 0.0, 0.1, 0.5)
        >>> round(pulse.impulse(), 6), round(pulse.impulse(0.0), 6)
        (0.125331, 0.062666)
        """
        scale = self.sigma * math.sqrt(2.0)
        return self.amplitude * self.sigma * math.sqrt(math.pi / 2.0) * (
            math.erf((end - self.center) / scale) - math.erf((start - self.center) / scale))


def _number(value, name: str) -> float:
    """``value`` as a finite float, or a ValueError naming the field."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def _non_negative(value, name: str) -> float:
    value = _number(value, name)
    if value < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return value


def _pulse(value, index: int) -> Pulse:
    name = f"Imperfections.pulses[{index}]"
    try:
        joint, center, sigma, amplitude = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be (joint, center, sigma, amplitude), "
                         f"got {value!r}") from None
    if isinstance(joint, bool) or not isinstance(joint, numbers.Integral) or joint not in (1, 2):
        raise ValueError(f"{name}: joint must be 1 or 2, got {joint!r}")
    sigma = _number(sigma, f"{name}: sigma")
    if sigma <= 0.0:
        raise ValueError(f"{name}: sigma must be > 0, got {sigma!r}")
    return Pulse(int(joint), _number(center, f"{name}: center"), sigma,
                 _number(amplitude, f"{name}: amplitude"))


@dataclass(frozen=True)
class Imperfections:
    """Which imperfections a real arm has, and how large; the defaults are a perfect arm.

    Parameters
    ----------
    q_noise : float, default 0
        Standard deviation of the Gaussian noise on each measured angle (rad).
    dq_noise : float, default 0
        Standard deviation of the Gaussian noise on each measured velocity (rad/s).
    delay : float, default 0
        Measurement delay (s); a whole number of communication steps (checked when
        the step is known: :class:`ImperfectPlant`'s construction, reset or first step).
    torque_noise : float, default 0
        Standard deviation of the Gaussian noise added to the applied active torque (N m).
    torque_response : float, default 1
        The actuator's gain k per communication step, in (0, 2]:
        ``tau_k = tau_{k-1} + k (tau_cmd - tau_{k-1})``. 1 is ideal, below 1 lags,
        above 1 overshoots.
    pulses : sequence of (joint, center, sigma, amplitude), default none
        Gaussian torque pulses in time (joint 1 or 2, s, s, N m), external disturbances.
        Stored as a tuple of :class:`Pulse`.
    seed : int, default 0
        Seed of the noise generators (``numpy.random.default_rng``), >= 0.

    Raises
    ------
    ValueError
        A value out of range; the message names the field and the value.

    Examples
    --------
    >>> Imperfections().perfect
    True
    >>> Imperfections(pulses=[(2, 1.5, 0.05, 0.2)]).pulses
    (Pulse(joint=2, center=1.5, sigma=0.05, amplitude=0.2),)
    >>> Imperfections(torque_response=2.5)
    Traceback (most recent call last):
    ...
    ValueError: Imperfections.torque_response must be in (0, 2], got 2.5
    """

    q_noise: float = 0.0
    dq_noise: float = 0.0
    delay: float = 0.0
    torque_noise: float = 0.0
    torque_response: float = 1.0
    pulses: tuple[Pulse, ...] = ()
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("q_noise", "dq_noise", "delay", "torque_noise"):
            value = _non_negative(getattr(self, name), f"Imperfections.{name}")
            object.__setattr__(self, name, value)
        k = _number(self.torque_response, "Imperfections.torque_response")
        # k > 2 makes the actuator's own recursion unstable (|1 - k| > 1).
        if not 0.0 < k <= 2.0:
            raise ValueError(f"Imperfections.torque_response must be in (0, 2], got {k!r}")
        object.__setattr__(self, "torque_response", k)
        if isinstance(self.pulses, str | bytes) or not hasattr(self.pulses, "__iter__"):
            raise ValueError(f"Imperfections.pulses must be a sequence of (joint, center, "
                             f"sigma, amplitude), got {self.pulses!r}")
        object.__setattr__(self, "pulses",
                           tuple(_pulse(p, i) for i, p in enumerate(self.pulses)))
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
            raise ValueError(f"Imperfections.seed must be an integer >= 0, got {seed!r}")
        object.__setattr__(self, "seed", int(seed))

    @property
    def perfect(self) -> bool:
        """No imperfection at all (the seed aside)."""
        return (self.q_noise == 0.0 and self.dq_noise == 0.0 and self.delay == 0.0
                and self.torque_noise == 0.0 and self.torque_response == 1.0
                and not self.pulses)

    def pulse_torque(self, t: float) -> np.ndarray:
        """The pulses' disturbance torque on each joint at time ``t`` (N m).

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        ndarray, shape (2,)

        Examples
        --------
        >>> Imperfections(pulses=[(1, 1.0, 0.1, 0.3)]).pulse_torque(1.0).tolist()
        [0.3, 0.0]
        """
        torque = [0.0, 0.0]
        for joint, center, sigma, amplitude in self.pulses:
            u = (t - center) / sigma
            torque[joint - 1] += amplitude * math.exp(-0.5 * u * u)
        return np.array(torque)

    def pulse_profile(self, time) -> np.ndarray:
        """:meth:`pulse_torque` at each time of ``time``, e.g. to record the disturbance.

        Parameters
        ----------
        time : array_like, shape (T,)

        Returns
        -------
        ndarray, shape (T, 2)
            Row k equals ``pulse_torque(time[k])`` bit for bit.

        Examples
        --------
        >>> Imperfections(pulses=[(2, 0.0, 0.1, 0.3)]).pulse_profile([0.0, 0.1]).round(4).tolist()
        [[0.0, 0.3], [0.0, 0.182]]
        """
        time = np.asarray(time, dtype=float).reshape(-1)
        return np.array([self.pulse_torque(t) for t in time.tolist()]).reshape(-1, 2)


def delay_steps(delay: float, h: float) -> int:
    """How many communication steps of ``h`` the measurement delay ``delay`` is.

    Parameters
    ----------
    delay : float
        Measurement delay (s), >= 0.
    h : float
        Communication step (s), > 0.

    Returns
    -------
    int

    Raises
    ------
    ValueError
        ``h`` not finite and > 0, or ``delay`` not a whole number of steps (within 1e-9).

    Examples
    --------
    >>> delay_steps(0.003, 0.001)
    3
    >>> delay_steps(0.0015, 0.001)
    Traceback (most recent call last):
    ...
    ValueError: Imperfections.delay (0.0015 s) must be a whole number of communication \
steps (h = 0.001 s); it is 1.5 steps
    """
    if not (isinstance(h, numbers.Real) and h > 0.0 and math.isfinite(h)):
        raise ValueError(f"communication step h must be finite and > 0, got {h!r}")
    ratio = delay / h
    n = round(ratio)
    if abs(ratio - n) > _WHOLE_TOLERANCE * max(1.0, n):
        raise ValueError(f"Imperfections.delay ({delay:g} s) must be a whole number of "
                         f"communication steps (h = {h:g} s); it is {ratio:.6g} steps")
    return int(n)


def _range(values, name: str, positive: bool) -> tuple[float, float]:
    """``(low, high)`` of random_pulses as floats, or a ValueError naming the argument."""
    try:
        low, high = values
    except (TypeError, ValueError):
        raise ValueError(f"random_pulses: {name} must be (low, high), got {values!r}") from None
    low = _non_negative(low, f"random_pulses: {name}[0]")
    high = _number(high, f"random_pulses: {name}[1]")
    if low > high or (positive and low == 0.0):
        bound = "0 < low <= high" if positive else "0 <= low <= high"
        raise ValueError(f"random_pulses: {name} must be a range {bound}, got {values!r}")
    return low, high


def random_pulses(rng_or_seed, tau_bound: float, duration: float = 7.0, per_joint: int = 3,
                  sigma=(0.05, 0.1), amplitude=(0.1, 0.5),
                  min_gap: float = 1.0) -> tuple[Pulse, ...]:
    """A random pulse profile in the style of the DFKI double-pendulum leaderboard.

    ``per_joint`` pulses on each joint; every two pulses (on any joints) are at least
    ``min_gap`` apart, their centers uniform over the placements that allow it in
    ``[0, duration]``; each width uniform in ``sigma``; each peak uniform in
    ``amplitude`` times ``tau_bound`` in magnitude, with a random sign.

    Parameters
    ----------
    rng_or_seed : numpy.random.Generator or int
        The generator, or a seed for ``numpy.random.default_rng``.
    tau_bound : float
        The torque bound (N m) the amplitudes scale, > 0.
    duration : float, default 7.0
        The centers lie in [0, duration] (s).
    per_joint : int, default 3
    sigma : (float, float), default (0.05, 0.1)
        Range of the widths (s).
    amplitude : (float, float), default (0.1, 0.5)
        Range of the peak magnitudes, as fractions of ``tau_bound``.
    min_gap : float, default 1.0
        Least distance between two centers (s).

    Returns
    -------
    tuple of Pulse
        Sorted by center; ready for ``Imperfections(pulses=...)``.

    Raises
    ------
    ValueError
        A bad range, or ``2 per_joint`` pulses that cannot be ``min_gap`` apart in
        ``duration``.

    Examples
    --------
    >>> pulses = random_pulses(7, tau_bound=5.0)
    >>> len(pulses), sorted({p.joint for p in pulses})
    (6, [1, 2])
    >>> all(b.center - a.center >= 1.0 for a, b in zip(pulses, pulses[1:]))
    True
    """
    tau_bound = _number(tau_bound, "random_pulses: tau_bound")
    duration = _non_negative(duration, "random_pulses: duration")
    min_gap = _non_negative(min_gap, "random_pulses: min_gap")
    if tau_bound <= 0.0:
        raise ValueError(f"random_pulses: tau_bound must be > 0, got {tau_bound!r}")
    if isinstance(per_joint, bool) or not isinstance(per_joint, numbers.Integral) \
            or per_joint < 0:
        raise ValueError(f"random_pulses: per_joint must be an integer >= 0, got {per_joint!r}")
    s_low, s_high = _range(sigma, "sigma", positive=True)
    a_low, a_high = _range(amplitude, "amplitude", positive=False)
    n = 2 * int(per_joint)
    slack = duration - (n - 1) * min_gap if n else duration
    if slack < 0.0:
        raise ValueError(f"random_pulses: {n} pulses {min_gap} s apart do not fit in "
                         f"{duration} s")
    rng = np.random.default_rng(rng_or_seed)
    # Sorted uniforms on [0, slack] plus i * min_gap: uniform over every placement
    # with the gaps, none more likely for being near an end.
    centers = np.sort(rng.uniform(0.0, slack, n)) + min_gap * np.arange(n)
    joints = rng.permutation(np.repeat([1, 2], per_joint))
    widths = rng.uniform(s_low, s_high, n)
    peaks = rng.uniform(a_low, a_high, n) * tau_bound * rng.choice([-1.0, 1.0], n)
    return tuple(Pulse(int(j), float(c), float(s), float(a))
                 for j, c, s, a in zip(joints, centers, widths, peaks, strict=True))


class ImperfectPlant:
    """Any plant, measured and driven as a real arm is (:class:`Imperfections`).

    Each :meth:`step` passes the commanded torque through the actuator (first-order
    response, then noise, on the active joints only: the passive entry is passed on
    as given, for the inner plant to zero), adds the pulses to the disturbance (their
    value at the step's start, held), steps the inner plant and returns the
    *measured* state: the true state ``delay`` earlier (the initial state until
    ``delay`` has passed), plus noise. With the default :class:`Imperfections` it
    returns exactly what the inner plant returns.

    Parameters
    ----------
    plant : plant
        Anything with the interface of :class:`~ptlum.plant.NativePlant`; its
        ``system`` attribute (if any, else all joints active) says which joint is passive.
    imperfections : Imperfections, default perfect
    communication_step : float, optional
        The step h every :meth:`step` will take; if given, ``delay`` is checked
        against it now. Otherwise the first step after a reset fixes h.

    Attributes
    ----------
    plant : plant
        The inner plant.
    imperfections : Imperfections

    Raises
    ------
    TypeError
        ``imperfections`` not an :class:`Imperfections`.
    ValueError
        ``delay`` not a whole number of ``communication_step``.

    Examples
    --------
    >>> from ptlum.plant import NativePlant, PlantParams
    >>> arm = NativePlant("pendubot", PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267))
    >>> real = ImperfectPlant(arm, Imperfections(delay=0.002, q_noise=1e-3, seed=1))
    >>> real.reset((2.8, 1.9))
    >>> for _ in range(3):
    ...     measured = real.step(1e-3, [0.1, 0.0])
    >>> measured[2:].round(6).tolist()   # dq after 1 ms: the delay of 2 ms, no dq noise
    [0.000758, -0.000528]
    >>> real.true_state[2:].round(6).tolist()
    [0.002274, -0.001585]
    """

    def __init__(self, plant, imperfections: Imperfections | None = None,
                 communication_step: float | None = None):
        if imperfections is None:
            imperfections = Imperfections()
        if not isinstance(imperfections, Imperfections):
            raise TypeError(f"ImperfectPlant: imperfections must be a "
                            f"ptlum.plant.Imperfections, got {imperfections!r}")
        for method in ("reset", "step"):
            if not callable(getattr(plant, method, None)):
                raise TypeError(f"ImperfectPlant: the plant has no {method}() method: "
                                f"{plant!r}")
        self.plant = plant
        self.imperfections = imp = imperfections
        self._communication_step = communication_step
        if communication_step is not None:
            delay_steps(imp.delay, communication_step)
        system = getattr(plant, "system", None)
        self._active = (0, 1) if system is None else (system.active,)
        self._perfect = imp.perfect
        self._exact_actuator = imp.torque_response == 1.0 and imp.torque_noise == 0.0
        self._exact_sensor = imp.q_noise == 0.0 and imp.dq_noise == 0.0 and imp.delay == 0.0
        self._sensor_sigma = np.array([imp.q_noise] * 2 + [imp.dq_noise] * 2)
        self._reset_internals(None)

    def _reset_internals(self, x0) -> None:
        imp = self.imperfections
        # Two streams from one seed: measurement noise stays the same whether or not
        # torque noise is switched on (and the other way round).
        sensor, actuator = np.random.SeedSequence(imp.seed).spawn(2)
        self._sensor_rng = np.random.default_rng(sensor)
        self._actuator_rng = np.random.default_rng(actuator)
        # The actuator starts at rest: no torque before the first command.
        self._tau = [0.0, 0.0]
        self._h = self._communication_step
        self._history = None
        self._initial = x0
        self._measured = None if x0 is None else self._measure(x0)
        self._handed = (0.0, 0.0), None

    def _measure(self, delayed: np.ndarray) -> np.ndarray:
        measured = np.array(delayed, dtype=float, copy=True)
        if self.imperfections.q_noise or self.imperfections.dq_noise:
            # Four draws even if one sigma is zero: the other's noise is then the same.
            measured += self._sensor_sigma * self._sensor_rng.standard_normal(4)
        return measured

    def reset(self, q0, dq0=(0.0, 0.0), t0: float = 0.0) -> None:
        """Reset the inner plant, the actuator (to zero torque) and the noise (to its seed).

        Parameters
        ----------
        q0 : array_like, shape (2,)
            Initial angles (rad).
        dq0 : array_like, shape (2,), default (0, 0)
            Initial velocities (rad/s).
        t0 : float, default 0
            Initial time (s); the pulses' centers are on the inner plant's clock.
        """
        self.plant.reset(q0, dq0, t0)
        if self._perfect:
            self._handed = (0.0, 0.0), None
            return
        if self._communication_step is not None:
            delay_steps(self.imperfections.delay, self._communication_step)
        self._reset_internals(np.asarray(self.plant.state, dtype=float).copy())

    def _check_step(self, h: float) -> None:
        """Refuse ``h`` if the delay is not a whole number of it, or if it changed under a
        delay; on the first step after a reset, build the delay line for it."""
        delay = self.imperfections.delay
        if self._h is not None and delay and abs(h - self._h) > _WHOLE_TOLERANCE * self._h:
            raise ValueError(f"ImperfectPlant: a measurement delay needs one communication "
                             f"step; got h = {h!r} after h = {self._h!r}")
        if self._history is None:
            n = delay_steps(delay, h if self._h is None else self._h)
            self._h = h if self._h is None else self._h
            self._history = deque([self._initial] * (n + 1), maxlen=n + 1)

    def _delayed(self, true: np.ndarray) -> np.ndarray:
        """Push the true state into the delay line; return the one ``delay`` old."""
        self._history.append(true)
        return self._history[0]

    def _actuate(self, tau) -> np.ndarray:
        """The torque the actuator applies for the command ``tau`` (active entries)."""
        applied = np.array(tau, dtype=float, copy=True)
        if applied.shape != (2,):
            raise ValueError(f"tau must be 2 numbers, got {applied.tolist()}")
        imp = self.imperfections
        k = imp.torque_response
        # Two draws even on a Pendubot: the same seed gives the same noise on either arm.
        noise = (self._actuator_rng.standard_normal(2) * imp.torque_noise
                 if imp.torque_noise else None)
        for i in self._active:
            # k == 1 is the ideal actuator exactly: a + (c - a) need not equal c.
            self._tau[i] = (float(applied[i]) if k == 1.0
                            else self._tau[i] + k * (float(applied[i]) - self._tau[i]))
            applied[i] = self._tau[i] if noise is None else self._tau[i] + noise[i]
        return applied

    def step(self, h: float, tau, tau_dist=None) -> np.ndarray:
        """Advance by ``h``; return the measured state [q1, q2, dq1, dq2].

        Parameters
        ----------
        h : float
            Communication step (s).
        tau : array_like, shape (2,)
            Commanded torques (N m).
        tau_dist : array_like, shape (2,), optional
            External disturbance (N m); the pulses are added to it.

        Returns
        -------
        ndarray, shape (4,)
            The measured state (see the class).

        Raises
        ------
        ValueError
            The delay is not a whole number of ``h``, or ``h`` changed under a delay.
        """
        if self._perfect:
            self._handed = tau, tau_dist
            return self.plant.step(h, tau, tau_dist)
        if self._initial is None:
            raise RuntimeError("ImperfectPlant: reset() before step()")
        # Checked before the inner plant moves, so a refused step changes nothing.
        self._check_step(h)
        pulses = self.imperfections.pulses
        if pulses:
            push = self.imperfections.pulse_torque(self.plant.time)
            tau_dist = push if tau_dist is None else push + np.asarray(tau_dist, dtype=float)
        applied = tau if self._exact_actuator else self._actuate(tau)
        true = np.asarray(self.plant.step(h, applied, tau_dist), dtype=float)
        self._handed = applied, tau_dist
        if self._exact_sensor:
            self._measured = true
            return true.copy()
        self._measured = self._measure(self._delayed(true.copy()))
        return self._measured.copy()

    @property
    def state(self) -> np.ndarray:
        """The measured state [q1, q2, dq1, dq2] (what the last step returned)."""
        if self._perfect or self._measured is None:
            return self.plant.state
        return self._measured.copy()

    @property
    def applied_torque(self) -> np.ndarray:
        """The torque handed to the inner plant at the last step (N m): after the actuator
        and its noise, the passive entry as commanded (zeros before the first step)."""
        return np.array(self._handed[0], dtype=float)

    @property
    def applied_disturbance(self) -> np.ndarray:
        """The disturbance handed to the inner plant at the last step, pulses included
        (N m; zeros if none)."""
        dist = self._handed[1]
        return np.zeros(2) if dist is None else np.array(dist, dtype=float)

    @property
    def true_state(self) -> np.ndarray:
        """The inner plant's state, as it really is."""
        return self.plant.state

    @property
    def time(self) -> float:
        """The inner plant's time (s)."""
        return self.plant.time

    @property
    def implementation(self) -> str:
        """The inner plant's implementation name."""
        return getattr(self.plant, "implementation", type(self.plant).__name__)

    @property
    def system(self):
        """The inner plant's system (``None`` if it has none: fully actuated)."""
        return getattr(self.plant, "system", None)

    def close(self) -> None:
        """Close the inner plant."""
        self.plant.close()

    def __enter__(self) -> ImperfectPlant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"ImperfectPlant({self.plant!r}, {self.imperfections!r})"
