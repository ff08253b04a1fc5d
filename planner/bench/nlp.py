"""The plan-NLP benchmark: the library's planners, other CasADi solvers and a baseline.

Goal sets (:data:`~planner.bench.nlp_sets.GOAL_SETS`): card rotations, rotations with contact
goals, contacts moved with the card held still, hemi-ellipsoid yaw and height goals. For each
goal set × knot count ``N`` × method the planner is built once (construction timed apart) and
every goal is planned from three starts (card goals from four):

- **cold**: from the simulator's guess, ``plan(goal, warm=False)``;
- **warm**: the goal's neighbour planned cold first (untimed), then
  ``plan(goal, warm=True)``: the planner starts from the neighbour's plan;
- **hot**: right after the goal's cold plan, ``plan(goal, warm=True)`` again: a re-solve of
  the same goal from its own plan (the card's planner: one solve at the final smoothing from
  the previous arrays and multipliers; the hemi-ellipsoid's: its warm path, the smoothing
  ladder from the previous arrays);
- **track** (card goals): then ``plan(goal.track, warm=True)``: one cycle of a 100 Hz
  replanning loop, the goal moved a little further (:data:`~planner.bench.nlp_sets.TRACK_DEG`,
  :data:`~planner.bench.nlp_sets.TRACK_M`) and planned from the goal's plan.

Plans are made with ``verify=False`` and then judged by ``plan.verify()`` (re-simulation by
the converged simulator): **success** = a plan came back (no
:class:`~planner.exceptions.PlanningError`), **correct** = it also passed verification.
Failures are rows, never exceptions.

Entry point: :func:`run_nlp_benchmark` (used by ``benchmarks/nlp_benchmark.py`` and
``planner bench nlp``).
"""

from __future__ import annotations

import os
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import InputError, UnknownNameError
from ..io import atomic_write_text
from ..qp import _quiet_stdout
from .nlp_report import headline, render_markdown, summarise
from .nlp_sets import GOAL_SETS, GoalSet, NLPGoal, NLPMethod, Outcome, Runner, default_methods
from .qp import _load
from .report import write_table_csv
from .sweep import run_sweep, sweep_label

__all__ = [
    "CSV_COLUMNS",
    "GOAL_SETS",
    "SETTINGS",
    "NLPBenchResult",
    "NLPBenchSettings",
    "NLPMethod",
    "default_methods",
    "run_nlp_benchmark",
]

CSV_COLUMNS = (
    "goal_set",
    "goal",
    "knots",
    "start",
    "method",
    "success",
    "correct",
    "iterations",
    "build_s",
    "solve_s",
    "nlp_s",
    "verify_s",
    "objective",
    "replayed_objective",
    "goal_corrected_objective",
    "rotation_error",
    "contact_error",
    "status",
)
"""Columns of ``nlp_benchmark.csv``: one row per goal × knots × start × method. Times [s];
``rotation_error`` [rad] and ``contact_error`` [m] from the verification (NaN without a plan);
``objective`` in the library's units (lengths in mm): the NLP's own value, then the same
objective on the re-simulated motion (``replayed_objective``) and that referred to the goal
(``goal_corrected_objective``; see :class:`planner.plan.Verification`)."""


@dataclass(frozen=True)
class NLPBenchSettings:
    """A preset.

    Attributes:
        name: Preset name (recorded in the report).
        knots: Knot counts ``N`` for the card (the hemi-ellipsoid stops at its set's
            ``max_knots``).
        goal_sets: Names of the goal sets (see :data:`GOAL_SETS`).
        goals_per_set: Goals taken from each set (``None``: all).
        methods: Method names to run (``None``: all of :func:`default_methods`).
        other_max_knots: Largest ``N`` for the non-default CasADi solvers.
        time_limit_s: Time [s] charged to a failure in the shifted geometric means, and the
            baseline's CPU-time limit per solve.
        shift_s: Shift of the geometric means [s].
        fit_from: Smallest ``N`` of the growth-exponent fit.
        set_max_knots: Largest ``N`` per goal set name, over the set's own ``max_knots``.
        set_goals: Goals taken per goal set name, over ``goals_per_set``.
        baseline_max_knots: Largest ``N`` of the baseline per goal set name.
        budget_s: Wall-clock budget of the run [s]: once spent, the remaining units
            (method × goal set × ``N``, run in order of increasing ``N``) are skipped and
            listed in the report; ``None``: no budget.
        repeats: Timings of each successful warm, hot and track start: it is run again
            from the same previous plan (restored) up to this many times in all, while its
            runs add up to less than ``repeat_budget_s``, and its median time counts (a
            single run of a short re-solve drifts with the machine's load). Cold starts run
            once.
        repeat_budget_s: See ``repeats`` [s].
    """

    name: str
    knots: tuple[int, ...]
    goal_sets: tuple[str, ...]
    goals_per_set: int | None = None
    methods: tuple[str, ...] | None = None
    other_max_knots: int = 25
    time_limit_s: float = 20.0
    shift_s: float = 1e-3
    fit_from: int = 25
    set_max_knots: dict[str, int] = field(default_factory=dict)
    set_goals: dict[str, int] = field(default_factory=dict)
    baseline_max_knots: dict[str, int] = field(default_factory=dict)
    budget_s: float | None = None
    repeats: int = 1
    repeat_budget_s: float = 1.0


