"""Offline planning of the active joint's velocity as a superposition of basis functions."""

from . import basis

__all__ = ["basis"]
