"""Spatial plans: the hemi-ellipsoid's planned motion, its re-simulation and its file.

A :class:`SpatialPlan` holds the knots of a planned motion of the hemi-ellipsoid on its lifter
(:mod:`planner.spatial_nlp`) and the fingertip controls held over each interval, in the
contacts' frames. :meth:`SpatialPlan.verify` replays those controls with the converged
simulator (:func:`planner.spatial.simulate_hemi_ellipsoid` with a
:class:`~planner.spatial.FingertipSchedule`) and reports how far the motion lands from the
plan and the goal.

**The file** is ``planner.plan/1`` (:mod:`planner.plan`) extended for a spatial object:
``"object": {"pose": [[x, y, yaw], ...]}`` (N+1; the object's horizontal position [m] and its
turn about the vertical [rad], counter-clockwise seen from above, world frame) with
``"z"`` (N+1, the height of its base [m]); per finger, ``"position"`` (N+1 × [x, y, z], the
contact point in the world [m]), ``"height"`` and ``"azimuth"`` (N+1, the contact's place on
the surface, object frame [m, rad]), ``"velocity"`` (N × [u_l, u_m], the fingertip velocity
held over each interval in its contact frame [m/s]), ``"spin"`` (N, [rad/s]),
``"normal_force"`` (N, [N]), ``"force"`` (N × [f_l, f_m], the friction force of the finger on
the object in its contact frame at the interval's start [N]) and ``"moment"`` (N, [N·m]);
``"support"``: ``"force"`` (N, the lifter's normal force [N]) and ``"wrench"`` (N × 3, its
friction wrench in its frame); ``"goal"``: ``"yaw"`` [rad] and ``"heights"`` [m].
"""

from __future__ import annotations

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
from .plan import FORMAT

log = logging.getLogger(__name__)

__all__ = ["SpatialPlan", "SpatialVerification", "load_spatial_plan", "spatial_plan_from_dict"]


@dataclass(frozen=True)
class SpatialVerification:
    """Replay of a spatial plan's controls with the converged simulator.

    Attributes:
        yaw_error: ``|replayed final yaw − goal yaw|`` [rad].
        contact_error: Largest distance between replayed and planned contact points on the
            object over all knots [m].
        height_error: Largest ``|replayed − goal|`` final contact height [m].
        max_residual: Largest contact-condition residual of the replay.
        termination: Why the replay stopped.
        ok: Within the tolerances (0.1°, 0.2 mm) with the replay run to the plan's end.
    """

    yaw_error: float
    contact_error: float
    height_error: float
    max_residual: float
    termination: str
    ok: bool


