"""Compiled against interpreted interval functions (values and derivatives), side by side.

    python benchmarks/compiled_timing.py [--repeats 7]

writes ``benchmarks/results/compiled_timing.{csv,md}``. For the NLP benchmark's headline
units (card rotations at N = 50, rotation-plus-contact goals at N = 100, the
hemi-ellipsoid at N = 25) it builds the default IPOPT planner twice, once with the interval
derivatives compiled (:mod:`planner.compiled`) and once with ``PLANNER_COMPILE=0`` (CasADi's
virtual machine), and times the NLP benchmark's cold, warm (from the neighbouring goal's
plan) and hot (the same goal again) plans with each, the two alternating repeat by repeat so
that the machine's drift falls on both. Every plan of the first repeat is verified by
re-simulation; a plan that fails it counts as not correct.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import RESULTS, stamp

from planner.bench.report import write_table_csv
from planner.io import atomic_write_text

DESCRIPTION = (
    "For the NLP benchmark's headline units (card rotations at N = 50, rotation-plus-"
    "contact goals at N = 100, the hemi-ellipsoid at N = 25) the default IPOPT planner is "
    "built twice, once with the interval's values and derivatives compiled "
    "(`planner.compiled`) and once with `PLANNER_COMPILE=0` (CasADi's virtual machine), and"
    " each times the NLP benchmark's cold, warm (from the neighbouring goal's plan) and hot"
    " (the same goal again) plans, the two alternating repeat by repeat so that the "
    "machine's drift falls on both. Every plan of the first repeat is verified by re-"
    "simulation; a plan that fails it counts as not correct."
)
UNITS = (("card-rotation", 50), ("card-rotation-contacts", 100), ("hemi", 25))
MODES = ("compiled", "interpreted")


def _build(mode: str, set_name: str, knots: int, cache: str | None = None):
    """The benchmark's IPOPT runner for one unit, built in ``mode`` (and ``cache``)."""
    from planner.bench.nlp_sets import GOAL_SETS, default_methods

    method = next(m for m in default_methods(60.0, 25) if m.name == "ipopt")
    settings = {"PLANNER_COMPILE": "1" if mode == "compiled" else "0"}
    if cache is not None:
        settings["PLANNER_CACHE_DIR"] = cache
    previous = {name: os.environ.get(name) for name in settings}
    os.environ.update(settings)
    try:
        t0 = time.perf_counter()
        runner = method.make(GOAL_SETS[set_name], knots)
        build_s = time.perf_counter() - t0
    finally:
        for name, value in previous.items():
            if value is None:
                del os.environ[name]
            else:
                os.environ[name] = value
    return GOAL_SETS[set_name], runner, build_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    header = [
        "goal_set",
        "knots",
        "mode",
        "goal",
        "start",
        "repeat",
        "build_s",
        "solve_s",
        "nlp_s",
        "iterations",
        "correct",
    ]
    rows: list[list] = []
    first_build: dict[tuple[str, int], float] = {}
    for set_name, knots in UNITS:
        with tempfile.TemporaryDirectory(prefix="planner-cache-") as empty:
            first_build[set_name, knots] = _build("compiled", set_name, knots, empty)[2]
        built = {mode: _build(mode, set_name, knots) for mode in MODES}
        for repeat in range(args.repeats):
            for mode in MODES if repeat % 2 == 0 else MODES[::-1]:
                goal_set, runner, build_s = built[mode]
                for goal in goal_set.goals:
                    runner.prepare(*goal.neighbour)
                    outcomes = {"warm": runner.run(goal.angle, goal.target, True)}
                    outcomes["cold"] = runner.run(goal.angle, goal.target, False)
                    outcomes["hot"] = runner.run(goal.angle, goal.target, True)
                    for start, out in outcomes.items():
                        correct = out.plan is not None
                        if correct and repeat == 0:
                            correct = bool(out.plan.verify().ok)
                        rows.append(
                            [
                                set_name,
                                knots,
                                mode,
                                goal.name,
                                start,
                                repeat,
                                build_s,
                                out.solve_s,
                                out.nlp_s,
                                out.iterations,
                                correct,
                            ]
                        )
            print(f"{set_name} N={knots}: repeat {repeat + 1}/{args.repeats}", flush=True)
    lines = [
        "# Compiled against interpreted interval functions (values and derivatives)",
        "",
        stamp(),
        "",
        DESCRIPTION,
        "",
        f"Median wall-clock time of the plan call [ms] over {args.repeats} repeats and the "
        "set's goals (retries, guesses and smoothing stages included, verification not); "
        "`correct`: plans of the first repeat that passed their re-simulation.",
        "",
        "| goal set | N | start | compiled [ms] | interpreted [ms] | speed-up | iterations "
        "(compiled / interpreted) | correct | build: compiling / cached / interpreted [s] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for set_name, knots in UNITS:
        for start in ("cold", "warm", "hot"):
            pick = {
                mode: [
                    r
                    for r in rows
                    if r[0] == set_name and r[1] == knots and r[2] == mode and r[4] == start
                ]
                for mode in MODES
            }
            med = {m: 1e3 * float(np.median([r[7] for r in pick[m]])) for m in MODES}
            its = {m: float(np.median([r[9] for r in pick[m]])) for m in MODES}
            first = {m: [r for r in pick[m] if r[5] == 0] for m in MODES}
            ok = sum(r[10] for m in MODES for r in first[m])
            total = sum(len(first[m]) for m in MODES)
            build = {m: pick[m][0][6] for m in MODES}
            lines.append(
                f"| {set_name} | {knots} | {start} | {med['compiled']:.1f} | "
                f"{med['interpreted']:.1f} | {med['interpreted'] / med['compiled']:.2f}× | "
                f"{its['compiled']:.0f} / {its['interpreted']:.0f} | {ok}/{total} | "
                f"{first_build[set_name, knots]:.2f} / {build['compiled']:.2f} / "
                f"{build['interpreted']:.2f} |"
            )
    lines += [
        "",
        "Build times: `compiling`, the planner built with an empty cache (its interval "
        "derivatives compiled, once per machine); `cached`, built again with them in the "
        "cache; `interpreted`, with `PLANNER_COMPILE=0`.",
        "",
    ]
    print("\n".join(lines), flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_table_csv(RESULTS / "compiled_timing.csv", header, rows)
    atomic_write_text(RESULTS / "compiled_timing.md", "\n".join(lines))


if __name__ == "__main__":
    main()
