"""Plan-to-goal timings for the hemi-ellipsoid: build, cold solve and warm re-solve per knots.

    python benchmarks/hemi_plan_timing.py [--knots 25 50 100]

writes ``benchmarks/results/hemi_plan_timing.{csv,md}``. A solve's time is IPOPT's (all
smoothing stages); the replay by the converged simulator is timed separately.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import stamp, write

from planner.spatial import simulate_hemi_ellipsoid
from planner.spatial_planning import HemiEllipsoidPlanner

HEADER = [
    "knots",
    "build_s",
    "cold_solve_s",
    "cold_iterations",
    "warm_solve_s",
    "warm_iterations",
    "verify_s",
    "yaw_error_deg",
    "contact_error_mm",
    "effort_ratio",
]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--knots", type=int, nargs="+", default=[25, 50, 100])
    args = parser.parse_args()
    thesis = simulate_hemi_ellipsoid()
    q = thesis.quaternion[-1]
    yaw, heights, T = 2 * np.arctan2(q[3], q[0]), thesis.heights[-1], float(thesis.t[-1])
    thesis_effort = T * 3 * 5.0**2  # the thesis' fingertips: 5 mm/s along l throughout
    rows: list[list[float]] = []
    lines = [
        "# Plan-to-goal timings: the hemi-ellipsoid",
        "",
        stamp(),
        "",
        f"Cold: the thesis motion's end state (yaw {np.degrees(yaw):.3f}°, contacts at "
        f"{heights[0] * 100:.2f} cm, {T:.3f} s), effort objective, from the thesis motion. "
        "Warm: a re-solve for −35° with contacts at 1.2 cm from the first plan. Times in "
        "seconds; both plans replayed by the converged simulator (errors of the warm one). "
        "Effort ratio: the cold plan's effort over the thesis motion's (T·n·v²).",
        "",
        "| knots | build | cold solve | cold iterations | warm solve | warm iterations "
        "| replay | yaw error [°] | contact error [mm] | effort ratio |",
        "|" + "---|" * 10,
    ]
    for knots in args.knots:
        t0 = time.perf_counter()
        planner = HemiEllipsoidPlanner(knots=knots)
        build = time.perf_counter() - t0
        cold = planner.plan(yaw, heights, duration=T, warm=False)
        warm = planner.plan(np.radians(-35.0), 0.012, verify=False)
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
            np.degrees(check.yaw_error),
            check.contact_error * 1e3,
            cold.objective["value"] / thesis_effort,
        ]
        rows.append(row)
        lines.append(
            f"| {knots} | {build:.3f} | {row[2]:.3f} | {row[3]:.0f} | {row[4]:.3f} | "
            f"{row[5]:.0f} | {verify:.2f} | {row[7]:.2e} | {row[8]:.2e} | {row[9]:.4f} |"
        )
        print(lines[-1], flush=True)
    lines.append("")
    write("hemi_plan_timing", HEADER, rows, "\n".join(lines))


if __name__ == "__main__":
    main()
