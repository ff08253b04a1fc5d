"""Verify a plan made for a user's planar grasp by re-simulating it on the grasp itself.

The plan file holds the grasp it was planned for (``problem["grasp"]``, the grasp file's
document). Its controls become each finger's piecewise-constant motion and the grasp is
simulated by the converged simulator (:func:`planner.simulate_grasp.simulate_grasp`:
adaptive DOP853 on the exact, unsmoothed contact law, with the support and the load): a
second method beside the planner's RK4 steps of the smoothed law. Every goal the plan states
is checked on that motion.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import numpy as np

from .exceptions import InputError, LoadNotHeldError, SolverError
from .grasp import FingertipMotion

if TYPE_CHECKING:
    from .plan import Plan, Verification

__all__ = ["verify_grasp_plan"]


def verify_grasp_plan(
    plan: Plan,
    *,
    rotation_tol: float,
    contact_tol: float,
    position_tol: float,
    rtol: float,
) -> Verification:
    """Re-simulate ``plan`` on its grasp; tolerances as :meth:`planner.plan.Plan.verify`."""
    from .grasp_file import grasp_from_dict
    from .nlp import MM
    from .plan import Verification
    from .simulate_grasp import simulate_grasp

    try:
        grasp = grasp_from_dict(plan.problem["grasp"])
    except (InputError, KeyError, TypeError) as exc:
        raise InputError("plan.problem['grasp']", "unreadable", f"a grasp document: {exc}") from exc
    n = plan.velocity.shape[1]
    if grasp.n_fingers != n:
        raise InputError("plan.problem['grasp']", f"{grasp.n_fingers} fingers", f"{n}, as the plan")
    starts = plan.t[:-1] - plan.t[0]
    fingers = tuple(
        dataclasses.replace(
            f,
            contact=plan.contacts_body[0, i],
            fn=float(plan.normal_force[0, i]),
            motion=FingertipMotion.piecewise(
                starts, np.column_stack([plan.velocity[:, i], plan.spin[:, i]])
            ),
        )
        for i, f in enumerate(grasp.fingers)
    )
    grasp = dataclasses.replace(grasp, fingers=fingers, pose=plan.pose[0])
    inf = float("inf")
    try:
        tr = simulate_grasp(grasp, float(plan.t[-1] - plan.t[0]), rtol=rtol)
    except (LoadNotHeldError, SolverError):
        return Verification(inf, inf, inf, inf, False, inf)
    if tr.termination != "end of the motion":
        return Verification(inf, inf, inf, tr.max_residual(), False, inf)
    # The simulation's samples at the knots (each interval is a span of its own).
    at = [int(np.argmin(np.abs(tr.t - (t - plan.t[0])))) for t in plan.t]
    pose, contacts = tr.pose[at], tr.contacts_body[at]
    contact_error = float(np.max(np.linalg.norm(contacts - plan.contacts_body, axis=-1)))
    pose_error = float(np.max(np.linalg.norm(pose[:, :2] - plan.pose[:, :2], axis=-1)))
    goal = plan.goal
    theta = goal.get("theta")
    rotation_error = 0.0 if theta is None else abs(float(pose[-1, 2]) - float(theta))
    target = goal.get("position")
    position_error = (
        0.0 if target is None else float(np.linalg.norm(pose[-1, :2] - np.asarray(target)))
    )
    contacts_goal = goal.get("contacts")
    goal_contact_error = 0.0
    if contacts_goal is not None:
        wanted = np.asarray(contacts_goal, dtype=float)
        named = np.all(np.isfinite(wanted), axis=1)
        goal_contact_error = float(
            np.max(np.linalg.norm(contacts[-1][named] - wanted[named], axis=-1), initial=0.0)
        )
    residual = tr.max_residual()
    name = str(plan.objective.get("name"))
    unit = {"nrb": MM**2, "effort": MM**2, "slip": MM, "time": 1.0}.get(name)
    objective = float("nan") if unit is None else _objective(tr, name, plan) * unit
    ok = (
        rotation_error <= rotation_tol
        and position_error <= position_tol
        and max(contact_error, goal_contact_error) <= contact_tol
        and residual < 1e-6
    )
    return Verification(
        rotation_error,
        max(contact_error, goal_contact_error),
        pose_error,
        residual,
        ok,
        position_error,
        objective,
    )


def _objective(tr: Any, name: str, plan: Plan) -> float:
    from .kinematics import nrb_characteristic_length

    if name == "time":
        return float(tr.t[-1])
    return float(
        tr.objective_integral(name, nrb_characteristic_length(plan.contacts_body[0], plan.lam))
    )
