"""Plan-to-goal for any planar grasp: ``Planner(grasp).plan(Goal(...))``.

The grasp (:class:`~planner.grasp.PlanarGrasp`: any outline, fingers of their own μ, f_n
and λ, a support, a constant load) becomes the NLP of :mod:`planner.nlp`, built once per
kind of goal and re-solved for each goal. A plan is found by one explicit route:

1. the goal is checked against what the grasp can reach at all (:mod:`planner.reachability`);
   an unreachable goal is refused at once, with the reason and what would make it reachable;
2. the initial guess is the grasp's motion under the fingertip velocities that would carry
   the object and its contacts to the goal along straight lines, rolled out through the
   NLP's own physics (:func:`planner.plan_rollout.rollout`): a physical motion that meets
   the first homotopy stage's constraints but for the goal, near the goal where the
   fingers can drive it;
3. the NLP is solved down the smoothing homotopy (the contacts' dissipation smoothed by ε,
   :data:`SMOOTHING`), each stage from the last one's solution;
4. where that fails, *shooting* (:mod:`planner.shooting`): one, two, then four constant
   fingertip motions whose rollout through the NLP's own physics ends at the goal, and the
   NLP solved from that feasible start at the last smoothing. A smoothing large enough to
   guide the solver moves sliding contacts by tenths of a millimetre, so contact goals are
   met better at the last one. Where the NLP stops short from there, the better feasible
   motion is kept and the plan says it is not proven optimal (``solver["optimal"]``);
   then the start re-aimed where the guess went, and the least-effort route;
5. if no stage sequence converges and the duration was not given, longer motions
   (:data:`LONGER`) are tried the same way, within the time budget;
6. the plan is re-simulated by the converged simulator on the grasp itself
   (:meth:`planner.plan.Plan.verify`) and returned only if it reaches every goal it states.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ._validation import finite_array, finite_scalar, positive_scalar
from .exceptions import InputError, PlanningError, SolverError
from .grasp import PlanarGrasp
from .grasp_file import grasp_to_dict
from .nlp import MM, OBJECTIVES, PlanNLP, build_plan_nlp
from .plan import Plan, solver_summary
from .plan_problem import PlanarPlanProblem
from .plan_rollout import rollout
from .reachability import check_reachable
from .shooting import shoot
from .spatial_grasp import SpatialGrasp

if TYPE_CHECKING:
    from .spatial_grasp_plan import SpatialGraspPlan

__all__ = ["LONGER", "SMOOTHING", "Goal", "Planner"]

log = logging.getLogger(__name__)

#: The homotopy's smoothings of the contacts' dissipation [m/s], first to last.
SMOOTHING = (3e-4, 3e-5, 3e-6)
#: The largest constraint violation (scaled: N, N·mm, mm) of an NLP point taken as feasible.
FEASIBLE = 1e-6
#: Durations tried after the first fails, as multiples of it (only when none was given).
LONGER = (2.0, 4.0)


@dataclass(frozen=True)
class Goal:
    """Where a plan must end; any combination of the parts, at least one.

    Args:
        rotation: The object's final orientation θ [rad], world frame, counter-clockwise
            (absolute: the grasp's initial θ is ``grasp.pose[2]``); for a spatial grasp on
            its support, the final turn about the vertical (yaw), seen from above.
        position: ``(x, y)`` the object's final origin [m], world frame.
        contacts: ``{finger index: point}`` final contact points in the object frame [m],
            ``(x, y)`` planar, ``(x, y, z)`` on a spatial object's surface; fingers not
            named end where the motion leaves them.
        heights: ``{finger index: z}`` final contact heights in the object frame [m]
            (spatial grasps).
    """

    rotation: float | None = None
    position: Any = None
    contacts: Mapping[int, Any] | None = None
    heights: Mapping[int, Any] | None = None

    def checked(self, n: int, dim: int = 2) -> Goal:
        """The goal with its values checked for ``n`` fingers of a ``dim``-D grasp (arrays
        as floats)."""
        rotation = None if self.rotation is None else finite_scalar("goal.rotation", self.rotation)
        position = None
        if self.position is not None:
            position = finite_array("goal.position", self.position)
            if position.shape != (2,):
                raise InputError("goal.position", self.position, "(x, y) [m], world frame")
        point = "(x, y)" if dim == 2 else "(x, y, z)"
        contacts = _per_finger(self.contacts, "goal.contacts", n, (dim,), f"{point} [m]")
        if self.heights is not None and dim == 2:
            raise InputError("goal.heights", dict(self.heights), "no heights: a planar grasp")
        heights = _per_finger(self.heights, "goal.heights", n, (), "z [m]")
        if rotation is None and position is None and contacts is None and heights is None:
            raise InputError(
                "goal", "Goal() with no part", "a rotation, a position, contacts or heights"
            )
        return Goal(rotation, position, contacts, heights)

    @property
    def fingers(self) -> tuple[int, ...]:
        """The fingers whose final contacts are goals, in order."""
        return tuple(sorted(self.contacts)) if self.contacts else ()

    @property
    def height_fingers(self) -> tuple[int, ...]:
        """The fingers whose final heights are goals, in order."""
        return tuple(sorted(self.heights)) if self.heights else ()


def _per_finger(
    values: Any, name: str, n: int, shape: tuple[int, ...], what: str
) -> dict[int, Any] | None:
    """``{finger index: value}`` checked: indices in ``0..n-1``, values finite of ``shape``."""
    if values is None:
        return None
    if not isinstance(values, Mapping) or not values:
        raise InputError(name, values, f"a non-empty {{finger index: {what}}}")
    out: dict[int, Any] = {}
    for key, value in values.items():
        if isinstance(key, bool) or not isinstance(key, (int, np.integer)) or not 0 <= key < n:
            raise InputError(name, key, f"finger indices 0..{n - 1}")
        arr = finite_array(f"{name}[{key}]", value)
        if arr.shape != shape:
            raise InputError(f"{name}[{key}]", value, what)
        out[int(key)] = arr if shape else float(arr)
    return out


class Planner:
    """Plans fingertip motions that bring a grasp to a goal, built once per kind of goal and
    re-solved for many.

    A :class:`~planner.spatial_grasp.SpatialGrasp` is planned by the same route on its own
    NLP (:class:`~planner.spatial_grasp_planner.SpatialGraspPlanner`, what
    ``Planner(spatial_grasp)`` returns).

    Args:
        grasp: The object, fingers, support and load, at the motion's start (the fingers'
            prescribed motions are not used): a :class:`~planner.grasp.PlanarGrasp` or a
            :class:`~planner.spatial_grasp.SpatialGrasp` on a support.
        knots: Number of intervals ``N`` of the plan (its controls are held over each).
        objective: ``"nrb"`` (the weighted NRB norm: the least wasted sliding; default),
            ``"slip"``, ``"effort"`` or ``"time"``, as :func:`planner.nlp.build_plan_nlp`.
        max_speed: Largest fingertip speed [m/s] (default: 3 times the grasp's fastest
            prescribed fingertip, or 0.02 m/s where none moves).
        allow_spin: Whether the fingertips may spin (their spin rates become controls).
        max_spin: Largest spin rate [rad/s] when they may.
        margin: Contacts stay this far inside the outline [m].
        time_limit: The plan's time budget [s]: no solve starts after it, and each is capped
            at it.
    """

    #: The grasp this planner takes, and its planning problem (the spatial planner's own).
    _GRASP: type = PlanarGrasp
    _PROBLEM: Any = PlanarPlanProblem

    def __new__(cls, grasp: Any = None, *args: Any, **kwargs: Any) -> Planner:
        # A spatial grasp gets the spatial route (planner.spatial_grasp_planner).
        if cls is Planner and isinstance(grasp, SpatialGrasp):
            from .spatial_grasp_planner import SpatialGraspPlanner

            return super().__new__(SpatialGraspPlanner)
        return super().__new__(cls)

    def __init__(
        self,
        grasp: PlanarGrasp,
        *,
        knots: int = 20,
        objective: str = "nrb",
        max_speed: float | None = None,
        allow_spin: bool = False,
        max_spin: float = 1.0,
        margin: float = 0.5e-3,
        time_limit: float = 60.0,
    ) -> None:
        if not isinstance(grasp, self._GRASP):
            raise InputError("grasp", type(grasp).__name__, f"a {self._GRASP.__name__}")
        if isinstance(knots, bool) or not isinstance(knots, int) or not 2 <= knots <= 2000:
            raise InputError("knots", knots, "an integer in 2..2000")
        if not isinstance(objective, str) or objective not in OBJECTIVES:
            raise InputError("objective", objective, f"one of {', '.join(OBJECTIVES)}")
        if max_speed is None:
            fastest = max(
                (
                    float(np.max(np.linalg.norm(f.motion.twists[:, :2], axis=1), initial=0.0))
                    for f in grasp.fingers
                ),
                default=0.0,
            )
            max_speed = 3.0 * fastest if fastest > 0 else 0.02
        self.grasp = grasp
        self.knots = knots
        self.objective = objective
        self.time_limit = positive_scalar("time_limit", time_limit)
        self.problem = self._PROBLEM.from_grasp(
            grasp, max_speed=max_speed, allow_spin=allow_spin, max_spin=max_spin, margin=margin
        )
        self._nlps: dict[Any, Any] = {}

    # --- building ------------------------------------------------------------------------------

    def nlp(self, goal: Goal, objective: str | None = None) -> PlanNLP:
        """The NLP for this kind of goal and ``objective`` (default: the planner's), built on
        first use, then kept."""
        goal = goal.checked(self.problem.n_contacts)
        objective = self.objective if objective is None else objective
        key = (goal.rotation is not None, goal.position is not None, goal.fingers, objective)
        if key not in self._nlps:
            log.info("building the plan NLP (%d intervals, %s) ...", self.knots, objective)
            self._nlps[key] = build_plan_nlp(
                self.problem,
                self.knots,
                objective=objective,
                rotation_goal=key[0],
                translation_goal=key[1],
                contact_goal=key[2],
                solver_options={"ipopt.max_wall_time": self.time_limit},
            )
        return self._nlps[key]

    # --- planning ------------------------------------------------------------------------------

    def plan(
        self, goal: Goal, *, duration: float | None = None, verify: bool = True
    ) -> Plan | SpatialGraspPlan:
        """A verified plan that reaches ``goal`` (a :class:`~planner.plan.Plan`; a
        :class:`~planner.spatial_grasp_plan.SpatialGraspPlan` for a spatial grasp).

        Args:
            goal: Where the motion must end.
            duration: Length of the motion [s] (default: twice the time the straight-line
                motion to the goal takes at the largest fingertip speed, at least 1 s; then
                :data:`LONGER` times that if no motion that long is found).
            verify: Re-simulate and refuse a plan that does not reach its goal (default;
                keep it on).

        Raises:
            InputError: A bad goal or duration (named).
            PlanningError: The goal cannot be reached (with the reason, before any solve),
                or no verified plan was found within the time budget (with the solver's
                status and worst constraint).
        """
        start = time.perf_counter()
        goal = self._reachable(goal)
        nlp = self.nlp(goal)
        if duration is None:
            base = self._default_duration(goal)
            durations = [base, *(base * f for f in LONGER)]
        else:
            durations = [positive_scalar("duration", duration)]
        raw: dict[str, Any] = {}
        failures: list[str] = []
        for T in durations:
            if time.perf_counter() - start > self.time_limit:
                failures.append(f"the time budget ({self.time_limit:g} s) ran out")
                break
            log.info("planning a %.3g s motion ...", T)
            solved = False
            for raw in self._attempts(nlp, goal, T, start):
                if not raw.get("success"):
                    continue
                solved = True
                plan = self._plan_of(nlp, raw, goal, T)
                if not verify:
                    return plan
                check = plan.verify()
                if check.ok:
                    return dataclasses.replace(plan, verification=check)
                log.info("the re-simulation missed the goal: the next start ...")
            if solved:
                failures.append(f"{T:.3g} s: planned, but the re-simulation missed the goal")
            else:
                failures.append(f"{T:.3g} s: {raw.get('status')}")
        raise PlanningError(
            "the planner found no verified motion to the goal (" + "; ".join(failures) + ")",
            status=str(raw.get("status", "not solved")),
            worst_violation=float(raw.get("worst_violation", np.nan)),
            worst_constraint=str(raw.get("worst_constraint", "")),
        )

    def _reachable(self, goal: Goal) -> Goal:
        """The goal checked, refused at once where the grasp cannot reach it
        (:mod:`planner.reachability`)."""
        goal = goal.checked(self.problem.n_contacts)
        check_reachable(self.grasp, self.problem, goal)
        return goal

    def _attempts(self, nlp: Any, goal: Goal, T: float, start: float) -> Iterator[dict[str, Any]]:
        """The route's starts for a motion of ``T`` [s], in order (see the module
        docstring): each one's raw solution, the next tried only where the caller asks
        (the last failed, or its plan missed the goal on re-simulation)."""
        ends = _goal_pose(self.problem, goal), _goal_contacts(self.problem, goal)
        pose_g, contacts_g = ends[0].copy(), ends[1].copy()
        initial, reached = self._guess(nlp, pose_g, contacts_g, T)
        yield self._homotopy(nlp, goal, T, initial, start)
        log.info("shooting: piecewise-constant motions to the goal ...")
        yield self._shoot_and_polish(nlp, goal, T, initial["U"], start)
        free = _free_parts(goal, self.problem.n_contacts)
        if free and reached is not None:
            # The goal leaves parts free: aim the straight lines at where the first
            # guess's motion took them instead of where they started.
            log.info("a second start, aimed where the first guess's motion went ...")
            pose_r, contacts_r = reached
            pose_g[free["pose"]] = pose_r[free["pose"]]
            contacts_g[free["contacts"]] = contacts_r[free["contacts"]]
            initial, _ = self._guess(nlp, pose_g, contacts_g, T)
            yield self._homotopy(nlp, goal, T, initial, start)
        if self.objective != "effort":
            # The least-effort motion to the same goal is the better-conditioned problem:
            # solved first, it starts the planner's own objective at the last smoothing.
            log.info("a third start, from the least-effort motion to the goal ...")
            effort = self.nlp(goal, "effort")
            first = self._homotopy(effort, goal, T, self._guess(effort, *ends, T)[0], start)
            if first.get("success"):
                yield self._homotopy(nlp, goal, T, first["arrays"], start, SMOOTHING[-1:])

    def _nlp_arguments(self, goal: Goal) -> tuple[float, dict[str, Any]]:
        """The goal as the NLP's arguments: the final rotation [rad] (0 where free) and the
        keyword goals of :meth:`planner.nlp.PlanNLP.solve`."""
        return _nlp_goal(self.problem, goal)

    def _default_duration(self, goal: Goal) -> float:
        """Twice the straight-line motion's time at the largest speed, at least 1 s [s]."""
        ends = _goal_pose(self.problem, goal), _goal_contacts(self.problem, goal)
        path = _straight_path(self.problem, *ends, np.linspace(0.0, 1.0, 65))
        travel = np.sum(np.linalg.norm(np.diff(path, axis=0), axis=-1), axis=0)
        return max(1.0, 2.0 * float(np.max(travel)) / self.problem.max_speed)

    def _homotopy(
        self,
        nlp: Any,
        goal: Goal,
        T: float,
        initial: dict[str, Any],
        start: float,
        stages: tuple[float, ...] = SMOOTHING,
    ) -> dict[str, Any]:
        """The NLP solved down ``stages`` (smoothings [m/s]), each from the last one's
        solution; no stage starts after the time budget."""
        raw: dict[str, Any] = {"success": False, "status": "time budget spent"}
        multipliers = None
        total, iterations = 0.0, 0
        solved: dict[str, Any] | None = None
        for k, eps in enumerate(stages):
            if time.perf_counter() - start > self.time_limit:
                break
            log.info("homotopy stage %d of %d (smoothing %.0e m/s)", k + 1, len(stages), eps)
            try:
                theta, ends = self._nlp_arguments(goal)
                raw = nlp.solve(
                    theta,
                    T,
                    **ends,
                    initial=initial,
                    multipliers=multipliers,
                    smoothing=eps,
                    warm_start=multipliers is not None,
                    loose=True,
                )
            except SolverError as exc:
                raw = {"success": False, "status": str(exc)}
                break
            total += raw["solve_time_s"]
            iterations += max(raw["iterations"], 0)
            raw["smoothing"] = eps
            if raw["success"]:
                solved = raw
            elif k == 0:
                break  # a first stage that fails has started badly
            initial, multipliers = raw["arrays"], (raw["lam_x"], raw["lam_g"])
        out = {**raw, "solve_time_s": total, "iterations": iterations}
        if not raw.get("success") and solved is not None:
            out["solved_stage"] = solved  # the last stage that solved (a coarser smoothing)
        return out

    def _shoot_and_polish(
        self, nlp: Any, goal: Goal, T: float, controls: NDArray[np.float64], start: float
    ) -> dict[str, Any]:
        """A motion to the goal by shooting (:func:`planner.shooting.shoot`), then the NLP
        solved from it at the last smoothing. Where that solve stops short, the better of its
        last point (if feasible) and the shot is kept, marked not optimal (status
        ``Feasible_Not_Optimal``, with the NLP's own as ``nlp_status`` and the shot's goal
        error [mm, scaled] as ``shot_goal_error_mm``)."""
        eps = SMOOTHING[-1]
        t0 = time.perf_counter()
        shot = shoot(nlp, goal, T, controls, smoothing=eps, deadline=start + self.time_limit)
        if shot is None:
            return {"success": False, "status": "shooting found no motion to the goal"}
        log.info(
            "shooting reached the goal with %d piece(s), %d rollouts", shot.pieces, shot.rollouts
        )
        theta, ends = self._nlp_arguments(goal)
        raw = nlp.solve(theta, T, initial=shot.arrays, smoothing=eps, loose=True, **ends)
        raw["solve_time_s"] = time.perf_counter() - t0
        if raw["success"]:
            return raw
        f_shot, _, _ = nlp.evaluate(shot.arrays, nlp.parameters(theta, T, smoothing=eps, **ends))
        polished = raw["worst_violation"] <= FEASIBLE and raw["f"] <= f_shot
        return {
            **raw,
            "arrays": raw["arrays"] if polished else shot.arrays,
            "f": raw["f"] if polished else f_shot,
            "success": True,
            "optimal": False,
            "status": "Feasible_Not_Optimal",
            "nlp_status": raw["status"],
            "shot_goal_error_mm": shot.error,
        }

    def _guess(
        self,
        nlp: PlanNLP,
        pose_g: NDArray[np.float64],
        contacts_g: NDArray[np.float64],
        T: float,
    ) -> tuple[dict[str, NDArray[np.float64]], Any]:
        """The motion under the fingertip velocities that would carry the object to ``pose_g``
        and the contacts to ``contacts_g`` along straight lines, rolled out through the NLP's
        own physics at the homotopy's first smoothing (so that it satisfies that stage's
        dynamics and equilibrium): the NLP's initial guess (scaled arrays) and its final
        ``(pose, contacts)`` (``None`` where the grasp let go on the way)."""
        p, N = self.problem, nlp.knots
        knots = _straight_path(p, pose_g, contacts_g, np.linspace(0.0, 1.0, N + 1))
        velocity = np.diff(knots, axis=0) / (T / N)  # (N, n, 2) [m/s, world]
        speed = np.linalg.norm(velocity, axis=-1, keepdims=True)
        velocity = velocity * np.minimum(1.0, 0.9 * p.max_speed / np.maximum(speed, 1e-300))
        U = np.vstack([(velocity.reshape(N, -1) * MM).T, np.zeros((p.n_spin, N))])
        try:
            guess = rollout(nlp, U, T, SMOOTHING[0])
        except SolverError:  # the grasp lets go on the way: start from rest instead
            X = np.tile(
                np.r_[np.asarray(p.pose[:2]) * MM, p.pose[2], p.contacts_body.reshape(-1) * MM],
                (N + 1, 1),
            ).T
            return {
                "X": X,
                "U": U,
                "V": np.zeros((3, 4 * N)),
                "H": np.zeros((3, N)),
                "T": np.array([[T if nlp.objective == "time" else 0.0]]),
            }, None
        end = guess["X"][:, -1]
        reached = (np.r_[end[:2] / MM, end[2]], end[3:].reshape(-1, 2) / MM)
        return guess, reached

    def _plan_of(self, nlp: PlanNLP, raw: dict[str, Any], goal: Goal, T: float) -> Plan:
        """The plan of a raw solution, its wrenches from the NLP's own physics."""
        a = raw["arrays"]
        p = self.problem
        n, N = p.n_contacts, nlp.knots
        X, U, V = a["X"], a["U"], a["V"]
        if nlp.objective == "time":
            T = float(a["T"][0, 0])
        controls = nlp.split_controls(U)
        pose = np.column_stack([X[0] / MM, X[1] / MM, X[2]])
        eps = raw.get("smoothing", SMOOTHING[-1]) * MM
        wrench = np.stack(
            [nlp.contact_wrenches(X[:, k], U[:, k], V[:, 4 * k], eps).full()[:n] for k in range(N)]
        )  # (N, n, 3) object frame [N, N, N·mm]
        c, s = np.cos(pose[:N, 2])[:, None], np.sin(pose[:N, 2])[:, None]
        force = np.stack(
            [c * wrench[..., 0] - s * wrench[..., 1], s * wrench[..., 0] + c * wrench[..., 1]], -1
        )
        contacts_goal = np.full((n, 2), np.nan)
        for i, point in (goal.contacts or {}).items():
            contacts_goal[i] = point
        V1 = V[:, ::4].T
        return Plan(
            t=np.linspace(0.0, T, N + 1),
            pose=pose,
            contacts_body=(X[3:].T / MM).reshape(N + 1, n, 2),
            velocity=(controls["velocity"].T / MM).reshape(N, n, 2),
            spin=controls["spin"].T if p.allow_spin else np.zeros((N, n)),
            normal_force=np.tile(p.fn, (N, 1)),
            force=force,
            moment=wrench[..., 2] / MM,
            object_twist=np.column_stack([V1[:, :2] / MM, V1[:, 2]]),
            mu=p.mu.copy(),
            lam=p.lam.copy(),
            goal={
                "theta": goal.rotation,
                "contacts": contacts_goal if goal.contacts else None,
                "position": goal.position,
            },
            problem={"name": p.name, "parameters": {}, "grasp": grasp_to_dict(self.grasp)},
            objective={"name": nlp.objective, "value": raw["f"]},
            solver=solver_summary(
                raw,
                nlp,
                optimal=bool(raw.get("optimal", True)),
                **{k: raw[k] for k in ("nlp_status", "shot_goal_error_mm") if k in raw},
            ),
        )


