"""Plan-to-goal for the thesis' hemi-ellipsoid: build the NLP once, plan goals, verify each.

    planner = HemiEllipsoidPlanner(knots=25)
    plan = planner.plan(yaw=np.radians(-30), heights=0.02)   # turn 30° clockwise, contacts at 2 cm

Every plan returned has passed :meth:`planner.spatial_plan.SpatialPlan.verify`: its fingertip
controls, replayed by the converged simulator, turn the object to the goal within 0.1° with
the contacts within 0.2 mm of the plan. Anything else raises
:class:`~planner.exceptions.PlanningError`.
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import finite_array, finite_scalar, positive_scalar
from .exceptions import InputError, PlanningError
from .nlp import MM
from .plan import solver_summary
from .plan_solver_options import IPOPT_MONOTONE_OPTIONS
from .spatial import HemiEllipsoidSetup, SpatialTrajectory, simulate_hemi_ellipsoid
from .spatial_nlp import HemiPlanNLP, HemiPlanProblem, build_hemi_plan_nlp
from .spatial_plan import SpatialPlan

__all__ = ["HemiEllipsoidPlanner"]


class HemiEllipsoidPlanner:
    """Plans for the hemi-ellipsoid on its lifter, built once, solved many times.

    Args:
        problem: The :class:`planner.problems.hemi_ellipsoid.HemiEllipsoid` (default: the
            thesis').
        setup: Friction, lifter and mass (:class:`planner.spatial.HemiEllipsoidSetup`).
        knots: Number of intervals ``N``.
        objective: ``"effort"`` (default), ``"nrb"``, ``"slip"``, ``"time"`` or weights
            (:func:`planner.spatial_nlp.objective_weights`). Not ``"nrb"`` by default, as
            for the card: on the hemi-ellipsoid the three fingertips translating together
            are a rigid motion, so a whole family of motions has zero NRB cost and IPOPT
            stalls on that flat valley; the effort objective picks one smooth motion.
        allow_spin: Whether fingertips may spin about their contact normals.
        solver: CasADi NLP solver name.
        max_speed: Largest fingertip speed [m/s] (default 3× the problem's ``v``).
        height_bounds: ``(lowest, highest)`` contact heights allowed [m].
    """

    #: Smoothing homotopy [m/s] (as :attr:`planner.planning.CardPlanner.SMOOTHING`).
    SMOOTHING = (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6)

    #: IPOPT's options for the last start, the simulator's guess again under the monotone
    #: barrier rule, where every other start failed (which goals do turns on the machine's
    #: rounding: :data:`planner.plan_solver_options.IPOPT_MONOTONE_OPTIONS`).
    MONOTONE_OPTIONS = IPOPT_MONOTONE_OPTIONS

    def __init__(
        self,
        problem: Any = None,
        setup: HemiEllipsoidSetup | None = None,
        *,
        knots: int = 25,
        objective: str | dict[str, float] = "effort",
        allow_spin: bool = False,
        solver: str = "ipopt",
        max_speed: float | None = None,
        height_bounds: tuple[float, float] | None = None,
    ) -> None:
        from .problems import hemi_ellipsoid

        self.problem = HemiPlanProblem(
            problem=hemi_ellipsoid.make() if problem is None else problem,
            setup=HemiEllipsoidSetup() if setup is None else setup,
            height_bounds=height_bounds,
            max_speed=max_speed,
            allow_spin=allow_spin,
        )
        self.nlp: HemiPlanNLP = build_hemi_plan_nlp(
            self.problem, knots, objective=objective, solver=solver
        )
        # Built on first use (see MONOTONE_OPTIONS), from the NLP it was built for.
        self._monotone: HemiPlanNLP | None = None
        self._monotone_of: HemiPlanNLP | None = None
        self._thesis: SpatialTrajectory | None = None
        self._last: dict[str, Any] | None = None
        self._failed: dict[str, Any] = {}

    def plan(
        self,
        yaw: float,
        heights: ArrayLike,
        *,
        duration: float | None = None,
        warm: bool = True,
        verify: bool = True,
    ) -> SpatialPlan:
        """Plan a motion to a goal and verify it.

        Args:
            yaw: Final turn of the object about the vertical [rad], counter-clockwise seen
                from above (the thesis' motion turns it clockwise: negative).
            heights: Final contact heights on the surface [m], one for all fingers or one
                per finger.
            duration: Length of the motion [s] (default: the time the thesis' motion takes
                to turn that far).
            warm: Start from this planner's previous plan, if any (else from the simulator).
            verify: Replay the plan and refuse one that does not hold (default; keep it on).

        Raises:
            InputError: Bad goal.
            PlanningError: The solver failed or the plan failed its verification.
        """
        yaw = finite_scalar("yaw", yaw)
        if abs(yaw) > 2 * np.pi:  # a turn in degrees passed as radians, most likely
            raise InputError("yaw", yaw, "a turn in radians, |yaw| <= 2π (degrees: np.radians)")
        if duration is not None:
            duration = positive_scalar("duration", duration)
        n = self.problem.n_contacts
        goal_heights = finite_array("heights", heights)
        if goal_heights.shape not in ((), (1,), (n,)):
            raise InputError("heights", goal_heights.tolist(), f"one height or {n} heights [m]")
        goal_heights = np.broadcast_to(goal_heights, (n,)).copy()
        guess, T = self._guess(yaw, duration)
        # Starts, best first: the previous plan with its multipliers, one solve at the sharp
        # end (a few iterations from a neighbour); the previous plan down the whole smoothing
        # ladder, for when that solve fails (a restoration phase, stopped early); the
        # simulator's guess. Last, for IPOPT, the simulator's guess under the monotone rule.
        starts: list[tuple[dict[str, NDArray[np.float64]], Any, bool]] = []
        if warm and self._last is not None:
            last = self._last
            starts += [
                (last["arrays"], (last["lam_x"], last["lam_g"]), False),
                (last["arrays"], None, False),
            ]
        starts.append((guess, None, False))
        if self.nlp.solver_name == "ipopt":
            starts.append((guess, None, True))
        failure: dict[str, Any] = {}
        for initial, multipliers, monotone in starts:
            nlp = self._monotone_nlp() if monotone else self.nlp
            for raw in self._homotopy(nlp, yaw, goal_heights, T, initial, multipliers):
                plan = self._plan(raw, yaw, goal_heights, T)
                if not verify:
                    self._last = raw
                    return plan
                logging.getLogger(__name__).info("re-simulating the plan to verify it ...")
                check = plan.verify()
                if check.ok:
                    self._last = raw
                    return dataclasses.replace(plan, verification=check)
                failure = {**raw, "check": check}
        if not failure:
            failure = self._failed
        found = failure.get("check")
        detail = (
            f"the plan failed its verification: final yaw off by "
            f"{np.degrees(found.yaw_error):.3g}°, contacts off by "
            f"{found.contact_error * 1e3:.3g} mm ({found.termination})"
            if found is not None
            else "the planner found no motion to the goal"
        )
        raise PlanningError(
            detail,
            status=failure["status"],
            worst_violation=failure["worst_violation"],
            worst_constraint=failure["worst_constraint"],
        )

    def _monotone_nlp(self) -> HemiPlanNLP:
        """This planner's NLP built again, with its own options and :attr:`MONOTONE_OPTIONS`
        (once per NLP)."""
        if self._monotone is None or self._monotone_of is not self.nlp:
            nlp = self.nlp
            self._monotone = build_hemi_plan_nlp(
                nlp.problem,
                nlp.knots,
                objective=dict(nlp.weights),
                solver=nlp.solver_name,
                solver_options={**nlp.solver_options, **self.MONOTONE_OPTIONS},
            )
            self._monotone_of = nlp
        return self._monotone

    def _homotopy(
        self,
        nlp: HemiPlanNLP,
        yaw: float,
        heights: NDArray[np.float64],
        T: float,
        initial: dict[str, NDArray[np.float64]],
        multipliers: Any,
    ) -> list[dict[str, Any]]:
        """Solve ``nlp`` down the smoothing ladder (with ``multipliers``, of another goal's
        plan: at its sharp end only, stopped early); the converged stages, sharpest first.

        Each stage starts from the last, until one does not converge; the caller takes the
        sharpest converged stage whose plan verifies.
        """
        # Multipliers come from another goal's plan at the sharp end: solve there at once.
        direct = multipliers is not None
        stages = self.SMOOTHING[-1:] if direct else self.SMOOTHING
        converged: list[dict[str, Any]] = []
        total, iterations = 0.0, 0
        for eps in stages:
            logging.getLogger(__name__).info(
                "homotopy stage %d of %d (smoothing %.0e m/s)",
                stages.index(eps) + 1,
                len(stages),
                eps,
            )
            raw = nlp.solve(
                yaw,
                heights,
                T,
                initial=initial,
                multipliers=multipliers,
                smoothing=eps,
                early_stop=direct,
            )
            total += raw["solve_time_s"]
            iterations += max(raw["iterations"], 0)
            raw = {**raw, "smoothing": eps, "solve_time_s": total, "iterations": iterations}
            if not raw["success"]:  # sharper stages from an unconverged point: no use
                break
            converged.append(raw)
            initial, multipliers = raw["arrays"], (raw["lam_x"], raw["lam_g"])
        self._failed = raw
        return converged[::-1]

    # --- the initial guess: the thesis' own motion, sampled at the knots ---------------------

    def _guess(
        self, yaw: float, duration: float | None
    ) -> tuple[dict[str, NDArray[np.float64]], float]:
        if self._thesis is None:
            self._thesis = simulate_hemi_ellipsoid(self.problem.problem, self.problem.setup)
        tr = self._thesis
        q = tr.quaternion
        turned = np.abs(2.0 * np.arctan2(q[:, 3], q[:, 0]))
        if duration is not None:
            T = positive_scalar("duration", duration)
        elif abs(yaw) < turned[-1]:
            T = float(np.interp(abs(yaw), turned, tr.t))
        else:
            T = float(tr.t[-1])
        T = max(T, 0.05)
        return self._knot_guess(tr, T), T

    def _knot_guess(self, tr: SpatialTrajectory, T: float) -> dict[str, NDArray[np.float64]]:
        N = self.nlp.knots
        n = self.problem.n_contacts
        times = np.linspace(0.0, min(T, float(tr.t[-1])), N + 1)

        def at(values: NDArray[np.float64]) -> NDArray[np.float64]:
            flat = values.reshape(len(tr.t), -1)
            return np.stack([np.interp(times, tr.t, flat[:, j]) for j in range(flat.shape[1])], 1)

        q = tr.quaternion
        yaw = 2.0 * np.arctan2(q[:, 3], q[:, 0])
        X = np.column_stack(
            [at(yaw), at(tr.position[:, :2]) * MM, at(tr.heights) * MM, at(tr.azimuths)]
        ).T
        U = (at(tr.fingertip_twists[..., :2])[:-1] * MM).T
        twist = at(tr.object_twist)[:-1]
        rows = [twist[:, 0] * MM, twist[:, 1] * MM, twist[:, 5]]
        if self.nlp.free_support_force:
            rows.append(at(tr.support_force)[:-1, 0])
        Vk = np.stack(rows)
        if self.problem.allow_spin:
            U = np.vstack([U, np.zeros((n, N))])
        return {
            "X": X,
            "U": U,
            "V": np.repeat(Vk, 4, axis=1),
            "H": np.column_stack([twist[:, :3] * MM, twist[:, 3:]]).T,
            "T": np.array([[T if "time" in self.nlp.weights else 0.0]]),
        }

    # --- from the NLP's arrays to a SpatialPlan ----------------------------------------------

    def _plan(
        self, raw: dict[str, Any], yaw: float, heights: NDArray[np.float64], T_guess: float
    ) -> SpatialPlan:
        a = raw["arrays"]
        p = self.problem
        n, N = p.n_contacts, self.nlp.knots
        T = float(a["T"][0, 0]) if "time" in self.nlp.weights else T_guess
        X, U, V = a["X"], a["U"], a["V"]
        t = np.linspace(0.0, T, N + 1)
        spin = U[2 * n :].T if p.allow_spin else np.zeros((N, n))
        wrenches, support = np.zeros((N, n, 3)), np.zeros((N, 3))
        for k in range(N):
            stage = self.nlp.stage(X[:, k], U[:, k], V[:, 4 * k], raw["smoothing"] * MM)
            wrenches[k] = stage["wrenches"]
            support[k] = stage["support"].reshape(-1)
        V1 = V[:, ::4]
        fb = V1[3] if self.nlp.free_support_force else np.full(N, p.setup.support_force)
        twist = np.zeros((N, 6))
        twist[:, 0], twist[:, 1], twist[:, 2], twist[:, 5] = (
            V1[0] / MM,
            V1[1] / MM,
            p.problem.vb,
            V1[2],
        )
        return SpatialPlan(
            t=t,
            pose=np.column_stack([X[1] / MM, X[2] / MM, X[0]]),
            base_height=p.problem.vb * t,
            heights=X[3 : 3 + n].T / MM,
            azimuths=X[3 + n : 3 + 2 * n].T,
            velocity=(U[: 2 * n].T / MM).reshape(N, n, 2),
            spin=spin,
            normal_force=np.full((N, n), p.problem.fn),
            force=wrenches[..., :2],
            moment=wrenches[..., 2] / MM,
            support_force=np.asarray(fb, dtype=float),
            support_wrench=np.column_stack([support[:, :2], support[:, 2] / MM]),
            object_twist=twist,
            goal={"yaw": yaw, "heights": heights},
            problem={
                "name": "hemi-ellipsoid",
                "parameters": {
                    "problem": dataclasses.asdict(p.problem),
                    "setup": dataclasses.asdict(p.setup),
                },
            },
            objective={"name": self.nlp.objective, "value": raw["f"]},
            solver=solver_summary(
                raw,
                self.nlp,
                smoothing=raw["smoothing"],
                worst_violation=raw["worst_violation"],
            ),
        )
