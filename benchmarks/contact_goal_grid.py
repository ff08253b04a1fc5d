"""Robustness of the card planner over a grid of rotation-and-contact goals.

    python benchmarks/contact_goal_grid.py [--knots 50]

writes ``benchmarks/results/contact_goal_grid.{csv,md}`` (``contact_goal_grid_n{N}`` at other
knots than 50). Every goal pairs a final rotation
(−10° to −75°) with final contact points moved from the start (0, ±15) mm in the card frame,
and is planned cold (``warm=False``) with the planner's defaults, then judged by
``plan.verify()`` (re-simulation by the converged simulator). The NLP benchmark's goal sets
are a few of these; this grid shows where the planner needs its fallbacks (longer durations,
the least-effort route) and what they cost.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import stamp, write

DESCRIPTION = (
    "Every goal pairs a final rotation with final contact points moved from the start "
    "(0, ±15) mm in the card frame (the second finger's at −(x, y)); each is planned cold "
    "(`warm=False`) with the planner's defaults, then judged by `plan.verify()` "
    "(re-simulation by the converged simulator). The NLP benchmark's contact goal sets are "
    "two of these; the grid shows where the planner needs its fallbacks (a longer duration, "
    "the least-effort route) and what they cost."
)

ROTATIONS_DEG = (-10.0, -20.0, -30.0, -45.0, -60.0, -75.0)
#: Final contact points (x, y) [m] of the first finger in the card frame (the second at −(x, y)).
CONTACTS = ((0.002, 0.014), (0.003, 0.015), (0.004, 0.012), (0.006, 0.018))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--knots", type=int, default=50)
    args = parser.parse_args(argv)
    from planner.plan import PlanningError
    from planner.planning import CardPlanner

    planner = CardPlanner(knots=args.knots, contact_goal=True)
    header = [
        "theta_deg",
        "x_mm",
        "y_mm",
        "planned",
        "correct",
        "plan_s",
        "duration_s",
        "objective",
    ]
    rows: list[list[float]] = []
    for degrees in ROTATIONS_DEG:
        for x, y in CONTACTS:
            goal = [[x, y], [-x, -y]]
            start = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    plan = planner.plan(np.radians(degrees), goal, warm=False, verify=False)
                except PlanningError:
                    plan = None
            elapsed = time.perf_counter() - start
            if plan is None:
                rows.append([degrees, x * 1e3, y * 1e3, 0, 0, elapsed, np.nan, np.nan])
            else:
                ok = plan.verify().ok
                value = float(plan.objective["value"])
                rows.append([degrees, x * 1e3, y * 1e3, 1, int(ok), elapsed, plan.t[-1], value])
            print(f"{degrees:g}° ({x * 1e3:g}, {y * 1e3:g}) mm: {rows[-1][3:]}", flush=True)
    table = np.asarray(rows)
    planned, correct = int(table[:, 3].sum()), int(table[:, 4].sum())
    times = table[table[:, 4] == 1, 5]
    lines = [
        f"# Card plans over a grid of rotation-and-contact goals (N = {args.knots})",
        "",
        stamp(),
        "",
        DESCRIPTION,
        "",
        f"**{correct} of {len(rows)} goals planned and verified** ({planned} returned a plan); "
        f"plan time (cold, verification not included) median {np.median(times):.3g} s, "
        f"largest {times.max():.3g} s."
        if times.size
        else f"**{correct} of {len(rows)} goals planned and verified.**",
        "",
        "| θ [°] | contacts (x, y) [mm] | verified | plan [s] | duration [s] | objective |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        verdict = "yes" if r[4] else ("plan failed verification" if r[3] else "no plan")
        lines.append(
            f"| {r[0]:g} | ({r[1]:g}, {r[2]:g}) | {verdict} | {r[5]:.3g} | {r[6]:.3g} | "
            f"{r[7]:.5g} |"
        )
    lines += [
        "",
        "A duration longer than the default (the thesis' time to turn that far, at least 2 s) "
        "means no motion of the default length reached the goal and the planner took "
        "`CardPlanner.LONGER` times it.",
        "",
    ]
    name = "contact_goal_grid" if args.knots == 50 else f"contact_goal_grid_n{args.knots}"
    csv_path, md_path = write(name, header, rows, "\n".join(lines))
    print(f"wrote {csv_path} {md_path}")
    return 0 if correct == len(rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