SETTINGS: dict[str, NLPBenchSettings] = {
    "default": NLPBenchSettings(
        "default",
        knots=(25, 50, 100, 200, 400),
        goal_sets=("card-rotation", "card-rotation-contacts", "card-held-still", "hemi"),
        set_goals={"hemi": 1},
        baseline_max_knots={"card-rotation-contacts": 50, "card-held-still": 50},
        budget_s=2400.0,
        repeats=7,
    ),
    "quick": NLPBenchSettings(
        "quick",
        knots=(25, 50),
        goal_sets=("card-rotation", "card-rotation-contacts"),
        goals_per_set=1,
        methods=("ipopt", "baseline"),
        time_limit_s=10.0,
        set_max_knots={"card-rotation-contacts": 25},
    ),
}
"""Named presets (``--settings default|quick``). The default preset runs every card set at
every N (a cold contact goal plans quickly up to N = 400, though its re-simulation takes far
longer); the hemi-ellipsoid set stops at its own ``max_knots`` (cold plans take seconds), and
the baseline stops contact goals at N = 50 (it fails them all there). The quick preset stops
contact goals at N = 25 and leaves out the held-still and hemi-ellipsoid sets and the other
CasADi solvers (each would take it past a minute)."""


@dataclass(frozen=True)
class NLPBenchResult:
    """What :func:`run_nlp_benchmark` measured and wrote.

    Attributes:
        rows: The CSV rows (see :data:`CSV_COLUMNS`).
        summary: Per ``(method, knots, start)``: rates and times [s].
        headline: The issue's goals and the numbers behind them.
        csv_path, markdown_path: The files written.
    """

    rows: list[tuple[Any, ...]]
    summary: dict[tuple[str, int, str], dict[str, float]]
    headline: dict[str, Any]
    csv_path: Path
    markdown_path: Path


def _resolve(settings: str | NLPBenchSettings) -> NLPBenchSettings:
    if isinstance(settings, NLPBenchSettings):
        preset = settings
    elif isinstance(settings, str) and settings in SETTINGS:
        preset = SETTINGS[settings]
    else:
        raise UnknownNameError("settings", str(settings), list(SETTINGS))
    if not preset.knots or any(
        isinstance(k, bool) or not isinstance(k, int) or k < 2 for k in preset.knots
    ):
        raise InputError("settings.knots", preset.knots, "integers >= 2")
    for name in preset.goal_sets:
        if name not in GOAL_SETS:
            raise UnknownNameError("settings.goal_sets", name, list(GOAL_SETS))
    if preset.goals_per_set is not None and (
        not isinstance(preset.goals_per_set, int) or preset.goals_per_set < 1
    ):
        raise InputError("settings.goals_per_set", preset.goals_per_set, "None or an integer >= 1")
    for name in ("time_limit_s", "shift_s"):
        value = getattr(preset, name)
        if not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
            raise InputError(f"settings.{name}", value, "a finite number > 0")
    return preset


def _methods(preset: NLPBenchSettings, methods: Sequence[NLPMethod] | None) -> list[NLPMethod]:
    chosen = list(
        default_methods(preset.time_limit_s, preset.other_max_knots) if methods is None else methods
    )
    if methods is None and preset.methods is not None:
        known = {m.name: m for m in chosen}
        for name in preset.methods:
            if name not in known:
                raise UnknownNameError("settings.methods", name, list(known))
        chosen = [known[name] for name in preset.methods]
    names = [m.name for m in chosen]
    if len(set(names)) != len(names):
        raise InputError("methods", names, "methods with distinct names")
    return chosen


