"""Shared pieces of the benchmark scripts: machine and version stamps, CSV + Markdown."""

from __future__ import annotations

import datetime as _dt
import platform
from importlib import metadata
from pathlib import Path

import numpy as np

from planner.io import atomic_write_text, write_csv

RESULTS = Path(__file__).resolve().parent / "results"


def machine() -> str:
    """One line: CPU, cores, OS, Python, and the versions of the libraries that matter."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os

    versions = []
    for name in ("planner", "numpy", "scipy", "casadi", "qpsolvers", "osqp"):
        try:
            versions.append(f"{name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            versions.append(f"{name} (not installed)")
    return (
        f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}; " + ", ".join(versions)
    )


def stamp() -> str:
    """Date and machine, for the head of a report."""
    now = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    return f"Generated {now} on {machine()}."


def write(
    name: str, header: list[str], rows: list[list[float]], markdown: str
) -> tuple[Path, Path]:
    """Write ``results/<name>.csv`` and ``results/<name>.md`` atomically."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    csv_path = write_csv(RESULTS / f"{name}.csv", header, np.asarray(rows, dtype=float))
    md_path = atomic_write_text(RESULTS / f"{name}.md", markdown)
    return csv_path, md_path
