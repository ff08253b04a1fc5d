"""Plan-to-goal for the thesis' card: build the NLP once, plan many goals, verify each.

    planner = CardPlanner(knots=25)
    plan = planner.plan(theta=np.radians(-60))            # rotation only
    planner = CardPlanner(contact_goal=True)
    plan = planner.plan(np.radians(-45), [[0.004, 0.012], [-0.004, -0.012]])
    planner = CardPlanner(translation_goal=True)
    plan = planner.plan(np.radians(-30), position=(0.002, -0.001))  # and move the centre [m]

Every plan returned has passed :meth:`planner.plan.Plan.verify`: its fingertip controls,
re-simulated by the converged simulator, turn the card to the goal within 0.1° with the
contacts within 0.2 mm of the plan (and its centre within 0.2 mm of a position goal).
Anything else raises :class:`~planner.exceptions.PlanningError`.
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import finite_array, finite_scalar, positive_scalar
from .exceptions import InputError, PlanningError, SolverError
from .kinematics import rotation_2d
from .kkt_newton import DUAL_TOL, PRIMAL_TOL, KKTNewton
from .nlp import MM, PlanarPlanProblem, PlanNLP, build_plan_nlp
from .plan import Plan, solver_summary
from .plan_solver_options import IPOPT_MONOTONE_OPTIONS
from .simulate import simulate_force_direction
from .trajectory import PlanarTrajectory
from .transcription import goal_sensitivity

__all__ = ["CardPlanner"]


@dataclasses.dataclass(frozen=True)
class _Goal:
    """A checked goal: θ [rad], contacts ``(n, 2)`` [m, card frame], position ``(2,)`` [m]."""

    theta: float
    contacts: NDArray[np.float64] | None
    position: NDArray[np.float64] | None


#: IPOPT's status for a stage that converged to a point of least infeasibility.
_LOCALLY_INFEASIBLE = "Infeasible_Problem_Detected"
#: IPOPT's status for a stage that ran out of iterations (a start that wandered).
_OUT_OF_ITERATIONS = "Maximum_Iterations_Exceeded"


class CardPlanner:
    """Plans for the thesis' card (:mod:`planner.problems.card`), built once, solved many times.

    Args:
        card: The card problem (default: the thesis' values).
        knots: Number of intervals ``N``.
        objective: ``"nrb"``, ``"slip"``, ``"effort"`` or ``"time"`` (see
            :func:`planner.nlp.build_plan_nlp`).
        contact_goal: Whether goals fix the final contact points on the card.
        translation_goal: Whether goals fix the card's final position ``(x, y)`` [m, world].
        allow_spin: Whether the fingertips may spin.
        fn_bounds: ``(lo, hi)`` [N]: plan the fingers' normal forces too, within these bounds
            (one per finger and interval; λ stays fixed); ``None``: the card's ``fn``.
        solver: CasADi NLP solver name: ``"ipopt"`` (the default), or ``"fatrop"``, which
            solves the NLP in stage order (:mod:`planner.stage_order`) by a Riccati recursion:
            rotation goals only (on contact goals it ran to its iteration limit), and its build
            takes seconds (it differentiates the expanded NLP itself); see
            ``benchmarks/results/nlp_benchmark.md`` for how the two compare.
        max_speed: Largest fingertip speed [m/s] (default 3× the card's ``v``).
    """

    def __init__(
        self,
        card: Any = None,
        *,
        knots: int = 25,
        objective: str = "nrb",
        contact_goal: bool = False,
        translation_goal: bool = False,
        allow_spin: bool = False,
        fn_bounds: tuple[float, float] | None = None,
        solver: str = "ipopt",
        max_speed: float | None = None,
    ) -> None:
        from .problems import card as card_module

        self.card = card_module.make() if card is None else card
        if not isinstance(self.card, card_module.Card):
            raise InputError("card", type(self.card).__name__, "a planner.problems.card.Card")
        for name, flag in (
            ("contact_goal", contact_goal),
            ("translation_goal", translation_goal),
            ("allow_spin", allow_spin),
        ):
            if not isinstance(flag, (bool, np.bool_)):
                raise InputError(name, flag, "True or False")
        c = self.card
        self.problem = PlanarPlanProblem(
            contacts_body=np.array([[0.0, c.y0], [0.0, -c.y0]]),
            mu=np.full(2, c.mu),
            fn=np.full(2, c.fn),
            lam=np.full(2, c.lam),
            half_extent=(c.width / 2, c.height / 2),
            max_speed=3 * c.v if max_speed is None else max_speed,
            allow_spin=allow_spin,
            fn_bounds=fn_bounds,
            name="card",
            parameters=dataclasses.asdict(c),
        )
        self.nlp: PlanNLP = self._build(objective, knots, solver, contact_goal, translation_goal)
        # What a coarser copy of this planner needs (see _coarse_guess).
        self._options: dict[str, Any] = {
            "objective": objective,
            "contact_goal": contact_goal,
            "translation_goal": translation_goal,
            "allow_spin": allow_spin,
            "fn_bounds": fn_bounds,
            "solver": solver,
            "max_speed": max_speed,
        }
        self._coarse: CardPlanner | None = None
        self._coarse_solve_s = 0.0
        self._last: dict[str, Any] | None = None
        # The final stage's optimality tolerance: loose (the plan is verified; tighter, contact
        # goals creep along a flat optimum), but tight for spinning fingertips, whose optimum
        # is a rigid motion that leftover slips make slow to re-simulate.
        self._tight = allow_spin
        self._effort: PlanNLP | None = None
        self._monotone: PlanNLP | None = None
        self._probing: PlanNLP | None = None
        self._guesses: dict[int, PlanarTrajectory] = {}
        # The Newton re-solvers of this planner's NLPs (by id: the NLPs live as long).
        self._newton: dict[int, tuple[PlanNLP, KKTNewton | None]] = {}

    def prepare(self) -> None:
        """Build now the solvers this planner's plans use, which some solvers (fatrop) build
        when first used (and the Newton re-solver of warm plans and later homotopy stages): a
        plan's first solve then costs no build."""
        # Intermediate stages are loose; a final stage is loose too unless the planner is tight.
        self.nlp.prepare(loose=(True, False) if self._tight else (True,))
        if self.NEWTON_RESOLVE or self.NEWTON_STAGES:
            self._newton_solver()

    def _build(
        self,
        objective: str,
        knots: int,
        solver: str,
        contact_goal: bool,
        translation_goal: bool,
        solver_options: dict[str, Any] | None = None,
    ) -> PlanNLP:
        return build_plan_nlp(
            self.problem,
            knots,
            objective=objective,
            contact_goal=contact_goal,
            translation_goal=translation_goal,
            solver=solver,
            solver_options=solver_options,
        )

    def plan(
        self,
        theta: float,
        contacts: ArrayLike | None = None,
        *,
        position: ArrayLike | None = None,
        duration: float | None = None,
        warm: bool = True,
        verify: bool = True,
    ) -> Plan:
        """Plan a motion to a goal and verify it.

        Args:
            theta: Final rotation of the card [rad], counter-clockwise (the thesis' card turns
                clockwise: negative).
            contacts: ``(2, 2)`` final contact points in the card's frame [m] (only with
                ``contact_goal=True``, and then required).
            position: ``(x, y)`` final position of the card's centre [m], world frame (only
                with ``translation_goal=True``, and then required).
            duration: Length of the motion [s] (default: the time the thesis' motion takes to
                turn that far, at least 2 s for contact and position goals, and if no motion
                that long reaches the goal, :attr:`LONGER` times that; the initial guess for
                the minimum-time objective).
            warm: Start from the previous plan of this planner, if any (else from the simulator).
            verify: Re-simulate and refuse a plan that does not hold (default; keep it on).

        Raises:
            InputError: Bad goal.
            PlanningError: The solver failed or the plan failed its verification.
        """
        goal = self._goal(theta, contacts, position)
        if duration is not None:
            duration = positive_scalar("duration", duration)
        self._coarse_solve_s = 0.0  # the NLP time of a coarse plan made as a guess, if any
        guesses = self._initial_guesses(goal, duration)
        newton: dict[str, Any] | None = None
        if warm and self._last is not None:
            # The new goal's own duration (the thesis' time to turn that far): reusing the
            # previous plan's would make the solver waste motion over too long a time. The
            # guess itself (a simulation) is made only if the warm start fails.
            T = self._duration(goal, duration)
            initial, multipliers = _retimed(self._last, T, self.nlp)
            if self.NEWTON_RESOLVE:
                newton = self._newton_resolve(goal, T, initial, multipliers)
                if newton is not None and not newton["success"] and self.GOAL_SUBSTEPS > 1:
                    newton = self._newton_substeps(
                        self._last.get("goal"), goal, T, initial, multipliers, newton
                    )
        else:
            initial, T = guesses[0]()
            multipliers = None
        # A rotation's guess is the thesis' own motion (exact physics, near the goal): solve
        # at the final smoothing at once, down the homotopy only if that fails.
        direct = self.DIRECT and multipliers is None and goal.contacts is None
        direct = direct and goal.position is None
        if newton is not None and newton["success"]:
            raw = newton
        else:
            raw = self._solve(goal, T, initial, multipliers, direct=direct)
            if newton is not None:  # the failed Newton re-solve's work is the plan's too
                raw = {
                    **raw,
                    "solve_time_s": raw["solve_time_s"] + newton["solve_time_s"],
                    "iterations": raw["iterations"] + newton["iterations"],
                }
        if direct and not raw["success"]:
            raw = self._solve(goal, T, initial, None)
        infeasible = raw["status"] == _LOCALLY_INFEASIBLE  # every attempt so far, see below
        longer = duration is None and self.nlp.objective != "time"  # then _plan_longer

        def longer_after(failed: dict[str, Any]) -> Plan | None:
            """After a cold start that found the default duration infeasible, the plan over a
            longer motion (LONGER_FIRST); ``None`` otherwise, or where no longer motion plans
            (then this duration's other starts go on, and no longer one is tried again)."""
            nonlocal longer
            if not (longer and multipliers is None and self.LONGER_FIRST):
                return None
            if failed["status"] != _LOCALLY_INFEASIBLE:
                return None
            try:
                return self._plan_longer(theta, contacts, position, goal, failed, verify)
            except PlanningError:
                longer = False
                return None

        planned = longer_after(raw)
        if planned is not None:
            return planned
        # A cold first start that ran out of iterations wandered: the monotone barrier rule's
        # case (MONOTONE_OPTIONS), tried next (after the least-effort route, if any).
        wandered = multipliers is None and raw["status"] == _OUT_OF_ITERATIONS
        for retry in self._retries(goal, guesses, warm=multipliers is not None, wandered=wandered):
            if raw["success"]:
                break
            if infeasible and longer and getattr(retry, "monotone", False):
                # Every start found this duration infeasible: the monotone barrier rule is
                # for starts that wander (MONOTONE_OPTIONS), and after starts that all
                # ended infeasible it ran out of iterations too (8 of 8 goals of the
                # contact-goal grid at N = 25 and 50); a longer motion is tried instead.
                continue
            raw, T = retry()
            infeasible = infeasible and raw["status"] == _LOCALLY_INFEASIBLE
            planned = longer_after(raw)
            if planned is not None:
                return planned
        if not raw["success"] and longer:
            return self._plan_longer(theta, contacts, position, goal, raw, verify)
        if not raw["success"]:
            raise PlanningError("the planner found no motion to the goal", **_diagnosis(raw))
        T_used = float(raw["arrays"]["T"][0, 0]) if self.nlp.objective == "time" else T
        if self._coarse_solve_s:
            raw = {**raw, "solve_time_s": raw["solve_time_s"] + self._coarse_solve_s}
        sensitivity = goal_sensitivity(raw["lam_g"], self.nlp.constraints, length_scale=MM)
        plan = self._plan(raw, goal, T_used, sensitivity)
        if verify:
            check = plan.verify()
            if not check.ok and multipliers is not None:
                # A warm start can land in a solution the NLP's discretisation misrepresents;
                # the re-simulation caught it. Plan again from the simulator's guess.
                self._last = None
                return self.plan(theta, contacts, position=position, duration=duration, warm=False)
            if not check.ok:
                raise PlanningError(
                    f"the plan failed its verification: final rotation off by "
                    f"{np.degrees(check.rotation_error):.3g}°, contacts off by "
                    f"{check.contact_error * 1e3:.3g} mm, final position off by "
                    f"{check.position_error * 1e3:.3g} mm",
                    **_diagnosis(raw),
                )
            plan = dataclasses.replace(plan, verification=check)
        self._last = {**raw, "duration": T_used, "goal": goal}
        return plan

    def _plan_longer(
        self,
        theta: float,
        contacts: ArrayLike | None,
        position: ArrayLike | None,
        goal: _Goal,
        failed: dict[str, Any],
        verify: bool,
    ) -> Plan:
        """Plan again over :attr:`LONGER` times the default duration, or raise ``failed``'s
        :class:`PlanningError`.

        The default duration is a guess, and some goals cannot be reached that fast within
        the speed bound: −10° with the contacts moved 3 mm, in the default 2 s, is
        infeasible to IPOPT from every start, and plans in 4 s. The physics are rate
        independent, so a longer motion can do all that a shorter one can, more slowly.
        """
        T = self._duration(goal, None)
        for factor in self.LONGER:
            try:
                return self.plan(
                    theta,
                    contacts,
                    position=position,
                    duration=factor * T,
                    warm=False,
                    verify=verify,
                )
            except PlanningError:
                continue
        raise PlanningError("the planner found no motion to the goal", **_diagnosis(failed))

    def _retries(
        self, goal: _Goal, guesses: list[Any], *, warm: bool, wandered: bool = False
    ) -> list[Any]:
        """What to try, in order, after the first solve failed: ``() -> (raw, T)`` each.

        Cold from every guess not yet tried cold, and the least-effort motion to the same goal
        (a better-conditioned problem) as the start for this objective. For contact and
        position goals the least-effort route comes right after the first guess: where the
        straight-line guess failed, the thesis' motion mostly failed too, slowly. Last, for
        IPOPT, the first guess again under the monotone barrier rule
        (:attr:`MONOTONE_OPTIONS`), or, where the first start ran out of iterations
        (``wandered``), right after the least-effort route (or first): the case that rule is
        for; and then, before all of them, the first guess under the probing oracle
        (:attr:`PROBE_AFTER_WANDERING`).
        """

        def cold(make: Any) -> Any:
            def run() -> tuple[dict[str, Any], float]:
                initial, T = make()
                return self._solve(goal, T, initial, None), T

            return run

        retries = [cold(make) for make in (guesses if warm else guesses[1:])]

        def effort() -> tuple[dict[str, Any], float]:
            return self._via_effort(goal, guesses[0])

        def monotone() -> tuple[dict[str, Any], float]:
            return self._via_monotone(goal, guesses[0])

        monotone.monotone = True  # type: ignore[attr-defined]  # see plan()

        def probing() -> tuple[dict[str, Any], float]:
            return self._via_probing(goal, guesses[0])

        if self.nlp.objective != "effort":
            if goal.contacts is None and goal.position is None:
                retries.append(effort)  # a rotation: the last resort but one
            else:
                retries.insert(1 if warm else 0, effort)  # right after the first guess cold
        if self.nlp.solver_name == "ipopt":
            if wandered:
                first_effort = bool(retries) and retries[0] is effort
                retries.insert(1 if first_effort else 0, monotone)
                if self.PROBE_AFTER_WANDERING and self.nlp.objective != "effort":
                    retries.insert(0, probing)
            else:
                retries.append(monotone)
        return retries

    def _goal(self, theta: float, contacts: ArrayLike | None, position: ArrayLike | None) -> _Goal:
        """Check a goal against what this planner's NLP was built for."""
        theta = finite_scalar("theta", theta)
        if abs(theta) > 2 * np.pi:  # a turn in degrees passed as radians, most likely
            raise InputError(
                "theta", theta, "a rotation in radians, |θ| <= 2π (degrees: np.radians(θ))"
            )
        goal_contacts = _goal_array(
            "contacts", contacts, self.nlp.contact_goal, (2, 2), "contact_goal=True"
        )
        if goal_contacts is not None:
            # A goal contact must lie on the card, inside the margin the NLP keeps.
            inside = np.asarray(self.problem.half_extent) - self.problem.margin
            if np.any(np.abs(goal_contacts) > inside):
                raise InputError(
                    "contacts",
                    goal_contacts.tolist(),
                    f"points on the card: |x| <= {inside[0]:g} m, |y| <= {inside[1]:g} m "
                    f"(half its size less the {self.problem.margin:g} m margin)",
                )
        goal_position = _goal_array(
            "position", position, self.nlp.translation_goal, (2,), "translation_goal=True"
        )
        return _Goal(theta, goal_contacts, goal_position)

    def _initial_guesses(self, goal: _Goal, duration: float | None) -> list[Any]:
        """Makers of initial guesses ``() -> (arrays, T)``, the first the one to try first."""

        def thesis() -> tuple[dict[str, NDArray[np.float64]], float]:
            # Over the goal's own duration: a contact or position goal's is at least 2 s,
            # longer than the thesis' motion takes to turn a few degrees (1 s for 10°).
            return self._guess(goal.theta, self._duration(goal, duration))

        def straight() -> tuple[dict[str, NDArray[np.float64]], float]:
            return self._straight_guess(goal.theta, goal.contacts, duration, goal.position)

        made: list[tuple[dict[str, NDArray[np.float64]], float]] = []

        def coarse_or(fallback: Any) -> Any:
            def coarse() -> tuple[dict[str, NDArray[np.float64]], float]:
                if not made:  # planned once per call of plan(), however often asked for
                    made.append(self._coarse_guess(goal, duration, fallback))
                return made[0]

            return coarse

        if goal.contacts is None and goal.position is None:
            return [thesis]
        N = self.nlp.knots
        if N >= self.COARSE_FIRST_KNOTS:
            return [coarse_or(straight), thesis]
        if N > self.COARSE_KNOTS:
            return [straight, coarse_or(thesis)]
        return [straight, thesis]

    def _simulated_guess(
        self, goal: _Goal, duration: float | None
    ) -> tuple[dict[str, NDArray[np.float64]], float]:
        """The simulator's guess for ``goal``: the thesis' motion for a rotation, fingertips
        heading straight to the goal for contact and position goals."""
        if goal.contacts is None and goal.position is None:
            return self._guess(goal.theta, duration)
        return self._straight_guess(goal.theta, goal.contacts, duration, goal.position)

    def _coarse_guess(
        self, goal: _Goal, duration: float | None, fallback: Any
    ) -> tuple[dict[str, NDArray[np.float64]], float]:
        """The goal planned by a copy of this planner at :attr:`COARSE_KNOTS` intervals (not
        verified: the plan made from it is), resampled to this planner's knots; ``fallback()``
        (the guess it stands in for) if that copy finds no plan."""
        if self._coarse is None:
            self._coarse = type(self)(self.card, knots=self.COARSE_KNOTS, **self._options)
            # IPOPT's own later stages: Newton's land on another point of the flat smoothed
            # optimum, as good, from which IPOPT's fine first stage can run out of iterations.
            self._coarse.NEWTON_STAGES = False
        try:
            # This planner's own duration: a coarse plan that only a longer motion reaches
            # must not lengthen this plan's first start (plan() lengthens it if need be).
            self._coarse.plan(
                goal.theta,
                goal.contacts,
                position=goal.position,
                duration=self._duration(goal, duration),
                warm=False,
                verify=False,
            )
        except (PlanningError, SolverError):
            return fallback()
        last = self._coarse._last  # set by every plan() that returns
        if last is None:
            return fallback()
        self._coarse_solve_s += float(last["solve_time_s"])
        return _resampled(last["arrays"], self.nlp.knots), float(last["duration"])

    #: Smoothing homotopy [m/s]: the contacts' dissipation is first smoothed wide (the NLP sees
    #: gentle stick-slip transitions), then sharpened to the value the plan is made with.
    SMOOTHING = (3e-4, 3e-5, 3e-6)

    #: Relative tolerance of the simulations behind the initial guesses (a guess only starts
    #: the NLP, which holds the physics exactly: a tighter one would only cost time).
    GUESS_RTOL = 1e-6

    #: IPOPT's options for the least-effort route (:meth:`_retries`), the planner's last
    #: resort: no cap on a guiding stage's iterations (its first stage may need hundreds) and
    #: no constraint regularisation
    #: (:data:`~planner.plan_solver_options.IPOPT_CARD_OPTIONS`), with which it failed.
    EFFORT_ROUTE_OPTIONS: ClassVar[dict[str, Any]] = {
        "ipopt.max_iter": 1000,
        "ipopt.perturb_always_cd": "no",
    }

    #: IPOPT's options for the planner's last start (:meth:`_retries`): the monotone
    #: (Fiacco-McCormick) barrier rule instead of the adaptive one, whose first step can raise
    #: the barrier parameter so far that the stage never regains feasibility (CHANGELOG).
    MONOTONE_OPTIONS: ClassVar[dict[str, Any]] = IPOPT_MONOTONE_OPTIONS

    #: IPOPT's options for the start that follows a cold first start that ran out of
    #: iterations (:attr:`PROBE_AFTER_WANDERING`): the adaptive barrier rule with Mehrotra's
    #: probing oracle instead of the quality function (IPOPT's ``mu_oracle``).
    PROBING_OPTIONS: ClassVar[dict[str, Any]] = {
        "ipopt.mu_oracle": "probing",
        "ipopt.max_iter": 150,
    }

    #: Whether a cold first start that ran out of iterations (it wandered) is followed by the same
    #: guess under :attr:`PROBING_OPTIONS`, before the least-effort route and the monotone rule:
    #: the probing oracle plans most such starts, but is no better as a first start. Not for the
    #: effort objective, where the monotone rule converges and stays next (CHANGELOG).
    PROBE_AFTER_WANDERING = True

    #: Multiples of the default duration tried, in turn, when no motion of the default
    #: length reaches the goal (:meth:`_plan_longer`; not when the caller gave a duration).
    LONGER = (2.0, 4.0)

    #: Whether a cold plan with a start that IPOPT found locally infeasible at the default
    #: duration goes to the longer durations (:attr:`LONGER`) right after that start, and to
    #: the default duration's remaining starts (least effort, the other guess, the monotone
    #: rule) only if no longer motion plans: once one start is infeasible there, the others
    #: have not planned either (``benchmarks/contact_goal_grid.py``).
    LONGER_FIRST = True

    #: Steps of the goal in which a warm plan's Newton re-solve goes from the previous plan's
    #: goal to the new one, each from the last one's solution (:meth:`_newton_substeps`),
    #: where the direct re-solve failed; 1: none (IPOPT's warm start follows at once). Smaller
    #: steps let Newton converge where the direct re-solve does not, at far less than IPOPT's
    #: cost. A substep that fails ends the attempt: at most about 10 more Newton steps.
    GOAL_SUBSTEPS = 4

    #: Whether a rotation goal is first solved directly at the final smoothing (see :meth:`plan`).
    DIRECT = True

    #: Contact and position goals at more knots than this are also started from a plan of
    #: the same goal at this many (:meth:`_coarse_guess`), resampled: from the straight-line
    #: guess IPOPT's first step at N >= 100 can land so far from the physics that the stage
    #: never recovers. Below :attr:`COARSE_FIRST_KNOTS` it is the second start, in place of
    #: the thesis' motion (which it falls back to): there the straight-line start is as quick,
    #: and some goals are slow from the resampled plan.
    COARSE_KNOTS = 50

    #: From this many knots on the coarse plan is the first start (it falls back to the
    #: straight-line guess): there it is far cheaper than the straight-line start; at N = 100
    #: it would be a trade, quicker in all but slower on most goals (CHANGELOG).
    COARSE_FIRST_KNOTS = 200

    #: Whether a warm plan (from this planner's previous one) first tries Newton's method on
    #: the NLP's KKT conditions (:mod:`planner.kkt_newton`) before IPOPT: from a neighbouring
    #: goal's plan it reaches IPOPT's optimum in a fraction of IPOPT's warm-start time
    #: (``benchmarks/nlp_benchmark.py``'s warm and track starts).
    NEWTON_RESOLVE = True

    #: The Newton re-solve's KKT tolerances ``(primal_tol, dual_tol)`` where the final stage
    #: is tight (spinning fingertips, whose IPOPT final stage runs at its tolerance 1e-8).
    NEWTON_TIGHT_TOLERANCES: ClassVar[tuple[float, float]] = (1e-9, 1e-8)

    #: Whether a homotopy stage after a converged one first tries Newton's method from that
    #: solution (:meth:`_newton_resolve` at the stage's smoothing), IPOPT if it does not
    #: converge: IPOPT takes one iteration for such a stage, but a costly one.
    NEWTON_STAGES = True

    #: A start's smoothing homotopy ends at a stage with one of these statuses if no stage
    #: of it has converged yet, and the next start is tried: after such a first stage no later
    #: stage of that start has converged (``benchmarks/contact_goal_grid.py``).
    ABANDONED_START_STATUSES: ClassVar[tuple[str, ...]] = (
        _OUT_OF_ITERATIONS,
        _LOCALLY_INFEASIBLE,
    )

    #: Later homotopy stages start at the previous stage's solution and multipliers with the
    #: solver's warm-start options (:attr:`~planner.nlp.PlanNLP.solve`'s ``warm_start``).
    WARM_STAGES = True

    def _solve(
        self,
        goal: _Goal,
        T: float,
        initial: dict[str, NDArray[np.float64]],
        multipliers: Any,
        *,
        direct: bool = False,
    ) -> dict[str, Any]:
        """Solve along the smoothing homotopy (:attr:`SMOOTHING`), from ``initial``.

        A stage that fails after a successful one is tried again through a halfway stage
        (the geometric mean of the two smoothings) from the successful one's solution: steps
        of 10 lose some contact goals (e.g. −45° or −75° with the contacts moved) between
        stages, smaller steps everywhere slow down sticking motions (spinning fingertips)
        several times over.

        With ``multipliers`` (a warm start from a neighbouring plan) or ``direct`` (a guess
        that is already a physical motion to the goal) only the final stage is solved. A
        stage after a converged one is solved by Newton's method where it converges
        (:attr:`NEWTON_STAGES`).
        """
        start = multipliers is not None or direct
        pending = list(self.SMOOTHING[-1:] if start else self.SMOOTHING)
        raw: dict[str, Any] = {}
        solved: tuple[float, dict[str, Any]] | None = None  # the last successful stage
        retried: set[float] = set()  # each stage is retried through a halfway one once
        total, iterations = 0.0, 0
        warm = multipliers is not None
        converged_before = False  # whether the stage before this one converged
        while pending:
            eps = pending.pop(0)
            logging.getLogger(__name__).info(
                "homotopy stage %d of %d (smoothing %.0e m/s)",
                1 if start else len(self.SMOOTHING) - len(set(pending) & set(self.SMOOTHING)),
                1 if start else len(self.SMOOTHING),
                eps,
            )
            loose = eps != self.SMOOTHING[-1] or not self._tight  # see _tight
            raw = {}
            if converged_before and self.NEWTON_STAGES:
                # A stage after a converged one starts next to its solution: Newton's method
                # first (IPOPT if it does not converge).
                raw = self._newton_resolve(goal, T, initial, multipliers, eps) or {}
                total += raw.get("solve_time_s", 0.0)
                iterations += raw.get("iterations", 0)
            if not raw.get("success"):
                raw = self._stage(goal, T, eps, initial, multipliers, warm, loose)
                total += raw["solve_time_s"]
                iterations += max(raw["iterations"], 0)
            if not raw["success"] and solved is not None and eps not in retried:
                retried.add(eps)
                pending[:0] = [float(np.sqrt(solved[0] * eps)), eps]
                raw = solved[1]
            elif raw["success"]:
                solved = (eps, raw)
            elif solved is None and raw["status"] in self.ABANDONED_START_STATUSES:
                # No stage has converged and this one ran out of iterations or converged to
                # a point of least infeasibility: the start is a bad one (see
                # ABANDONED_START_STATUSES); the caller tries another start instead.
                break
            # An intermediate stage only guides: go on from wherever it stopped.
            initial, multipliers = raw["arrays"], (raw["lam_x"], raw["lam_g"])
            warm = self.WARM_STAGES and raw["success"]
            converged_before = bool(raw["success"])
        raw = dict(raw, solve_time_s=total, iterations=iterations)
        return raw

    def _stage(
        self,
        goal: _Goal,
        T: float,
        eps: float,
        initial: dict[str, NDArray[np.float64]],
        multipliers: Any,
        warm: bool = False,
        loose: bool = False,
    ) -> dict[str, Any]:
        """One solve of the NLP for ``goal`` with the dissipation smoothed by ``eps`` [m/s]."""
        return self.nlp.solve(
            goal.theta,
            T,
            contacts_goal=goal.contacts,
            position_goal=goal.position,
            initial=initial,
            multipliers=multipliers,
            smoothing=eps,
            warm_start=warm,
            loose=loose,
        )

    def _newton_resolve(
        self,
        goal: _Goal,
        T: float,
        initial: dict[str, NDArray[np.float64]],
        multipliers: tuple[NDArray[np.float64], NDArray[np.float64]],
        smoothing: float | None = None,
    ) -> dict[str, Any] | None:
        """Newton's method on the NLP's KKT conditions at ``smoothing`` [m/s] (default the
        final one) from a neighbouring solution (:mod:`planner.kkt_newton`), or ``None``
        where it does not apply (another solver than IPOPT, the minimum-time objective). Its
        raw solution succeeds only if it converged; the caller then solves with IPOPT."""
        newton = self._newton_solver()
        if newton is None:
            return None
        eps = self.SMOOTHING[-1] if smoothing is None else smoothing
        parameters = self.nlp.parameters(
            goal.theta,
            T,
            contacts_goal=goal.contacts,
            position_goal=goal.position,
            smoothing=eps,
        )
        # A tight planner's (spinning fingertips') final tolerances as its IPOPT's (_tight).
        tight = self._tight and eps == self.SMOOTHING[-1]
        primal_tol, dual_tol = self.NEWTON_TIGHT_TOLERANCES if tight else (None, None)
        return newton.solve(
            parameters,
            self.nlp.pack(initial),
            *multipliers,
            primal_tol=PRIMAL_TOL if primal_tol is None else primal_tol,
            dual_tol=DUAL_TOL if dual_tol is None else dual_tol,
        )

    def _newton_substeps(
        self,
        start: _Goal | None,
        goal: _Goal,
        T: float,
        initial: dict[str, NDArray[np.float64]],
        multipliers: tuple[NDArray[np.float64], NDArray[np.float64]],
        failed: dict[str, Any],
    ) -> dict[str, Any]:
        """Newton's method from the previous plan (for goal ``start``) to ``goal`` in
        :attr:`GOAL_SUBSTEPS` steps of the goal, each from the last one's solution, after the
        direct re-solve ``failed``; the last re-solve's raw solution (successful only if
        every substep converged), with the time and iterations of all, ``failed``'s too."""
        raw, total_s, total_its = failed, failed["solve_time_s"], failed["iterations"]
        k = self.GOAL_SUBSTEPS
        for j in range(1, k + 1):
            sub = goal if j == k else _between(start, goal, j / k)
            if sub is None:  # no previous goal to start from
                break
            result = self._newton_resolve(sub, T, initial, multipliers)
            if result is None:
                break
            raw = result
            total_s += raw["solve_time_s"]
            total_its += raw["iterations"]
            if not raw["success"]:
                break
            initial, multipliers = dict(raw["arrays"]), (raw["lam_x"], raw["lam_g"])
        return {**raw, "solve_time_s": total_s, "iterations": total_its}

    def _newton_solver(self) -> KKTNewton | None:
        """The Newton re-solver of the NLP in use (built on first use, one per NLP: the
        least-effort and monotone routes swap theirs in), or ``None``."""
        key = id(self.nlp)
        if key not in self._newton:
            try:
                newton: KKTNewton | None = KKTNewton(self.nlp)
            except InputError:  # not an IPOPT NLP, or the minimum-time objective
                newton = None
            self._newton[key] = (self.nlp, newton)  # the NLP held: its id stays its own
        return self._newton[key][1]

    def _via_effort(self, goal: _Goal, guess: Any) -> tuple[dict[str, Any], float]:
        """Solve the least-effort problem from ``guess()``, then this objective from there."""
        if self._effort is None:
            self._effort = self._rebuilt(
                "effort", self.EFFORT_ROUTE_OPTIONS if self.nlp.solver_name == "ipopt" else None
            )
        first, T = self._solve_with(self._effort, goal, guess)
        if not first["success"]:
            return first, T
        return self._solve(goal, T, dict(first["arrays"]), None), T

    def _via_monotone(self, goal: _Goal, guess: Any) -> tuple[dict[str, Any], float]:
        """Solve this objective from ``guess()`` with IPOPT's :attr:`MONOTONE_OPTIONS`."""
        if self._monotone is None:
            self._monotone = self._rebuilt(self.nlp.objective, self.MONOTONE_OPTIONS)
        return self._solve_with(self._monotone, goal, guess)

    def _via_probing(self, goal: _Goal, guess: Any) -> tuple[dict[str, Any], float]:
        """Solve this objective from ``guess()`` with IPOPT's :attr:`PROBING_OPTIONS`."""
        if self._probing is None:
            self._probing = self._rebuilt(self.nlp.objective, self.PROBING_OPTIONS)
        return self._solve_with(self._probing, goal, guess)

    def _rebuilt(self, objective: str, solver_options: dict[str, Any] | None) -> PlanNLP:
        """This planner's NLP built again with ``objective`` and extra ``solver_options``."""
        return self._build(
            objective,
            self.nlp.knots,
            self.nlp.solver_name,
            self.nlp.contact_goal,
            self.nlp.translation_goal,
            solver_options,
        )

    def _solve_with(self, nlp: PlanNLP, goal: _Goal, guess: Any) -> tuple[dict[str, Any], float]:
        """:meth:`_solve` from ``guess()`` with ``nlp`` in place of this planner's own."""
        main, self.nlp = self.nlp, nlp
        try:
            initial, T = guess()
            return self._solve(goal, T, initial, None), T
        finally:
            self.nlp = main

    # --- the initial guess: the thesis' own motion, sampled at the knots ---------------------

    def _guess(
        self, theta: float, duration: float | None
    ) -> tuple[dict[str, NDArray[np.float64]], float]:
        T = self._thesis_duration(theta, duration)
        return self._knot_guess(self._thesis_motion(theta), T), T

    def _thesis_motion(self, theta: float) -> PlanarTrajectory:
        """The thesis' motion turning the card the way of ``theta`` (simulated once)."""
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
                rtol=self.GUESS_RTOL,
            )
        return self._guesses[sense]

    def _thesis_duration(self, theta: float, duration: float | None) -> float:
        """``duration``, or the time the thesis' motion takes to turn the card to ``theta``."""
        tr = self._thesis_motion(theta)
        turned = np.abs(tr.rotation)
        if duration is not None:
            T = finite_scalar("duration", duration)
        elif abs(theta) < turned[-1]:
            T = float(np.interp(abs(theta), turned, tr.t))
        else:
            T = float(tr.t[-1])
        return max(T, 1e-3)

    def _duration(self, goal: _Goal, duration: float | None) -> float:
        """The motion's length for ``goal``: that of its first initial guess, not simulated."""
        if goal.contacts is None and goal.position is None:
            return self._thesis_duration(goal.theta, duration)
        return self._straight_duration(goal.theta, duration)

    def _straight_duration(self, theta: float, duration: float | None) -> float:
        if duration is not None:
            return finite_scalar("duration", duration)
        return max(self._thesis_duration(theta, None), 2.0)

    def _straight_guess(
        self,
        theta: float,
        contacts: NDArray[np.float64] | None,
        duration: float | None,
        position: NDArray[np.float64] | None = None,
    ) -> tuple[dict[str, NDArray[np.float64]], float]:
        """A physical guess for contact and position goals: fingertips heading straight there.

        Each fingertip moves at constant world velocity from its start to where the goal
        contact (the initial contact without a contact goal) would be with the card turned to
        θ and its centre at the goal position (the initial one without a position goal); the
        simulator gives the motion that results (consistent physics, if not the goal).
        """
        from .simulate import simulate_planar_motion

        p = self.problem
        T = self._straight_duration(theta, duration)
        target = np.asarray(p.contacts_body if contacts is None else contacts)
        centre = np.asarray(p.pose[:2] if position is None else position)
        start = np.asarray(p.contacts_body) @ rotation_2d(p.pose[2]).T + np.asarray(p.pose[:2])
        end = target @ rotation_2d(theta).T + centre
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
        p = self.problem
        lo, hi = p.fn_bounds if p.fn_bounds is not None else (0.0, np.inf)
        fn = np.clip(np.asarray(p.fn, float), lo, hi)  # the problem's force, within the bounds
        U = np.vstack([U, np.zeros((p.n_spin, N)), np.tile(fn[:, None], N)[: p.n_fn]])
        return {
            "X": X,
            "U": U,
            "V": np.repeat(Vk, 4, axis=1),
            "H": Vk,
            "T": np.array([[T if self.nlp.objective == "time" else 0.0]]),
        }

    # --- from the NLP's arrays to a Plan -----------------------------------------------------

    def _plan(
        self,
        raw: dict[str, Any],
        goal: _Goal,
        T: float,
        sensitivity: dict[str, Any] | None = None,
    ) -> Plan:
        """The plan of a raw solution; ``sensitivity``: the objective's goal sensitivity
        (:func:`planner.transcription.goal_sensitivity`), kept in ``plan.objective``."""

        a = raw["arrays"]
        p = self.problem
        n, N = p.n_contacts, self.nlp.knots
        X, V = a["X"], a["V"]
        controls = self.nlp.split_controls(a["U"])
        U = controls["velocity"]
        pose = np.column_stack([X[0] / MM, X[1] / MM, X[2]])
        cb = (X[3:].T / MM).reshape(N + 1, n, 2)
        velocity = (U.T / MM).reshape(N, n, 2)
        spin = controls["spin"].T if p.allow_spin else np.zeros((N, n))
        fn = controls["fn"].T if p.fn_bounds is not None else np.tile(p.fn, (N, 1))
        V1 = V[:, ::4].T  # stage-1 twists: at each interval's start
        # The wrenches the plan's smoothed physics transmits (physics.flow_wrench, vectorised).
        th = pose[:N, 2]
        c, s = np.cos(th)[:, None], np.sin(th)[:, None]
        uw = U.T.reshape(N, n, 2)  # [mm/s, world]
        ub = np.stack([c * uw[..., 0] + s * uw[..., 1], -s * uw[..., 0] + c * uw[..., 1]], -1)
        cx, cy = X[3:-1:2, :N].T, X[4::2, :N].T  # [mm]
        slip = np.stack(
            [
                ub[..., 0] - (V1[:, 0:1] - V1[:, 2:3] * cy),
                ub[..., 1] - (V1[:, 1:2] + V1[:, 2:3] * cx),
                spin - V1[:, 2:3],
            ],
            -1,
        )
        lam_mm = np.asarray(p.lam, float) * MM
        eps = self.SMOOTHING[-1] * MM
        norm = np.sqrt(
            slip[..., 0] ** 2 + slip[..., 1] ** 2 + (lam_mm * slip[..., 2]) ** 2 + eps**2
        )
        F = np.asarray(p.mu, float) * fn / norm
        wx, wy, wm = F * slip[..., 0], F * slip[..., 1], F * lam_mm**2 * slip[..., 2]
        force = np.stack([c * wx - s * wy, s * wx + c * wy], -1)
        moment = wm / MM
        return Plan(
            t=np.linspace(0.0, T, N + 1),
            pose=pose,
            contacts_body=cb,
            velocity=velocity,
            spin=spin,
            normal_force=fn,
            force=force,
            moment=moment,
            object_twist=np.column_stack([V1[:, :2] / MM, V1[:, 2]]),
            mu=p.mu.copy(),
            lam=p.lam.copy(),
            goal={"theta": goal.theta, "contacts": goal.contacts, "position": goal.position},
            problem={"name": p.name, "parameters": p.parameters},
            objective={
                "name": self.nlp.objective,
                "value": raw["f"],
                **({} if sensitivity is None else {"goal_sensitivity": sensitivity}),
            },
            solver=solver_summary(raw, self.nlp),
        )


#: How each objective scales when a motion is re-timed (rates times ``r``, the step times
#: ``1/r``): as ``r**a`` (the step times rates squared: ``a = 1``; the step times a slip
#: distance rate, one-homogeneous: ``a = 0``).
_OBJECTIVE_POWER = {"nrb": 1, "effort": 1, "slip": 0}


def _between(start: _Goal | None, goal: _Goal, fraction: float) -> _Goal | None:
    """The goal ``fraction`` of the way from ``start`` to ``goal`` (rotation, contacts and
    position each on the straight line), or ``None`` without a comparable ``start``."""
    if start is None or (start.contacts is None) != (goal.contacts is None):
        return None
    if (start.position is None) != (goal.position is None):
        return None

    def on_line(a: Any, b: Any) -> Any:
        return None if b is None else a + fraction * (b - a)

    return _Goal(
        start.theta + fraction * (goal.theta - start.theta),
        on_line(start.contacts, goal.contacts),
        on_line(start.position, goal.position),
    )


def _retimed(
    last: dict[str, Any], duration: float, nlp: PlanNLP
) -> tuple[dict[str, NDArray[np.float64]], tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """A plan's (scaled) arrays and multipliers as the start of a motion of ``duration`` [s].

    The quasistatic physics is rate independent: the same path over another time is the same
    motion with every rate (fingertip velocities and spins, stage twists, the NRB helper)
    scaled by ``r`` = the old duration over the new. Equilibrium (up to the smoothing ε) and
    continuity hold as before; the speed limits and spin bounds, which are on rates, may not
    (Newton's active sets and IPOPT take them up). With the objective scaling as ``r**a``
    (:data:`_OBJECTIVE_POWER`), stationarity holds again with the multipliers of the
    equilibrium, continuity, goal and contact-bound rows scaled by ``r**a``, of the speed
    rows (squared rates) by ``r**(a - 2)`` and of the spin bounds by ``r**(a - 1)``.

    Started as it was, a plan of another duration is far from the new one: Newton's method
    can diverge, and IPOPT's warm start takes more iterations. The minimum-time objective's
    plan is returned as it is (its duration is a variable of the NLP).
    """
    arrays = last["arrays"]
    lam_x, lam_g = np.asarray(last["lam_x"]), np.asarray(last["lam_g"])
    if nlp.objective not in _OBJECTIVE_POWER:
        return dict(arrays), (lam_x, lam_g)
    problem = nlp.problem
    ratio = float(last["duration"]) / float(duration)
    a = _OBJECTIVE_POWER[nlp.objective]
    rates = 2 * problem.n_contacts + problem.n_spin  # the controls that are rates
    U = np.array(arrays["U"], dtype=float)
    U[:rates] *= ratio
    retimed = {
        **arrays,
        "U": U,
        "V": np.asarray(arrays["V"]) * ratio,
        "H": np.asarray(arrays["H"]) * ratio,
    }
    scale_g = np.full(lam_g.shape, ratio**a)
    for name, begin, stop in nlp.constraints.blocks:
        if name.startswith("speed"):
            scale_g[begin:stop] = ratio ** (a - 2)
    scale_x = np.full(lam_x.shape, ratio**a)
    start, (nu, N) = nlp.variables.layout["U"]
    spin = start + np.arange(nu * N).reshape(nu, N, order="F")[2 * problem.n_contacts : rates]
    scale_x[spin.reshape(-1)] = ratio ** (a - 1)
    return retimed, (lam_x * scale_x, lam_g * scale_g)


def _resampled(
    arrays: dict[str, NDArray[np.float64]], knots: int
) -> dict[str, NDArray[np.float64]]:
    """A plan's (scaled) arrays on ``knots`` intervals of the same motion: the states
    interpolated linearly in time, each new interval's controls, stage twists and NRB helper
    those of the old interval that holds its midpoint."""
    X = arrays["X"]
    M = X.shape[1] - 1
    old, new = np.linspace(0.0, 1.0, M + 1), np.linspace(0.0, 1.0, knots + 1)
    holder = np.minimum(((np.arange(knots) + 0.5) * M / knots).astype(int), M - 1)
    V = arrays["V"]
    stages = V.reshape(V.shape[0], M, 4)[:, holder].reshape(V.shape[0], 4 * knots)
    return {
        "X": np.stack([np.interp(new, old, row) for row in X]),
        "U": arrays["U"][:, holder],
        "V": stages,
        "H": arrays["H"][:, holder],
        "T": arrays["T"].copy(),
    }


def _goal_array(
    name: str, value: ArrayLike | None, built_for: bool, shape: tuple[int, ...], option: str
) -> NDArray[np.float64] | None:
    """A goal array of ``shape``: refused unless the planner was built for it, then required."""
    if value is None:
        if built_for:
            raise InputError(name, None, f"a goal of shape {shape} (the planner has {option})")
        return None
    if not built_for:
        raise InputError(name, "given", f"a planner built with {option}")
    arr = finite_array(name, value)
    if arr.shape != shape:
        raise InputError(name, f"array of shape {arr.shape}", f"shape {shape}")
    return arr


def _diagnosis(raw: dict[str, Any]) -> dict[str, Any]:
    """The solver's status and worst constraint, for a :class:`PlanningError`."""
    return {
        "status": raw["status"],
        "worst_violation": raw["worst_violation"],
        "worst_constraint": raw["worst_constraint"],
    }