def _row(
    goal_set: GoalSet,
    goal: NLPGoal,
    knots: int,
    start: str,
    method: NLPMethod,
    build_s: float,
    out: Outcome,
) -> tuple[Any, ...]:
    """One CSV row: the outcome, judged by the plan's own re-simulation."""
    correct, verify_s = False, float("nan")
    rot = con = objective = replayed = corrected = float("nan")
    status = out.status
    if out.plan is not None:
        objective = float(out.plan.objective.get("value", np.nan))
        t0 = time.perf_counter()
        try:
            check = out.plan.verify()
        except Exception as exc:  # a replay that breaks down is a wrong plan, not a crash
            status = f"verification raised {type(exc).__name__}: {exc}"[:200]
        else:
            correct = bool(check.ok)
            rot = float(getattr(check, "rotation_error", getattr(check, "yaw_error", np.nan)))
            con = float(check.contact_error)
            replayed = float(getattr(check, "objective", np.nan))
            corrected = float(getattr(check, "goal_corrected_objective", np.nan))
        verify_s = time.perf_counter() - t0
    return (
        goal_set.name,
        goal.name,
        knots,
        start,
        method.name,
        out.plan is not None,
        correct,
        out.iterations,
        build_s,
        out.solve_s,
        out.nlp_s,
        verify_s,
        objective,
        replayed,
        corrected,
        rot,
        con,
        status,
    )


def _unit(
    method: NLPMethod,
    goal_set: GoalSet,
    goals: Sequence[NLPGoal],
    knots: int,
    repeats: int = 1,
    repeat_budget_s: float = 1.0,
) -> list[tuple[Any, ...]]:
    """Every goal of a set at one knot count with one method (built once); warm, hot and
    track starts timed as :class:`NLPBenchSettings` ``repeats`` says."""
    rows: list[tuple[Any, ...]] = []
    try:
        runner: Runner | None = method.make(goal_set, knots)
        build_s = runner.build_s if runner is not None else float("nan")
    except Exception as exc:  # a method that cannot even be built fails everywhere
        runner, build_s = None, float("nan")
        failure = Outcome(None, float("nan"), float("nan"), 0, f"build raised {exc}"[:200])

    for goal in goals:
        if runner is None:
            rows += [
                _row(goal_set, goal, knots, s, method, build_s, failure) for s in method.starts
            ]
            continue
        if "warm" in method.starts:
            runner.prepare(*goal.neighbour)
            warm = _timed(runner, (goal.angle, goal.target), repeats, repeat_budget_s)
            rows.append(_row(goal_set, goal, knots, "warm", method, build_s, warm))
        cold = runner.run(goal.angle, goal.target, False)
        rows.append(_row(goal_set, goal, knots, "cold", method, build_s, cold))
        no_plan = Outcome(None, float("nan"), float("nan"), 0, "no cold plan to start from")
        if "hot" in method.starts:
            # Only a goal that was planned has a plan of its own to start from.
            hot = (
                _timed(runner, (goal.angle, goal.target), repeats, repeat_budget_s)
                if cold.plan is not None
                else no_plan
            )
            rows.append(_row(goal_set, goal, knots, "hot", method, build_s, hot))
        if "track" in method.starts and goal.track is not None:
            # One cycle of a replanning loop: the goal a little further, from this goal's plan.
            track = (
                _timed(runner, goal.track, repeats, repeat_budget_s)
                if cold.plan is not None
                else no_plan
            )
            rows.append(_row(goal_set, goal, knots, "track", method, build_s, track))
    return rows


def _timed(runner: Runner, goal: tuple[float, Any], repeats: int, budget_s: float) -> Outcome:
    """A start from the runner's previous plan to ``goal`` (``(angle, target)``), run again
    from the same previous plan while it succeeded, up to ``repeats`` runs in all and while
    they add up to less than ``budget_s`` [s]; the first run's outcome with the median
    times."""
    before = runner.previous()
    first = runner.run(*goal, True)
    solve, nlp = [first.solve_s], [first.nlp_s]
    while first.plan is not None and len(solve) < repeats and sum(solve) < budget_s:
        runner.restore(before)
        again = runner.run(*goal, True)
        solve.append(again.solve_s)
        nlp.append(again.nlp_s)
    return replace(first, solve_s=float(np.median(solve)), nlp_s=float(np.median(nlp)))


def _goals(preset: NLPBenchSettings, goal_set: GoalSet) -> Sequence[NLPGoal]:
    return goal_set.goals[: preset.set_goals.get(goal_set.name, preset.goals_per_set)]


def _quiet_unit(
    preset: NLPBenchSettings, method: NLPMethod, goal_set: GoalSet, knots: int
) -> list[tuple[Any, ...]]:
    with warnings.catch_warnings(), _quiet_stdout():
        warnings.simplefilter("ignore")
        return _unit(
            method,
            goal_set,
            _goals(preset, goal_set),
            knots,
            preset.repeats,
            preset.repeat_budget_s,
        )


