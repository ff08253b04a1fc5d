"""Where a cold card plan's time goes, and the least any solver on this transcription could take.

    python benchmarks/cold_breakdown.py [--knots 25 50 100] [--repeats 3]

writes ``benchmarks/results/cold_breakdown.{csv,md}``.

The goals are the NLP benchmark's
rotation-plus-contact card goals (:data:`planner.bench.nlp_sets.GOAL_SETS`). A cold plan
(``plan(goal, warm=False, verify=False)``, after one untimed plan of another goal: the
solvers built and loaded) is split into the simulator's initial guess, IPOPT's first
homotopy stage (its iterations, and the part of its time spent evaluating the NLP's
functions, from CasADi's statistics), and the later stages (Newton's method on the KKT
conditions where it converges, IPOPT where it does not).

**The floor.** The cheapest iteration this transcription has is one iteration of
:class:`planner.kkt_newton.KKTNewton` (structured elimination in C, a banded LU, the
NLP's derivatives through compiled buffers). It is measured in the plan's own Newton
stages: the medians of its three parts (the KKT system built and solved; the Hessian; the
first derivatives at the new point), the residual test and the call's fixed cost left out.
The floor of a cold plan is its guess, plus IPOPT's first-stage iterations at that cost
each, plus the later stages as they ran. It assumes an interior-point method of our own
that needs no more iterations than IPOPT and costs no more per iteration than one Newton
step with a fixed active set: a real one costs more (barrier terms, a line search, the
barrier rule's extra solve), so the floor is a lower bound on this transcription, guess and
homotopy.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import RESULTS, stamp

from planner import kkt_newton as kkt_newton_module
from planner import nlp as nlp_module
from planner.bench.nlp_sets import GOAL_SETS
from planner.bench.report import write_table_csv
from planner.io import atomic_write_text
from planner.planning import CardPlanner

#: A cold plan "under 20 ms" at N = 100 is the NLP benchmark's goal (issue 5).
GOAL_MS = 20.0

HEADER = [
    "goal",
    "knots",
    "repeat",
    "total_s",
    "guess_s",
    "first_stage_s",
    "first_stage_iterations",
    "first_stage_evaluations_s",
    "later_stages_s",
    "later_stages",
    "newton_step_s",
    "floor_s",
]


class _Recorder:
    """While active, records each solve a plan makes: IPOPT calls (time, iterations, time in
    the NLP's functions), Newton re-solves (time, steps) and the initial guesses' time."""

    def __init__(self) -> None:
        self.solves: list[dict[str, Any]] = []
        self.guess_s = 0.0
        self._depth = 0  # guesses made of other guesses are counted once
        self.parts: dict[str, list[float]] = {"step": [], "hessian": [], "functions": []}
        self._saved: list[tuple[Any, str, Any]] = []

    def __enter__(self) -> _Recorder:
        run, newton = nlp_module.run_nlp_solver, kkt_newton_module.KKTNewton.solve

        def recorded_run(solver: Any, *args: Any, **kwargs: Any) -> Any:
            raw = run(solver, *args, **kwargs)
            stats = solver.stats()
            evaluations = sum(v for k, v in stats.items() if k.startswith("t_wall_nlp_"))
            self.solves.append(
                {
                    "by": "ipopt",
                    "s": raw["solve_time_s"],
                    "iterations": raw["iterations"],
                    "evaluations_s": float(evaluations),
                }
            )
            return raw

        def recorded_newton(solver: Any, *args: Any, **kwargs: Any) -> Any:
            raw = newton(solver, *args, **kwargs)
            self.solves.append(
                {"by": "newton", "s": raw["solve_time_s"], "iterations": raw["iterations"]}
            )
            return raw

        self._saved = [
            (nlp_module, "run_nlp_solver", run),
            (kkt_newton_module.KKTNewton, "solve", newton),
        ]
        nlp_module.run_nlp_solver = recorded_run  # type: ignore[assignment]
        kkt_newton_module.KKTNewton.solve = recorded_newton  # type: ignore[method-assign]
        step, buffered = kkt_newton_module.KKTNewton._step, kkt_newton_module._Buffered.__call__

        def timed_step(solver: Any, *args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            out = step(solver, *args, **kwargs)
            self.parts["step"].append(time.perf_counter() - t0)
            return out

        def timed_buffered(function: Any, *args: Any) -> Any:
            t0 = time.perf_counter()
            out = buffered(function, *args)
            # The Hessian's function has one output; the first derivatives' four.
            self.parts["hessian" if len(out) == 1 else "functions"].append(time.perf_counter() - t0)
            return out

        self._saved += [
            (kkt_newton_module.KKTNewton, "_step", step),
            (kkt_newton_module._Buffered, "__call__", buffered),
        ]
        kkt_newton_module.KKTNewton._step = timed_step  # type: ignore[method-assign]
        kkt_newton_module._Buffered.__call__ = timed_buffered  # type: ignore[method-assign]
        for name in ("_straight_guess", "_guess", "_coarse_guess"):
            method = getattr(CardPlanner, name)
            self._saved.append((CardPlanner, name, method))
            setattr(CardPlanner, name, self._timed(method))
        return self

    def _timed(self, method: Any) -> Any:
        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            self._depth += 1
            try:
                return method(*args, **kwargs)
            finally:
                self._depth -= 1
                if self._depth == 0:
                    self.guess_s += time.perf_counter() - t0

        return timed

    def newton_step_s(self) -> float:
        """The least a Newton iteration took [s]: the medians of its step (the KKT system
        built and solved), its Hessian and its first derivatives at the new point, over the
        Newton re-solves recorded (NaN if none)."""
        if not self.parts["step"]:
            return float("nan")
        return float(sum(np.median(v) for v in self.parts.values()))

    def __exit__(self, *exc: object) -> None:
        for owner, name, value in self._saved:
            setattr(owner, name, value)


def _measure(knots: int, repeats: int) -> list[list[object]]:
    goal_set = GOAL_SETS["card-rotation-contacts"]
    planner = CardPlanner(knots=knots, **goal_set.planner)
    planner.prepare()
    warm_up = goal_set.goals[-1]
    planner.plan(warm_up.neighbour[0], warm_up.neighbour[1], warm=False, verify=False)
    rows: list[list[object]] = []
    for goal in goal_set.goals:
        for repeat in range(repeats):
            with _Recorder() as rec:
                t0 = time.perf_counter()
                planner.plan(goal.angle, goal.target, warm=False, verify=False)
                total = time.perf_counter() - t0
            first, later = rec.solves[0], rec.solves[1:]
            step = rec.newton_step_s()
            later_s = sum(s["s"] for s in later)
            floor = rec.guess_s + first["iterations"] * step + later_s
            rows.append(
                [
                    goal.name,
                    knots,
                    repeat,
                    total,
                    rec.guess_s,
                    first["s"],
                    first["iterations"],
                    first.get("evaluations_s", float("nan")),
                    later_s,
                    " ".join(f"{s['by']}:{s['iterations']}" for s in later),
                    step,
                    floor,
                ]
            )
            print(dict(zip(HEADER, rows[-1], strict=True)), flush=True)
    return rows


def _markdown_text(docstring_part: str) -> str:
    """A paragraph of this module's docstring as one Markdown line (roles dropped)."""
    text = re.sub(r":\w+:`([^`]*)`", r"`\1`", docstring_part.replace("\n", " ").strip())
    return text.replace("``", "`")


def _markdown(rows: list[list[object]], repeats: int) -> str:
    col = {name: i for i, name in enumerate(HEADER)}

    def med(group: list[list[object]], name: str) -> float:
        return float(np.median([float(r[col[name]]) for r in group]))  # type: ignore[arg-type]

    lines = [
        "# Cold card plans: where the time goes, and the floor",
        "",
        stamp(),
        "",
        *(line for part in __doc__.split("\n\n")[3:] for line in (_markdown_text(part), "")),
        f"Medians over {repeats} cold plans of each goal; times in ms.",
        "",
        "| goal | N | plan | guess | IPOPT first stage (its; in functions) | later stages "
        "| Newton iteration | floor |",
        "|---|---|---|---|---|---|---|---|",
    ]
    groups: dict[tuple[str, int], list[list[object]]] = {}
    for r in rows:
        groups.setdefault((str(r[0]), int(r[1])), []).append(r)  # type: ignore[call-overload]
    for (name, knots), group in groups.items():
        ms = {k: 1e3 * med(group, k) for k in HEADER if k.endswith("_s")}
        iterations = med(group, "first_stage_iterations")
        lines.append(
            f"| {name} | {knots} | {ms['total_s']:.1f} | {ms['guess_s']:.1f} "
            f"| {ms['first_stage_s']:.1f} ({iterations:g}; {ms['first_stage_evaluations_s']:.1f}) "
            f"| {ms['later_stages_s']:.1f} ({group[-1][col['later_stages']]}) "
            f"| {ms['newton_step_s']:.2f} | {ms['floor_s']:.1f} |"
        )
    at_100 = [r for r in rows if int(r[1]) == 100]  # type: ignore[call-overload]
    if at_100:
        plan_ms = 1e3 * med(at_100, "total_s")
        floor_ms = 1e3 * med(at_100, "floor_s")
        fixed_ms = 1e3 * float(
            np.median([float(r[col["guess_s"]]) + float(r[col["later_stages_s"]]) for r in at_100])  # type: ignore[arg-type]
        )
        lines += [
            "",
            f"At N = 100 (both goals): cold plan median {plan_ms:.1f} ms, floor median "
            f"{floor_ms:.1f} ms (the guess and the later stages alone: {fixed_ms:.1f} ms), "
            f"against the goal of {GOAL_MS:g} ms: "
            + ("the floor is above it." if floor_ms > GOAL_MS else "the floor is below it."),
        ]
    lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--knots", type=int, nargs="+", default=[25, 50, 100])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error(f"--repeats={args.repeats} is not allowed: expected an integer >= 1")
    if any(n < 2 for n in args.knots):
        parser.error(f"--knots={args.knots} is not allowed: expected integers >= 2")
    rows: list[list[object]] = []
    for knots in args.knots:
        rows += _measure(knots, args.repeats)
    markdown = _markdown(rows, args.repeats)
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_table_csv(RESULTS / "cold_breakdown.csv", HEADER, rows)
    atomic_write_text(RESULTS / "cold_breakdown.md", markdown)
    print(markdown)


if __name__ == "__main__":
    main()
