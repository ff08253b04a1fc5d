"""Plans for a user's spatial grasp: the planned motion, its re-simulation and its file.

A :class:`SpatialGraspPlan` holds the knots of a motion planned for a
:class:`~planner.spatial_grasp.SpatialGrasp` on its support
(:class:`planner.grasp_planner.Planner`) and the fingertip controls held over each
interval, in the contacts' frames. :meth:`SpatialGraspPlan.verify` re-simulates those
controls on the grasp itself with the converged simulator
(:func:`planner.simulate_spatial.simulate_spatial_grasp`, the instant solver of
:mod:`planner.quasistatic`, not the NLP's transcription) and checks every goal the plan
states.

**The file** is ``planner.plan/1`` (:mod:`planner.plan`) with the grasp it was planned for
(``problem.grasp``, a ``planner.grasp/1`` document): ``"object"``: ``"position"`` (N+1 ×
[x, y, z], world [m]), ``"yaw"`` (N+1, the turn about the vertical [rad]), ``"twist"`` (N ×
6, object frame); per finger ``"contact_body"`` (N+1 × [x, y, z], object frame [m]),
``"velocity"`` (N × [u_l, u_m], contact frame [m/s]), ``"spin"``, ``"normal_force"``,
``"force"`` (N × [f_l, f_m] [N]) and ``"moment"`` (N [N·m]); ``"support"``: ``"force"`` (N
[N]) and ``"wrench"`` (N × 3); ``"goal"``: ``"yaw"`` [rad], ``"position"`` [m], ``"heights"``
(n, [m], null where not a goal) and ``"contacts"`` (n × 3 [m], null where not a goal), each
null where not a goal.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validation import positive_scalar
from .exceptions import InputError, LoadNotHeldError, SolverError
from .io import atomic_write_text
from .plan import FORMAT, plan_repr

log = logging.getLogger(__name__)

__all__ = ["SpatialGraspPlan", "SpatialGraspVerification", "spatial_grasp_plan_from_dict"]


@dataclass(frozen=True)
class SpatialGraspVerification:
    """Re-simulation of a spatial grasp plan's controls with the converged simulator.

    Attributes:
        yaw_error: ``|re-simulated final yaw − goal|`` [rad] (the planned final yaw where
            the yaw is not a goal).
        position_error: ``|re-simulated final (x, y) − goal|`` [m] (planned, where not a goal).
        contact_error: Largest distance between re-simulated and planned contact points on
            the object over all knots [m].
        goal_contact_error: Largest distance of a re-simulated final contact from its goal
            point, and of a final height from its goal [m] (0 without such goals).
        max_residual: Largest contact-condition residual of the re-simulation.
        termination: Why the re-simulation stopped.
        ok: Every check within its tolerance, the re-simulation run to the plan's end.
    """

    yaw_error: float
    position_error: float
    contact_error: float
    goal_contact_error: float
    max_residual: float
    termination: str
    ok: bool


@dataclass(frozen=True)
class SpatialGraspPlan:
    """A planned motion of a spatial grasp with ``N`` intervals and ``n`` fingers (SI).

    Attributes:
        t: ``(N+1,)`` knot times [s].
        position: ``(N+1, 3)`` the object's origin, world frame [m].
        yaw: ``(N+1,)`` its turn about the vertical, counter-clockwise from above [rad].
        contacts_body: ``(N+1, n, 3)`` contact points in the object frame [m].
        velocity: ``(N, n, 2)`` fingertip velocities ``(u_l, u_m)`` in the contact frames,
            held over each interval [m/s].
        spin: ``(N, n)`` fingertip spin rates [rad/s].
        normal_force: ``(N, n)`` [N].
        force: ``(N, n, 2)`` friction force of each finger on the object, contact frame, at
            each interval's start [N].
        moment: ``(N, n)`` moment of each finger about its contact normal [N·m].
        support_force: ``(N,)`` the support's normal force [N].
        support_wrench: ``(N, 3)`` the support's friction wrench, its frame [N, N, N·m].
        object_twist: ``(N, 6)`` the object's twist ``(v, ω)`` in its frame at each
            interval's start [m/s, rad/s].
        goal: ``yaw`` [rad] or ``None``, ``position`` ``(2,)`` [m] or ``None``, ``heights``
            ``(n,)`` [m] and ``contacts`` ``(n, 3)`` [m] (NaN where a finger has none) or
            ``None``.
        problem: ``name`` and ``grasp`` (the grasp's ``planner.grasp/1`` document).
        objective, solver, verification: As in :class:`planner.plan.Plan`.
    """

    t: NDArray[np.float64]
    position: NDArray[np.float64]
    yaw: NDArray[np.float64]
    contacts_body: NDArray[np.float64]
    velocity: NDArray[np.float64]
    spin: NDArray[np.float64]
    normal_force: NDArray[np.float64]
    force: NDArray[np.float64]
    moment: NDArray[np.float64]
    support_force: NDArray[np.float64]
    support_wrench: NDArray[np.float64]
    object_twist: NDArray[np.float64]
    goal: dict[str, Any] = field(default_factory=dict)
    problem: dict[str, Any] = field(default_factory=dict)
    objective: dict[str, Any] = field(default_factory=dict)
    solver: dict[str, Any] = field(default_factory=dict)
    verification: SpatialGraspVerification | None = field(default=None, compare=False)

    @property
    def knots(self) -> int:
        """Number of intervals ``N``."""
        return int(self.velocity.shape[0])

    def __repr__(self) -> str:
        """One line, as :class:`planner.plan.Plan`'s."""
        goal = []
        if self.goal.get("yaw") is not None:
            goal.append(f"yaw = {np.degrees(float(self.goal['yaw'])):+.3f}°")
        if self.goal.get("position") is not None:
            x, y = (float(v) * 1e3 for v in self.goal["position"])
            goal.append(f"position ({x:.3g}, {y:.3g}) mm")
        heights = self.goal.get("heights")
        if heights is not None:
            named = [f"{i + 1}: {h * 1e3:.3g}" for i, h in enumerate(heights) if np.isfinite(h)]
            goal.append(f"heights {', '.join(named)} mm")
        contacts = self.goal.get("contacts")
        if contacts is not None:
            named = [str(i + 1) for i, c in enumerate(contacts) if np.all(np.isfinite(c))]
            goal.append(f"contacts of finger {', '.join(named)}")
        return plan_repr(self, "SpatialGraspPlan", f"{self.velocity.shape[1]} fingers", goal)

    def grasp(self) -> Any:
        """The :class:`~planner.spatial_grasp.SpatialGrasp` the plan was made for, its
        fingertips moved by the plan's controls."""
        from .grasp import FingertipMotion
        from .grasp_file import grasp_from_dict

        grasp = grasp_from_dict(self.problem["grasp"])
        fingers = []
        for i, f in enumerate(grasp.fingers):
            twists = np.column_stack([self.velocity[:, i], self.spin[:, i]])
            motion = FingertipMotion.piecewise(self.t[:-1] - self.t[0], twists)
            fingers.append(dataclasses.replace(f, motion=motion))
        return dataclasses.replace(grasp, fingers=tuple(fingers))

    def contacts_world(self) -> NDArray[np.float64]:
        """``(N+1, n, 3)`` contact (fingertip) points in the world [m]."""
        c, s = np.cos(self.yaw)[:, None], np.sin(self.yaw)[:, None]
        b = self.contacts_body
        x = c * b[..., 0] - s * b[..., 1]
        y = s * b[..., 0] + c * b[..., 1]
        return np.stack([x, y, b[..., 2]], -1) + self.position[:, None, :]

    def verify(
        self,
        *,
        yaw_tol: float = np.radians(0.1),
        contact_tol: float = 0.2e-3,
        position_tol: float = 0.2e-3,
        rtol: float = 1e-9,
    ) -> SpatialGraspVerification:
        """Re-simulate the plan's controls on its grasp with the converged simulator and
        check every goal and every knot's contacts.

        Args:
            yaw_tol: Accepted final-yaw error [rad] (default 0.1°).
            contact_tol: Accepted contact deviation from the plan at any knot, and from a
                contact or height goal [m] (0.2 mm).
            position_tol: Accepted final-position error [m] (0.2 mm).
            rtol: The simulator's relative tolerance, in [1e-13, 1e-3].
        """
        from .simulate_spatial import simulate_spatial_grasp

        for name, tol in (
            ("yaw_tol", yaw_tol),
            ("contact_tol", contact_tol),
            ("position_tol", position_tol),
        ):
            positive_scalar(name, tol)
        rtol = positive_scalar("rtol", rtol)
        if not 1e-13 <= rtol <= 1e-3:
            raise InputError("rtol", rtol, "a relative tolerance in [1e-13, 1e-3]")
        grasp = self.grasp()
        log.info("re-simulating the plan with the converged simulator ...")
        duration = float(self.t[-1] - self.t[0])
        inf = float("inf")
        try:
            tr = simulate_spatial_grasp(grasp, duration, rtol=rtol)
        except (LoadNotHeldError, SolverError) as exc:  # the re-simulation itself says no
            return SpatialGraspVerification(inf, inf, inf, inf, inf, f"stopped: {exc}", False)
        finished = tr.termination == "end of the motion"
        if not finished:
            return SpatialGraspVerification(inf, inf, inf, inf, inf, tr.termination, False)
        at = np.array([int(np.argmin(np.abs(tr.t - (t - self.t[0])))) for t in self.t])
        q = tr.quaternion[-1]
        yaw = float(2.0 * np.arctan2(q[3], q[0]))
        goal_yaw = self.goal.get("yaw")
        yaw_error = abs(yaw - float(self.yaw[-1] if goal_yaw is None else goal_yaw))
        goal_position = self.goal.get("position")
        target = self.position[-1, :2] if goal_position is None else np.asarray(goal_position)
        position_error = float(np.linalg.norm(tr.position[-1, :2] - target))
        contacts = tr.contacts_body[at]
        contact_error = float(np.max(np.linalg.norm(contacts - self.contacts_body, axis=-1)))
        goal_error = 0.0
        final = tr.contacts_body[-1]
        heights = self.goal.get("heights")
        if heights is not None:
            h = np.asarray(heights, dtype=float)
            named = np.isfinite(h)
            goal_error = max(goal_error, float(np.max(np.abs(final[named, 2] - h[named]))))
        points = self.goal.get("contacts")
        if points is not None:
            c = np.asarray(points, dtype=float)
            named = np.all(np.isfinite(c), axis=1)
            if named.any():
                miss = np.linalg.norm(final[named] - c[named], axis=1)
                goal_error = max(goal_error, float(np.max(miss)))
        residual = tr.max_residual()
        ok = (
            yaw_error <= yaw_tol
            and position_error <= position_tol
            and contact_error <= contact_tol
            and goal_error <= contact_tol
            and residual < 1e-6
        )
        return SpatialGraspVerification(
            yaw_error,
            position_error,
            contact_error,
            goal_error,
            residual,
            tr.termination,
            bool(ok),
        )

    # --- the file ------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The ``planner.plan/1`` document (see the module docstring)."""
        xw = self.contacts_world()
        grasp = self.problem.get("grasp", {})
        fingers = []
        for i in range(self.velocity.shape[1]):
            entry = grasp.get("fingers", [{}] * (i + 1))[i] if isinstance(grasp, dict) else {}
            fingers.append(
                {
                    "name": f"finger{i + 1}",
                    "mu": entry.get("mu"),
                    "position": xw[:, i].tolist(),
                    "contact_body": self.contacts_body[:, i].tolist(),
                    "velocity": self.velocity[:, i].tolist(),
                    "spin": self.spin[:, i].tolist(),
                    "normal_force": self.normal_force[:, i].tolist(),
                    "force": self.force[:, i].tolist(),
                    "moment": self.moment[:, i].tolist(),
                }
            )
        goal: dict[str, Any] = {}
        for key in ("yaw", "position", "heights", "contacts"):
            value = self.goal.get(key)
            if value is None:
                goal[key] = None
            elif key == "yaw":
                goal[key] = float(value)
            else:
                arr = np.asarray(value, dtype=float)
                goal[key] = _nulls(arr) if key in ("heights", "contacts") else arr.tolist()
        return {
            "format": FORMAT,
            "problem": self.problem,
            "t": self.t.tolist(),
            "object": {
                "position": self.position.tolist(),
                "yaw": self.yaw.tolist(),
                "twist": self.object_twist.tolist(),
            },
            "fingers": fingers,
            "support": {
                "force": self.support_force.tolist(),
                "wrench": self.support_wrench.tolist(),
            },
            "goal": goal,
            "objective": self.objective,
            "solver": self.solver,
        }

    def save(self, path: str | Path) -> Path:
        """Write the plan file atomically."""
        return atomic_write_text(path, json.dumps(self.to_dict(), allow_nan=False, indent=1))


def _nulls(arr: NDArray[np.float64]) -> list[Any]:
    """Rows (or entries) with a NaN as ``None``: a finger without that goal."""
    if arr.ndim == 1:
        return [None if not np.isfinite(v) else float(v) for v in arr]
    return [None if not np.all(np.isfinite(r)) else r.tolist() for r in arr]


def spatial_grasp_plan_from_dict(doc: dict[str, Any], where: str = "plan") -> SpatialGraspPlan:
    """Validate a ``planner.plan/1`` document of a spatial grasp plan and build the plan.

    Raises:
        InputError: Saying what is wrong and where (the grasp included: it must rebuild).
    """
    from .grasp_file import grasp_from_dict
    from .spatial_grasp import SpatialGrasp
    from .trajectory import field_readers

    need, array = field_readers(where)
    t = array(need(doc, "t", ""), "t", None)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise InputError(f"{where}: t", "not increasing", "N+1 increasing knot times [s]")
    N = t.size - 1
    problem = need(doc, "problem", "")
    try:
        grasp = grasp_from_dict(need(problem, "grasp", "problem."))
    except InputError as exc:
        raise InputError(f"{where}: problem.grasp", "not a valid grasp", str(exc)) from exc
    if not isinstance(grasp, SpatialGrasp):
        raise InputError(f"{where}: problem.grasp", "a planar grasp", "a spatial grasp")
    n = grasp.n_fingers
    obj = need(doc, "object", "")
    fingers = need(doc, "fingers", "")
    if not isinstance(fingers, list) or len(fingers) != n:
        raise InputError(f"{where}: fingers", type(fingers).__name__, f"a list of {n} fingers")
    shapes = {
        "contact_body": (N + 1, 3),
        "velocity": (N, 2),
        "spin": (N,),
        "normal_force": (N,),
        "force": (N, 2),
        "moment": (N,),
    }
    cols: dict[str, list[Any]] = {}
    for i, f in enumerate(fingers):
        w = f"fingers[{i}]."
        for key, shape in shapes.items():
            cols.setdefault(key, []).append(array(need(f, key, w), w + key, shape))
    support = need(doc, "support", "")
    goal = need(doc, "goal", "")
    goals: dict[str, Any] = {}
    for key, shape in (("yaw", ()), ("position", (2,)), ("heights", (n,)), ("contacts", (n, 3))):
        value = goal.get(key)
        if value is None:
            goals[key] = None
        elif key in ("heights", "contacts"):
            if not isinstance(value, list) or len(value) != n:
                raise InputError(f"{where}: goal.{key}", type(value).__name__, f"{n} entries")
            goals[key] = np.array(
                [
                    np.full(shape[1:], np.nan)
                    if v is None
                    else array(v, f"goal.{key}[{i}]", shape[1:])
                    for i, v in enumerate(value)
                ]
            )
        else:
            arr = array(value, f"goal.{key}", shape)
            goals[key] = float(arr) if key == "yaw" else arr
    return SpatialGraspPlan(
        t=t,
        position=array(need(obj, "position", "object."), "object.position", (N + 1, 3)),
        yaw=array(need(obj, "yaw", "object."), "object.yaw", (N + 1,)),
        contacts_body=np.stack(cols["contact_body"], 1),
        velocity=np.stack(cols["velocity"], 1),
        spin=np.stack(cols["spin"], 1),
        normal_force=np.stack(cols["normal_force"], 1),
        force=np.stack(cols["force"], 1),
        moment=np.stack(cols["moment"], 1),
        support_force=array(need(support, "force", "support."), "support.force", (N,)),
        support_wrench=array(need(support, "wrench", "support."), "support.wrench", (N, 3)),
        object_twist=array(need(obj, "twist", "object."), "object.twist", (N, 6)),
        goal=goals,
        problem=dict(problem),
        objective=doc.get("objective", {}) if isinstance(doc.get("objective"), dict) else {},
        solver=doc.get("solver", {}) if isinstance(doc.get("solver"), dict) else {},
    )
