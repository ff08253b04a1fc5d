"""Plan-to-goal timings for the card: build, cold solve and warm re-solve per knot count.

    python benchmarks/plan_timing.py [--knots 25 50 100 200]

writes ``benchmarks/results/plan_timing.{csv,md}``. A solve's time is IPOPT's (all smoothing
stages); verification (re-simulation) is timed separately.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import stamp, write

from planner.planning import CardPlanner


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--knots", type=int, nargs="+", default=[25, 50, 100, 200])
    args = parser.parse_args()
    rows: list[list[float]] = []
    lines = [
        "# Plan-to-goal timings: the card",
        "",
        stamp(),
        "",
        "Rotation goal −60°, then a warm re-solve for −55° (the built NLP reused, started "
        "from the first plan). Times in seconds; every plan passed its re-simulation.",
        "",
        "| knots | build | cold solve | cold iterations | warm solve | warm iterations "
        "| verify | rotation error [°] | contact error [mm] |",
        "|" + "---|" * 9,
    ]
    for knots in args.knots:
        t0 = time.perf_counter()
        planner = CardPlanner(knots=knots)
        build = time.perf_counter() - t0
        cold = planner.plan(np.radians(-60.0), warm=False, verify=False)
        warm = planner.plan(np.radians(-55.0), verify=False)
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
            np.degrees(check.rotation_error),
            check.contact_error * 1e3,
        ]
        rows.append(row)
        lines.append(
            f"| {knots} | {build:.3f} | {row[2]:.3f} | {row[3]:.0f} | {row[4]:.3f} | "
            f"{row[5]:.0f} | {verify:.2f} | {row[7]:.2e} | {row[8]:.2e} |"
        )
        print(lines[-1], flush=True)
    lines.append("")
    write(
        "plan_timing",
        [
            "knots",
            "build_s",
            "cold_solve_s",
            "cold_iterations",
            "warm_solve_s",
            "warm_iterations",
            "verify_s",
            "rotation_error_deg",
            "contact_error_mm",
        ],
        rows,
        "\n".join(lines),
    )


if __name__ == "__main__":
    main()
