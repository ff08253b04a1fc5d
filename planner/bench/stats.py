"""qpbenchmark's summary statistics: shifted geometric means with a failure penalty."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from .._validation import finite_array, positive_scalar
from ..exceptions import InputError

__all__ = ["penalised_times", "shifted_geometric_mean"]


def shifted_geometric_mean(values: ArrayLike, shift: float) -> float:
    r"""``(∏ (t_i + s))^{1/N} − s``: a mean of times that small times do not dominate.

    Args:
        values: ``(N,)`` non-negative times [s], ``N >= 1``.
        shift: ``s`` [s] > 0 (qpbenchmark uses 10 µs for runtimes).

    Raises:
        InputError: On an empty, negative or non-finite ``values``, or ``shift <= 0``.
    """
    t = finite_array("values", values, ndim=1)
    s = positive_scalar("shift", shift)
    if t.size == 0 or np.any(t < 0.0):
        raise InputError("values", f"array of shape {t.shape}", "one or more times >= 0")
    return float(np.exp(np.mean(np.log(t + s))) - s)


def penalised_times(
    times: ArrayLike, ok: Sequence[bool] | ArrayLike, time_limit: float
) -> np.ndarray:
    """Times with every failed entry (``ok`` false, or a non-finite time) set to the limit.

    Args:
        times: ``(N,)`` measured times [s] (NaN where none was measured).
        ok: ``(N,)`` whether each entry counts as solved.
        time_limit: The penalty [s] > 0 given to a failure (qpbenchmark's rule).
    """
    t = np.asarray(times, dtype=float)
    good = np.asarray(ok, dtype=bool)
    limit = positive_scalar("time_limit", time_limit)
    if t.ndim != 1 or good.shape != t.shape:
        raise InputError("ok", f"array of shape {good.shape}", f"shape {t.shape} like times")
    return np.where(good & np.isfinite(t), np.minimum(t, limit), limit)
