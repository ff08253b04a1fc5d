"""Necessary conditions a planar goal must meet, checked before any solve.

Each is a property of the grasp that no fingertip motion changes; a goal that breaks one is
refused with :class:`~planner.exceptions.UnreachableGoalError`, the number that breaks it,
and what would make the goal reachable:

- every contact goal lies ``margin`` inside the outline;
- one finger alone, with nothing else touching the object and no load, carries it: the
  contact cannot slide (any slip would leave its wrench unbalanced), so the contact point
  stays where it is and the object turns only with the fingertip's spin;
- two fingers of equal ``μ f_n`` and λ that do not spin, with nothing else touching the
  object and no load, slide by equal and opposite amounts on it (their forces are equal and
  opposite, the same limit surface makes their slips' linear parts equal and opposite, in
  the smoothed model of the planner as in the exact one): the contacts' midpoint on the
  object stays where it starts.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .exceptions import UnreachableGoalError

if TYPE_CHECKING:
    from .grasp import PlanarGrasp
    from .grasp_planner import Goal
    from .plan_problem import PlanarPlanProblem

__all__ = ["check_reachable"]

#: Goals closer than this to what the grasp keeps fixed count as reached [m] / [rad].
TOLERANCE = 1e-6


def _mm(point: Any) -> str:
    x, y = (float(v) * 1e3 for v in point)
    return f"({x:.3f}, {y:.3f}) mm"


def _finger(i: int) -> str:
    """``finger1 (index 0)``: the plan file's and the command line's name, and Python's
    index."""
    return f"finger{i + 1} (index {i})"


def _from_edge(shape: Any, point: Any) -> str:
    """``"5 mm outside"`` / ``"0.2 mm inside"``: the point's true distance from the outline
    (the closest of its segments; smooth outlines finely sampled)."""
    edges = shape.outline(4096)
    a, d = edges[:-1], np.diff(edges, axis=0)
    p = np.asarray(point, dtype=float)
    t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    distance = float(np.min(np.linalg.norm(a + t[:, None] * d - p, axis=1)))
    where = "outside" if float(shape.margin(p)) < 0 else "inside"
    return f"{distance * 1e3:.3g} mm {where}"


def check_reachable(grasp: PlanarGrasp, problem: PlanarPlanProblem, goal: Goal) -> None:
    """Refuse a goal that breaks a necessary condition (see the module docstring).

    Raises:
        UnreachableGoalError: With the reason and the remedy.
    """
    shape, margin = grasp.shape, problem.margin
    for i, point in (goal.contacts or {}).items():
        if float(shape.margin(point)) < margin:
            raise UnreachableGoalError(
                f"{_finger(i)}'s contact goal {_mm(point)} is {_from_edge(shape, point)} the "
                f"{shape.kind}'s edge, where the contacts stay {margin * 1e3:g} mm inside",
                "move the goal inside the outline or make the margin smaller "
                "(Planner(margin=...), planner plan --margin)",
            )
    alone = problem.support is None and not np.any(problem.external_wrench)
    if not alone:
        return
    n = problem.n_contacts
    c0 = np.asarray(problem.contacts_body, dtype=float)
    if n == 1:
        moved = {i: float(np.linalg.norm(p - c0[i])) for i, p in (goal.contacts or {}).items()}
        if moved and max(moved.values()) > TOLERANCE:
            raise UnreachableGoalError(
                f"one finger alone carries the object without sliding, so its contact stays at "
                f"{_mm(c0[0])} on it; the goal moves it by {max(moved.values()) * 1e3:.3g} mm",
                "add a finger or a support",
            )
        turn = 0.0 if goal.rotation is None else abs(goal.rotation - problem.pose[2])
        if not problem.allow_spin and turn > TOLERANCE:
            raise UnreachableGoalError(
                f"one finger alone carries the object without sliding and does not spin, so "
                f"the object cannot turn; the goal turns it by {np.degrees(turn):.3g}°",
                "let the fingertip spin (allow_spin=True) or add a finger",
            )
        return
    equal = np.allclose(problem.mu * problem.fn, (problem.mu * problem.fn)[0], rtol=1e-12)
    equal = equal and np.allclose(problem.lam, problem.lam[0], rtol=1e-12)
    if n != 2 or problem.allow_spin or not equal or not goal.contacts:
        return
    midpoint = c0.mean(axis=0)
    if len(goal.contacts) == 2:
        moved = 0.5 * (goal.contacts[0] + goal.contacts[1]) - midpoint
        if float(np.linalg.norm(moved)) > TOLERANCE:
            raise UnreachableGoalError(
                f"two equal fingers that do not spin slide by equal and opposite amounts on "
                f"the object, so the midpoint of their contacts stays at {_mm(midpoint)}; the "
                f"goal moves it by {float(np.linalg.norm(moved)) * 1e3:.3g} mm",
                "let the fingertips spin (allow_spin=True), give the fingers unequal normal "
                "forces, or keep the midpoint",
            )
        return
    ((i, point),) = goal.contacts.items()
    other = 2.0 * midpoint - point  # where the other finger must then end
    if float(shape.margin(other)) < margin:
        raise UnreachableGoalError(
            f"two equal fingers that do not spin keep the midpoint of their contacts at "
            f"{_mm(midpoint)}, so {_finger(1 - i)} would end at {_mm(other)}, "
            f"{_from_edge(shape, other)} the edge",
            "let the fingertips spin (allow_spin=True) or choose a goal nearer the midpoint",
        )
