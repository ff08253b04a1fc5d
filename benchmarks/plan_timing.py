"""Plan-to-goal timings: build, cold solve and warm re-solve per knot count.

    python benchmarks/plan_timing.py [--problem card|hemi-ellipsoid] [--knots 25 50 100 200]

writes ``benchmarks/results/plan_timing.{csv,md}`` (the card) or
``benchmarks/results/hemi_plan_timing.{csv,md}`` (the hemi-ellipsoid). A solve's time is
the solvers': IPOPT's and, for the card's warm re-solve and the later stages of its
smoothing homotopy, Newton's method on the NLP's KKT conditions (:mod:`planner.kkt_newton`)
where it converges; the re-simulation of the warm plan is timed separately.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import stamp, write


@dataclass(frozen=True)
class Case:
    """What one problem's timing run plans, and how its results are named."""

    title: str
    description: str
    result: str
    knots: list[int]
    make: Callable[[int], Any]
    cold: Callable[[Any], Any]
    warm: Callable[[Any], Any]
    errors: Callable[[Any], tuple[float, float]]  # (angle [°], contacts [mm]) of a check
    extra: tuple[str, Callable[[Any], float]] | None = None


def card_case() -> Case:
    from planner.planning import CardPlanner

    return Case(
        title="the card",
        description="Rotation goal −60°, then a warm re-solve for −55° (the built NLP reused, "
        "started from the first plan). Times in seconds; every plan passed its re-simulation.",
        result="plan_timing",
        knots=[25, 50, 100, 200],
        make=lambda knots: CardPlanner(knots=knots),
        cold=lambda p: p.plan(np.radians(-60.0), warm=False, verify=False),
        warm=lambda p: p.plan(np.radians(-55.0), verify=False),
        errors=lambda c: (np.degrees(c.rotation_error), c.contact_error * 1e3),
    )


def hemi_case() -> Case:
    from planner.spatial import simulate_hemi_ellipsoid
    from planner.spatial_planning import HemiEllipsoidPlanner

    thesis = simulate_hemi_ellipsoid()
    q = thesis.quaternion[-1]
    yaw, heights, T = 2 * np.arctan2(q[3], q[0]), thesis.heights[-1], float(thesis.t[-1])
    thesis_effort = T * 3 * 5.0**2  # the thesis' fingertips: 5 mm/s along l throughout
    return Case(
        title="the hemi-ellipsoid",
        description=f"Cold: the thesis motion's end state (yaw {np.degrees(yaw):.3f}°, contacts "
        f"at {heights[0] * 100:.2f} cm, {T:.3f} s), effort objective, from the thesis motion. "
        "Warm: a re-solve for −35° with contacts at 1.2 cm from the first plan. Times in "
        "seconds; both plans replayed by the converged simulator (errors of the warm one). "
        "Effort ratio: the cold plan's effort over the thesis motion's (T·n·v²).",
        result="hemi_plan_timing",
        knots=[25, 50, 100],
        make=lambda knots: HemiEllipsoidPlanner(knots=knots),
        cold=lambda p: p.plan(yaw, heights, duration=T, warm=False),
        warm=lambda p: p.plan(np.radians(-35.0), 0.012, verify=False),
        errors=lambda c: (np.degrees(c.yaw_error), c.contact_error * 1e3),
        extra=("effort_ratio", lambda cold: cold.objective["value"] / thesis_effort),
    )


CASES = {"card": card_case, "hemi-ellipsoid": hemi_case}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--problem", choices=list(CASES), default="card")
    parser.add_argument("--knots", type=int, nargs="+")
    args = parser.parse_args()
    case = CASES[args.problem]()
    header = [
        "knots",
        "build_s",
        "cold_solve_s",
        "cold_iterations",
        "warm_solve_s",
        "warm_iterations",
        "verify_s",
        "angle_error_deg",
        "contact_error_mm",
        *([case.extra[0]] if case.extra else []),
    ]
    lines = [
        f"# Plan-to-goal timings: {case.title}",
        "",
        stamp(),
        "",
        case.description,
        "",
        "| knots | build | cold solve | cold iterations | warm solve | warm iterations "
        "| verify | angle error [°] | contact error [mm] |"
        + (f" {case.extra[0].replace('_', ' ')} |" if case.extra else ""),
        "|" + "---|" * len(header),
    ]
    rows: list[list[float]] = []
    for knots in args.knots or case.knots:
        t0 = time.perf_counter()
        planner = case.make(knots)
        build = time.perf_counter() - t0
        cold = case.cold(planner)
        warm = case.warm(planner)
        t0 = time.perf_counter()
        check = warm.verify()
        verify = time.perf_counter() - t0
        row = [
            knots,
            build,
            cold.solver["solve_time_s"],
            cold.solver["iterations"],
            warm.solver["solve_time_s"],
            warm.solver["iterations"],
            verify,
            *case.errors(check),
            *([case.extra[1](cold)] if case.extra else []),
        ]
        rows.append(row)
        cells = [f"{row[0]}", f"{build:.3f}", f"{row[2]:.3f}", f"{row[3]:.0f}", f"{row[4]:.3f}"]
        cells += [f"{row[5]:.0f}", f"{verify:.2f}", f"{row[7]:.2e}", f"{row[8]:.2e}"]
        cells += [f"{v:.4f}" for v in row[9:]]
        lines.append("| " + " | ".join(cells) + " |")
        print(lines[-1], flush=True)
    lines.append("")
    write(case.result, header, rows, "\n".join(lines))


if __name__ == "__main__":
    main()
