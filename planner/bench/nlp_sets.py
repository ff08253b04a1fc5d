"""Goal sets and methods of the plan-NLP benchmark (:mod:`~planner.bench.nlp`).

A goal is what a planner is asked for (card: final rotation [rad], optionally final contacts
[m, card frame]; hemi-ellipsoid: final yaw [rad] and contact heights [m]), with a
neighbouring goal from whose plan the *warm* start begins. A method makes a runner for one
goal set and knot count; the runner plans cold, warm and hot and reports what it did.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..exceptions import PlannerError

__all__ = [
    "GOAL_SETS",
    "GoalSet",
    "NLPGoal",
    "NLPMethod",
    "Outcome",
    "Runner",
    "baseline_method",
    "default_methods",
    "library_method",
]


@dataclass(frozen=True)
class NLPGoal:
    """One goal and its neighbour.

    Attributes:
        name: Label in the CSV (e.g. ``"-30deg c(3,15)mm"``).
        angle: Final rotation (card) or yaw (hemi-ellipsoid) [rad].
        target: Card: ``(2, 2)`` final contacts [m] or ``None``; hemi: ``(3,)`` heights [m].
        neighbour: ``(angle, target)`` of the neighbouring goal planned before a warm start.
        track: ``(angle, target)`` of the goal one cycle of a 100 Hz replanning loop further
            along (from the neighbour through this goal): the *track* start plans it from
            this goal's plan; ``None``: no track start.
    """

    name: str
    angle: float
    target: Any
    neighbour: tuple[float, Any]
    track: tuple[float, Any] | None = None


@dataclass(frozen=True)
class GoalSet:
    """Goals that share a planner configuration.

    Attributes:
        name: Set name.
        problem: ``"card"`` or ``"hemi"``.
        goals: The goals, in order (quick presets take the first).
        planner: Keyword arguments of the planner (``contact_goal``, ``objective``).
        duration: Length of every motion [s] (``None``: the planner's choice).
        max_knots: Largest ``N`` the set is run at (hemi plans are slow).
        description: One line for the report.
    """

    name: str
    problem: str
    goals: tuple[NLPGoal, ...]
    planner: dict[str, Any] = field(default_factory=dict)
    duration: float | None = None
    max_knots: int = 400
    description: str = ""


#: One cycle of a 100 Hz replanning loop (the *track* start): the goal's rotation moves
#: 0.5° (a goal turning at 50°/s), or its contacts 0.1 mm (at 10 mm/s).
TRACK_DEG = 0.5
TRACK_M = 1e-4


def _deg(x: float) -> float:
    return float(np.radians(x))


def _c(x: float, y: float) -> list[list[float]]:
    return [[x, y], [-x, -y]]


GOAL_SETS: dict[str, GoalSet] = {
    s.name: s
    for s in (
        GoalSet(
            "card-rotation",
            "card",
            tuple(
                NLPGoal(
                    f"{d:g}deg",
                    _deg(d),
                    None,
                    (_deg(d + 5 if d < -10 else d - 5), None),
                    (_deg(d - TRACK_DEG if d < -10 else d + TRACK_DEG), None),
                )
                for d in (-45.0, -10.0, -75.0)
            ),
            description="final rotation only (nrb objective, the planner's duration)",
        ),
        GoalSet(
            "card-rotation-contacts",
            "card",
            (
                NLPGoal(
                    "-30deg c(3,15)mm",
                    _deg(-30),
                    _c(0.003, 0.015),
                    (_deg(-35), _c(0.003, 0.015)),
                    (_deg(-30 + TRACK_DEG), _c(0.003, 0.015)),
                ),
                NLPGoal(
                    "-60deg c(6,18)mm",
                    _deg(-60),
                    _c(0.006, 0.018),
                    (_deg(-55), _c(0.006, 0.018)),
                    (_deg(-60 - TRACK_DEG), _c(0.006, 0.018)),
                ),
            ),
            planner={"contact_goal": True},
            description="final rotation and final contacts (nrb objective)",
        ),
        GoalSet(
            "card-held-still",
            "card",
            (
                NLPGoal(
                    "0deg c(3,18)mm",
                    0.0,
                    _c(0.003, 0.018),
                    (0.0, _c(0.003, 0.016)),
                    (0.0, _c(0.003, 0.018 + TRACK_M)),
                ),
            ),
            planner={"contact_goal": True, "objective": "effort"},
            duration=6.0,
            description="contacts moved with the card held still (θ = 0, effort, 6 s)",
        ),
        GoalSet(
            "hemi",
            "hemi",
            (
                NLPGoal("-20deg h25mm", _deg(-20), [0.025] * 3, (_deg(-25), [0.025] * 3)),
                NLPGoal(
                    "-30deg h(30,20,25)mm",
                    _deg(-30),
                    [0.03, 0.02, 0.025],
                    (_deg(-25), [0.03, 0.02, 0.025]),
                ),
            ),
            # Cold plans and their replays grow fast with N (nlp_benchmark.md): N = 400 would
            # keep one worker busy far longer than the rest of the run.
            max_knots=200,
            description="hemi-ellipsoid: final yaw and contact heights (effort objective)",
        ),
    )
}
"""The goal sets, by name."""


@dataclass
class Outcome:
    """What one plan call did.

    Attributes:
        plan: The plan (``None`` on failure).
        solve_s: Wall-clock time of the plan call, without verification [s].
        nlp_s: Time inside the NLP solver, summed over its calls [s].
        iterations: Solver iterations, summed over its calls.
        status: The solver's last status, or why it failed.
    """

    plan: Any
    solve_s: float
    nlp_s: float
    iterations: int
    status: str


class _Counted:
    """Wraps a built NLP's (or a Newton re-solver's) ``solve`` to add up the solver's time and
    iterations."""

    def __init__(self, nlp: Any) -> None:
        self.nlp, self.solve = nlp, nlp.solve
        self.time, self.iterations, self.status = 0.0, 0, ""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        raw = self.solve(*args, **kwargs)
        self.time += raw["solve_time_s"]
        self.iterations += max(int(raw["iterations"]), 0)
        self.status = str(raw["status"])
        return raw


class Runner:
    """A built planner for one goal set and knot count (see :func:`library_method`)."""

    def __init__(self, planner: Any, goal_set: GoalSet, build_s: float) -> None:
        self.planner, self.goal_set, self.build_s = planner, goal_set, build_s

    def _call(self, angle: float, target: Any, warm: bool) -> Any:
        # CardPlanner.plan(theta, contacts, ...) and HemiEllipsoidPlanner.plan(yaw, heights, ...)
        return self.planner.plan(
            angle, target, duration=self.goal_set.duration, warm=warm, verify=False
        )

    def run(self, angle: float, target: Any, warm: bool) -> Outcome:
        """Plan (``warm``: from this planner's previous plan); failures become outcomes."""
        # The planner's own NLP and those of its fallback routes (built on their first use:
        # one built during this call is not counted).
        # The card planner's Newton re-solvers (planner.kkt_newton) are among its solvers too.
        nlps = [getattr(self.planner, name, None) for name in ("nlp", "_effort", "_monotone")]
        nlps += [newton for _, newton in getattr(self.planner, "_newton", {}).values()]
        counters = [_Counted(n) for n in nlps if n is not None]
        for c in counters:
            c.nlp.solve = c
        t0 = time.perf_counter()
        plan, status = None, ""
        try:
            plan = self._call(angle, target, warm)
        except PlannerError as exc:
            status = f"{type(exc).__name__}: {getattr(exc, 'status', '') or exc}"
        except Exception as exc:  # a backend's own error: recorded, never raised
            status = f"{type(exc).__name__}: {exc}"
        elapsed = time.perf_counter() - t0
        for c in counters:
            del c.nlp.solve
        nlp_s = sum(c.time for c in counters)
        iterations = sum(c.iterations for c in counters)
        if plan is not None:
            status = str(plan.solver.get("status", ""))
            if not counters:  # a planner with its own solver (the baseline)
                nlp_s = float(plan.solver.get("solve_time_s", np.nan))
                iterations = int(plan.solver.get("iterations", -1))
        return Outcome(plan, elapsed, nlp_s, iterations, status.replace("\n", " ")[:200])

    def prepare(self, angle: float, target: Any) -> None:
        """Plan a goal cold and keep it as the previous plan (before a warm start)."""
        self.run(angle, target, warm=False)

    def previous(self) -> Any:
        """The plan a warm start would start from (the planner's ``_last``; ``None``)."""
        return getattr(self.planner, "_last", None)

    def restore(self, previous: Any) -> None:
        """Make ``previous`` (from :meth:`previous`) the plan the next warm start starts
        from, to time one start again."""
        if hasattr(self.planner, "_last"):
            self.planner._last = previous


@dataclass(frozen=True)
class NLPMethod:
    """A way to plan: a name, what it is, and a factory ``(goal_set, knots) -> Runner``.

    Attributes:
        name: Label in the CSV and report.
        note: One line for the report.
        make: Builds the runner (its exceptions are recorded as failures of every goal).
        problems: The problems (``"card"``, ``"hemi"``) it applies to.
        max_knots: Largest ``N`` it is run at.
        starts: The starts it is run from (``"cold"``, ``"warm"``, ``"hot"``, ``"track"``).
        goal_sets: The goal sets it is run on (``None``: every set of its problems).
    """

    name: str
    note: str
    make: Callable[[GoalSet, int], Runner]
    problems: tuple[str, ...] = ("card", "hemi")
    max_knots: int = 400
    starts: tuple[str, ...] = ("cold", "warm", "hot", "track")
    goal_sets: tuple[str, ...] | None = None


def library_method(
    solver: str,
    *,
    name: str | None = None,
    note: str = "",
    max_knots: int = 400,
    goal_sets: tuple[str, ...] | None = None,
) -> NLPMethod:
    """The library's planners (:class:`~planner.planning.CardPlanner`,
    :class:`~planner.spatial_planning.HemiEllipsoidPlanner`) with CasADi solver ``solver``."""

    def make(goal_set: GoalSet, knots: int) -> Runner:
        t0 = time.perf_counter()
        if goal_set.problem == "hemi":
            from ..spatial_planning import HemiEllipsoidPlanner

            planner: Any = HemiEllipsoidPlanner(knots=knots, solver=solver, **goal_set.planner)
        else:
            from ..planning import CardPlanner

            planner = CardPlanner(knots=knots, solver=solver, **goal_set.planner)
        # Solvers built on first use (fatrop's variants) are built here, with the construction.
        prepare = getattr(planner, "prepare", None)
        if prepare is not None:
            prepare()
        return Runner(planner, goal_set, time.perf_counter() - t0)

    return NLPMethod(name or solver, note, make, max_knots=max_knots, goal_sets=goal_sets)


def baseline_method(max_cpu_time: float, *, max_knots: int = 400) -> NLPMethod:
    """The straightforward transcription of :mod:`.nlp_baseline` (card only, cold only)."""

    def make(goal_set: GoalSet, knots: int) -> Runner:
        from ..planning import CardPlanner
        from .nlp_baseline import BaselineCardPlanner

        reference = CardPlanner(knots=knots, **goal_set.planner)
        baseline = BaselineCardPlanner(reference, max_cpu_time=max_cpu_time)
        return _BaselineRunner(baseline, goal_set, baseline.build_time_s)

    return NLPMethod(
        "baseline",
        "IPOPT defaults, multiple shooting, explicit Euler with one twist per interval, SI, "
        "no scaling, one solve at the final smoothing",
        make,
        problems=("card",),
        max_knots=max_knots,
        starts=("cold",),
    )


class _BaselineRunner(Runner):
    def _call(self, angle: float, target: Any, warm: bool) -> Any:
        return self.planner.plan(angle, target, duration=self.goal_set.duration)


def default_methods(time_limit_s: float, other_max_knots: int = 25) -> list[NLPMethod]:
    """The library default (IPOPT), CasADi's sqpmethod (on the card's rotation goals only, up
    to ``other_max_knots``: each solve takes seconds and most fail), fatrop in stage order (the
    card's rotation goals, every N), and the baseline."""
    return [
        library_method("ipopt", note="the library default: IPOPT (MUMPS), its tuned options"),
        library_method(
            "sqpmethod",
            note="CasADi's SQP, qrqp subproblems, Hessian regularised",
            max_knots=other_max_knots,
            goal_sets=("card-rotation",),
        ),
        library_method(
            "fatrop",
            note="fatrop on the NLP in stage order (planner.stage_order: a Riccati recursion "
            "over the intervals per iteration), its own derivatives of the expanded NLP; "
            "rotation goals only: on contact goals every stage ran to its iteration limit "
            "(6 of 6 goals failed at N = 25-100, 16 s or more each)",
            goal_sets=("card-rotation",),
        ),
        baseline_method(time_limit_s),
    ]
