"""Plans: the result of plan-to-goal, its checks, its re-simulation and its file.

A :class:`Plan` holds the knots of a planned planar motion (SI, world frame, θ
counter-clockwise) and the fingertip controls held over each interval.
:meth:`Plan.verify` re-simulates those controls with the converged simulator (not the NLP's
discretisation) and reports how far the motion lands from the plan and the goal.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ._validation import positive_scalar
from .decomposition import Decomposition, project_batch
from .exceptions import InputError
from .exceptions import PlanningError as PlanningError  # its old home: still importable here
from .io import atomic_write_text
from .kinematics import (
    contact_weights,
    nrb_characteristic_length,
    planar_grasp_jacobian,
    rotation_2d,
)
from .progress import step

if TYPE_CHECKING:
    from .spatial_grasp_plan import SpatialGraspPlan
    from .spatial_plan import SpatialPlan

__all__ = ["FORMAT", "Plan", "Verification", "load_plan", "plan_repr", "solver_summary"]

FORMAT = "planner.plan/1"


@dataclass(frozen=True)
class Verification:
    """Re-simulation of a plan's controls with the converged simulator.

    Attributes:
        rotation_error: ``|re-simulated final θ − goal θ|`` [rad].
        contact_error: Largest distance between re-simulated and planned contacts over all
            knots [m].
        pose_error: Largest distance between re-simulated and planned object positions over
            all knots [m].
        max_residual: Largest contact-condition residual of the re-simulation.
        ok: Within the tolerances (0.1°, 0.2 mm for the contacts and, when the plan has a
            position goal, 0.2 mm for the final position by default).
        position_error: ``|re-simulated final position − goal position|`` [m] (the planned final
            position when the plan has no position goal).
        objective: The plan's objective evaluated on the re-simulated motion, in the units of
            ``plan.objective["value"]`` (the NLP's, lengths in mm): the continuous integral
            (:meth:`planner.trajectory.PlanarTrajectory.objective_integral`, interval by
            interval) of what the NLP sums over its knots (slip: unsmoothed, where the NLP's
            dissipation adds about ``T·n·ε``). NaN when the plan names no objective. Plans
            of different transcriptions compare by this, not by their NLPs' own sums.
        goal_corrected_objective: :attr:`objective` referred to the goal: plus, to first
            order, what reaching the goal exactly would change, ``Σ (∂f*/∂b)(b − b̂)`` over
            the goal's parts ``b`` (rotation, and contacts and position where they are goals)
            with ``b̂`` the re-simulated motion's and ``∂f*/∂b`` the plan's
            ``objective["goal_sensitivity"]`` (its NLP's multipliers). A plan that stops
            short of the goal also spends less; this is what compares such plans. NaN
            without a sensitivity.
    """

    rotation_error: float
    contact_error: float
    pose_error: float
    max_residual: float
    ok: bool
    position_error: float = 0.0
    objective: float = float("nan")
    goal_corrected_objective: float = float("nan")


@dataclass(frozen=True)
class Plan:
    """A planned planar motion with ``N`` intervals and ``n`` fingers (SI).

    Attributes:
        t: ``(N+1,)`` knot times [s].
        pose: ``(N+1, 3)`` object pose ``(x, y, θ)`` [m, m, rad], world frame.
        contacts_body: ``(N+1, n, 2)`` contact points in the object frame [m].
        velocity: ``(N, n, 2)`` fingertip world velocities held over each interval [m/s].
        spin: ``(N, n)`` fingertip spin rates over each interval [rad/s].
        normal_force: ``(N, n)`` normal force of each finger held over each interval [N].
        force: ``(N, n, 2)`` tangential force of each finger on the object at the interval's
            start, world frame [N].
        moment: ``(N, n)`` moment of each finger on the object about the contact normal [N·m].
        object_twist: ``(N, 3)`` object twist ``(v_x, v_y, ω)`` at each interval's start,
            object frame [m/s, m/s, rad/s].
        mu, lam: ``(n,)`` friction coefficient [-] and λ [m] per finger.
        goal: The goal: ``theta`` [rad], ``contacts`` ``(n, 2)`` in the object frame [m] or
            ``None``, ``position`` ``(2,)`` of the object's centre in the world [m] or ``None``.
        problem: Name and parameters of the problem.
        objective: Objective name and value (the NLP's, lengths in mm), and
            ``goal_sensitivity``: ``∂f*/∂b`` of the value to the goal's parts (``theta`` per
            rad; ``contacts`` ``(n, 2)``, ``position`` ``(2,)`` per m, ``None`` where not a
            goal), from the NLP's goal-row multipliers.
        solver: Name, status, success, iterations, solve_time_s. ``iterations`` and
            ``solve_time_s`` add up every solve the plan took (IPOPT's iterations and Newton
            steps, :mod:`planner.kkt_newton`, failed attempts included); ``status`` is the
            last one's.
        verification: The planner's own re-simulation of the plan (:meth:`verify` with its
            default tolerances), where it verified the plan; ``None`` otherwise (and for a
            plan loaded from a file, which does not hold it).
    """

    t: NDArray[np.float64]
    pose: NDArray[np.float64]
    contacts_body: NDArray[np.float64]
    velocity: NDArray[np.float64]
    spin: NDArray[np.float64]
    normal_force: NDArray[np.float64]
    force: NDArray[np.float64]
    moment: NDArray[np.float64]
    object_twist: NDArray[np.float64]
    mu: NDArray[np.float64]
    lam: NDArray[np.float64]
    goal: dict[str, Any] = field(default_factory=dict)
    problem: dict[str, Any] = field(default_factory=dict)
    objective: dict[str, Any] = field(default_factory=dict)
    solver: dict[str, Any] = field(default_factory=dict)
    verification: Verification | None = field(default=None, compare=False)

    @property
    def knots(self) -> int:
        """Number of intervals ``N``."""
        return int(self.velocity.shape[0])

    def __repr__(self) -> str:
        """One line: the problem, its size, goal, objective, solver and verification (the
        arrays are the attributes)."""
        goal: list[str] = []
        if self.goal.get("theta") is not None:
            goal.append(f"θ = {np.degrees(float(self.goal['theta'])):+.3f}°")
        if self.goal.get("position") is not None:
            x, y = (float(v) * 1e3 for v in self.goal["position"])
            goal.append(f"origin ({x:.3f}, {y:.3f}) mm")
        contacts = self.goal.get("contacts")
        if contacts is not None:
            rows = np.asarray(contacts, dtype=float)
            named = [f"finger{i + 1}" for i, c in enumerate(rows) if np.all(np.isfinite(c))]
            goal.append("contacts of " + ", ".join(named))
        return plan_repr(self, "Plan", f"{self.velocity.shape[1]} fingers", goal)

    def contacts_world(self) -> NDArray[np.float64]:
        """``(N+1, n, 2)`` contact (fingertip) positions in the world [m]."""
        R = rotation_2d(self.pose[:, 2])
        return np.asarray(self.pose[:, None, :2] + np.einsum("kij,knj->kni", R, self.contacts_body))

    def fingertip_twists(self) -> NDArray[np.float64]:
        """``(N, n, 3)`` fingertip twists held over each interval, in the object frame at the
        interval's start ``(v_x [m/s], v_y [m/s], spin [rad/s])``."""
        R = rotation_2d(self.pose[:-1, 2])
        v = np.einsum("kji,knj->kni", R, self.velocity)  # world → object: Rᵀ u
        return np.concatenate([v, self.spin[..., None]], axis=-1)

    def decomposition(self) -> Decomposition:
        """RB/NRB split of the fingertip twists at each interval's start (eq. A.3 weights,
        ``r = |c_i|``, as :meth:`planner.trajectory.PlanarTrajectory.decomposition`)."""
        c = self.contacts_body[:-1]
        J = planar_grasp_jacobian(c, np.zeros(c.shape[:2]))
        W = np.stack([contact_weights(r) for r in np.maximum(np.linalg.norm(c, axis=-1), 1e-12)])
        return project_batch(J, self.fingertip_twists().reshape(self.knots, -1), W)

    def verify(
        self,
        *,
        rotation_tol: float = np.radians(0.1),
        contact_tol: float = 0.2e-3,
        position_tol: float = 0.2e-3,
        rtol: float = 1e-10,
    ) -> Verification:
        """Re-simulate the plan's controls interval by interval with the converged simulator.

        Each interval is simulated with its own fingertip velocities, spins and normal forces.

        Args:
            rotation_tol: Accepted final-rotation error [rad] (default 0.1°).
            contact_tol: Accepted contact deviation from the plan at any knot [m] (0.2 mm).
            position_tol: Accepted final-position error [m] when the plan has a position goal
                (0.2 mm).
            rtol: The simulator's relative tolerance.
        """
        from .simulate import simulate_planar_motion

        for name, tol in (
            ("rotation_tol", rotation_tol),
            ("contact_tol", contact_tol),
            ("position_tol", position_tol),
        ):
            positive_scalar(name, tol)
        if "grasp" in self.problem:  # a user's grasp: re-simulated on the grasp itself
            from .grasp_plan_check import verify_grasp_plan

            return verify_grasp_plan(
                self,
                rotation_tol=rotation_tol,
                contact_tol=contact_tol,
                position_tol=position_tol,
                rtol=rtol,
            )
        from .nlp import MM

        pose = self.pose[0].copy()
        contacts = self.contacts_body[0].copy()
        worst_c = worst_p = worst_r = 0.0
        objective_name = str(self.objective.get("name"))
        # The NLP's objective weights (planner.nlp: r_i = max(|c_i(0)|, λ_i)) and units
        # (lengths in mm: nrb and effort are squared speeds times time, slip a length).
        r_char = nrb_characteristic_length(self.contacts_body[0], self.lam)
        unit = {"nrb": MM**2, "effort": MM**2, "slip": MM, "time": 1.0}.get(objective_name)
        objective = 0.0 if unit is not None else float("nan")
        guess = None
        for k in range(self.knots):
            h = float(self.t[k + 1] - self.t[k])
            tr = simulate_planar_motion(
                contacts_body=contacts,
                fingertip_velocity=self.velocity[k],
                mu=self.mu,
                fn=self.normal_force[k],
                lam=self.lam,
                duration=h,
                pose=tuple(pose),
                fingertip_spin=self.spin[k],
                rtol=rtol,
                twist_guess=guess,
                first_step=h,  # one step of the whole interval where error control allows
            )
            # The interval's end starts the next one's solves: near it unless the controls jump.
            pose, contacts, guess = tr.pose[-1], tr.contacts_body[-1], tr.object_twist[-1]
            worst_r = max(worst_r, tr.max_residual())
            if unit is not None:
                objective += unit * tr.objective_integral(objective_name, r_char)
            worst_c = max(
                worst_c, float(np.max(np.linalg.norm(contacts - self.contacts_body[k + 1], axis=1)))
            )
            worst_p = max(worst_p, float(np.linalg.norm(pose[:2] - self.pose[k + 1, :2])))
            step("re-simulating the plan's intervals", k + 1, self.knots)
        rot_err = abs(float(pose[2]) - float(self.goal.get("theta", self.pose[-1, 2])))
        goal_position = self.goal.get("position")
        target = self.pose[-1, :2] if goal_position is None else np.asarray(goal_position)
        pos_err = float(np.linalg.norm(pose[:2] - target))
        ok = (
            rot_err <= rotation_tol
            and worst_c <= contact_tol
            and worst_r < 1e-6
            and (goal_position is None or pos_err <= position_tol)
        )
        corrected = objective + _goal_correction(
            self.objective.get("goal_sensitivity"), self.goal, pose, contacts
        )
        return Verification(rot_err, worst_c, worst_p, worst_r, ok, pos_err, objective, corrected)

    # --- the file ------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The ``planner.plan/1`` document (see :func:`load_plan`)."""
        xw = self.contacts_world()
        fingers = []
        for i in range(self.velocity.shape[1]):
            fingers.append(
                {
                    "name": f"finger{i + 1}",
                    "mu": float(self.mu[i]),
                    "lam": float(self.lam[i]),
                    "position": xw[:, i].tolist(),
                    "velocity": self.velocity[:, i].tolist(),
                    "spin": self.spin[:, i].tolist(),
                    "normal_force": self.normal_force[:, i].tolist(),
                    "force": self.force[:, i].tolist(),
                    "moment": self.moment[:, i].tolist(),
                    "contact_body": self.contacts_body[:, i].tolist(),
                }
            )
        theta = self.goal.get("theta")
        goal: dict[str, Any] = {"theta": None if theta is None else float(theta)}
        for key in ("contacts", "position"):
            value = self.goal.get(key)
            goal[key] = None if value is None else np.asarray(value, dtype=float).tolist()
        if goal["contacts"] is not None:  # a finger without a contact goal: null
            goal["contacts"] = [None if np.isnan(c).any() else c for c in goal["contacts"]]
        return {
            "format": FORMAT,
            "problem": self.problem,
            "t": self.t.tolist(),
            "object": {"pose": self.pose.tolist(), "twist": self.object_twist.tolist()},
            "fingers": fingers,
            "goal": goal,
            "objective": self.objective,
            "solver": self.solver,
        }

    def save(self, path: str | Path) -> Path:
        """Write the plan file atomically (JSON, ``"format": "planner.plan/1"``)."""
        return atomic_write_text(path, json.dumps(self.to_dict(), allow_nan=False, indent=1))


def _goal_correction(
    sensitivity: dict[str, Any] | None,
    goal: dict[str, Any],
    pose: NDArray[np.float64],
    contacts: NDArray[np.float64],
) -> float:
    """``Σ (∂f*/∂b)(b − b̂)`` over the goal's parts (see
    :attr:`Verification.goal_corrected_objective`); NaN without a sensitivity."""
    if (
        not isinstance(sensitivity, dict)
        or sensitivity.get("theta") is None
        or goal.get("theta") is None
    ):
        return float("nan")
    total = float(sensitivity["theta"]) * (float(goal["theta"]) - float(pose[2]))
    for key, reached in (("contacts", contacts), ("position", pose[:2])):
        slope, target = sensitivity.get(key), goal.get(key)
        if slope is not None and target is not None:
            miss = np.asarray(target, dtype=float) - np.asarray(reached, dtype=float)
            total += float(np.sum(np.asarray(slope, dtype=float) * miss))
    return total


def plan_repr(plan: Any, kind: str, size: str, goal: list[str]) -> str:
    """``<Plan 'card': 2 fingers, 25 intervals over 6 s; goal …; nrb = …; solver …>``."""
    check = plan.verification
    verdict = "not verified here" if check is None else ("holds" if check.ok else "FAILS")
    objective = plan.objective.get("name", "?")
    value = plan.objective.get("value")
    cost = objective if value is None else f"{objective} = {float(value):.6g}"
    solver = plan.solver
    optimal = "" if solver.get("optimal", True) else ", not proven optimal"
    return (
        f"<{kind} {plan.problem.get('name', '?')!r}: {size}, {plan.knots} intervals over "
        f"{float(plan.t[-1] - plan.t[0]):.4g} s; goal {', '.join(goal) or 'none'}; {cost}; "
        f"solver {solver.get('status', '?')}, {solver.get('iterations', '?')} iterations"
        f"{optimal}; verification: {verdict}>"
    )


def solver_summary(raw: dict[str, Any], nlp: Any, **extra: Any) -> dict[str, Any]:
    """The ``solver`` record of a plan: name, status, success, iterations, solve and build
    times [s], knots, from a raw NLP solution and the built NLP; ``extra`` adds fields."""
    return {
        "name": nlp.solver_name,
        "status": raw["status"],
        "success": raw["success"],
        "iterations": raw["iterations"],
        "solve_time_s": raw["solve_time_s"],
        "knots": nlp.knots,
        "build_time_s": nlp.build_time_s,
        # The dissipation's smoothing of the NLP it solved [m/s], where a homotopy says.
        **({"smoothing_m_per_s": float(raw["smoothing"])} if "smoothing" in raw else {}),
        **extra,
    }


def _spatial_grasp(grasp: Any) -> bool:
    """Whether a plan's ``problem.grasp`` document is a spatial grasp (its object a solid)."""
    from .grasp_file_spatial import SOLIDS

    obj = grasp.get("object") if isinstance(grasp, dict) else None
    return isinstance(obj, dict) and obj.get("shape") in SOLIDS


def load_plan(path: str | Path) -> Plan | SpatialPlan | SpatialGraspPlan:
    """Read and validate a plan file: a planar :class:`Plan`, a
    :class:`~planner.spatial_plan.SpatialPlan` when the problem is the hemi-ellipsoid, or a
    :class:`~planner.spatial_grasp_plan.SpatialGraspPlan` for a user's spatial grasp.

    Raises:
        InputError: Saying what is wrong and where (format version, missing field, shape,
            NaN, types).
    """
    from .spatial_plan import spatial_plan_from_dict
    from .trajectory import field_readers, read_json_document

    doc = read_json_document(path, FORMAT)
    problem = doc.get("problem")
    if isinstance(problem, dict) and problem.get("name") == "hemi-ellipsoid":
        return spatial_plan_from_dict(doc, str(path))
    if isinstance(problem, dict) and _spatial_grasp(problem.get("grasp")):
        from .spatial_grasp_plan import spatial_grasp_plan_from_dict

        return spatial_grasp_plan_from_dict(doc, str(path))
    need, array = field_readers(str(path))

    t = np.asarray(need(doc, "t", ""), dtype=float) if isinstance(doc.get("t"), list) else None
    if t is None or t.ndim != 1 or t.size < 2:
        raise InputError(f"{path}: t", "not a list of at least 2 times", "N+1 knot times [s]")
    t = array(t, "t", (t.size,))
    if np.any(np.diff(t) <= 0):
        raise InputError(f"{path}: t", "not increasing", "strictly increasing times")
    N = t.size - 1
    obj = need(doc, "object", "")
    pose = array(need(obj, "pose", "object."), "object.pose", (N + 1, 3))
    twist = array(obj.get("twist", np.zeros((N, 3)).tolist()), "object.twist", (N, 3))
    fingers = need(doc, "fingers", "")
    if not isinstance(fingers, list) or not fingers:
        raise InputError(f"{path}: fingers", type(fingers).__name__, "a non-empty list")
    cols: dict[str, list[Any]] = {
        k: []
        for k in ("mu", "lam", "velocity", "spin", "normal_force", "force", "moment", "contact")
    }
    for i, f in enumerate(fingers):
        w = f"fingers[{i}]."
        cols["mu"].append(float(array(need(f, "mu", w), w + "mu", ())))
        cols["lam"].append(float(array(need(f, "lam", w), w + "lam", ())))
        cols["velocity"].append(array(need(f, "velocity", w), w + "velocity", (N, 2)))
        cols["spin"].append(array(f.get("spin", [0.0] * N), w + "spin", (N,)))
        cols["normal_force"].append(array(need(f, "normal_force", w), w + "normal_force", (N,)))
        cols["force"].append(array(need(f, "force", w), w + "force", (N, 2)))
        cols["moment"].append(array(need(f, "moment", w), w + "moment", (N,)))
        position = array(need(f, "position", w), w + "position", (N + 1, 2))
        if "contact_body" in f:
            cols["contact"].append(array(f["contact_body"], w + "contact_body", (N + 1, 2)))
        else:  # from the world positions and the pose
            R = rotation_2d(pose[:, 2])
            cols["contact"].append(np.einsum("kji,kj->ki", R, position - pose[:, :2]))
    goal = need(doc, "goal", "")
    problem = doc.get("problem", {}) if isinstance(doc.get("problem"), dict) else {}
    of_grasp = "grasp" in problem  # a user's grasp: any combination of goals
    theta: float | None = None
    if not (of_grasp and goal.get("theta") is None):
        theta = float(array(need(goal, "theta", "goal."), "goal.theta", ()))
    contacts, position = goal.get("contacts"), goal.get("position")
    goal_contacts: NDArray[np.float64] | None = None
    if contacts is not None and of_grasp and isinstance(contacts, list):
        # null: a finger without a contact goal
        if len(contacts) != len(fingers):
            raise InputError(f"{path}: goal.contacts", len(contacts), f"{len(fingers)} entries")
        goal_contacts = np.full((len(fingers), 2), np.nan)
        for i, c in enumerate(contacts):
            if c is not None:
                goal_contacts[i] = array(c, f"goal.contacts[{i}]", (2,))
    elif contacts is not None:
        goal_contacts = array(contacts, "goal.contacts", (len(fingers), 2))
    return Plan(
        t=t,
        pose=pose,
        contacts_body=np.stack(cols["contact"], 1),
        velocity=np.stack(cols["velocity"], 1),
        spin=np.stack(cols["spin"], 1),
        normal_force=np.stack(cols["normal_force"], 1),
        force=np.stack(cols["force"], 1),
        moment=np.stack(cols["moment"], 1),
        object_twist=twist,
        mu=np.asarray(cols["mu"]),
        lam=np.asarray(cols["lam"]),
        goal={
            "theta": theta,
            "contacts": goal_contacts,
            "position": None if position is None else array(position, "goal.position", (2,)),
        },
        problem=problem,
        objective=doc.get("objective", {}) if isinstance(doc.get("objective"), dict) else {},
        solver=doc.get("solver", {}) if isinstance(doc.get("solver"), dict) else {},
    )
