"""The per-step RB/NRB QP: every installed backend, a persistent OSQP workspace, CasADi's
``conic`` through a function buffer, and the closed forms, timed and judged side by side.

    python benchmarks/qp_benchmark.py [--settings default|quick] [-o DIR]

writes ``DIR/qp_benchmark.{csv,md}`` (default ``benchmarks/results/``); a progress bar goes
to standard error. The work is done by :func:`planner.bench.qp.run_qp_benchmark`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import RESULTS

from planner.bench.qp import SETTINGS, run_qp_benchmark
from planner.exceptions import PlannerError


def progress_bar(done: int, total: int, width: int = 40) -> None:
    """Draw ``[####....] done/total`` on standard error."""
    filled = int(width * done / max(total, 1))
    end = "\n" if done >= total else ""
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total}{end}")
    sys.stderr.flush()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--settings", choices=sorted(SETTINGS), default="default")
    parser.add_argument(
        "-o",
        "--output",
        "--out",
        dest="out",
        type=Path,
        default=RESULTS,
        help="folder for the results",
    )
    args = parser.parse_args(argv)
    try:
        result = run_qp_benchmark(args.settings, args.out, progress=progress_bar)
    except PlannerError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for key, value in result.headline.items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
    print("wrote", result.csv_path, result.markdown_path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
