"""A motion to the goal by shooting: piecewise-constant controls whose rollout ends at it.

The plan NLP minimises its objective over every motion to the goal; from a start far from
the goal its solver can wander for hundreds of iterations, and contact goals are the hard
case (a contact moves only by sliding, and each fingertip's slip is tied to the others' by
the equilibrium). Shooting asks less: a few constant fingertip motions (one piece of the
motion, then 2, then 4) whose rollout (:func:`planner.plan_rollout.rollout`, the NLP's own
physics) ends at the goal, found by bounded nonlinear least squares on the goal error. Its
result satisfies the NLP's dynamics and equilibrium exactly and its goal to the tolerance:
a feasible start next to which the NLP only optimises.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .exceptions import SolverError
from .plan_rollout import rollout

__all__ = ["PIECES", "Shot", "shoot"]

#: The piece counts tried, fewest first: each a family of motions the last one is part of.
PIECES = (1, 2, 4)
#: Goal error accepted [mm; a rotation as its arc at the grasp's size]: 1/20 of the
#: verification's contact tolerance (:meth:`planner.plan.Plan.verify`).
GOAL_TOL = 1e-2


@dataclass(frozen=True)
class Shot:
    """A shooting result: the NLP's variables (scaled) of the motion, its largest goal error
    (scaled: mm, rotation as the arc at the grasp's size), the pieces, the rollouts made."""

    arrays: dict[str, NDArray[np.float64]]
    error: float
    pieces: int
    rollouts: int


#: The status of the :class:`~planner.exceptions.SolverError` a rollout past the deadline
#: raises (any other is the grasp letting go on the way: a large residual).
OUT_OF_TIME = "time budget spent"


def shoot(
    nlp: Any,
    goal: Any,
    duration: float,
    controls: NDArray[np.float64],
    *,
    smoothing: float,
    deadline: float,
    pieces: tuple[int, ...] = PIECES,
) -> Shot | None:
    """Piecewise-constant controls whose rollout reaches ``goal`` (``rotation`` [rad],
    ``position`` [m], ``contacts`` ``{i: (x, y)}`` [m], each or ``None``), starting from the
    pieces' means of ``controls`` ``(nu, N)`` (scaled); ``None`` if no piece count reaches it
    before ``deadline`` (a :func:`time.perf_counter` value).
    """
    from .nlp import MM

    p, N = nlp.problem, nlp.knots
    n = p.n_contacts
    start, (nu, _) = nlp.variables.layout["U"]
    low = nlp.variables.lower[start : start + nu * N].reshape(N, nu).T[:, 0].copy()
    high = nlp.variables.upper[start : start + nu * N].reshape(N, nu).T[:, 0].copy()
    # Each fingertip's speed bound as a box inside its disc.
    box = 0.99 * p.max_speed * MM / np.sqrt(2.0)
    low[: 2 * n] = np.maximum(low[: 2 * n], -box)
    high[: 2 * n] = np.minimum(high[: 2 * n], box)
    target, rows = _targets(goal, nlp.initial_state(), n)
    best: Shot | None = None
    count = 0
    last: dict[str, Any] = {}

    def motion(z: NDArray[np.float64], m: int) -> dict[str, NDArray[np.float64]]:
        """The rollout (with its final state's derivative) of parameters ``z``, kept for the
        Jacobian of the same point."""
        nonlocal count
        key = (m, z.tobytes())
        if last.get("key") == key:
            return last["arrays"]
        if time.perf_counter() > deadline:
            raise SolverError("shooting", OUT_OF_TIME, "no time left for another rollout")
        piece = np.repeat(np.arange(m), _lengths(N, m))
        dU = np.zeros((N, nu, nu * m))
        for k in range(N):
            dU[k, np.arange(nu), np.arange(nu) * m + piece[k]] = 1.0
        count += 1
        arrays = rollout(nlp, z.reshape(nu, m)[:, piece], duration, smoothing, last.get("V"), dU)
        last.update(key=key, arrays=arrays, V=arrays["V"])
        return arrays

    def residual(z: NDArray[np.float64], m: int) -> NDArray[np.float64]:
        try:
            arrays = motion(z, m)
        except SolverError as exc:  # the grasp lets go of the object on the way
            if exc.status == OUT_OF_TIME:
                raise
            return np.full(target.size, 1e3)
        return _end(arrays["X"][:, -1], rows) - target

    def jacobian(z: NDArray[np.float64], m: int) -> NDArray[np.float64]:
        try:
            dX = motion(z, m)["dX"]
        except SolverError as exc:
            if exc.status == OUT_OF_TIME:
                raise
            return np.zeros((target.size, z.size))
        return np.array([dX[r] * s for r, s in rows])

    from scipy.optimize import least_squares

    for m in pieces:
        if m > N:
            break
        groups = np.split(np.arange(N), np.cumsum(_lengths(N, m))[:-1])
        base = controls if best is None else best.arrays["U"]
        z0 = np.column_stack([base[:, g].mean(axis=1) for g in groups]).reshape(-1)
        lo, hi = np.repeat(low, m), np.repeat(high, m)
        z0 = np.clip(z0, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))
        try:
            fit = least_squares(
                residual,
                z0,
                jac=jacobian,
                bounds=(lo, hi),
                args=(m,),
                method="trf",
                xtol=1e-12,
                max_nfev=60,
            )
            arrays = motion(fit.x, m)
        except SolverError:
            break
        error = float(np.max(np.abs(_end(arrays["X"][:, -1], rows) - target)))
        if best is None or error < best.error:
            best = Shot(arrays, error, m, count)
        if error <= GOAL_TOL:
            break
    return best if best is not None and best.error <= GOAL_TOL else None


def _lengths(N: int, m: int) -> list[int]:
    """The intervals of each of ``m`` pieces of ``N`` (as equal as they come)."""
    return [len(g) for g in np.array_split(np.arange(N), m)]


def _targets(
    goal: Any, start: NDArray[np.float64], n: int
) -> tuple[NDArray[np.float64], list[tuple[int, float]]]:
    """The goal as scaled final-state entries: the values and ``(state row, scale)`` of
    each. A plan NLP's state (scaled, from its ``initial_state()``) is ``(x, y, θ)`` [mm,
    rad] and the ``n`` contact points, 2 or 3 coordinates each [mm]; a rotation counts as
    its arc at the grasp's size [mm]."""
    from .nlp import MM

    dim = (start.size - 3) // n
    contacts = start[3:].reshape(n, dim)
    size = max(1.0, float(np.max(np.linalg.norm(contacts, axis=1))))
    rows: list[tuple[int, float]] = []
    values: list[float] = []
    if goal.rotation is not None:
        rows.append((2, size))
        values.append(float(goal.rotation) * size)
    if goal.position is not None:
        rows += [(0, 1.0), (1, 1.0)]
        values += [float(v) * MM for v in goal.position]
    for i, z in sorted((getattr(goal, "heights", None) or {}).items()):
        rows.append((3 + dim * i + 2, 1.0))
        values.append(float(z) * MM)
    for i, point in sorted((goal.contacts or {}).items()):
        rows += [(3 + dim * i + j, 1.0) for j in range(dim)]
        values += [float(v) * MM for v in point]
    return np.array(values), rows


def _end(x: NDArray[np.float64], rows: list[tuple[int, float]]) -> NDArray[np.float64]:
    """The final state's goal entries, scaled as :func:`_targets`'."""
    return np.array([x[r] * s for r, s in rows])
