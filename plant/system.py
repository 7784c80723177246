"""Which joint of the arm is passive."""

from __future__ import annotations

from enum import Enum

__all__ = ["System"]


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