@dataclass(frozen=True)
class SpatialPlan:
    """A planned motion of the hemi-ellipsoid with ``N`` intervals and ``n`` fingers (SI).

    Attributes:
        t: ``(N+1,)`` knot times [s].
        pose: ``(N+1, 3)`` ``(x [m], y [m], yaw [rad])`` of the object, world frame.
        base_height: ``(N+1,)`` height of the object's base (the lifter's travel) [m].
        heights, azimuths: ``(N+1, n)`` the contacts' places on the surface [m, rad].
        velocity: ``(N, n, 2)`` fingertip velocities ``(u_l, u_m)`` in the contact frames,
            held over each interval [m/s].
        spin: ``(N, n)`` fingertip spin rates [rad/s].
        normal_force: ``(N, n)`` [N].
        force: ``(N, n, 2)`` friction force of each finger on the object, contact frame, at
            each interval's start [N].
        moment: ``(N, n)`` moment of each finger about its contact normal [N·m].
        support_force: ``(N,)`` the lifter's normal force [N].
        support_wrench: ``(N, 3)`` the lifter's friction wrench, its frame [N, N, N·m].
        object_twist: ``(N, 6)`` the object's twist ``(v, ω)`` in its frame at each
            interval's start [m/s, rad/s].
        goal: ``yaw`` [rad] and ``heights`` [m].
        problem: Name and parameters (``problem`` and ``setup`` of the simulation).
        objective, solver, verification: As in :class:`planner.plan.Plan`.
    """

    t: NDArray[np.float64]
    pose: NDArray[np.float64]
    base_height: NDArray[np.float64]
    heights: NDArray[np.float64]
    azimuths: NDArray[np.float64]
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
    verification: SpatialVerification | None = field(default=None, compare=False)

    @property
    def knots(self) -> int:
        """Number of intervals ``N``."""
        return int(self.velocity.shape[0])

    def __repr__(self) -> str:
        """One line, as :class:`planner.plan.Plan`'s."""
        from .plan import plan_repr

        goal = []
        if self.goal.get("yaw") is not None:
            goal.append(f"yaw = {np.degrees(float(self.goal['yaw'])):+.3f}°")
        if self.goal.get("heights") is not None:
            mm = ", ".join(f"{float(h) * 1e3:.3g}" for h in np.ravel(self.goal["heights"]))
            goal.append(f"heights {mm} mm")
        return plan_repr(self, "SpatialPlan", f"{self.velocity.shape[1]} fingers", goal)

    def problem_and_setup(self) -> tuple[Any, Any]:
        """The :class:`~planner.problems.hemi_ellipsoid.HemiEllipsoid` and
        :class:`~planner.spatial.HemiEllipsoidSetup` the plan was made for."""
        from .problems import hemi_ellipsoid
        from .spatial import HemiEllipsoidSetup

        params = self.problem.get("parameters", {})
        return hemi_ellipsoid.make(**params["problem"]), HemiEllipsoidSetup(**params["setup"])

    def contact_points(self) -> NDArray[np.float64]:
        """``(N+1, n, 3)`` contact points in the object frame [m]."""
        problem, _ = self.problem_and_setup()
        return np.asarray(problem.surface.point_at(self.heights, self.azimuths))

    def contacts_world(self) -> NDArray[np.float64]:
        """``(N+1, n, 3)`` contact (fingertip) points in the world [m]."""
        body = self.contact_points()
        c, s = np.cos(self.pose[:, 2]), np.sin(self.pose[:, 2])
        x = c[:, None] * body[..., 0] - s[:, None] * body[..., 1] + self.pose[:, None, 0]
        y = s[:, None] * body[..., 0] + c[:, None] * body[..., 1] + self.pose[:, None, 1]
        return np.stack([x, y, body[..., 2] + self.base_height[:, None]], -1)

    def verify(
        self,
        *,
        yaw_tol: float = np.radians(0.1),
        contact_tol: float = 0.2e-3,
        rtol: float = 1e-9,
    ) -> SpatialVerification:
        """Replay the plan's controls with the converged simulator.

        Args:
            yaw_tol: Accepted final-yaw error [rad] (default 0.1°).
            contact_tol: Accepted contact deviation from the plan at any knot [m] (0.2 mm).
            rtol: The simulator's relative tolerance.
        """
        from .spatial import FingertipSchedule, simulate_hemi_ellipsoid

        positive_scalar("yaw_tol", yaw_tol)
        positive_scalar("contact_tol", contact_tol)
        rtol = positive_scalar("rtol", rtol)
        if rtol >= 1.0:
            raise InputError("rtol", rtol, "a relative tolerance in (0, 1)")
        problem, setup = self.problem_and_setup()
        schedule = FingertipSchedule(self.t, self.velocity, self.spin)
        log.info("re-simulating the plan with the converged simulator ...")
        try:
            tr = simulate_hemi_ellipsoid(problem, setup, rtol=rtol, schedule=schedule)
        except (LoadNotHeldError, SolverError) as exc:  # the replay itself says no
            inf = float("inf")
            return SpatialVerification(inf, inf, inf, inf, f"replay stopped: {exc}", False)
        q = tr.quaternion
        yaw = 2.0 * np.arctan2(q[:, 3], q[:, 0])
        at_knots = np.searchsorted(tr.t, self.t - 1e-12)
        finished = tr.termination == "end of schedule"
        if finished:
            points = problem.surface.point_at(tr.heights[at_knots], tr.azimuths[at_knots])
            contact_error = float(np.max(np.linalg.norm(points - self.contact_points(), axis=-1)))
            yaw_error = abs(float(yaw[-1]) - float(self.goal["yaw"]))
            height_error = float(np.max(np.abs(tr.heights[-1] - self.goal["heights"])))
        else:
            contact_error = yaw_error = height_error = float("inf")
        residual = tr.max_residual()
        ok = (
            finished
            and yaw_error <= yaw_tol
            and contact_error <= contact_tol
            and height_error <= contact_tol
            and residual < 1e-6
        )
        return SpatialVerification(
            yaw_error, contact_error, height_error, residual, tr.termination, bool(ok)
        )

    # --- the file ------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The ``planner.plan/1`` document for a spatial plan (see the module docstring)."""
        xw = self.contacts_world()
        fingers = []
        problem, setup = self.problem_and_setup()
        for i in range(self.velocity.shape[1]):
            fingers.append(
                {
                    "name": f"finger{i + 1}",
                    "mu": float(setup.mu),
                    "lam": float(problem.lam),
                    "position": xw[:, i].tolist(),
                    "height": self.heights[:, i].tolist(),
                    "azimuth": self.azimuths[:, i].tolist(),
                    "velocity": self.velocity[:, i].tolist(),
                    "spin": self.spin[:, i].tolist(),
                    "normal_force": self.normal_force[:, i].tolist(),
                    "force": self.force[:, i].tolist(),
                    "moment": self.moment[:, i].tolist(),
                }
            )
        return {
            "format": FORMAT,
            "problem": self.problem,
            "t": self.t.tolist(),
            "object": {
                "pose": self.pose.tolist(),
                "z": self.base_height.tolist(),
                "twist": self.object_twist.tolist(),
            },
            "fingers": fingers,
            "support": {
                "force": self.support_force.tolist(),
                "wrench": self.support_wrench.tolist(),
            },
            "goal": {
                "yaw": float(self.goal["yaw"]),
                "heights": np.asarray(self.goal["heights"]).tolist(),
            },
            "objective": self.objective,
            "solver": self.solver,
        }

    def save(self, path: str | Path) -> Path:
        """Write the plan file atomically."""
        return atomic_write_text(path, json.dumps(self.to_dict(), allow_nan=False, indent=1))


