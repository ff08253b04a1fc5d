"""Regenerate every named figure (``planner figure --list``) into
``benchmarks/results/figures/``, plus the card animation.

    python benchmarks/figures.py
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import matplotlib

matplotlib.use("Agg")

from _report import RESULTS

from planner.plotting import FIGURES, animate_planar, make_figure, save_figure
from planner.simulate import simulate_card


def main() -> None:
    out = RESULTS / "figures"
    out.mkdir(parents=True, exist_ok=True)
    for name in FIGURES:
        path = save_figure(make_figure(name), out / f"fig-{name}.png")
        print("wrote", path)
    print("wrote", animate_planar(simulate_card(), out / "card.gif"))


if __name__ == "__main__":
    main()
