"""Describe a grasp of your own in a file (examples/my_grasp.toml), simulate it, plan it.

    python examples/own_grasp_from_file.py [GRASP.toml] [-o DIR]

Writes DIR/my_grasp_summary.png (the object and fingertip paths, its angular speed, the RB/NRB
split and the contact wrenches on their limit surfaces), DIR/my_grasp.csv (every sample) and
DIR/my_grasp_plan.json: the least-sliding fingertip motion (the NRB objective) that brings
the object to where the file's own motion took it, verified by re-simulation
(``planner verify DIR/my_grasp_plan.json`` checks it again).
"""

import argparse
from pathlib import Path

import matplotlib
import numpy as np

from planner import Goal, Planner
from planner.grasp import PlanarGrasp
from planner.grasp_file import load_grasp
from planner.plotting import plot_summary, save_figure
from planner.simulate_grasp import simulate_grasp

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
here = Path(__file__).resolve().parent
parser.add_argument("grasp", type=Path, nargs="?", default=here / "my_grasp.toml")
parser.add_argument(
    "-o",
    "--output",
    "--out",
    dest="out",
    type=Path,
    default=Path("."),
    help="folder for the outputs",
)
parser.add_argument("--quick", action="store_true", help="plan over 10 intervals, not 20")
args = parser.parse_args()
matplotlib.use("Agg")  # write files, never open a window
args.out.mkdir(parents=True, exist_ok=True)

# load_grasp checks every field (units included: "60 mm", "2 N", "3 mm/s") and names the one at
# fault; it also returns the file's [simulation] table in SI units.
grasp, settings = load_grasp(args.grasp)
if not isinstance(grasp, PlanarGrasp):  # a solid: planner.simulate_spatial instead
    raise SystemExit(f"{args.grasp} holds a spatial grasp; this example simulates planar ones")
duration = settings.get("duration", 3.0)  # [s]

# The same grasp is Python data too: e.g. grasp.with_fingers(fn=3.0) presses every finger
# harder, and planner.grasp_file.save_grasp(grasp, "g.toml") writes it back to a file.
trajectory = simulate_grasp(grasp, duration)

figure = save_figure(plot_summary(trajectory), args.out / "my_grasp_summary.png")
table = trajectory.to_csv(args.out / "my_grasp.csv")
print(
    f"{grasp.name or args.grasp.name}: turned {np.degrees(trajectory.rotation[-1]):.2f} deg "
    f"(counter-clockwise positive) in {trajectory.t[-1]:.2f} s; {trajectory.termination}"
)

# Plan to the same final pose (reachable: the file's motion got there) with least sliding;
# plan() returns only a plan that its re-simulation confirms.
goal = Goal(rotation=float(trajectory.pose[-1, 2]), position=trajectory.pose[-1, :2])
plan = Planner(grasp, knots=10 if args.quick else 20).plan(goal, duration=trajectory.t[-1])
plan_file = plan.save(args.out / "my_grasp_plan.json")
check = plan.verification
print(
    f"planned: final rotation off by {np.degrees(check.rotation_error):.2e} deg and position "
    f"by {check.position_error * 1e3:.2e} mm on re-simulation; NRB norm "
    f"{check.objective:.4g} mm²/s (re-simulated) against the file's motion's "
    f"{trajectory.objective_integral('nrb') * 1e6:.4g}"
)
print(f"wrote {figure}, {table} and {plan_file}")
