"""Smooth convex solids for spatial grasps, each an implicit function written once in CasADi.

A solid is ``F(x) <= 0`` in the object frame, ``F`` smooth with ``∇F ≠ 0`` on the surface
``F = 0``; the outward normal is ``∇F/|∇F|``. Every numeric use (contact points, normals,
frames, the simulator's contact rates, validation) evaluates the one expression through a
generated :class:`casadi.Function`. Built in: :class:`Sphere`, :class:`Superellipsoid`
(whose exponent 2 is the ellipsoid and whose large exponents approach a box with rounded
edges: one smooth convex family from one to the other, with the same closed-form surface
point along a ray, so no box-with-fillets piecewise surface is needed), and
:class:`ImplicitSolid` for any function a user writes.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import finite_array, positive_scalar
from .exceptions import InputError

__all__ = ["ImplicitSolid", "Solid", "Sphere", "Superellipsoid"]

_PROJECT_TOL = 1e-13  # relative size of |F|/|∇F| at which a point counts as on the surface


class Solid(ABC):
    """A smooth convex solid ``F(x) <= 0`` in the object frame (SI units)."""

    kind: str = ""

    @abstractmethod
    def value_expr(self, point: ca.SX) -> ca.SX:
        """``F`` of a CasADi point ``(3,)`` [m]: < 0 inside, 0 on the surface."""

    @property
    @abstractmethod
    def size(self) -> float:
        """A characteristic length: about the largest distance from the origin [m]."""

    def to_dict(self) -> dict[str, Any]:
        """The solid as a file writes it (SI numbers, ``kind`` first).

        Raises:
            InputError: A solid no file can hold (a Python function).
        """
        raise InputError("solid", type(self).__name__, "a built-in solid (files hold no code)")

    @cached_property
    def _geometry(self) -> ca.Function:
        p = ca.SX.sym("p", 3)
        f = self.value_expr(p)
        return ca.Function("geometry", [p], [f, ca.gradient(f, p)])

    def _evaluate(self, points: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        flat = points.reshape(-1, 3)
        f, g = self._geometry.map(flat.shape[0])(flat.T)
        return f.full().reshape(points.shape[:-1]), g.full().T.reshape(points.shape)

    def value(self, points: ArrayLike) -> NDArray[np.float64]:
        """``F`` at points ``(..., 3)`` [m] in the object frame."""
        return self._evaluate(finite_array("points", points, last_dim=3))[0]

    def normal(self, points: ArrayLike) -> NDArray[np.float64]:
        """Outward unit normals ``∇F/|∇F|`` at points ``(..., 3)`` [-].

        Raises:
            InputError: A point where ``∇F = 0`` (no normal: the solid's centre).
        """
        _, g = self._evaluate(finite_array("points", points, last_dim=3))
        norm = np.linalg.norm(g, axis=-1, keepdims=True)
        if np.any(norm == 0.0) or not np.all(np.isfinite(g)):
            raise InputError("points", "a point with no normal", "points on the surface")
        return np.asarray(g / norm)

    def project(self, points: ArrayLike, *, max_iter: int = 50) -> NDArray[np.float64]:
        """The surface points reached from ``points`` ``(..., 3)`` by Newton steps along ``∇F``.

        A point already on the surface (``|F|/|∇F|`` below 1e-13 of :attr:`size`) is kept.

        Raises:
            InputError: A point from which the steps do not reach the surface.
        """
        x = finite_array("points", points, last_dim=3).reshape(-1, 3).copy()
        for _ in range(max_iter):
            f, g = self._evaluate(x)
            gg = np.sum(g * g, axis=-1)
            if not np.all(gg > 0):  # a stationary point of F (a centre): no way out
                break
            step = (f / gg)[:, None] * g
            if np.all(np.abs(f) <= _PROJECT_TOL * self.size * np.sqrt(gg)):
                return x.reshape(np.shape(points))
            x = x - step
            if not np.all(np.isfinite(x)):
                break
        raise InputError("points", "points too far from the surface", "points on or near it")

    def surface_point(self, direction: ArrayLike) -> NDArray[np.float64]:
        """The surface point along ``direction`` ``(..., 3)`` from the origin [m].

        Newton's method on ``F(r d) = 0`` from outside, where ``F`` is convex along the ray.

        Raises:
            InputError: A zero direction, or a ray that meets no surface within 1e3 sizes.
        """
        d = finite_array("direction", direction, last_dim=3)
        length = np.linalg.norm(d, axis=-1, keepdims=True)
        if np.any(length == 0):
            raise InputError("direction", "a zero vector", "nonzero directions")
        d = (d / length).reshape(-1, 3)
        r = np.full(d.shape[0], 2.0 * self.size)
        for _ in range(10):  # start outside: F(r d) > 0
            f, _ = self._evaluate(r[:, None] * d)
            if np.all(f > 0):
                break
            r = np.where(f > 0, r, 10 * r)
        else:
            raise InputError("direction", "a ray that stays inside", "a bounded solid")
        for _ in range(100):
            f, g = self._evaluate(r[:, None] * d)
            slope = np.sum(g * d, axis=-1)
            step = f / slope
            r = r - step
            if np.all(np.abs(step) <= 1e-15 * r):
                break
        return np.asarray((r[:, None] * d).reshape(np.shape(direction)))

    def point_at_height(self, height: float, azimuth: float) -> NDArray[np.float64]:
        """The surface point at ``height`` (object z) [m] and ``azimuth`` [rad] (from +x
        towards +y), on the horizontal ray from the z axis.

        Raises:
            InputError: A height at which the z axis is not inside the solid.
        """
        z = float(height)
        d = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
        if not self.value(np.array([0.0, 0.0, z])) < 0:
            raise InputError("height", z, "a height at which the solid's axis is inside it")
        lo, hi = 0.0, 2.0 * self.size
        for _ in range(10):
            if self.value(np.r_[hi * d[:2], z]) > 0:
                break
            hi *= 10.0
        for _ in range(200):  # bisection: F along the ray is convex, one crossing
            mid = 0.5 * (lo + hi)
            if self.value(np.r_[mid * d[:2], z]) > 0:
                hi = mid
            else:
                lo = mid
            if hi - lo <= 1e-15 * hi:
                break
        return self.project(np.r_[0.5 * (lo + hi) * d[:2], z])


@dataclass(frozen=True)
class Sphere(Solid):
    """A sphere of ``radius`` centred on the object's origin.

    Args:
        radius: Radius [m].
    """

    radius: float
    kind = "sphere"

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", positive_scalar("radius", self.radius))

    def value_expr(self, point: ca.SX) -> ca.SX:
        return (point[0] ** 2 + point[1] ** 2 + point[2] ** 2) / self.radius**2 - 1.0

    @property
    def size(self) -> float:
        return self.radius

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "radius": self.radius}


@dataclass(frozen=True)
class Superellipsoid(Solid):
    """``|x/a|^p + |y/b|^p + |z/c|^p <= 1``: the ellipsoid at ``p = 2``, a box with rounded
    edges as ``p`` grows.

    Args:
        a, b, c: Semi-axes along the object's x, y, z [m].
        p: Exponent, >= 2 (so that the surface is twice differentiable and convex).
    """

    a: float
    b: float
    c: float
    p: float = 2.0
    kind = "superellipsoid"

    def __post_init__(self) -> None:
        for name in ("a", "b", "c"):
            object.__setattr__(self, name, positive_scalar(name, getattr(self, name)))
        p = positive_scalar("p", self.p)
        if p < 2.0:
            raise InputError("p", self.p, "an exponent >= 2 (2: the ellipsoid)")
        object.__setattr__(self, "p", p)

    def value_expr(self, point: ca.SX) -> ca.SX:
        # |u|^p as (u²)^(p/2): smooth at u = 0 for p >= 2, where fabs would break the Hessian.
        terms = [(point[i] / s) ** 2 for i, s in enumerate((self.a, self.b, self.c))]
        if self.p == 2.0:
            return terms[0] + terms[1] + terms[2] - 1.0
        half = self.p / 2.0
        return terms[0] ** half + terms[1] ** half + terms[2] ** half - 1.0

    @property
    def size(self) -> float:
        return max(self.a, self.b, self.c)

    def surface_point(self, direction: ArrayLike) -> NDArray[np.float64]:
        d = finite_array("direction", direction, last_dim=3)
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        # F + 1 is homogeneous of degree p in x: the ray meets F = 0 at r = G(d)^(-1/p).
        g = np.sum(np.abs(d / np.array([self.a, self.b, self.c])) ** self.p, axis=-1)
        return np.asarray(d * g[..., None] ** (-1.0 / self.p))

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "a": self.a, "b": self.b, "c": self.c, "p": self.p}


class ImplicitSolid(Solid):
    """Any smooth convex solid ``F(x) <= 0`` given as a function of a CasADi point.

    Args:
        function: ``F``: takes a CasADi ``SX`` point ``(3,)`` [m], returns a scalar ``SX``
            expression, < 0 inside, 0 on the surface, with a nonzero gradient there.
        size: About the largest distance of the surface from the origin [m].

    Raises:
        InputError: ``function`` does not give a scalar expression, or the origin is not
            inside (``F(0) >= 0``).
    """

    kind = "implicit"

    def __init__(self, function: Callable[[ca.SX], ca.SX], size: float) -> None:
        if not callable(function):
            raise InputError("function", type(function).__name__, "a function of a point")
        self.function = function
        self._size = positive_scalar("size", size)
        try:
            expr = function(ca.SX.sym("p", 3))
        except Exception as exc:
            raise InputError(
                "function", repr(exc), "F(point) built from CasADi operations"
            ) from None
        if not isinstance(expr, (ca.SX, float, int)) or ca.SX(expr).numel() != 1:
            raise InputError("function", type(expr).__name__, "a scalar CasADi SX expression")
        if not float(self.value(np.zeros(3))) < 0:
            raise InputError("function", "F(0) >= 0", "a solid with the origin inside (F(0) < 0)")

    def value_expr(self, point: ca.SX) -> ca.SX:
        return ca.SX(self.function(point))

    @property
    def size(self) -> float:
        return self._size
