"""Joint friction: viscous and smooth Coulomb, the one law every part of ptlum uses.

On joint i, with velocity dq_i,

    tau_f,i = -b_i dq_i - cf_i tanh(dq_i / COULOMB_VELOCITY)

``b_i`` in N m s/rad, ``cf_i`` in N m. The tanh is Coulomb's sign law made smooth
(an integrator with a fixed step cannot stop on a discontinuity, and a measured velocity
is never exactly zero); below about ``COULOMB_VELOCITY`` the law is viscous, with slope
``cf_i / COULOMB_VELOCITY``. See ``docs/identification.md``.

The plants (:class:`ptlum.plant.NativePlant`, the FMU's ``model.c``) add this torque to
the applied one inside the dynamics, at every RK4 stage and on both joints; their
coefficients are a :class:`Friction`.

The tanh is the C library's (``math.tanh``), not numpy's: numpy's vectorised tanh
differs from it in the last bit for about a third of all arguments (measured with
numpy 2.4 on x86-64 with AVX-512), and its exp as well, so no formula on numpy's
functions could equal the FMU's. ``math.tanh`` is the very ``tanh`` of ``math.h`` that
``fmu/src/model.c`` calls, which keeps the native plant and the FMU equal bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

__all__ = ["COULOMB_VELOCITY", "FRICTION_NAMES", "FRICTION_UNITS", "Friction",
           "NO_FRICTION", "friction_torque", "coulomb_shape", "coulomb_shape_single",
           "joint_friction",
           "require_friction"]

#: The velocity scale of the smooth Coulomb law (rad/s): tanh(dq / COULOMB_VELOCITY).
#: ``fmu/src/model.c`` states the same number (a test holds the two equal).
COULOMB_VELOCITY = 1e-2



def coulomb_shape_single(dq: float) -> float:
    """tanh(dq / COULOMB_VELOCITY) of one velocity, on a Python float (the C library's
    tanh, as the FMU's): :func:`coulomb_shape` maps it over arrays, and the identifier
    compiles it (:mod:`ptlum.plant.identification`).

    Examples
    --------
    >>> coulomb_shape_single(-1.0)
    -1.0
    """
    return math.tanh(dq / COULOMB_VELOCITY)


_each_shape = np.frompyfunc(coulomb_shape_single, 1, 1)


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
    return np.asarray(_each_shape(np.asarray(dq, dtype=float)), dtype=float)


def joint_friction(dq: float, b: float, cf: float) -> float:
    """The friction torque on one joint (N m), on Python floats.

    The same numbers as :func:`friction_torque`, bit for bit, without numpy's
    per-call cost: the native stepper calls it at every RK4 stage.

    Parameters
    ----------
    dq : float
        Joint velocity (rad/s).
    b : float
        Viscous coefficient (N m s/rad).
    cf : float
        Coulomb level (N m).

    Returns
    -------
    float

    Examples
    --------
    >>> round(joint_friction(0.5, 0.01, 0.1), 4)
    -0.105
    """
    return -b * dq - cf * math.tanh(dq / COULOMB_VELOCITY)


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


#: The units of the friction coefficients, keyed by name (the FMU's parameters).
FRICTION_UNITS = {"b1": "N m s/rad", "b2": "N m s/rad", "cf1": "N m", "cf2": "N m"}


@dataclass(frozen=True, slots=True)
class Friction:
    """The friction coefficients of the two joints (the law of :func:`friction_torque`).

    Parameters
    ----------
    b1, b2 : float, default 0
        Viscous coefficients of joints 1 and 2 (N m s/rad).
    cf1, cf2 : float, default 0
        Coulomb levels of joints 1 and 2 (N m).

    Raises
    ------
    ValueError
        If any value is not a finite number >= 0; the message names the field and
        the value.

    Examples
    --------
    >>> f = Friction(b1=0.02, b2=0.01, cf1=0.01, cf2=0.005)
    >>> f.b, f.cf
    ((0.02, 0.01), (0.01, 0.005))
    >>> Friction().is_zero
    True
    >>> Friction(cf2=-0.1)
    Traceback (most recent call last):
    ...
    ValueError: Friction.cf2 must be finite and >= 0, got -0.1
    """

    b1: float = 0.0
    b2: float = 0.0
    cf1: float = 0.0
    cf2: float = 0.0

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"Friction.{field.name} must be a number, got {value!r}")
            try:
                finite = math.isfinite(value)
            except OverflowError:      # an int beyond the doubles' range
                finite = False
            if not finite or value < 0.0:
                raise ValueError(
                    f"Friction.{field.name} must be finite and >= 0, got {value!r}")
            object.__setattr__(self, field.name, float(value))

    @property
    def b(self) -> tuple[float, float]:
        """The viscous coefficients (b1, b2)."""
        return (self.b1, self.b2)

    @property
    def cf(self) -> tuple[float, float]:
        """The Coulomb levels (cf1, cf2)."""
        return (self.cf1, self.cf2)

    @property
    def is_zero(self) -> bool:
        """True when every coefficient is 0: the plants then skip the law altogether."""
        return self.b1 == self.b2 == self.cf1 == self.cf2 == 0.0

    def torque(self, dq) -> np.ndarray:
        """:func:`friction_torque` of these coefficients at the velocities ``dq``."""
        return friction_torque(dq, self.b, self.cf)

    def as_dict(self) -> dict[str, float]:
        """The four values keyed by name (b1, b2, cf1, cf2)."""
        # Not dataclasses.asdict, which deep-copies: the supervisor asks at every model
        # refresh (every 10 ms), and asdict took 40 of its 60 us.
        return {name: getattr(self, name) for name in FRICTION_NAMES}

    @classmethod
    def from_dict(cls, values: dict) -> Friction:
        """Build from a mapping with some of the keys b1, b2, cf1, cf2 (the rest 0).

        Examples
        --------
        >>> Friction.from_dict({"b2": 0.01})
        Friction(b1=0.0, b2=0.01, cf1=0.0, cf2=0.0)
        """
        unknown = [key for key in values if key not in FRICTION_NAMES]
        if unknown:
            raise ValueError(f"friction: unknown {', '.join(map(str, unknown))}; "
                             f"expected some of {', '.join(FRICTION_NAMES)}")
        return cls(**values)


#: The names of the four coefficients, in :class:`Friction` order.
FRICTION_NAMES = tuple(field.name for field in fields(Friction))
#: No friction: what every plant assumes unless told.
NO_FRICTION = Friction()


def require_friction(value, function: str) -> Friction:
    """The ``friction`` argument of a plant: ``None`` means :data:`NO_FRICTION`.

    Parameters
    ----------
    value : Friction or None
    function : str
        The factory's name, for the message.

    Returns
    -------
    Friction

    Raises
    ------
    TypeError
        ``value`` is neither a :class:`Friction` nor None.

    Examples
    --------
    >>> require_friction(None, "NativePlant") is NO_FRICTION
    True
    >>> require_friction((0.1, 0.1), "NativePlant")
    Traceback (most recent call last):
    ...
    TypeError: NativePlant: argument 'friction' must be a ptlum.plant.Friction or None, \
got (0.1, 0.1)
    """
    if value is None:
        return NO_FRICTION
    if not isinstance(value, Friction):
        raise TypeError(f"{function}: argument 'friction' must be a ptlum.plant.Friction "
                        f"or None, got {value!r}")
    return value
