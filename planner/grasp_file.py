"""Grasp files: a :class:`~planner.grasp.PlanarGrasp` in TOML or JSON, format ``planner.grasp/1``.

Users write these by hand and keep them with their experiments; ``docs/grasp-files.md``
documents every field. Numbers alone are SI; any quantity may carry a unit as a string
(``"60 mm"``, ``"2 N"``, ``"3 mm/s"``), and angles and angular speeds must
(``"30 deg"``, ``"0 deg/s"``): :func:`planner.units.quantity`. Unknown fields are errors,
so a misspelt name is never silently ignored.
"""

from __future__ import annotations

import difflib
import json
import math
import re
import tomllib
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .exceptions import InputError, PlannerError, UnitWarning
from .friction import PowerLawPressure
from .grasp import Finger, FingertipMotion, PlanarGrasp, Support
from .io import atomic_write_text
from .shapes import SHAPES, ConvexPolygon, Disc, Ellipse, PlanarShape, Rectangle
from .units import quantity

__all__ = [
    "FORMAT",
    "grasp_from_dict",
    "grasp_to_dict",
    "load_grasp",
    "save_grasp",
    "shape_from_dict",
]

#: The format tag every grasp file carries.
FORMAT = "planner.grasp/1"

_SUFFIXES = (".toml", ".json")


def load_grasp(path: str | Path) -> tuple[Any, dict[str, Any]]:
    """Read a grasp file (``.toml`` or ``.json``).

    Returns:
        The grasp (:class:`~planner.grasp.PlanarGrasp`, or
        :class:`~planner.spatial_grasp.SpatialGrasp` for a solid), and the file's
        ``[simulation]`` table in SI (``duration`` [s], ``stop_height`` [m], if given).

    Raises:
        InputError: A missing or unreadable file, a wrong suffix, a syntax error, or a field
            out of range; the message names the file and the field.
    """
    file = Path(path)
    if file.suffix.lower() not in _SUFFIXES:
        raise InputError("grasp file", str(path), "a .toml or .json file")
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError("grasp file", str(path), f"a readable file ({exc.strerror})") from None
    try:
        doc = tomllib.loads(text) if file.suffix.lower() == ".toml" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise InputError(
            f"{path}", "a syntax error", f"valid {file.suffix[1:].upper()}: {exc}"
        ) from None
    try:
        grasp, settings = grasp_from_dict(doc), _simulation(doc.get("simulation", {}))
    except InputError as exc:
        raise InputError(f"{path}: {exc.argument}", exc.value, exc.allowed) from None
    _warn_implausible(grasp, path)
    return grasp, settings


def _warn_implausible(grasp: Any, path: Any) -> None:
    """A :class:`~planner.exceptions.UnitWarning` for sizes, forces and speeds far outside a
    hand's: most likely a bare number meant in mm or mm/s but read in SI."""
    size = grasp.shape.size if isinstance(grasp, PlanarGrasp) else grasp.solid.size
    checks = [("the object's size", size, "m", 1e-4, 1.0)]
    checks += [(f"fingers[{i}].fn", f.fn, "N", 1e-3, 1e3) for i, f in enumerate(grasp.fingers)]
    for i, f in enumerate(grasp.fingers):
        speed = float(np.max(np.linalg.norm(f.motion.twists[:, :2], axis=1), initial=0.0))
        checks.append((f"fingers[{i}] fingertip speed", speed, "m/s", 0.0, 1.0))
    for what, value, unit, low, high in checks:
        if not low <= value <= high:
            warnings.warn(
                f"{path}: {what} is {value:g} {unit}, outside [{low:g}, {high:g}] {unit}: "
                "a number without a unit is SI (write e.g. '25 mm' or '3 mm/s')",
                UnitWarning,
                stacklevel=3,
            )


def save_grasp(grasp: Any, path: str | Path, duration: float | None = None) -> Path:
    """Write ``grasp`` (and a default ``duration`` [s]) as TOML or JSON, atomically, SI units.

    Raises:
        InputError: A wrong suffix, or a finger moved by a function of time (no file holds it).
    """
    file = Path(path)
    if file.suffix.lower() not in _SUFFIXES:
        raise InputError("path", str(path), "a .toml or .json file")
    doc = grasp_to_dict(grasp)
    if duration is not None:
        doc["simulation"] = {"duration": float(duration)}
    text = _to_toml(doc) if file.suffix.lower() == ".toml" else json.dumps(doc, indent=2) + "\n"
    return atomic_write_text(file, text)


