"""The planar simulators' inputs checked, and the outline's edge as an integrator event.

Shared by :func:`planner.simulate.simulate_planar_motion` and
:func:`planner.simulate.simulate_force_direction`: each check names the argument, its value
and what is allowed (:class:`~planner.exceptions.InputError`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validation import finite_array, positive_scalar
from .exceptions import InputError
from .shapes import PlanarShape

__all__ = [
    "contacts",
    "edge_event",
    "half_extent",
    "per_contact",
    "pose",
    "spin_schedule",
    "tolerance",
]


def contacts(value: Any) -> NDArray[np.float64]:
    c = finite_array("contacts_body", value, ndim=2, last_dim=2)
    if c.shape[0] == 0:
        raise InputError("contacts_body", "no contacts", "shape (n, 2) with n >= 1")
    return c


def per_contact(name: str, value: Any, n: int, *, allow_zero: bool = False) -> NDArray[np.float64]:
    arr = finite_array(name, value)
    if arr.shape != (n,):
        raise InputError(name, f"array of shape {arr.shape}", f"shape ({n},): one per contact")
    if np.any(arr < 0) or (not allow_zero and np.any(arr == 0)):
        raise InputError(name, arr.tolist(), "entries >= 0" if allow_zero else "entries > 0")
    return arr


def pose(value: Any) -> NDArray[np.float64]:
    p = finite_array("pose", value)
    if p.shape != (3,):
        raise InputError("pose", f"array of shape {p.shape}", "shape (3,): (x [m], y [m], θ [rad])")
    return p


def tolerance(rtol: Any) -> float:
    out = positive_scalar("rtol", rtol)
    if out >= 1.0:
        raise InputError("rtol", rtol, "a relative tolerance in (0, 1)")
    return out


def half_extent(value: Any) -> NDArray[np.float64]:
    h = finite_array("half_extent", value)
    if h.shape != (2,) or np.any(h <= 0):
        raise InputError("half_extent", value, "two numbers > 0 (half the size along x, y)")
    return h


def edge_event(
    c0: NDArray[np.float64], shape: PlanarShape
) -> Callable[[float, NDArray[np.float64]], float]:
    """The terminal event "a contact reaches the edge" of ``shape`` (its smallest margin
    over the contacts, :meth:`~planner.shapes.PlanarShape.margin`), shared by both control
    schemes.

    Raises:
        InputError: A contact starts outside the shape (``contacts_body``).
    """
    outside = np.flatnonzero(shape.margin(c0) < 0.0)
    if outside.size:
        raise InputError(
            "contacts_body",
            f"contact(s) {outside.tolist()} outside the object",
            f"contacts inside the {shape.kind} {shape.to_dict()} at the start",
        )
    n = c0.shape[0]
    margin = shape.margin_map(n)

    def edge(_t: float, y: NDArray[np.float64]) -> float:
        return float(margin(y[3:].reshape(n, 2).T).full().min())

    edge.terminal = True  # type: ignore[attr-defined]
    edge.direction = -1  # type: ignore[attr-defined]
    return edge


def spin_schedule(value: Any, n: int) -> Callable[[float], NDArray[np.float64]]:
    """The fingertip spins ``(n,)`` [rad/s] as a checked function of time."""
    if value is None:
        zero = np.zeros(n)
        return lambda _t: zero
    if not callable(value):
        spin = finite_array("fingertip_spin", value)
        if spin.shape != (n,):
            raise InputError("fingertip_spin", f"array of shape {spin.shape}", f"shape ({n},)")
        return lambda _t: spin

    def checked(t: float) -> NDArray[np.float64]:
        try:
            w = np.asarray(value(t), dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError("fingertip_spin", f"non-numeric at t = {t:.6g} s", "reals") from exc
        if w.shape != (n,) or not np.all(np.isfinite(w)):
            raise InputError(
                "fingertip_spin", f"shape {w.shape} or NaN at t = {t:.6g} s", f"({n},) finite"
            )
        return w

    checked(0.0)
    return checked
