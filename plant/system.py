"""Which joint of the arm is passive."""

from __future__ import annotations

from enum import Enum

__all__ = ["System", "require_system"]


class System(Enum):
    """The underactuated structure of the arm.

    ``PENDUBOT`` has joint 2 passive (active a = 1, passive p = 2);
    ``ACROBOT`` has joint 1 passive (active a = 2, passive p = 1).
    Indices :attr:`active` and :attr:`passive` are 0-based, for arrays;
    :attr:`passive_joint` is the 1-based number that the FMU's
    ``passive_joint`` parameter takes.

    Examples
    --------
    >>> from ptlum.plant import System
    >>> System("pendubot").passive
    1
    """

    PENDUBOT = "pendubot"
    ACROBOT = "acrobot"

    @property
    def passive(self) -> int:
        """0-based index of the passive joint."""
        return 1 if self is System.PENDUBOT else 0

    @property
    def active(self) -> int:
        """0-based index of the actuated joint."""
        return 1 - self.passive

    @property
    def passive_joint(self) -> int:
        """1-based number of the passive joint (the FMU's convention)."""
        return self.passive + 1

    @classmethod
    def parse(cls, name: str) -> System:
        """The system named ``name`` ("pendubot" or "acrobot"), else ValueError."""
        try:
            return cls(str(name).lower())
        except ValueError:
            choices = ", ".join(repr(s.value) for s in cls)
            raise ValueError(f"unknown system {name!r}; expected one of {choices}") from None


def require_system(value, function: str, *, optional: bool = False) -> System | None:
    """The ``system`` argument of a ptlum factory, or a TypeError naming it.

    ptlum's factories take ``(system, params, ...)``; a caller who passes them the
    other way round gets this message instead of an AttributeError deep inside.

    Parameters
    ----------
    value : System, str or None
        A :class:`System`, or its name ("pendubot", "acrobot").
    function : str
        The factory's name, for the message.
    optional : bool, default False
        Accept ``None`` (a fully actuated arm).

    Returns
    -------
    System or None

    Raises
    ------
    TypeError
        ``value`` is neither a System nor a system's name.

    Examples
    --------
    >>> require_system("acrobot", "make_plant")
    <System.ACROBOT: 'acrobot'>
    >>> require_system(3.0, "make_plant")
    Traceback (most recent call last):
    ...
    TypeError: make_plant: argument 'system' must be a ptlum.plant.System or 'pendubot' / \
'acrobot', got 3.0 (ptlum's factories take the system first, then the arm's \
parameters)
    """
    if isinstance(value, System) or (value is None and optional):
        return value
    if isinstance(value, str):
        try:
            return System.parse(value)
        except ValueError as exc:
            raise TypeError(f"{function}: argument 'system': {exc}") from None
    shown = repr(value) if len(repr(value)) <= 80 else f"a {type(value).__name__}"
    raise TypeError(f"{function}: argument 'system' must be a ptlum.plant.System or "
                    f"'pendubot' / 'acrobot', got {shown} (ptlum's factories take the system "
                    f"first, then the arm's parameters)")
