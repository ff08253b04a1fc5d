"""The thesis' card (ch. 2): a 36 mm × 48 mm card on a frictionless table, pinched by two
soft fingers at (0, ±15 mm) whose tangential forces are kept along ±X.

All values SI. ``make(**params)`` returns the problem with the thesis' values, any of
them overridden by name.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from planner._validation import positive_scalar
from planner.exceptions import InputError, UnknownNameError
from planner.friction import EllipticLimitSurface

__all__ = ["Card", "make"]


@dataclass(frozen=True)
class Card:
    """Parameters of the card problem.

    Attributes:
        width: Card size along its own x axis (the world X at rest) [m].
        height: Card size along its own y axis [m].
        y0: Initial contact offset along Y; finger 1 at (0, y0), finger 2 at (0, −y0) [m].
        mu: Friction coefficient between fingertip and card [-].
        fn: Normal force of each finger [N].
        mn_max: Largest moment about the contact normal, ``λ μ f_n`` [N·m].
        v: Fingertip speed [m/s].
    """

    width: float = 0.036
    height: float = 0.048
    y0: float = 0.015
    mu: float = 0.38
    fn: float = 1.0
    mn_max: float = 0.00247
    v: float = 0.003

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            object.__setattr__(
                self, field.name, positive_scalar(field.name, getattr(self, field.name))
            )
        if self.y0 >= self.height / 2:
            raise InputError(
                "y0", self.y0, f"a contact on the card: 0 < y0 < height/2 = {self.height / 2:g}"
            )

    @property
    def lam(self) -> float:
        """λ = mn_max / (μ f_n) [m]."""
        return self.mn_max / (self.mu * self.fn)

    def limit_surface(self) -> EllipticLimitSurface:
        """Both fingers' limit surfaces, stacked (they are equal)."""
        return EllipticLimitSurface.from_max_moment([self.mu] * 2, [self.fn] * 2, [self.mn_max] * 2)


PARAMETERS = tuple(f.name for f in dataclasses.fields(Card))


def make(**params: Any) -> Card:
    """The card with the thesis' values, overridden by ``params`` (names in :data:`PARAMETERS`)."""
    for name in params:
        if name not in PARAMETERS:
            raise UnknownNameError("parameter", name, PARAMETERS)
    return Card(**params)
