"""Plan-to-goal for a spatial grasp on its support: what ``Planner(spatial_grasp)`` is.

The route is :class:`planner.grasp_planner.Planner`'s (the homotopy from a rollout of the
NLP's own physics, then shooting and a polish, then the least-effort start, longer motions
within the time budget, every plan re-simulated before it is returned) on the spatial NLP of
:mod:`planner.spatial_grasp_nlp`. The first guess moves each fingertip with the object's
rigid motion to the goal plus the slip that carries its contact straight to its goal, in
its contact frame at the start.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .exceptions import InputError, SolverError, UnreachableGoalError
from .grasp_file import grasp_to_dict
from .grasp_planner import SMOOTHING, Goal, Planner
from .nlp import MM
from .plan import solver_summary
from .plan_rollout import rollout
from .spatial_geometry import GraspGeometry
from .spatial_grasp import SpatialGrasp
from .spatial_grasp_nlp import SpatialGraspNLP, SpatialPlanProblem, build_spatial_grasp_nlp
from .spatial_grasp_plan import SpatialGraspPlan

__all__ = ["SpatialGraspPlanner"]

log = logging.getLogger(__name__)


class SpatialGraspPlanner(Planner):
    """Plans fingertip motions that bring a spatial grasp on its support to a goal (yaw,
    position, contact heights, contact points), built once per kind of goal.

    Made by ``Planner(grasp)`` for a :class:`~planner.spatial_grasp.SpatialGrasp`; the
    arguments are :class:`~planner.grasp_planner.Planner`'s, with ``margin`` [m] the least
    height the contacts keep from the support and from the solid's top (a tenth of the height
    between them where that is more). The controls are each fingertip's velocity
    ``(u_l, u_m)`` in its contact frame (and its spin, with ``allow_spin``); the normal forces
    are the grasp's.
    """

    _GRASP = SpatialGrasp
    _PROBLEM = SpatialPlanProblem

    @functools.cached_property
    def _geometry(self) -> GraspGeometry:
        """The grasp's generated contact frames and Jacobian (the first guess's)."""
        return GraspGeometry(self.grasp)

    # --- building ------------------------------------------------------------------------------

    def nlp(self, goal: Goal, objective: str | None = None) -> SpatialGraspNLP:  # type: ignore[override]
        """The NLP for this kind of goal and ``objective`` (default: the planner's), built on
        first use, then kept."""
        goal = goal.checked(self.problem.n_contacts, 3)
        objective = self.objective if objective is None else objective
        key = (
            goal.rotation is not None,
            goal.position is not None,
            goal.fingers,
            goal.height_fingers,
            objective,
        )
        if key not in self._nlps:
            log.info("building the spatial plan NLP (%d intervals, %s) ...", self.knots, objective)
            self._nlps[key] = build_spatial_grasp_nlp(
                self.problem,
                self.knots,
                objective=objective,
                rotation_goal=key[0],
                translation_goal=key[1],
                contact_goal=key[2],
                height_goal=key[3],
                solver_options={"ipopt.max_wall_time": self.time_limit},
            )
        return self._nlps[key]

    # --- the route's parts -----------------------------------------------------------------------

    def _reachable(self, goal: Goal) -> Goal:
        """The goal checked: its heights within the plan's bounds, its contact points on the
        surface (moved onto it, as a grasp's contacts are) and within those bounds."""
        p: SpatialPlanProblem = self.problem
        goal = goal.checked(p.n_contacts, 3)
        lo, hi = p.height_bounds
        solid = p.grasp.solid
        contacts = None
        if goal.contacts:
            contacts = {}
            for i, point in goal.contacts.items():
                try:
                    on = solid.project(point)
                except InputError:  # e.g. the solid's centre: no way onto the surface
                    on = np.full(3, np.inf)
                gap = float(np.linalg.norm(on - point))
                if not gap <= 0.01 * solid.size:
                    raise InputError(
                        f"goal.contacts[{i}]",
                        point.tolist(),
                        "a point on the object's surface (object frame [m])"
                        + (f"; it is {gap * 1e3:.3g} mm off" if np.isfinite(gap) else ""),
                    )
                contacts[i] = on
        heights = dict(goal.heights or {})
        heights.update({i: float(c[2]) for i, c in (contacts or {}).items()})
        for i, z in heights.items():
            if not lo <= z <= hi:
                raise UnreachableGoalError(
                    f"finger{i + 1} (index {i}) cannot end at height {z * 1e3:.4g} mm: the "
                    f"contacts stay between {lo * 1e3:.4g} and {hi * 1e3:.4g} mm (clear of the "
                    "support and of the solid's top)",
                    "choose a height in that range, or a smaller margin "
                    "(Planner(margin=...), --margin)",
                )
        return Goal(goal.rotation, goal.position, contacts, goal.heights)

    def _nlp_arguments(self, goal: Goal) -> tuple[float, dict[str, Any]]:
        """The goal as :meth:`SpatialGraspNLP.solve`'s arguments."""
        p: SpatialPlanProblem = self.problem
        n = p.n_contacts
        yaw = 0.0 if goal.rotation is None else float(goal.rotation)
        points = np.zeros((n, 3))
        for i, c in (goal.contacts or {}).items():
            points[i] = c
        heights = np.zeros(n)
        for i, z in (goal.heights or {}).items():
            heights[i] = z
        return yaw, {
            "contacts_goal": points if goal.contacts else None,
            "position_goal": goal.position,
            "heights_goal": heights if goal.heights else None,
        }

    def _ends(self, goal: Goal) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The goal's final ``(x, y, yaw)`` and ``(n, 3)`` contacts, the start's where free
        (a height goal moves its contact straight up or down the surface)."""
        p: SpatialPlanProblem = self.problem
        g = p.grasp
        pose = np.r_[g.position[:2], p.yaw]
        if goal.position is not None:
            pose[:2] = goal.position
        if goal.rotation is not None:
            pose[2] = goal.rotation
        contacts = g.contacts.copy()
        for i, z in (goal.heights or {}).items():
            azimuth = float(np.arctan2(contacts[i, 1], contacts[i, 0]))
            try:
                contacts[i] = g.solid.point_at_height(z, azimuth)
            except InputError:
                contacts[i, 2] = z
        for i, c in (goal.contacts or {}).items():
            contacts[i] = c
        return pose, contacts

    def _default_duration(self, goal: Goal) -> float:
        """Twice the longest straight fingertip path's time at the largest speed, at least
        1 s [s]."""
        pose, contacts = self._ends(goal)
        p: SpatialPlanProblem = self.problem
        start = self._world(np.r_[p.grasp.position[:2], p.yaw], p.grasp.contacts)
        travel = np.linalg.norm(self._world(pose, contacts) - start, axis=1)
        return max(1.0, 2.0 * float(np.max(travel)) / p.max_speed)

    @staticmethod
    def _world(pose: NDArray[np.float64], contacts: NDArray[np.float64]) -> NDArray[np.float64]:
        c, s = np.cos(pose[2]), np.sin(pose[2])
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return np.asarray(contacts @ R.T + np.r_[pose[:2], 0.0])

    def _attempts(self, nlp: Any, goal: Goal, T: float, start: float) -> Iterator[dict[str, Any]]:
        """The homotopy from the first guess's rollout; where its last stages fail, the last
        stage that solved (a motion whose contacts all but stick is stiff for the solver at
        the smallest smoothings; the re-simulation judges it by the exact physics); then
        shooting and a polish; then the least-effort start."""
        initial = self._spatial_guess(nlp, goal, T)
        raw = self._homotopy(nlp, goal, T, initial, start)
        yield raw
        if "solved_stage" in raw:
            log.info(
                "the homotopy's last solved stage (smoothing %.0e m/s) ...",
                raw["solved_stage"]["smoothing"],
            )
            yield {
                **raw["solved_stage"],
                "solve_time_s": raw["solve_time_s"],
                "iterations": raw["iterations"],
            }
        log.info("shooting: piecewise-constant motions to the goal ...")
        yield self._shoot_and_polish(nlp, goal, T, initial["U"], start)
        if self.objective != "effort":
            log.info("a second start, from the least-effort motion to the goal ...")
            effort = self.nlp(goal, "effort")
            first = self._homotopy(effort, goal, T, self._spatial_guess(effort, goal, T), start)
            if first.get("success"):
                yield self._homotopy(nlp, goal, T, first["arrays"], start, SMOOTHING[-1:])

    def _spatial_guess(
        self, nlp: SpatialGraspNLP, goal: Goal, T: float
    ) -> dict[str, NDArray[np.float64]]:
        """Constant fingertip motions: the object's rigid motion to the goal and each
        contact's straight slip to its goal, in the start's contact frames, rolled out
        through the NLP's own physics at the homotopy's first smoothing (the object at rest
        where the grasp lets go on the way)."""
        p: SpatialPlanProblem = self.problem
        g = p.grasp
        n, N = p.n_contacts, nlp.knots
        (x, y, yaw), contacts = self._ends(goal)
        frames, J, _ = self._geometry(g.contacts, g.quaternion)
        c0, s0 = np.cos(p.yaw), np.sin(p.yaw)
        d = np.array([x, y]) - g.position[:2]
        assert g.support is not None
        V = np.r_[c0 * d[0] + s0 * d[1], -s0 * d[0] + c0 * d[1], 0.0, 0.0, 0.0, yaw - p.yaw] / T
        V[2] = g.support.lift_speed
        rigid = (J[: 3 * n] @ V).reshape(n, 3)
        slide = np.einsum("nij,ni->nj", frames, (contacts - g.contacts) / T)
        u = rigid[:, :2] + slide[:, :2]
        speed = np.linalg.norm(u, axis=1, keepdims=True)
        u = u * np.minimum(1.0, 0.9 * p.max_speed / np.maximum(speed, 1e-300))
        U = np.vstack([np.tile(u.reshape(-1, 1) * MM, (1, N)), np.zeros((p.n_spin, N))])
        try:
            return rollout(nlp, U, T, SMOOTHING[0])
        except SolverError:
            X = np.tile(nlp.initial_state()[:, None], (1, N + 1))
            V0 = np.tile(nlp.twist_start()[:, None], (1, 4 * N))
            return {
                "X": X,
                "U": U,
                "V": V0,
                "H": nlp.helper_from_twists(V0),
                "T": np.array([[T if nlp.objective == "time" else 0.0]]),
            }

    def _plan_of(  # type: ignore[override]
        self, nlp: SpatialGraspNLP, raw: dict[str, Any], goal: Goal, T: float
    ) -> SpatialGraspPlan:
        """The plan of a raw solution, its wrenches from the NLP's own physics."""
        a = raw["arrays"]
        p: SpatialPlanProblem = self.problem
        g = p.grasp
        n, N = p.n_contacts, nlp.knots
        X, U, V = a["X"], a["U"], a["V"]
        if nlp.objective == "time":
            T = float(a["T"][0, 0])
        t = np.linspace(0.0, T, N + 1)
        controls = nlp.split_controls(U)
        eps = raw.get("smoothing", SMOOTHING[-1]) * MM
        wrenches = np.stack(
            [
                np.asarray(nlp.contact_wrenches(X[:, k], U[:, k], V[:, 4 * k], eps)[0])
                for k in range(N)
            ]
        )  # (N, n + 1, 3) contact frames [N, N, N·mm]
        assert g.support is not None
        first = V[:, ::4].T
        twist = np.zeros((N, 6))
        twist[:, [0, 1, 5]] = first[:, :3] / np.r_[MM, MM, 1.0]
        twist[:, 2] = g.support.lift_speed
        fb = first[:, 3] if nlp.twist_size == 4 else np.full(N, float(g.support.force or 0.0))
        position = np.column_stack([X[0] / MM, X[1] / MM, g.position[2] + g.support.lift_speed * t])
        heights = np.full(n, np.nan)
        for i, z in (goal.heights or {}).items():
            heights[i] = z
        points = np.full((n, 3), np.nan)
        for i, c in (goal.contacts or {}).items():
            points[i] = c
        spin = controls["spin"].T if p.allow_spin else np.zeros((N, n))
        return SpatialGraspPlan(
            t=t,
            position=position,
            yaw=X[2].copy(),
            contacts_body=(X[3:].T / MM).reshape(N + 1, n, 3),
            velocity=(controls["velocity"].T / MM).reshape(N, n, 2),
            spin=spin,
            normal_force=np.tile(g.fn, (N, 1)),
            force=wrenches[:, :n, :2],
            moment=wrenches[:, :n, 2] / MM,
            support_force=fb,
            support_wrench=np.column_stack([wrenches[:, n, :2], wrenches[:, n, 2] / MM]),
            object_twist=twist,
            goal={
                "yaw": goal.rotation,
                "position": None if goal.position is None else np.asarray(goal.position),
                "heights": heights if goal.heights else None,
                "contacts": points if goal.contacts else None,
            },
            problem={"name": g.name or g.solid.kind, "grasp": grasp_to_dict(g)},
            objective={"name": nlp.objective, "value": raw["f"]},
            solver=solver_summary(
                raw,
                nlp,
                optimal=bool(raw.get("optimal", True)),
                **{k: raw[k] for k in ("nlp_status", "shot_goal_error_mm") if k in raw},
            ),
        )
