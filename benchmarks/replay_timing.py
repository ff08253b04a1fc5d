"""Replays (``plan.verify()``): time per replay and which path each instant's solve took.

    python benchmarks/replay_timing.py [--repeats 3]

writes ``benchmarks/results/replay_timing.{csv,md}``. A replay re-simulates a plan's
fingertip controls with the converged simulator; each of its instants is solved from the
previous one's answer (:func:`planner.quasistatic.solve_instant` with ``initial_twist``).
The plans: a card rotation (every contact slides), the card turned by spinning fingertips
(both slide slowly, mostly in spin), and a hemi-ellipsoid goal (a fingertip sticks for part
of the motion). For each, the instants are counted by the path that answered them: Newton
on the exact objective (every contact slides), the held-contact active set (some stick),
or the smoothing continuation (the fallback, and every cold start).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import RESULTS, stamp

from planner import quasistatic
from planner.bench.report import write_table_csv
from planner.io import atomic_write_text

PATHS = ("exact Newton", "held active set", "continuation")


def _card_rotation() -> Any:
    from planner.planning import CardPlanner

    return CardPlanner(knots=50).plan(np.radians(-60.0), verify=False)


def _card_spinning() -> Any:
    from planner.planning import CardPlanner

    planner = CardPlanner(knots=25, contact_goal=True, allow_spin=True)
    return planner.plan(np.radians(-40.0), [[0.0, 0.015], [0.0, -0.015]], verify=False)


def _hemi() -> Any:
    from planner.spatial_planning import HemiEllipsoidPlanner

    return HemiEllipsoidPlanner(knots=10).plan(np.radians(-20.0), 0.025, verify=False)


CASES: dict[str, tuple[str, Callable[[], Any]]] = {
    "card-rotation": ("card, −60°, N = 50", _card_rotation),
    "card-spinning": ("card, −40° by spinning fingertips, contacts kept, N = 25", _card_spinning),
    "hemi": ("hemi-ellipsoid, −20°, contacts at 2.5 cm, N = 10", _hemi),
}


class _PathCounter:
    """Counts, while active, which path answered each instant solved from a neighbour."""

    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()
        self._saved: dict[str, Any] = {}

    def __enter__(self) -> _PathCounter:
        exact, warm = quasistatic._exact_newton, quasistatic._warm_active_set
        minimum = quasistatic._min_dissipation

        def counted_exact(*args: Any) -> Any:
            out = exact(*args)
            self.counts["exact Newton"] += out is not None
            return out

        def counted_warm(*args: Any) -> Any:
            out = warm(*args)
            self.counts["held active set"] += out is not None
            return out

        def counted_minimum(*args: Any) -> Any:
            self.counts["continuation"] += 1
            return minimum(*args)

        self._saved = {
            "_exact_newton": exact,
            "_warm_active_set": warm,
            "_min_dissipation": minimum,
        }
        quasistatic._exact_newton = counted_exact  # type: ignore[assignment]
        quasistatic._warm_active_set = counted_warm  # type: ignore[assignment]
        quasistatic._min_dissipation = counted_minimum  # type: ignore[assignment]
        return self

    def __exit__(self, *exc: object) -> None:
        for name, function in self._saved.items():
            setattr(quasistatic, name, function)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error(f"--repeats={args.repeats} is not allowed: expected an integer >= 1")
    header = ["case", "repeat", "replay_s", "ok", "max_residual", *PATHS]
    rows: list[list[object]] = []
    for name, (_, make) in CASES.items():
        plan = make()
        for repeat in range(args.repeats):
            with _PathCounter() as counter:
                t0 = time.perf_counter()
                check = plan.verify()
                elapsed = time.perf_counter() - t0
            counts = [counter.counts[p] for p in PATHS]
            rows.append([name, repeat, elapsed, check.ok, check.max_residual, *counts])
        print(f"{name}: {rows[-1]}", flush=True)
    lines = [
        "# Replays: time and the path of each instant",
        "",
        stamp(),
        "",
        __doc__.split("\n\n", 2)[2].replace("\n", " ").strip(),
        "",
        f"Median over {args.repeats} replays of the same plan; the counts are of one replay.",
        "",
        "| plan | replay [s] | verified | largest residual | " + " | ".join(PATHS) + " |",
        "|---|---|---|---|" + "---|" * len(PATHS),
    ]
    for name, (what, _) in CASES.items():
        mine = [r for r in rows if r[0] == name]
        seconds = float(np.median([float(r[2]) for r in mine]))  # type: ignore[arg-type]
        last = mine[-1]
        ok = "yes" if all(r[3] for r in mine) else "NO"
        counts = " | ".join(str(c) for c in last[5:])
        lines.append(f"| {what} | {seconds:.2f} | {ok} | {float(last[4]):.1e} | {counts} |")  # type: ignore[arg-type]
    lines.append("")
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_table_csv(RESULTS / "replay_timing.csv", header, rows)
    atomic_write_text(RESULTS / "replay_timing.md", "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
