"""The thesis' hemi-ellipsoid (ch. 3): the upper half of x²/a² + y²/b² + z²/c² = 1 with
a = b = 3 cm, c = 5 cm, held by three soft fingers 120° apart starting at z = 4 cm,
f_n = 1 N, λ = 0.35 cm, speeds 0.5 cm/s, on a support (eq. B.4).

All values SI inside the code (the thesis works in cm). ``make(**params)`` returns the
problem with the thesis' values, any of them overridden by name.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner._validation import positive_scalar
from planner.exceptions import InputError, UnknownNameError
from planner.surfaces import Ellipsoid

__all__ = ["HemiEllipsoid", "make"]


@dataclass(frozen=True)
class HemiEllipsoid:
    """Parameters of the hemi-ellipsoid problem.

    Attributes:
        a, b, c: Semi-axes [m].
        z0: Initial contact height [m].
        lam: λ of every contact [m].
        fn: Normal force of every finger [N].
        v: Fingertip speed [m/s].
        vb: Upward speed of the object [m/s].
        n_fingers: Number of fingers, equally spaced in azimuth.
    """

    a: float = 0.03
    b: float = 0.03
    c: float = 0.05
    z0: float = 0.04
    lam: float = 0.0035
    fn: float = 1.0
    v: float = 0.005
    vb: float = 0.005
    n_fingers: int = 3

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            if field.name != "n_fingers":
                object.__setattr__(
                    self, field.name, positive_scalar(field.name, getattr(self, field.name))
                )
        if (
            not isinstance(self.n_fingers, int)
            or isinstance(self.n_fingers, bool)
            or self.n_fingers < 3
        ):
            raise InputError("n_fingers", self.n_fingers, "an integer >= 3")
        if self.z0 >= self.c:
            raise InputError("z0", self.z0, f"a height on the surface: 0 < z0 < c = {self.c:g}")

    @property
    def surface(self) -> Ellipsoid:
        """The object's surface."""
        return Ellipsoid(self.a, self.b, self.c)

    def initial_contacts(self) -> NDArray[np.float64]:
        """``(n_fingers, 3)`` initial contact points, finger 1 at azimuth 0 (+y) [m]."""
        azimuth = 2 * np.pi * np.arange(self.n_fingers) / self.n_fingers
        return self.surface.point_at(np.full(self.n_fingers, self.z0), azimuth)


PARAMETERS = tuple(f.name for f in dataclasses.fields(HemiEllipsoid))


def make(**params: Any) -> HemiEllipsoid:
    """The hemi-ellipsoid with the thesis' values (SI), overridden by ``params``."""
    for name in params:
        if name not in PARAMETERS:
            raise UnknownNameError("parameter", name, PARAMETERS)
    return HemiEllipsoid(**params)
