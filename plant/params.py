"""Physical parameters of the planar two-link arm."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

__all__ = ["PlantParams", "require_params"]


@dataclass(frozen=True, slots=True)
class PlantParams:
    """Masses, lengths and inertias of the two links (``docs/model.md``).

    Each link's centre of mass lies at half its length, and ``J_i`` is its
    moment of inertia about that centre of mass (for a slender rod,
    ``m_i L_i**2 / 12``).

    Parameters
    ----------
    m1, m2 : float
        Link masses in kg.
    L1, L2 : float
        Link lengths in m.
    J1, J2 : float
        Moments of inertia about each link's centre of mass, in kg m^2.

    Raises
    ------
    ValueError
        If any value is not a finite number greater than zero; the message
        names the field and the value.

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> p = PlantParams(m1=0.2, m2=0.5, L1=0.5, L2=0.8, J1=0.0042, J2=0.0267)
    >>> p.l2
    0.4
    """

    m1: float
    m2: float
    L1: float
    L2: float
    J1: float
    J2: float

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(
                    f"PlantParams.{field.name} must be a number, got {value!r}"
                )
            try:
                finite = math.isfinite(value)
            except OverflowError:      # an int beyond the doubles' range
                finite = False
            if not finite or value <= 0.0:
                raise ValueError(
                    f"PlantParams.{field.name} must be finite and > 0, got {value!r}"
                )
            object.__setattr__(self, field.name, float(value))

    @property
    def l1(self) -> float:
        """Distance from joint 1 to link 1's centre of mass (m)."""
        return 0.5 * self.L1

    @property
    def l2(self) -> float:
        """Distance from joint 2 to link 2's centre of mass (m)."""
        return 0.5 * self.L2

    def as_dict(self) -> dict[str, float]:
        """The six values keyed by field name."""
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> PlantParams:
        """Build from a mapping with exactly the keys m1, m2, L1, L2, J1, J2."""
        names = [f.name for f in fields(cls)]
        missing = [n for n in names if n not in values]
        unknown = [k for k in values if k not in names]
        if missing:
            raise ValueError(f"plant parameters: missing {', '.join(missing)}")
        if unknown:
            raise ValueError(f"plant parameters: unknown {', '.join(map(str, unknown))}")
        return cls(**{n: values[n] for n in names})


def require_params(value, function: str, argument: str = "params") -> PlantParams:
    """The ``params`` argument of a ptlum factory, or a TypeError naming it.

    Parameters
    ----------
    value : PlantParams
    function : str
        The factory's name, for the message.
    argument : str, default "params"
        The argument's name (a controller calls its own ``model``).

    Returns
    -------
    PlantParams

    Raises
    ------
    TypeError
        ``value`` is not a :class:`PlantParams`.

    Examples
    --------
    >>> require_params("pendubot", "plant_system")
    Traceback (most recent call last):
    ...
    TypeError: plant_system: argument 'params' must be a ptlum.plant.PlantParams, got \
'pendubot' (ptlum's factories take the system first, then the arm's \
parameters)
    """
    if isinstance(value, PlantParams):
        return value
    shown = repr(value) if len(repr(value)) <= 80 else f"a {type(value).__name__}"
    raise TypeError(f"{function}: argument {argument!r} must be a ptlum.plant.PlantParams, "
                    f"got {shown} (ptlum's factories take the system first, then the arm's "
                    f"parameters)")
