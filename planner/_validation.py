"""Boundary checks shared by the public functions (raise, never assert)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .exceptions import InputError


def finite_scalar(name: str, value: Any) -> float:
    """Return ``value`` as a finite float, or raise :class:`InputError`."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(name, value, "a real number")
    out = float(value)
    if not math.isfinite(out):
        raise InputError(name, value, "a finite real number")
    return out


def positive_scalar(name: str, value: Any) -> float:
    """Return ``value`` as a finite float > 0."""
    out = finite_scalar(name, value)
    if out <= 0.0:
        raise InputError(name, value, "a finite number > 0")
    return out


def nonnegative_scalar(name: str, value: Any) -> float:
    """Return ``value`` as a finite float >= 0."""
    out = finite_scalar(name, value)
    if out < 0.0:
        raise InputError(name, value, "a finite number >= 0")
    return out


def finite_array(
    name: str, value: ArrayLike, *, last_dim: int | None = None, ndim: int | None = None
) -> NDArray[np.float64]:
    """Return ``value`` as a float array with only finite entries.

    Args:
        name: Argument name for the error message.
        value: Array-like input.
        last_dim: Required size of the last axis, if any.
        ndim: Required number of dimensions, if any.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(name, value, "an array of real numbers") from exc
    if ndim is not None and arr.ndim != ndim:
        raise InputError(name, f"array of shape {arr.shape}", f"an array with {ndim} dimension(s)")
    if last_dim is not None and (arr.ndim == 0 or arr.shape[-1] != last_dim):
        raise InputError(name, f"array of shape {arr.shape}", f"shape (..., {last_dim})")
    if not np.isfinite(arr).all():
        raise InputError(name, "array with NaN or inf entries", "finite entries only")
    return arr


def nonnegative_array(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """Return a finite float array whose entries are all >= 0."""
    arr = finite_array(name, value)
    if np.any(arr < 0.0):
        raise InputError(name, f"array with minimum {arr.min():g}", "entries >= 0")
    return arr


def positive_array(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """Return a finite float array whose entries are all > 0."""
    arr = finite_array(name, value)
    if np.any(arr <= 0.0):
        raise InputError(name, f"array with minimum {arr.min():g}", "entries > 0")
    return arr