def load_spatial_plan(path: str | Path) -> SpatialPlan:
    """Read and validate a spatial plan file.

    Raises:
        InputError: Saying what is wrong and where.
    """
    from .trajectory import read_json_document

    return spatial_plan_from_dict(read_json_document(path, FORMAT), str(path))


def spatial_plan_from_dict(doc: dict[str, Any], where: str = "plan") -> SpatialPlan:
    """Validate a ``planner.plan/1`` document of a spatial plan and build the plan.

    Raises:
        InputError: Saying what is wrong and where.
    """
    from .trajectory import field_readers

    need, array = field_readers(where)
    t = array(need(doc, "t", ""), "t", None)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0) or t[0] != 0.0:
        raise InputError(f"{where}: t", "not increasing from 0", "N+1 increasing knot times [s]")
    N = t.size - 1
    obj = need(doc, "object", "")
    fingers = need(doc, "fingers", "")
    if not isinstance(fingers, list) or len(fingers) < 3:
        raise InputError(f"{where}: fingers", type(fingers).__name__, "a list of >= 3 fingers")
    cols: dict[str, list[Any]] = {}
    shapes = {
        "height": (N + 1,),
        "azimuth": (N + 1,),
        "velocity": (N, 2),
        "spin": (N,),
        "normal_force": (N,),
        "force": (N, 2),
        "moment": (N,),
    }
    for i, f in enumerate(fingers):
        w = f"fingers[{i}]."
        for key, shape in shapes.items():
            cols.setdefault(key, []).append(array(need(f, key, w), w + key, shape))
    support = need(doc, "support", "")
    goal = need(doc, "goal", "")
    n = len(fingers)
    problem = doc.get("problem")
    parameters = problem.get("parameters") if isinstance(problem, dict) else None
    if not isinstance(parameters, dict) or not {"problem", "setup"} <= set(parameters):
        raise InputError(
            f"{where}: problem.parameters", "missing", "an object with 'problem' and 'setup'"
        )
    _check_parameters(parameters, where)
    return SpatialPlan(
        t=t,
        pose=array(need(obj, "pose", "object."), "object.pose", (N + 1, 3)),
        base_height=array(need(obj, "z", "object."), "object.z", (N + 1,)),
        heights=np.stack(cols["height"], 1),
        azimuths=np.stack(cols["azimuth"], 1),
        velocity=np.stack(cols["velocity"], 1),
        spin=np.stack(cols["spin"], 1),
        normal_force=np.stack(cols["normal_force"], 1),
        force=np.stack(cols["force"], 1),
        moment=np.stack(cols["moment"], 1),
        support_force=array(need(support, "force", "support."), "support.force", (N,)),
        support_wrench=array(need(support, "wrench", "support."), "support.wrench", (N, 3)),
        object_twist=array(need(obj, "twist", "object."), "object.twist", (N, 6)),
        goal={
            "yaw": float(array(need(goal, "yaw", "goal."), "goal.yaw", ())),
            "heights": array(need(goal, "heights", "goal."), "goal.heights", (n,)),
        },
        problem=dict(problem) if isinstance(problem, dict) else {},
        objective=doc.get("objective", {}) if isinstance(doc.get("objective"), dict) else {},
        solver=doc.get("solver", {}) if isinstance(doc.get("solver"), dict) else {},
    )


def _check_parameters(parameters: dict[str, Any], where: str) -> None:
    """The problem and setup must rebuild: they are what a replay simulates."""
    from .problems import hemi_ellipsoid
    from .spatial import HemiEllipsoidSetup

    try:
        hemi_ellipsoid.make(**parameters["problem"])
        HemiEllipsoidSetup(**parameters["setup"])
    except (TypeError, InputError) as exc:
        raise InputError(
            f"{where}: problem.parameters", "not a valid hemi-ellipsoid problem", str(exc)
        ) from exc
