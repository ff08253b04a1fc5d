"""Soft-finger friction: limit-surface models behind one small interface."""

from .base import ContactState, LimitSurface
from .elliptic import EllipticLimitSurface
from .pressure import LimitCurve, PowerLawPressure, moment_ratio, uniform_disc_max_moment

__all__ = [
    "ContactState",
    "EllipticLimitSurface",
    "LimitCurve",
    "LimitSurface",
    "PowerLawPressure",
    "moment_ratio",
    "uniform_disc_max_moment",
]
