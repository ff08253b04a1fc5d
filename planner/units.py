"""Quantities with units, as users write them in grasp files and on the command line.

One rule everywhere: a number alone is SI (m, N, s, kg, m/s), except an angle or an angular
speed, which must carry its unit (``"30deg"``, ``"0.52rad"``, ``"5deg/s"``) so that degrees
are never read as radians. A
string is a number followed by one of the units of its kind, with or without a space
(``"60mm"``, ``"60 mm"``, ``"3 mm/s"``).
"""

from __future__ import annotations

import math
import re
from typing import Any

from .exceptions import InputError

__all__ = ["KINDS", "quantity"]

#: Units accepted per kind of quantity, with their value in SI.
KINDS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "µm": 1e-6},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0, "°": math.pi / 180.0},
    "force": {"N": 1.0, "mN": 1e-3},
    "moment": {"N*m": 1.0, "N·m": 1.0, "Nm": 1.0, "N*mm": 1e-3, "N·mm": 1e-3, "mN*m": 1e-3},
    "speed": {"m/s": 1.0, "cm/s": 1e-2, "mm/s": 1e-3},
    "angular speed": {"rad/s": 1.0, "deg/s": math.pi / 180.0},
    "time": {"s": 1.0, "ms": 1e-3},
    "mass": {"kg": 1.0, "g": 1e-3},
    "dimensionless": {"": 1.0},
}

_SI = {
    "length": "m",
    "angle": "rad",
    "force": "N",
    "moment": "N·m",
    "speed": "m/s",
    "angular speed": "rad/s",
    "time": "s",
    "mass": "kg",
    "dimensionless": "",
}

_NEEDS_UNIT = ("angle", "angular speed")

_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(\S*)\s*$")


def quantity(name: str, value: Any, kind: str) -> float:
    """``value`` in SI units, read as a quantity of ``kind`` (a key of :data:`KINDS`).

    Args:
        name: What the value is (named in the error, e.g. ``"fingers[1].contact[0]"``).
        value: A number (SI; refused for angles and angular speeds) or a string
            ``"NUMBER UNIT"``.
        kind: ``"length"``, ``"angle"``, ``"force"``, ``"moment"``, ``"speed"``,
            ``"angular speed"``, ``"time"``, ``"mass"`` or ``"dimensionless"``.

    Returns:
        The finite value in SI units ([m], [rad], [N], [N·m], [m/s], [rad/s], [s], [kg]).

    Raises:
        InputError: A value that is not a finite number with one of the kind's units, or a
            bare number for an angle.
    """
    units = KINDS[kind]
    forms = ", ".join(f"'1.5{u}'" for u in units if u) or "a number"
    if kind == "dimensionless":
        allowed = "a number"
    else:
        allowed = f"a {kind} in {_SI[kind]} or with a unit ({forms})"
    if isinstance(value, bool):
        raise InputError(name, value, allowed)
    if isinstance(value, (int, float)):
        if kind in _NEEDS_UNIT:
            raise InputError(name, value, f"an {kind} with its unit ({forms})")
        out = float(value)
    elif isinstance(value, str):
        match = _NUMBER.match(value)
        unit = "" if match is None else match.group(2)
        if kind in _NEEDS_UNIT and match is not None and not unit:
            raise InputError(name, value, f"an {kind} with its unit ({forms})")
        if match is None or (unit and unit not in units):
            raise InputError(name, value, allowed)
        out = float(match.group(1)) * units.get(unit, 1.0)
    else:
        raise InputError(name, value, allowed)
    if not math.isfinite(out):
        raise InputError(name, value, allowed)
    return out
