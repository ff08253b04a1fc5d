"""Simulate the thesis' card (Xue 1994, ch. 2) turned by two soft fingers, and plot it.

    python examples/simulate_card.py [-o DIR]

Writes DIR/card_summary.png: the fingertip paths with the card's outline, its angular speed,
the RB/NRB split of the fingertip motion and the contact wrenches on their limit surfaces.
"""

import argparse
from pathlib import Path

import matplotlib
import numpy as np

from planner.plotting import plot_summary, save_figure
from planner.problems import card
from planner.simulate import simulate_card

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
# Every example takes --quick so that CI runs them all alike; this one is quick already.
parser.add_argument("--quick", action="store_true", help="(no effect: already under a second)")
args = parser.parse_args()
matplotlib.use("Agg")  # write files, never open a window
args.out.mkdir(parents=True, exist_ok=True)

# The thesis' values (36 x 48 mm card, fingers at (0, +-15 mm), mu = 0.38, f_n = 1 N, ...);
# override any of them by name, e.g. card.make(fn=2.0, mu=0.5).
thesis_card = card.make()

# Force-direction control: the fingertips' tangential forces stay along +-X and the card turns
# until a contact reaches its edge. "converged" is error-controlled; "thesis" is the thesis'
# explicit Euler at its 1 s step, shown for how far that step takes it from the exact 77.277 deg.
converged = simulate_card(thesis_card)
euler = simulate_card(thesis_card, mode="thesis", dt=1.0)

# Rotation is counter-clockwise positive; the thesis' card turns clockwise.
turned = np.degrees(-converged.rotation[-1])
figure = save_figure(plot_summary(converged), args.out / "card_summary.png")
print(
    f"card turned {turned:.4f} deg clockwise in {converged.t[-1]:.2f} s ({converged.termination}; "
    f"exact 77.277 deg, thesis Euler {np.degrees(-euler.rotation[-1]):.4f} deg)"
)
print(f"wrote {figure}")
