"""Planar object outlines: rectangle, disc, ellipse and convex polygon, in the object frame.

Each outline is written once as a CasADi expression of a point, its *margin* ``g(p)`` [m]:
positive inside, zero on the edge, negative outside. The simulator's "a contact reached the
edge" event, the grasp's validation and (later) the planner's "contacts kept inside"
constraints all evaluate that one expression. For the rectangle, disc and convex polygon the
margin is the distance to the nearest edge inside; for the ellipse it is
``min(a, b)·(1 − ‖(x/a, y/b)‖)``, which has the same zero set and is within a factor
``max(a, b)/min(a, b)`` of that distance.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import finite_array, positive_scalar
from .exceptions import InputError

__all__ = ["SHAPES", "ConvexPolygon", "Disc", "Ellipse", "PlanarShape", "Rectangle"]


class PlanarShape(ABC):
    """A convex planar outline in the object frame (SI units)."""

    kind: str = ""

    @abstractmethod
    def margin_expr(self, point: ca.SX) -> ca.SX:
        """The margin ``g(p)`` [m] of a CasADi point ``(2,)``: > 0 inside, 0 on the edge."""

    @abstractmethod
    def inside_expr(self, point: ca.SX, margin: float) -> ca.SX:
        """Smooth rows, each ``>= 0`` exactly where ``g(p) >= margin`` holds for all of them
        together: the margin's level set as constraints a solver can differentiate [m]
        (a planner's "contacts kept ``margin`` inside")."""

    @abstractmethod
    def outline(self, samples: int = 128) -> NDArray[np.float64]:
        """``(m, 2)`` points along the edge, counter-clockwise, first = last [m]."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """The shape as a grasp file writes it (SI numbers, ``kind`` first)."""

    @property
    @abstractmethod
    def size(self) -> float:
        """A characteristic length: the largest distance from the origin to the edge [m]."""

    def margin_map(self, n: int) -> ca.Function:
        """The margins of ``n`` points, a CasADi function of a ``(2, n)`` matrix [m].

        Made once per outline and ``n`` (equal outlines share it): building one costs more
        than a simulation's edge events."""
        return _margin_map(self, n)

    def margin(self, points: ArrayLike) -> NDArray[np.float64]:
        """The margin [m] of points ``(..., 2)`` in the object frame (> 0 inside)."""
        p = finite_array("points", points, last_dim=2)
        flat = p.reshape(-1, 2)
        out = self.margin_map(flat.shape[0])(flat.T).full().reshape(-1)
        return out.reshape(p.shape[:-1])

    def contains(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Whether points ``(..., 2)`` lie inside or on the edge."""
        return np.asarray(self.margin(points) >= 0.0)


_MAPS: dict[tuple[str, int], ca.Function] = {}


def _margin_map(shape: PlanarShape, n: int) -> ca.Function:
    key = (repr(shape.to_dict()), n)  # equal outlines, one function (polygons hold arrays)
    if key not in _MAPS:
        if len(_MAPS) >= 256:
            _MAPS.clear()
        p = ca.SX.sym("p", 2)
        _MAPS[key] = ca.Function("margin", [p], [shape.margin_expr(p)]).map(n)
    return _MAPS[key]


def _least(rows: ca.SX) -> ca.SX:
    """The smallest of a column's rows (a polygon's margin: its nearest edge's distance)."""
    out = rows[0]
    for i in range(1, rows.numel()):
        out = ca.fmin(out, rows[i])
    return out


def _length(name: str, value: Any) -> float:
    return positive_scalar(name, value)


@dataclass(frozen=True)
class Rectangle(PlanarShape):
    """A ``width × height`` rectangle centred on the object's origin, sides along its axes.

    Args:
        width: Size along the object's x axis [m].
        height: Size along the object's y axis [m].
    """

    width: float
    height: float
    kind = "rectangle"

    def __post_init__(self) -> None:
        object.__setattr__(self, "width", _length("width", self.width))
        object.__setattr__(self, "height", _length("height", self.height))

    def margin_expr(self, point: ca.SX) -> ca.SX:
        return _least(self.inside_expr(point, 0.0))

    def inside_expr(self, point: ca.SX, margin: float) -> ca.SX:
        hx, hy = self.width / 2 - margin, self.height / 2 - margin
        return ca.vertcat(hx - point[0], hx + point[0], hy - point[1], hy + point[1])

    def outline(self, samples: int = 128) -> NDArray[np.float64]:
        hx, hy = self.width / 2, self.height / 2
        return np.array([[hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "width": self.width, "height": self.height}

    @property
    def size(self) -> float:
        return float(np.hypot(self.width, self.height) / 2)


@dataclass(frozen=True)
class Disc(PlanarShape):
    """A disc of ``radius`` centred on the object's origin.

    Args:
        radius: Radius [m].
    """

    radius: float
    kind = "disc"

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _length("radius", self.radius))

    def margin_expr(self, point: ca.SX) -> ca.SX:
        return self.radius - ca.sqrt(point[0] ** 2 + point[1] ** 2)

    def inside_expr(self, point: ca.SX, margin: float) -> ca.SX:
        # |p|² <= (R − m)², over 2(R − m): the distance inside near the edge, smooth at 0.
        r = self.radius - margin
        return (r**2 - point[0] ** 2 - point[1] ** 2) / (2.0 * r)

    def outline(self, samples: int = 128) -> NDArray[np.float64]:
        a = np.linspace(0.0, 2 * np.pi, samples + 1)
        return self.radius * np.stack([np.cos(a), np.sin(a)], -1)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "radius": self.radius}

    @property
    def size(self) -> float:
        return self.radius


@dataclass(frozen=True)
class Ellipse(PlanarShape):
    """An ellipse ``(x/a)² + (y/b)² <= 1`` centred on the object's origin.

    Args:
        a: Semi-axis along the object's x axis [m].
        b: Semi-axis along the object's y axis [m].
    """

    a: float
    b: float
    kind = "ellipse"

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", _length("a", self.a))
        object.__setattr__(self, "b", _length("b", self.b))

    def margin_expr(self, point: ca.SX) -> ca.SX:
        rho = ca.sqrt((point[0] / self.a) ** 2 + (point[1] / self.b) ** 2)
        return min(self.a, self.b) * (1.0 - rho)

    def inside_expr(self, point: ca.SX, margin: float) -> ca.SX:
        # ρ² <= k², k = 1 − m / min(a, b): the margin's level set, smooth at the centre.
        short = min(self.a, self.b)
        k = 1.0 - margin / short
        rho2 = (point[0] / self.a) ** 2 + (point[1] / self.b) ** 2
        return short * (k**2 - rho2) / (2.0 * k)

    def outline(self, samples: int = 128) -> NDArray[np.float64]:
        t = np.linspace(0.0, 2 * np.pi, samples + 1)
        return np.stack([self.a * np.cos(t), self.b * np.sin(t)], -1)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "a": self.a, "b": self.b}

    @property
    def size(self) -> float:
        return max(self.a, self.b)


@dataclass(frozen=True)
class ConvexPolygon(PlanarShape):
    """A convex polygon given by its vertices in the object frame.

    Args:
        vertices: ``(m, 2)`` vertices [m], ``m >= 3``, in either winding order; the origin
            need not be inside (contacts must be).

    Raises:
        InputError: Fewer than 3 vertices, repeated vertices, or a polygon that is not
            strictly convex (a reflex or straight angle, or edges that cross).
    """

    vertices: NDArray[np.float64]
    kind = "polygon"

    def __post_init__(self) -> None:
        v = finite_array("vertices", self.vertices, ndim=2, last_dim=2)
        if v.shape[0] < 3:
            raise InputError("vertices", f"{v.shape[0]} vertices", "at least 3 (x, y) vertices")
        edges = np.roll(v, -1, axis=0) - v
        if np.any(np.linalg.norm(edges, axis=1) == 0.0):
            raise InputError("vertices", v.tolist(), "distinct consecutive vertices")
        turns = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1]
        turns = turns - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
        if not (np.all(turns > 0) or np.all(turns < 0)):
            raise InputError("vertices", v.tolist(), "the vertices of a strictly convex polygon")
        if turns[0] < 0:  # store counter-clockwise
            v = v[::-1].copy()
        angle = np.arctan2(edges[:, 1], edges[:, 0])
        if np.ptp(np.unwrap(np.r_[angle, angle[0]])) > 2 * np.pi + 1e-9:
            raise InputError("vertices", v.tolist(), "a simple polygon (edges that do not cross)")
        v.flags.writeable = False
        object.__setattr__(self, "vertices", v)

    @property
    def _inward(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        v = self.vertices
        e = np.roll(v, -1, axis=0) - v
        n = np.stack([-e[:, 1], e[:, 0]], -1) / np.linalg.norm(e, axis=1, keepdims=True)
        return n, np.sum(n * v, axis=1)

    def margin_expr(self, point: ca.SX) -> ca.SX:
        return _least(self.inside_expr(point, 0.0))

    def inside_expr(self, point: ca.SX, margin: float) -> ca.SX:
        normals, offsets = self._inward
        return ca.vertcat(
            *[
                normals[i, 0] * point[0] + normals[i, 1] * point[1] - offsets[i] - margin
                for i in range(len(offsets))
            ]
        )

    def outline(self, samples: int = 128) -> NDArray[np.float64]:
        return np.vstack([self.vertices, self.vertices[:1]])

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "vertices": self.vertices.tolist()}

    @property
    def size(self) -> float:
        return float(np.max(np.linalg.norm(self.vertices, axis=1)))


#: Shape kinds as grasp files name them, with their classes.
SHAPES: dict[str, type[PlanarShape]] = {
    "rectangle": Rectangle,
    "disc": Disc,
    "ellipse": Ellipse,
    "polygon": ConvexPolygon,
}
