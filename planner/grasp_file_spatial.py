"""The spatial half of grasp files (``planner.grasp/1``): a solid, fingers on its surface and a
support under it (:class:`~planner.spatial_grasp.SpatialGrasp`). Read through
:func:`planner.grasp_file.load_grasp`, which picks this half by the object's shape."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .exceptions import InputError
from .grasp_file import (
    FORMAT,
    _exponent,
    _named,
    _number,
    _Table,
    finger_entry,
    finger_fields,
    load_wrench,
)
from .solids import Solid, Sphere, Superellipsoid
from .spatial_grasp import SpatialFinger, SpatialGrasp, SpatialSupport
from .surfaces import Ellipsoid
from .units import quantity

__all__ = ["SOLIDS", "solid_from_table", "spatial_from_dict", "spatial_to_dict"]

#: Solid kinds as grasp files name them.
SOLIDS = ("ellipsoid", "sphere", "superellipsoid")


def spatial_to_dict(grasp: SpatialGrasp) -> dict[str, Any]:
    """The grasp as a ``planner.grasp/1`` document (SI numbers).

    Raises:
        InputError: A solid no file holds (:class:`~planner.solids.ImplicitSolid`), or a
            finger moved by a function of time.
    """
    shape = grasp.solid.to_dict()
    obj: dict[str, Any] = {"shape": shape.pop("kind"), **shape}
    obj["position"] = grasp.position.tolist()
    obj["quaternion"] = grasp.quaternion.tolist()
    obj["mass"] = grasp.mass
    obj["center_of_mass"] = grasp.center_of_mass.tolist()
    doc: dict[str, Any] = {
        "format": FORMAT,
        "name": grasp.name,
        "object": obj,
        "fingers": [finger_entry(f) for f in grasp.fingers],
    }
    s = grasp.support
    if s is not None:
        assert s.point is not None
        doc["support"] = {
            "mu": s.mu,
            "radius": s.radius,
            "point": s.point.tolist(),
            "k": _number(s.k),
            "lift_speed": s.lift_speed,
        }
    if grasp.external_wrench.any():
        doc["load"] = {"wrench": grasp.external_wrench.tolist()}
    return doc


def solid_from_table(obj: _Table) -> Solid:
    """The solid an ``[object]`` table names (``shape`` and its sizes)."""
    kind = obj.take("shape")

    def length(key: str) -> float:
        return quantity(obj.name(key), obj.take(key), "length")

    try:
        if kind == "sphere":
            return Sphere(length("radius"))
        if kind == "ellipsoid":
            return Ellipsoid(length("a"), length("b"), length("c"))
        if kind == "superellipsoid":
            a, b, c = length("a"), length("b"), length("c")
            return Superellipsoid(a, b, c, quantity(obj.name("p"), obj.take("p"), "dimensionless"))
    except InputError as exc:
        if exc.argument.startswith("object."):
            raise
        raise InputError(f"object.{exc.argument}", exc.value, exc.allowed) from None
    raise InputError("object.shape", kind, "one of " + ", ".join(repr(k) for k in SOLIDS))


def spatial_from_dict(table: _Table, name: str) -> SpatialGrasp:
    """A spatial grasp from a document's top-level table (format and name already read)."""
    obj = _Table(table.take("object"), "object")
    solid = solid_from_table(obj)
    position = _triple(obj, "position", "length", [0.0, 0.0, 0.0])
    if "yaw" in obj.raw and "quaternion" in obj.raw:
        raise InputError("object.yaw", obj.raw["yaw"], "yaw or quaternion, not both")
    if "quaternion" in obj.raw:
        raw = obj.take("quaternion")
        if not isinstance(raw, list) or len(raw) != 4:
            raise InputError("object.quaternion", raw, "[w, x, y, z]")
        quaternion = [
            quantity(f"object.quaternion[{i}]", v, "dimensionless") for i, v in enumerate(raw)
        ]
    else:
        yaw = quantity("object.yaw", obj.take("yaw", "0 rad"), "angle")
        quaternion = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    mass = quantity("object.mass", obj.take("mass", 0.0), "mass")
    com = _triple(obj, "center_of_mass", "length", [0.0, 0.0, 0.0])
    obj.done()
    raw_fingers = table.take("fingers")
    if not isinstance(raw_fingers, list) or not raw_fingers:
        raise InputError("fingers", raw_fingers, "a list of one or more finger tables")
    fingers = tuple(_finger(solid, _Table(f, f"fingers[{i}]")) for i, f in enumerate(raw_fingers))
    support = None
    if "support" in table.raw:
        s = _Table(table.take("support"), "support")
        point = _triple(s, "point", "length", None) if "point" in s.raw else None
        support = SpatialSupport(
            quantity(s.name("mu"), s.take("mu"), "dimensionless"),
            quantity(s.name("radius"), s.take("radius"), "length"),
            None if point is None else np.array(point),
            _exponent(s.name("k"), s.take("k", math.inf)),
            quantity(s.name("lift_speed"), s.take("lift_speed", 0.0), "speed"),
        )
        s.done()
    wrench = np.zeros(6)
    if "load" in table.raw:
        kinds = ("force",) * 3 + ("moment",) * 3
        wrench = load_wrench(table, kinds, "[f_x, f_y, f_z, m_x, m_y, m_z]")
    table.take("simulation", {})
    table.done()
    return SpatialGrasp(
        solid,
        fingers,
        np.array(position),
        np.array(quaternion),
        support,
        mass,
        np.array(com),
        wrench,
        name,
    )


def _triple(table: _Table, key: str, kind: str, default: Any) -> list[float]:
    raw = table.take(key, default)
    if not isinstance(raw, list) or len(raw) != 3:
        raise InputError(table.name(key), raw, "[x, y, z]")
    return [quantity(f"{table.name(key)}[{i}]", v, kind) for i, v in enumerate(raw)]


def _finger(solid: Solid, f: _Table) -> SpatialFinger:
    if ("contact" in f.raw) == ("at" in f.raw):
        raise InputError(
            f.name("contact"), "missing", "contact = [x, y, z] or at = {height, azimuth}"
        )
    if "contact" in f.raw:
        contact = np.array(_triple(f, "contact", "length", None))
    else:
        at = _Table(f.take("at"), f.name("at"))
        height = quantity(at.name("height"), at.take("height"), "length")
        azimuth = quantity(at.name("azimuth"), at.take("azimuth"), "angle")
        at.done()
        contact = _named(at.where, solid.point_at_height, height, azimuth)
    mu, fn, lam, pressure, motion = finger_fields(f)
    f.done()
    return _named(f.where, SpatialFinger, contact, mu, fn, motion, lam, pressure)
