"""Test sets of the per-step RB/NRB QP benchmark (seeded, SI units) and their references.

The thesis' card over ``q`` from 0 to 90°, random planar grasps with 2 to 6 fingers, random
spatial grasps with 3 to 5 fingers; each also with a box ``|V_j| <= b_j`` on the object twist
(``b`` drawn so that some bounds are active). References: the closed form
(:func:`~planner.decomposition.project`) without bounds; with bounds, a tight solve on which
two independent backends agree to 1e-10 and whose projected-gradient KKT residual vanishes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import qpsolvers
from numpy.typing import NDArray

from ..decomposition import build_decomposition_qp, card_decomposition, project
from ..exceptions import PlannerError
from ..kinematics import (
    contact_frame,
    contact_weights,
    planar_grasp_jacobian,
    spatial_grasp_jacobian,
)
from ..qp import available_qp_solvers, solve_qp_problem

if TYPE_CHECKING:
    from .qp import QPBenchSettings

__all__ = [
    "BOUNDED_REFERENCE_BACKENDS",
    "QPInstance",
    "QPSet",
    "bounded_sets_left_out",
    "error",
    "make_sets",
]

_CARD_R, _CARD_SPEED = 0.015, 3e-3  # the thesis' card: contacts 15 mm from the centre, 3 mm/s
_AGREE = 1e-10  # two reference backends must agree this closely on a bounded instance
#: The backends tried, in this order, for a bounded instance's reference (two must agree).
BOUNDED_REFERENCE_BACKENDS = ("daqp", "quadprog", "clarabel", "osqp")


@dataclass(frozen=True)
class QPInstance:
    """One RB/NRB QP (SI units).

    Attributes:
        jacobian: ``(3n, k)`` grasp Jacobian.
        twists: ``(3n,)`` fingertip twists [m/s, m/s, rad/s per contact].
        weights: ``(3n,)`` diagonal of ``W`` (eq. A.3).
        lb, ub: ``(k,)`` bounds on the object twist, or ``None``.
        problem: The QP of :func:`~planner.decomposition.build_decomposition_qp`.
        reference: ``(k,)`` the trusted object twist.
    """

    jacobian: NDArray[np.float64]
    twists: NDArray[np.float64]
    weights: NDArray[np.float64]
    lb: NDArray[np.float64] | None
    ub: NDArray[np.float64] | None
    problem: qpsolvers.Problem
    reference: NDArray[np.float64]

    @property
    def n_fingers(self) -> int:
        """Number of contacts."""
        return int(self.twists.size // 3)


@dataclass(frozen=True)
class QPSet:
    """Instances of one kind, all with the same number of unknowns ``k``.

    Attributes:
        name: Set name, e.g. ``"planar-bounded"``.
        bounded: Whether its instances carry bounds on the object twist.
        instances: The instances.
        reference: How the references were obtained (one line, for the report).
    """

    name: str
    bounded: bool
    instances: tuple[QPInstance, ...]
    reference: str

    @property
    def k(self) -> int:
        """Number of unknowns (3 planar, 6 spatial)."""
        return int(self.instances[0].reference.size)


def make_sets(settings: QPBenchSettings) -> list[QPSet]:
    """The six test sets of a preset (card, planar, spatial; unbounded and bounded).

    Raises:
        PlannerError: If the card's closed form disagrees with eq. A.4–A.5 (a self-check).
    """
    rng = np.random.default_rng(settings.seed)
    raw: dict[str, list[tuple[NDArray[np.float64], ...]]] = {
        "card": [_card(q) for q in np.linspace(0.0, np.pi / 2, settings.card_instances)],
        "planar": [_planar(rng, n) for n in range(2, 7) for _ in range(settings.planar_per_size)],
        "spatial": [
            _spatial(rng, n) for n in range(3, 6) for _ in range(settings.spatial_per_size)
        ],
    }
    sets: list[QPSet] = []
    # With fewer than two reference backends no bounded instance can have a reference.
    with_bounds = bounded_sets_left_out() is None
    for name, items in raw.items():
        free = tuple(_unbounded(J, v, W) for J, v, W in items)
        if name == "card":
            _check_card(free, settings.card_instances)
        sets.append(QPSet(name, False, free, "closed form (planner.decomposition.project)"))
        if not with_bounds:
            continue
        boxed = [_bounded(rng, inst) for inst in free]
        kept = tuple(b for b in boxed if b is not None)
        note = (
            "tight daqp/quadprog/clarabel/osqp solves, two agreeing to 1e-10, "
            "projected-gradient KKT residual checked"
        )
        if len(kept) < len(boxed):
            note += f"; {len(boxed) - len(kept)} instance(s) without agreement dropped"
        if kept:
            sets.append(QPSet(f"{name}-bounded", True, kept, note))
    return sets


def bounded_sets_left_out() -> str | None:
    """Why the bounded sets cannot be made on this machine, or ``None`` if they can.

    Their references need two of :data:`BOUNDED_REFERENCE_BACKENDS` installed.
    """
    installed = [s for s in BOUNDED_REFERENCE_BACKENDS if s in available_qp_solvers()]
    if len(installed) >= 2:
        return None
    return (
        f"their references need two of {', '.join(BOUNDED_REFERENCE_BACKENDS)} and this "
        f'machine has {", ".join(installed) or "none"} (pip install "planner[solvers]")'
    )


def _card(q: float) -> tuple[NDArray[np.float64], ...]:
    """The card turned clockwise by ``q``, both fingertips pushing along world ±x."""
    r = _CARD_R
    points = np.array([[r * np.sin(q), r * np.cos(q)], [-r * np.sin(q), -r * np.cos(q)]])
    J = planar_grasp_jacobian(points, [-q, -q])
    # World ±x in a contact frame turned by −q is the direction β = q from its l axis.
    a, b = _CARD_SPEED * np.cos(q), _CARD_SPEED * np.sin(q)
    return J, np.array([a, b, 0.0, -a, -b, 0.0]), contact_weights(r, 2)


def _check_card(instances: Sequence[QPInstance], count: int) -> None:
    for inst, q in zip(instances, np.linspace(0.0, np.pi / 2, count), strict=True):
        v_rb, _ = card_decomposition(_CARD_SPEED, q, _CARD_R)
        rigid = inst.jacobian @ inst.reference
        if np.max(np.abs(rigid[:3] - v_rb)) > 1e-12 * _CARD_SPEED / _CARD_R:
            raise PlannerError(f"card reference disagrees with eq. A.4-A.5 at q = {q:.6g} rad")


def _random_twists(rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    """Fingertip twists: tangential ~ 3 mm/s, spin ~ 0.1 rad/s."""
    return np.concatenate([np.r_[rng.normal(0, 3e-3, 2), rng.normal(0, 0.1)] for _ in range(n)])


def _planar(rng: np.random.Generator, n: int) -> tuple[NDArray[np.float64], ...]:
    """``n`` face contacts within ±30 mm, random frame angles and reference point."""
    points = rng.uniform(-0.03, 0.03, (n, 2))
    J = planar_grasp_jacobian(points, rng.uniform(-np.pi, np.pi, n), rng.uniform(-0.01, 0.01, 2))
    return J, _random_twists(rng, n), contact_weights(rng.uniform(0.005, 0.03, n))


def _spatial(rng: np.random.Generator, n: int) -> tuple[NDArray[np.float64], ...]:
    """``n`` soft contacts at random unit normals on a body 20–50 mm across."""
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    points = normals * rng.uniform(0.02, 0.05, (n, 1))
    J = spatial_grasp_jacobian(points, contact_frame(normals), rng.uniform(-0.01, 0.01, 3))
    return J, _random_twists(rng, n), contact_weights(rng.uniform(0.005, 0.03, n))


def _unbounded(
    J: NDArray[np.float64], v: NDArray[np.float64], W: NDArray[np.float64]
) -> QPInstance:
    problem = build_decomposition_qp(J, v, W)
    return QPInstance(J, v, W, None, None, problem, project(J, v, W).object_twist)


def _bounded(rng: np.random.Generator, free: QPInstance) -> QPInstance | None:
    """A box ``|V_j| <= b_j`` with ``b_j`` between 0.3 and 1.5 times the free ``|V_j|``.

    Returns ``None`` if no two reference backends agree on the bounded solution.
    """
    x = free.reference
    b = np.abs(x) * rng.uniform(0.3, 1.5, x.size) + 1e-6 * np.max(np.abs(x))
    J, v, W = free.jacobian, free.twists, free.weights
    problem = build_decomposition_qp(J, v, W, lb=-b, ub=b)
    ref = _bounded_reference(problem)
    return None if ref is None else QPInstance(J, v, W, -b, b, problem, ref)


def _bounded_reference(problem: qpsolvers.Problem) -> NDArray[np.float64] | None:
    """A tight solve on which two backends agree to 1e-10, with a vanishing KKT residual."""
    installed = available_qp_solvers()
    candidates = [s for s in BOUNDED_REFERENCE_BACKENDS if s in installed]
    found: list[NDArray[np.float64]] = []
    for solver in candidates:
        try:
            found.append(solve_qp_problem(problem, solver=solver))
        except PlannerError:
            continue
        for other in found[:-1]:
            if error(found[-1], other) <= _AGREE and _box_kkt(problem, other) <= _AGREE:
                return other
    return None


def _box_kkt(problem: qpsolvers.Problem, x: NDArray[np.float64]) -> float:
    """``|x − Π(x − ∇f/‖P‖)|∞`` in units of ``x``: zero exactly at the box QP's optimum."""
    P = np.asarray(problem.P)
    grad = P @ x + problem.q
    step = x - grad / max(float(np.linalg.norm(P, 2)), 1e-300)
    return float(np.max(np.abs(x - np.clip(step, problem.lb, problem.ub))))


def error(x: NDArray[np.float64], reference: NDArray[np.float64]) -> float:
    """``|x − x_ref| / max(1, |x_ref|)`` (2-norms)."""
    return float(np.linalg.norm(x - reference) / max(1.0, float(np.linalg.norm(reference))))
