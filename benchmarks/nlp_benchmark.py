"""The plan NLP: the library's planners (IPOPT), CasADi's sqpmethod and fatrop, and a
straightforward baseline transcription, timed and judged by re-simulation side by side.

    python benchmarks/nlp_benchmark.py [--settings default|quick] [-o DIR]

writes ``DIR/nlp_benchmark.{csv,md}`` (default ``benchmarks/results/``); a progress bar goes
to standard error. The work is done by :func:`planner.bench.nlp.run_nlp_benchmark`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import RESULTS
from qp_benchmark import progress_bar

from planner.bench.nlp import SETTINGS, run_nlp_benchmark
from planner.exceptions import PlannerError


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
        result = run_nlp_benchmark(args.settings, args.out, progress=progress_bar)
    except PlannerError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for key, value in result.headline.items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
    print("wrote", result.csv_path, result.markdown_path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
