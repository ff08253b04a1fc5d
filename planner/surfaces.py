r"""Object surfaces given as implicit functions ``F(x) = 0`` (``F < 0`` inside).

The outward unit normal is ``∇F/|∇F|``; with :func:`planner.kinematics.contact_frame` it
gives the contact frame ``(l, m, n)`` of a contact anywhere on the surface.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import finite_array, nonnegative_scalar, positive_scalar
from .exceptions import InputError
from .solids import Solid

__all__ = ["Ellipsoid"]


@dataclass(frozen=True)
class Ellipsoid(Solid):
    """Ellipsoid ``x²/a² + y²/b² + z²/c² = 1`` centred at the origin of the object frame.

    The thesis' hemi-ellipsoid (ch. 3) is its upper half, ``a = b = 3 cm``, ``c = 5 cm``.

    Args:
        a, b, c: Semi-axes along the object's ``x``, ``y``, ``z`` [m].
    """

    a: float
    b: float
    c: float
    kind = "ellipsoid"

    def __post_init__(self) -> None:
        for name in ("a", "b", "c"):
            object.__setattr__(self, name, positive_scalar(name, getattr(self, name)))

    def value_expr(self, point: ca.SX) -> ca.SX:
        """``F`` as a CasADi expression (a spatial grasp's solid, :mod:`planner.solids`)."""
        return (point[0] / self.a) ** 2 + (point[1] / self.b) ** 2 + (point[2] / self.c) ** 2 - 1

    @property
    def size(self) -> float:
        """The largest semi-axis [m]."""
        return max(self.a, self.b, self.c)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "a": self.a, "b": self.b, "c": self.c}

    @property
    def semi_axes(self) -> NDArray[np.float64]:
        """``(a, b, c)`` [m]."""
        return np.array([self.a, self.b, self.c])

    def value(self, point: ArrayLike) -> NDArray[np.float64]:
        """``F(x) = x²/a² + y²/b² + z²/c² − 1`` [-]: 0 on the surface, < 0 inside."""
        x = finite_array("point", point, last_dim=3)
        return np.asarray(np.sum((x / self.semi_axes) ** 2, axis=-1) - 1.0)

    def gradient(self, point: ArrayLike) -> NDArray[np.float64]:
        """``∇F = 2 (x/a², y/b², z/c²)`` [1/m]."""
        x = finite_array("point", point, last_dim=3)
        return 2.0 * x / self.semi_axes**2

    def normal(self, point: ArrayLike) -> NDArray[np.float64]:
        """Outward unit normal ``∇F/|∇F|`` at surface points ``(..., 3)``."""
        g = self.gradient(point)
        norm = np.linalg.norm(g, axis=-1, keepdims=True)
        if np.any(norm == 0.0):
            raise InputError("point", "the centre", "points on the surface")
        return g / norm

    def point_at(self, height: ArrayLike, azimuth: ArrayLike) -> NDArray[np.float64]:
        """Surface point at height ``z`` [m] and azimuth ``ψ`` [rad] (from ``+y`` towards ``+x``).

        The azimuth follows the thesis' App. C.2 (``x = r sin ψ``, ``y = r cos ψ``).

        Args:
            height: Heights ``z`` [m], ``|z| <= c``.
            azimuth: Azimuths ``ψ`` [rad]; broadcasts against ``height``.

        Returns:
            ``(..., 3)`` points, the broadcast shape of the arguments first.

        Raises:
            InputError: If ``|z| > c``, or the shapes of ``height`` and ``azimuth`` do not
                broadcast together.
        """
        z = finite_array("height", height)
        psi = finite_array("azimuth", azimuth)
        try:
            np.broadcast_shapes(z.shape, psi.shape)
        except ValueError as exc:
            raise InputError(
                "height, azimuth", f"shapes {z.shape}, {psi.shape}", "shapes that broadcast"
            ) from exc
        if np.any(np.abs(z) > self.c):
            raise InputError(
                "height", z.tolist() if z.size < 8 else "array", f"|z| <= c = {self.c:g}"
            )
        s = np.sqrt(np.maximum(1.0 - (z / self.c) ** 2, 0.0))
        z, psi, s = np.broadcast_arrays(z, psi, s)
        return np.stack([self.a * s * np.sin(psi), self.b * s * np.cos(psi), z], -1)

    def contains(self, point: ArrayLike, *, tol: float = 1e-9) -> NDArray[np.bool_]:
        """Whether points lie on the surface, ``|F| <= tol``.

        Raises:
            InputError: If ``tol`` is negative or not finite.
        """
        tol = nonnegative_scalar("tol", tol)
        return np.abs(self.value(point)) <= tol