def grasp_to_dict(grasp: Any) -> dict[str, Any]:
    """The grasp (planar or spatial) as a ``planner.grasp/1`` document (SI numbers; angles
    as ``"... rad"``)."""
    if not isinstance(grasp, PlanarGrasp):
        from .grasp_file_spatial import spatial_to_dict

        return spatial_to_dict(grasp)
    obj: dict[str, Any] = {"shape": grasp.shape.kind}
    obj.update({k: v for k, v in grasp.shape.to_dict().items() if k != "kind"})
    x, y, theta = (float(v) for v in grasp.pose)
    obj["pose"] = [x, y, f"{theta!r} rad"]
    obj["mass"] = grasp.mass
    fingers = [finger_entry(f) for f in grasp.fingers]
    doc: dict[str, Any] = {"format": FORMAT, "name": grasp.name, "object": obj, "fingers": fingers}
    if grasp.support is not None:
        s = grasp.support
        doc["support"] = {
            "mu": s.mu,
            "radius": s.radius,
            "center": s.center.tolist(),
            "k": _number(s.k),
        }
    if grasp.external_wrench.any():
        doc["load"] = {"wrench": grasp.external_wrench.tolist()}
    return doc


def load_wrench(table: _Table, kinds: tuple[str, ...], form: str) -> NDArray[np.float64]:
    """The ``[load]`` table's ``wrench`` in SI, one quantity of each of ``kinds``."""
    load = _Table(table.take("load"), "load")
    raw = load.take("wrench")
    if not isinstance(raw, list) or len(raw) != len(kinds):
        raise InputError("load.wrench", raw, f"{form}, world frame")
    wrench = np.array(
        [
            quantity(f"load.wrench[{i}]", v, k)
            for i, (v, k) in enumerate(zip(raw, kinds, strict=True))
        ]
    )
    load.done()
    return wrench


def finger_entry(f: Any) -> dict[str, Any]:
    """A finger (planar or spatial) as a grasp document's table (SI numbers)."""
    entry: dict[str, Any] = {"contact": f.contact.tolist(), "mu": f.mu, "fn": f.fn}
    if f.pressure is not None:
        p = f.pressure
        entry["pressure"] = {"delta": p.delta, "gamma": p.gamma, "k": _number(p.k)}
    else:
        entry["lam"] = f.lam
    motion = f.motion.to_dict()
    if "velocity" in motion:
        entry["velocity"] = motion["velocity"]
        entry["spin"] = f"{motion['spin']!r} rad/s"
    else:
        entry["motion"] = [
            {"start": t, "velocity": [w[0], w[1]], "spin": f"{w[2]!r} rad/s"}
            for t, w in zip(motion["starts"], motion["twists"], strict=True)
        ]
    return entry


def grasp_from_dict(doc: Any) -> Any:
    """A grasp from a ``planner.grasp/1`` document (see :func:`load_grasp`): a
    :class:`~planner.grasp.PlanarGrasp`, or a :class:`~planner.spatial_grasp.SpatialGrasp`
    where the object is a solid (``ellipsoid``, ``sphere``, ``superellipsoid``).

    Raises:
        InputError: The field at fault named, e.g. ``fingers[2].fn``.
    """
    table = _Table(doc, "")
    fmt = table.take("format")
    if fmt != FORMAT:
        raise InputError("format", fmt, f"{FORMAT!r}")
    name = table.take("name", "")
    if not isinstance(name, str):
        raise InputError("name", name, "a string")
    raw_object = table.raw.get("object")
    if isinstance(raw_object, dict) and raw_object.get("shape") in (
        "ellipsoid",
        "sphere",
        "superellipsoid",
    ):
        from .grasp_file_spatial import spatial_from_dict

        try:
            return spatial_from_dict(table, name)
        except InputError as exc:
            raise InputError(_field(exc.argument), exc.value, exc.allowed) from None
    obj = _Table(table.take("object"), "object")
    shape = _shape(obj)
    pose = obj.take("pose", [0.0, 0.0, "0 rad"])
    if not isinstance(pose, list) or len(pose) != 3:
        raise InputError("object.pose", pose, "[x, y, θ] (θ with its unit, e.g. '0 deg')")
    pose_si = [
        quantity("object.pose[0]", pose[0], "length"),
        quantity("object.pose[1]", pose[1], "length"),
        quantity("object.pose[2]", pose[2], "angle"),
    ]
    mass = quantity("object.mass", obj.take("mass", 0.0), "mass")
    obj.done()
    raw_fingers = table.take("fingers")
    if not isinstance(raw_fingers, list) or not raw_fingers:
        raise InputError("fingers", raw_fingers, "a list of one or more finger tables")
    fingers = tuple(_finger(_Table(f, f"fingers[{i}]")) for i, f in enumerate(raw_fingers))
    support = None
    if "support" in table.raw:
        support = _support(_Table(table.take("support"), "support"))
    wrench = np.zeros(3)
    if "load" in table.raw:
        wrench = load_wrench(table, ("force", "force", "moment"), "[f_x, f_y, m]")
    table.take("simulation", {})
    table.done()
    try:
        return PlanarGrasp(shape, fingers, np.array(pose_si), support, mass, wrench, name)
    except InputError as exc:
        raise InputError(_field(exc.argument), exc.value, exc.allowed) from None


