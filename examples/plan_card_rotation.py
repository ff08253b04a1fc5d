"""Plan fingertip motions for the thesis' card: a rotation, then a rotation that also moves
the contacts to chosen points on the card (a contact relocation).

    python examples/plan_card_rotation.py [--quick] [-o DIR]

Writes DIR/plan_rotation.png and DIR/plan_relocation.png: the card and fingertip paths, each
finger's wrench on its limit surface, and the RB/NRB split of the planned fingertip motion.
"""

import argparse
from pathlib import Path

import matplotlib
import numpy as np

from planner.planning import CardPlanner
from planner.plotting import plot_plan, save_figure

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument(
    "-o",
    "--output",
    "--out",
    dest="out",
    type=Path,
    default=Path("."),
    help="folder for the figures",
)
parser.add_argument("--quick", action="store_true", help="10 knots instead of 25")
args = parser.parse_args()
matplotlib.use("Agg")  # write files, never open a window
args.out.mkdir(parents=True, exist_ok=True)
knots = 10 if args.quick else 25  # intervals of piecewise-constant fingertip velocities

# A planner builds its NLP once; build one per kind of goal and re-solve it for new goals.
rotation = CardPlanner(knots=knots)
# The contact goal fixes where each fingertip ends up on the card (card frame, metres).
relocation = CardPlanner(knots=knots, contact_goal=True)

goals = {
    "rotation": (rotation, np.radians(-60.0), None),
    # Turn 30 deg clockwise while the fingertips slide from (0, +-15 mm) to (+-4, +-12) mm.
    "relocation": (relocation, np.radians(-30.0), [[0.004, 0.012], [-0.004, -0.012]]),
}
for name, (planner, theta, contacts) in goals.items():
    # plan() re-simulates its controls with the converged simulator and raises
    # planner.PlanningError if they miss the goal; verify() reports by how much.
    plan = planner.plan(theta, contacts)
    check = plan.verify()
    figure = save_figure(plot_plan(plan), args.out / f"plan_{name}.png")
    print(
        f"{name}: {np.degrees(plan.pose[-1, 2]):.2f} deg in {plan.t[-1]:.2f} s over "
        f"{plan.knots} knots; re-simulated within {np.degrees(check.rotation_error):.1e} deg, "
        f"contacts within {check.contact_error * 1e3:.1e} mm; wrote {figure}"
    )
