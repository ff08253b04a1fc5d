"""Plan-to-goal for the thesis' card: build the NLP once, plan many goals, verify each.

    planner = CardPlanner(knots=25)
    plan = planner.plan(theta=np.radians(-60))            # rotation only
    plan = planner.plan(theta=np.radians(-45), contacts=[[0.004, 0.012], [-0.004, -0.012]])

Every plan returned has passed :meth:`planner.plan.Plan.verify`: its fingertip controls,
re-simulated by the converged simulator, turn the card to the goal within 0.1° with the
contacts within 0.2 mm of the plan. Anything else raises :class:`~planner.plan.PlanningError`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import physics
from ._validation import finite_array, finite_scalar
from .exceptions import InputError
from .kinematics import rotation_2d
from .nlp import MM, PlanarPlanProblem, PlanNLP, build_plan_nlp
from .plan import Plan, PlanningError
from .simulate import simulate_force_direction
from .trajectory import PlanarTrajectory

__all__ = ["CardPlanner"]


class CardPlanner:
    """Plans for the thesis' card (:mod:`planner.problems.card`), built once, solved many times.

    Args:
        card: The card problem (default: the thesis' values).
        knots: Number of intervals ``N``.
        objective: ``"nrb"``, ``"slip"``, ``"effort"`` or ``"time"`` (see
            :func:`planner.nlp.build_plan_nlp`).
        contact_goal: Whether goals fix the final contact points on the card.
        allow_spin: Whether the fingertips may spin.
        solver: CasADi NLP solver name.
        max_speed: Largest fingertip speed [m/s] (default 3× the card's ``v``).
    """

    def __init__(
        self,
        card: Any = None,
        *,
        knots: int = 25,
        objective: str = "nrb",
        contact_goal: bool = False,
        allow_spin: bool = False,
        solver: str = "ipopt",
        max_speed: float | None = None,
    ) -> None:
        from .problems import card as card_module

        self.card = card_module.make() if card is None else card
        c = self.card
        self.problem = PlanarPlanProblem(
            contacts_body=np.array([[0.0, c.y0], [0.0, -c.y0]]),
            mu=np.full(2, c.mu),
            fn=np.full(2, c.fn),
            lam=np.full(2, c.lam),
            half_extent=(c.width / 2, c.height / 2),
            max_speed=3 * c.v if max_speed is None else max_speed,
            allow_spin=allow_spin,
            name="card",
            parameters=dataclasses.asdict(c),
        )
        self.nlp: PlanNLP = build_plan_nlp(
            self.problem, knots, objective=objective, contact_goal=contact_goal, solver=solver
        )
        self._last: dict[str, Any] | None = None
        self._effort: PlanNLP | None = None
        self._guesses: dict[int, PlanarTrajectory] = {}

    def plan(
        self,
        theta: float,
        contacts: ArrayLike | None = None,
        *,
        duration: float | None = None,
        warm: bool = True,
        verify: bool = True,
    ) -> Plan:
        """Plan a motion to a goal and verify it.

        Args:
            theta: Final rotation of the card [rad], counter-clockwise (the thesis' card turns
                clockwise: negative).
            contacts: ``(2, 2)`` final contact points in the card's frame [m] (only with
                ``contact_goal=True``).
            duration: Length of the motion [s] (default: the time the thesis' motion takes to
                turn that far; the initial guess for the minimum-time objective).
            warm: Start from the previous plan of this planner, if any (else from the simulator).
            verify: Re-simulate and refuse a plan that does not hold (default; keep it on).

        Raises:
            InputError: Bad goal.
            PlanningError: The solver failed or the plan failed its verification.
        """
        theta = finite_scalar("theta", theta)
        if contacts is not None and not self.nlp.contact_goal:
            raise InputError("contacts", "given", "a planner built with contact_goal=True")
        goal_contacts = None if contacts is None else finite_array("contacts", contacts)
        guess, T = (
            self._guess(theta, duration)
            if goal_contacts is None
            else self._straight_guess(theta, goal_contacts, duration)
        )
        if warm and self._last is not None:
            initial, multipliers = self._last["arrays"], (self._last["lam_x"], self._last["lam_g"])
            # The new goal's own duration (the thesis' time to turn that far): reusing the
            # previous plan's would make the solver waste motion over too long a time.
        else:
            initial, multipliers = guess, None
        raw = self._solve(theta, T, goal_contacts, initial, multipliers)
        if not raw["success"]:  # retry from the other kind of guess, cold
            for make in (self._guess, lambda th, d: self._straight_guess(th, goal_contacts, d)):
                if goal_contacts is None and make is not self._guess:
                    continue
                initial, T = make(theta, duration)
                raw = self._solve(theta, T, goal_contacts, initial, None)
                if raw["success"]:
                    break
        if not raw["success"] and self.nlp.objective != "effort":
            # Last resort: the least-effort motion to the same goal (a better-conditioned
            # problem) as the start for this objective.
            raw = self._via_effort(theta, T, goal_contacts, duration)
        if not raw["success"]:
            raise PlanningError(
                "the planner found no motion to the goal",
                status=raw["status"],
                worst_violation=raw["worst_violation"],
                worst_constraint=raw["worst_constraint"],
            )
        T_used = float(raw["arrays"]["T"][0, 0]) if self.nlp.objective == "time" else T
        plan = self._plan(raw, theta, goal_contacts, T_used)
        if verify:
            check = plan.verify()
            if not check.ok and multipliers is not None:
                # A warm start can land in a solution the NLP's discretisation misrepresents;
                # the re-simulation caught it. Plan again from the simulator's guess.
                self._last = None
                return self.plan(theta, contacts, duration=duration, warm=False, verify=True)
            if not check.ok:
                raise PlanningError(
                    f"the plan failed its verification: final rotation off by "
                    f"{np.degrees(check.rotation_error):.3g}°, contacts off by "
                    f"{check.contact_error * 1e3:.3g} mm",
                    status=raw["status"],
                    worst_violation=raw["worst_violation"],
                    worst_constraint=raw["worst_constraint"],
                )
        self._last = {**raw, "duration": T_used}
        return plan

    #: Smoothing homotopy [m/s]: the contacts' dissipation is first smoothed wide (the NLP sees
    #: gentle stick-slip transitions), then sharpened to the value the plan is made with.
    SMOOTHING = (3e-4, 3e-5, 3e-6)

    def _solve(
        self,
        theta: float,
        T: float,
        contacts: NDArray[np.float64] | None,
        initial: dict[str, NDArray[np.float64]],
        multipliers: Any,
    ) -> dict[str, Any]:
        # A warm start (multipliers given) is already near a sharp solution: finish there.
        stages = self.SMOOTHING[-1:] if multipliers is not None else self.SMOOTHING
        raw: dict[str, Any] = {}
        total, iterations = 0.0, 0
        for eps in stages:
            raw = self.nlp.solve(
                theta,
                T,
                contacts_goal=contacts,
                initial=initial,
                multipliers=multipliers,
                smoothing=eps,
            )
            total += raw["solve_time_s"]
            iterations += max(raw["iterations"], 0)
            # An intermediate stage only guides: go on from wherever it stopped.
            initial, multipliers = raw["arrays"], (raw["lam_x"], raw["lam_g"])
        raw["solve_time_s"], raw["iterations"] = total, iterations
        return raw

    def _via_effort(
        self, theta: float, T: float, contacts: NDArray[np.float64] | None, duration: float | None
    ) -> dict[str, Any]:
        if self._effort is None:
            self._effort = build_plan_nlp(
                self.problem,
                self.nlp.knots,
                objective="effort",
                contact_goal=self.nlp.contact_goal,
                solver=self.nlp.solver_name,
            )
        main, self.nlp = self.nlp, self._effort
        try:
            initial, T = (
                self._guess(theta, duration)
                if contacts is None
                else self._straight_guess(theta, contacts, duration)
            )
            first = self._solve(theta, T, contacts, initial, None)
        finally:
            self.nlp = main
        if not first["success"]:
            return first
        arrays = dict(first["arrays"])
        return self._solve(theta, T, contacts, arrays, None)

    # --- the initial guess: the thesis' own motion, sampled at the knots ---------------------

    def _guess(
        self, theta: float, duration: float | None
    ) -> tuple[dict[str, NDArray[np.float64]], float]:
        sense = -1 if theta <= 0 else 1
        if sense not in self._guesses:
            c = self.card
            directions = np.array([[1.0, 0.0], [-1.0, 0.0]]) * (-sense)
            self._guesses[sense] = simulate_force_direction(
                contacts_body=self.problem.contacts_body,
                directions_world=directions,
                mu=self.problem.mu,
                fn=self.problem.fn,
                lam=self.problem.lam,
                speed=c.v,
                half_extent=(c.width / 2, c.height / 2),
            )
        tr = self._guesses[sense]
        turned = np.abs(tr.rotation)
        if duration is not None:
            T = finite_scalar("duration", duration)
        elif abs(theta) < turned[-1]:
            T = float(np.interp(abs(theta), turned, tr.t))
        else:
            T = float(tr.t[-1])
        T = max(T, 1e-3)
        return self._knot_guess(tr, T), T

    def _straight_guess(
        self, theta: float, contacts: NDArray[np.float64] | None, duration: float | None
    ) -> tuple[dict[str, NDArray[np.float64]], float]:
        """A physical guess for contact goals: fingertips heading straight for the goal.

        Each fingertip moves at constant world velocity from its start to where the goal
        contact would be with the card turned to θ; the simulator gives the motion that
        results (consistent physics, if not the goal).
        """
        from .simulate import simulate_planar_motion

        p = self.problem
        _, T_thesis = self._guess(theta, None)
        T = finite_scalar("duration", duration) if duration is not None else max(T_thesis, 2.0)
        start = np.asarray(p.contacts_body) @ rotation_2d(p.pose[2]).T + np.asarray(p.pose[:2])
        end = np.asarray(contacts) @ rotation_2d(theta).T + np.asarray(p.pose[:2])
        velocity = (end - start) / T
        tr = simulate_planar_motion(
            contacts_body=np.asarray(p.contacts_body),
            fingertip_velocity=velocity,
            mu=p.mu,
            fn=p.fn,
            lam=p.lam,
            duration=T,
            pose=p.pose,
            rtol=1e-8,
        )
        return self._knot_guess(tr, T), T

    def _knot_guess(self, tr: PlanarTrajectory, T: float) -> dict[str, NDArray[np.float64]]:
        """A simulated motion sampled at the knots, as the NLP's (scaled) initial guess.

        The controls are the fingertips' world displacements over each interval divided by
        its length (exact for constant velocities).
        """
        N = self.nlp.knots
        times = np.linspace(0.0, min(T, float(tr.t[-1])), N + 1)

        def at(values: NDArray[np.float64]) -> NDArray[np.float64]:
            flat = values.reshape(len(tr.t), -1)
            return np.stack([np.interp(times, tr.t, flat[:, j]) for j in range(flat.shape[1])], 1)

        pose = at(tr.pose)
        X = np.column_stack([pose[:, :2] * MM, pose[:, 2], at(tr.contacts_body) * MM]).T
        U = (np.diff(at(tr.contacts_world()), axis=0) / (T / N) * MM).T
        twist = at(tr.object_twist)[:-1]
        Vk = np.column_stack([twist[:, :2] * MM, twist[:, 2]]).T
        n_spin = self.problem.n_contacts if self.problem.allow_spin else 0
        U = np.vstack([U, np.zeros((n_spin, N))])
        return {
            "X": X,
            "U": U,
            "V": np.repeat(Vk, 4, axis=1),
            "H": Vk,
            "T": np.array([[T if self.nlp.objective == "time" else 0.0]]),
        }

    # --- from the NLP's arrays to a Plan -----------------------------------------------------

    def _plan(
        self, raw: dict[str, Any], theta: float, contacts: NDArray[np.float64] | None, T: float
    ) -> Plan:
        a = raw["arrays"]
        p = self.problem
        n, N = p.n_contacts, self.nlp.knots
        X, U, V = a["X"], a["U"], a["V"]
        pose = np.column_stack([X[0] / MM, X[1] / MM, X[2]])
        cb = (X[3:].T / MM).reshape(N + 1, n, 2)
        velocity = (U[: 2 * n].T / MM).reshape(N, n, 2)
        spin = U[2 * n :].T if p.allow_spin else np.zeros((N, n))
        V1 = V[:, ::4].T  # stage-1 twists: at each interval's start
        force = np.zeros((N, n, 2))
        moment = np.zeros((N, n))
        F = p.mu * p.fn
        for k in range(N):
            R = rotation_2d(pose[k, 2])
            for i in range(n):
                ub = R.T @ U[2 * i : 2 * i + 2, k]
                cx, cy = X[3 + 2 * i, k], X[4 + 2 * i, k]
                s = np.r_[ub, spin[k, i]] - np.array(
                    [V1[k, 0] - V1[k, 2] * cy, V1[k, 1] + V1[k, 2] * cx, V1[k, 2]]
                )
                eps = self.SMOOTHING[-1] * MM
                w = np.asarray(physics.flow_wrench(s, F[i], p.lam[i] * MM, eps)).reshape(-1)
                force[k, i] = R @ w[:2]
                moment[k, i] = w[2] / MM
        return Plan(
            t=np.linspace(0.0, T, N + 1),
            pose=pose,
            contacts_body=cb,
            velocity=velocity,
            spin=spin,
            normal_force=np.tile(p.fn, (N, 1)),
            force=force,
            moment=moment,
            object_twist=np.column_stack([V1[:, :2] / MM, V1[:, 2]]),
            mu=p.mu.copy(),
            lam=p.lam.copy(),
            goal={"theta": theta, "contacts": contacts},
            problem={"name": p.name, "parameters": p.parameters},
            objective={"name": self.nlp.objective, "value": raw["f"]},
            solver={
                "name": self.nlp.solver_name,
                "status": raw["status"],
                "success": raw["success"],
                "iterations": raw["iterations"],
                "solve_time_s": raw["solve_time_s"],
                "knots": N,
                "build_time_s": self.nlp.build_time_s,
            },
        )
