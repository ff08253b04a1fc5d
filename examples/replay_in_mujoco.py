"""Plan a card rotation and replay it in MuJoCo, an independent physics engine.

    pip install "planner[mujoco]"
    python examples/replay_in_mujoco.py [--quick] [-o DIR]

Writes DIR/mujoco_replay.png: the card's rotation as planned and as MuJoCo replays it, the
contacts on the card, and each contact's wrench against its limit surface (1: sliding).
"""

import argparse
import importlib.util
import sys
from pathlib import Path

import matplotlib
import numpy as np

from planner.mujoco_replay import replay_plan_in_mujoco
from planner.planning import CardPlanner
from planner.plotting import plot_replay, save_figure

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument(
    "-o",
    "--output",
    "--out",
    dest="out",
    type=Path,
    default=Path("."),
    help="folder for the figure",
)
parser.add_argument("--quick", action="store_true", help="a 30 deg turn over 10 knots")
args = parser.parse_args()
# MuJoCo is an optional extra: say so before spending time on the plan.
if importlib.util.find_spec("mujoco") is None:
    sys.exit('this example needs MuJoCo: pip install "planner[mujoco]"')

matplotlib.use("Agg")  # write files, never open a window
args.out.mkdir(parents=True, exist_ok=True)
knots, degrees = (10, -30.0) if args.quick else (25, -60.0)

plan = CardPlanner(knots=knots).plan(np.radians(degrees))
# MuJoCo's fingertips are servoed along the planned paths and press with the planned normal
# forces; its soft contacts use an elliptic cone with torsional friction mu*lambda, the same
# limit surface as the plan's. What the card does there is MuJoCo's own answer.
replay = replay_plan_in_mujoco(plan)

figure = save_figure(plot_replay(plan, replay), args.out / "mujoco_replay.png")
print(
    f"planned {degrees:.0f} deg over {knots} knots; MuJoCo ends "
    f"{np.degrees(replay.rotation_error):.3f} deg from the plan, its contacts within "
    f"{replay.worst_contact_deviation * 1e3:.3f} mm of the plan's"
)
print(f"wrote {figure}")