# Every field a table of each kind may hold (docs/grasp-files.md), by its path with the
# indices left out.
_FIELDS: dict[str, tuple[str, ...]] = {
    "": ("format", "name", "object", "fingers", "support", "load", "simulation"),
    "object": (
        "shape", "width", "height", "radius", "a", "b", "c", "p", "vertices", "pose",
        "position", "yaw", "quaternion", "mass", "center_of_mass",
    ),
    "fingers": ("contact", "at", "mu", "fn", "lam", "pressure", "velocity", "spin", "motion"),
    "fingers.pressure": ("delta", "gamma", "k"),
    "fingers.motion": ("start", "velocity", "spin"),
    "fingers.at": ("height", "azimuth"),
    "support": ("mu", "radius", "center", "point", "k", "lift_speed"),
    "load": ("wrench",),
    "simulation": ("duration", "stop_height"),
}  # fmt: skip


class _Table:
    """A table of a grasp document whose fields are taken one by one, then checked all used."""

    def __init__(self, raw: Any, where: str) -> None:
        if not isinstance(raw, dict):
            raise InputError(where or "document", type(raw).__name__, "a table of fields")
        self.raw, self.where = raw, where
        self.used: set[str] = set()
        self.fields = _FIELDS.get(re.sub(r"\[\d+\]", "", where), ())

    def name(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def take(self, key: str, default: Any = ...) -> Any:
        self.used.add(key)
        if key not in self.raw:
            if default is ...:
                # A misspelling of a required field is named as the misspelling.
                strangers = [k for k in self.raw if k not in self.fields]
                close = difflib.get_close_matches(key, strangers, n=1)
                if close:
                    raise InputError(
                        self.name(close[0]), "an unknown field", f"a known field: {key!r}?"
                    )
                raise InputError(self.name(key), "missing", "a value (see docs/grasp-files.md)")
            return default
        return self.raw[key]

    def done(self) -> None:
        for key in sorted(set(self.raw) - self.used):
            if key not in self.fields:
                close = difflib.get_close_matches(key, self.fields, n=1)
                hint = (
                    f"a known field: {close[0]!r}?" if close else "one of " + ", ".join(self.fields)
                )
                raise InputError(self.name(key), "an unknown field", hint)
            raise InputError(self.name(key), "a field this table does not use here", self._used())

    def _used(self) -> str:
        return "only " + ", ".join(sorted(self.used)) + " (see docs/grasp-files.md)"


def shape_from_dict(doc: dict[str, Any]) -> PlanarShape:
    """A shape from :meth:`~planner.shapes.PlanarShape.to_dict`'s form (``kind`` and SI sizes)."""
    fields = dict(doc)
    fields["shape"] = fields.pop("kind", None)
    table = _Table(fields, "object")
    out = _shape(table)
    table.done()
    return out


def _shape(obj: _Table) -> PlanarShape:
    kind = obj.take("shape")
    if kind not in SHAPES:
        raise InputError("object.shape", kind, "one of " + ", ".join(repr(k) for k in SHAPES))
    length = lambda key: quantity(obj.name(key), obj.take(key), "length")  # noqa: E731
    try:
        if kind == "rectangle":
            return Rectangle(length("width"), length("height"))
        if kind == "disc":
            return Disc(length("radius"))
        if kind == "ellipse":
            return Ellipse(length("a"), length("b"))
        raw = obj.take("vertices")
        if not isinstance(raw, list) or not all(isinstance(v, list) and len(v) == 2 for v in raw):
            raise InputError("object.vertices", raw, "a list of [x, y] vertices")
        vertices = [
            [quantity(f"object.vertices[{i}]", c, "length") for c in v] for i, v in enumerate(raw)
        ]
        return ConvexPolygon(np.array(vertices))
    except InputError as exc:
        if exc.argument.startswith("object."):
            raise
        raise InputError(f"object.{exc.argument}", exc.value, exc.allowed) from None


def _pair(table: _Table, key: str, kind: str, default: Any = ...) -> list[float]:
    raw = table.take(key, default)
    if not isinstance(raw, list) or len(raw) != 2:
        raise InputError(table.name(key), raw, "[x, y]")
    return [quantity(f"{table.name(key)}[{i}]", v, kind) for i, v in enumerate(raw)]


def _finger(f: _Table) -> Finger:
    contact = _pair(f, "contact", "length")
    mu, fn, lam, pressure, motion = finger_fields(f)
    f.done()
    return _named(f.where, Finger, np.array(contact), mu, fn, motion, lam, pressure)


def finger_fields(f: _Table) -> tuple[float, float, float | None, Any, FingertipMotion]:
    """A finger table's μ, f_n [N], λ [m] or pressure model, and fingertip motion."""
    mu = quantity(f.name("mu"), f.take("mu"), "dimensionless")
    fn = quantity(f.name("fn"), f.take("fn"), "force")
    lam, pressure = None, None
    if "pressure" in f.raw and "lam" in f.raw:
        raise InputError(f.name("lam"), f.raw["lam"], "lam or pressure, not both")
    if "pressure" in f.raw:
        p = _Table(f.take("pressure"), f.name("pressure"))
        try:
            pressure = PowerLawPressure(
                mu,
                quantity(p.name("delta"), p.take("delta"), "dimensionless"),
                quantity(p.name("gamma"), p.take("gamma"), "dimensionless"),
                _exponent(p.name("k"), p.take("k", 2.0)),
            )
        except InputError as exc:
            raise InputError(p.name(exc.argument), exc.value, exc.allowed) from None
        p.done()
    else:
        lam = quantity(f.name("lam"), f.take("lam"), "length")
    if "motion" in f.raw:
        pieces = f.take("motion")
        if not isinstance(pieces, list) or not pieces:
            raise InputError(f.name("motion"), pieces, "a list of {start, velocity, spin} tables")
        starts, twists = [], []
        for i, raw in enumerate(pieces):
            piece = _Table(raw, f"{f.name('motion')}[{i}]")
            starts.append(quantity(piece.name("start"), piece.take("start"), "time"))
            v = _pair(piece, "velocity", "speed")
            w = quantity(piece.name("spin"), piece.take("spin", "0 rad/s"), "angular speed")
            twists.append([*v, w])
            piece.done()
        motion = _named(f.name("motion"), FingertipMotion.piecewise, starts, twists)
    else:
        v = _pair(f, "velocity", "speed")
        w = quantity(f.name("spin"), f.take("spin", "0 rad/s"), "angular speed")
        motion = FingertipMotion.constant(v, w)
    return mu, fn, lam, pressure, motion


def _support(s: _Table) -> Support:
    mu = quantity(s.name("mu"), s.take("mu"), "dimensionless")
    radius = quantity(s.name("radius"), s.take("radius"), "length")
    center = _pair(s, "center", "length", [0.0, 0.0])
    k = _exponent(s.name("k"), s.take("k", math.inf))
    s.done()
    return Support(mu, radius, np.array(center), k)


def _simulation(raw: Any) -> dict[str, Any]:
    sim = _Table(raw, "simulation")
    out: dict[str, Any] = {}
    if "duration" in raw:
        out["duration"] = quantity("simulation.duration", sim.take("duration"), "time")
        if not out["duration"] > 0:
            raise InputError("simulation.duration", raw["duration"], "a duration > 0")
    if "stop_height" in raw:
        out["stop_height"] = quantity("simulation.stop_height", sim.take("stop_height"), "length")
    sim.done()
    return out


def _exponent(name: str, value: Any) -> float:
    if value in ("inf", "uniform") or (isinstance(value, float) and value == math.inf):
        return math.inf
    return quantity(name, value, "dimensionless")


def _named(where: str, make: Any, *args: Any) -> Any:
    """``make(*args)`` with an error's argument placed under ``where``."""
    try:
        return make(*args)
    except InputError as exc:
        raise InputError(f"{where}.{exc.argument}", exc.value, exc.allowed) from None


def _field(argument: str) -> str:
    """A grasp error's argument as the file's field (``support.mu`` stays, ``pose`` moves)."""
    renamed = {
        "pose": "object.pose",
        "mass": "object.mass",
        "shape": "object.shape",
        "solid": "object.shape",
        "position": "object.position",
        "quaternion": "object.quaternion",
        "center_of_mass": "object.center_of_mass",
    }
    return renamed.get(argument, argument)


def _number(value: float) -> float | str:
    return "inf" if math.isinf(value) else value


def _to_toml(doc: dict[str, Any]) -> str:
    """TOML for a grasp document (its tables, arrays of tables and inline values only)."""
    lines = [f"format = {_toml(doc['format'])}", f"name = {_toml(doc['name'])}"]
    for key in ("object", "support", "load", "simulation"):
        if key in doc:
            lines += ["", f"[{key}]", *(f"{k} = {_toml(v)}" for k, v in doc[key].items())]
        if key == "object":
            for finger in doc["fingers"]:
                lines += ["", "[[fingers]]", *(f"{k} = {_toml(v)}" for k, v in finger.items())]
    return "\n".join(lines) + "\n"


def _toml(value: Any) -> str:
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, bool):
        raise PlannerError("a grasp document holds no booleans")
    if isinstance(value, (int, float)):
        return repr(float(value))
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + " }"
    raise PlannerError(f"no TOML form for {type(value).__name__}")
