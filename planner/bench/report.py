"""Stamps and files shared by the benchmarks: machine, versions, date; long-format CSV."""

from __future__ import annotations

import csv
import datetime as _dt
import io
import os
import platform
from collections.abc import Iterable, Sequence
from importlib import metadata
from pathlib import Path

import numpy as np

from ..io import atomic_write_text

__all__ = ["BASE_PACKAGES", "machine", "markdown_table", "stamp", "write_table_csv"]

BASE_PACKAGES = ("planner", "numpy", "scipy", "casadi", "qpsolvers", "osqp")
"""Packages whose versions every report records."""


def machine(extra_packages: Sequence[str] = ()) -> str:
    """One line: CPU, cores, OS, Python, and the versions of the libraries that matter.

    Args:
        extra_packages: Distribution names recorded after :data:`BASE_PACKAGES` (e.g. the
            QP backends a benchmark ran).
    """
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = []
    for name in dict.fromkeys((*BASE_PACKAGES, *extra_packages)):
        try:
            versions.append(f"{name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            versions.append(f"{name} (not installed)")
    return (
        f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}; " + ", ".join(versions)
    )


def stamp(extra_packages: Sequence[str] = ()) -> str:
    """Date and machine (see :func:`machine`), for the head of a report."""
    now = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    return f"Generated {now} on {machine(extra_packages)}."


def write_table_csv(
    path: str | os.PathLike[str],
    header: Sequence[str],
    rows: Iterable[Sequence[object]],
    *,
    digits: int | None = None,
) -> Path:
    """Write a long-format table (text and numbers) as CSV, atomically.

    Floats keep full precision (``repr``) unless ``digits`` gives the significant digits to
    keep; booleans are written ``1``/``0``.
    """
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow([_cell(x, digits) for x in row])
    return atomic_write_text(path, buffer.getvalue())


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[object]]) -> list[str]:
    """Lines of a Markdown table (cells already formatted as text)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines


def _cell(x: object, digits: int | None) -> str:
    if isinstance(x, (bool, np.bool_)):
        return "1" if x else "0"
    if isinstance(x, (float, np.floating)):
        return repr(float(x)) if digits is None else f"{float(x):.{digits}g}"
    return str(x)