def _free_parts(goal: Goal, n: int) -> dict[str, NDArray[np.bool_]]:
    """Which pose entries ``(x, y, θ)`` and which fingers' contacts the goal leaves free
    (empty if none)."""
    pose = np.array([goal.position is None] * 2 + [goal.rotation is None])
    contacts = np.array([i not in (goal.contacts or {}) for i in range(n)])
    return {"pose": pose, "contacts": contacts} if pose.any() or contacts.any() else {}


def _nlp_goal(p: PlanarPlanProblem, goal: Goal) -> tuple[float, dict[str, Any]]:
    """The goal as the NLP's arguments: the final rotation [rad] (0 where free) and the
    contact and position goals [m]."""
    theta = 0.0 if goal.rotation is None else float(goal.rotation)
    contacts = _goal_contacts(p, goal) if goal.fingers else None
    return theta, {"contacts_goal": contacts, "position_goal": goal.position}


def _goal_pose(p: PlanarPlanProblem, goal: Goal) -> NDArray[np.float64]:
    """The goal's final pose, the start's where the goal leaves a part free."""
    pose = np.array(p.pose, dtype=float)
    if goal.position is not None:
        pose[:2] = goal.position
    if goal.rotation is not None:
        pose[2] = goal.rotation
    return pose


def _goal_contacts(p: PlanarPlanProblem, goal: Goal) -> NDArray[np.float64]:
    """``(n, 2)`` the goal's final contacts, the start's for fingers it leaves free [m]."""
    contacts = np.array(p.contacts_body, dtype=float)
    for i, point in (goal.contacts or {}).items():
        contacts[i] = point
    return contacts


def _straight_path(
    p: PlanarPlanProblem,
    pose_goal: NDArray[np.float64],
    contacts_goal: NDArray[np.float64],
    fractions: NDArray[np.float64],
) -> NDArray[np.float64]:
    """``(m, n, 2)`` the fingertips' world positions along straight lines in pose and in
    contact points, at ``fractions`` of the way [m]."""
    pose0, c0 = np.asarray(p.pose, dtype=float), np.asarray(p.contacts_body, dtype=float)
    f = fractions[:, None]
    pose = pose0 + f * (pose_goal - pose0)
    contacts = c0 + fractions[:, None, None] * (contacts_goal - c0)
    cos, sin = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
    x = pose[:, None, 0] + cos * contacts[..., 0] - sin * contacts[..., 1]
    y = pose[:, None, 1] + sin * contacts[..., 0] + cos * contacts[..., 1]
    return np.stack([x, y], -1)