def _unit_task(item: tuple[NLPBenchSettings, str, str, int]) -> list[tuple[Any, ...]]:
    """One unit in a worker: rebuild the named method and goal set, run, return the rows."""
    preset, method_name, set_name, knots = item
    method = next(m for m in _methods(preset, None) if m.name == method_name)
    return _quiet_unit(preset, method, GOAL_SETS[set_name], knots)


def _run_unit_here(
    preset: NLPBenchSettings,
) -> Callable[[tuple[NLPMethod, GoalSet, int]], list[tuple[Any, ...]]]:
    def run(unit: tuple[NLPMethod, GoalSet, int]) -> list[tuple[Any, ...]]:
        return _quiet_unit(preset, *unit)

    return run


def run_nlp_benchmark(
    settings: str | NLPBenchSettings = "default",
    out_dir: str | os.PathLike[str] = ".",
    *,
    progress: Callable[[int, int], None] | None = None,
    methods: Sequence[NLPMethod] | None = None,
    jobs: int | None = None,
    scheduler: Any = None,
) -> NLPBenchResult:
    """Run the plan-NLP benchmark and write ``nlp_benchmark.csv`` and ``nlp_benchmark.md``.

    Args:
        settings: A preset name (``"default"``, ``"quick"``; see :data:`SETTINGS`) or an
            :class:`NLPBenchSettings`.
        out_dir: Folder for the files (created if missing); files are written atomically.
        progress: Called as ``progress(done, total)`` after each method × goal set × ``N``.
        methods: The methods to run (default: :func:`default_methods`, filtered by the
            preset's ``methods``). Custom methods run in this process (``jobs`` ignored).
        jobs: Worker processes for the method × goal set × ``N`` units (``None``: one per
            core, see :mod:`.sweep`; 1: in this process). Each unit is timed in its worker.
        scheduler: A Dask scheduler address (or client/cluster) to run the units on instead.

    Returns:
        The rows, the summary, the headline and the paths written.

    Raises:
        UnknownNameError: Unknown preset, goal set or method name.
        InputError: Invalid preset values, an unusable ``out_dir``, duplicate method names,
            invalid ``jobs`` or an unusable ``scheduler``.
    """
    preset = _resolve(settings)
    folder = Path(out_dir)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("out_dir", str(out_dir), f"a writable folder ({exc.strerror})") from exc
    chosen = _methods(preset, methods)
    sets = [GOAL_SETS[name] for name in preset.goal_sets]
    units = [
        (m, s, n)
        for s in sets
        for n in preset.knots
        for m in chosen
        if s.problem in m.problems
        and (m.goal_sets is None or s.name in m.goal_sets)
        and n <= min(preset.set_max_knots.get(s.name, s.max_knots), m.max_knots)
        and (m.name != "baseline" or n <= preset.baseline_max_knots.get(s.name, n))
    ]
    # Smallest N first, the slow hemi-ellipsoid last: a spent budget cuts the least useful.
    units.sort(key=lambda u: (u[1].problem == "hemi", u[2]))
    load_start = _load()
    t_start = time.perf_counter()
    if methods is None:
        # Workers rebuild the methods from the preset: NLPMethod factories are closures.
        items: list[Any] = [(preset, m.name, s.name, n) for m, s, n in units]
        task: Callable[[Any], list[tuple[Any, ...]]] = _unit_task
    else:
        items, task, jobs, scheduler = list(units), _run_unit_here(preset), 1, None
    results = run_sweep(
        task, items, jobs=jobs, scheduler=scheduler, budget_s=preset.budget_s, progress=progress
    )
    rows: list[tuple[Any, ...]] = []
    skipped: list[str] = []
    for (method, goal_set, knots), unit_rows in zip(units, results, strict=True):
        if unit_rows is None:
            skipped.append(f"{method.name} on {goal_set.name} at N = {knots}")
        else:
            rows += unit_rows
    elapsed = time.perf_counter() - t_start
    summary = summarise(rows, preset)
    head = headline(rows, preset)
    csv_path = write_table_csv(folder / "nlp_benchmark.csv", CSV_COLUMNS, rows, digits=6)
    text = render_markdown(
        preset,
        sets,
        chosen,
        rows,
        head,
        elapsed,
        (load_start, _load()),
        skipped,
        sweep_label(jobs, scheduler),
    )
    md_path = atomic_write_text(folder / "nlp_benchmark.md", text)
    return NLPBenchResult(rows, summary, head, csv_path, md_path)
