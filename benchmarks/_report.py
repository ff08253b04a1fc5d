"""Shared pieces of the benchmark scripts: machine and version stamps, CSV + Markdown."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planner.bench.report import machine, stamp
from planner.io import atomic_write_text, write_csv

__all__ = ["RESULTS", "machine", "stamp", "write"]

RESULTS = Path(__file__).resolve().parent / "results"


def write(
    name: str, header: list[str], rows: list[list[float]], markdown: str
) -> tuple[Path, Path]:
    """Write ``results/<name>.csv`` and ``results/<name>.md`` atomically."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    csv_path = write_csv(RESULTS / f"{name}.csv", header, np.asarray(rows, dtype=float))
    md_path = atomic_write_text(RESULTS / f"{name}.md", markdown)
    return csv_path, md_path
