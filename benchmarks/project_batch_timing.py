"""Per-instance time of ``project_batch`` on the stacks of the QP benchmark's sets.

    python benchmarks/project_batch_timing.py [--repeats 50] [--baseline REV]

writes ``benchmarks/results/project_batch_timing.{csv,md}``. The instances are those of
``planner bench qp --settings default`` (its generators and seed): the card (1000 rotations,
2 fingers), random planar grasps (100 per finger count, 2 to 6) and random spatial grasps
(100 per finger count, 3 to 5), each also with the benchmark's box ``|V_j| <= b_j`` on the
object twist. Every stack of one finger count is one ``project_batch`` call, timed as the
best of ``--repeats`` blocks of calls (a block lasts at least ``--min-block-ms``); a set's
time per instance is the sum of its calls over its instances, as the QP benchmark counts it.

``--baseline REV`` also times ``planner/decomposition.py`` as of the git revision ``REV``
(e.g. ``802a2d1``, the last one before the fast paths, or ``0b06828``, the last before the
native kernel), interleaved with the working tree's, so both see the same machine load.
"""

from __future__ import annotations

import argparse
import csv
import functools
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import RESULTS, stamp

from planner.bench.qp_sets import _card, _planar, _spatial
from planner.bench.report import write_table_csv
from planner.decomposition import project_batch
from planner.io import atomic_write_text

SEED = 20261213  # planner.bench.qp.QPBenchSettings.seed
GOAL = 1000.0  # the goal: this many times faster than a qpsolvers call of OSQP


def osqp_us() -> float:
    """A qpsolvers call of OSQP per step [µs]: the median over the unbounded sets of the
    committed QP benchmark (``benchmarks/results/qp_benchmark.csv``, tight settings)."""
    with open(RESULTS / "qp_benchmark.csv", newline="") as handle:
        times = [
            float(row["time_s"])
            for row in csv.DictReader(handle)
            if row["method"] == "qpsolvers:osqp"
            and row["settings"] == "tight"
            and row["set"] in ("card", "planar", "spatial")
        ]
    return float(np.median(times)) * 1e6


Stack = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def stacks() -> dict[str, list[tuple[int, Stack]]]:
    """Per set, ``(fingers, (J, v, w, lb, ub))`` per finger count, drawn as
    :func:`planner.bench.qp_sets.make_sets` draws them (same generator, same order)."""
    rng = np.random.default_rng(SEED)
    raw = {
        "card": [_card(q) for q in np.linspace(0.0, np.pi / 2, 1000)],
        "planar": [_planar(rng, n) for n in range(2, 7) for _ in range(100)],
        "spatial": [_spatial(rng, n) for n in range(3, 6) for _ in range(100)],
    }
    out: dict[str, list[tuple[int, Stack]]] = {}
    for name, items in raw.items():
        groups: dict[int, list[tuple[np.ndarray, ...]]] = {}
        for item in items:
            groups.setdefault(item[1].size // 3, []).append(item)
        out[name] = []
        for n, group in groups.items():
            J, v, w = (np.stack(a) for a in zip(*group, strict=True))
            x = project_batch(J, v, w).object_twist
            # The QP benchmark's box (planner.bench.qp_sets._bounded), one draw per instance.
            b = np.abs(x) * rng.uniform(0.3, 1.5, x.shape)
            b += 1e-6 * np.max(np.abs(x), axis=1, keepdims=True)
            out[name].append((n, (J, v, w, -b, b)))
    return out


def load_baseline(rev: str) -> tuple[str, Callable[..., Any]]:
    """The short hash of git revision ``rev`` and ``project_batch`` of its
    ``planner/decomposition.py``."""
    root = Path(__file__).resolve().parent.parent

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], cwd=root, capture_output=True, text=True, check=True
        ).stdout

    short = git("rev-parse", "--short", rev).strip()
    source = git("show", f"{short}:planner/decomposition.py")
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as handle:
        handle.write(source)
    name = "planner._baseline_decomposition"  # inside the package: its relative imports work
    spec = importlib.util.spec_from_file_location(name, handle.name)
    if spec is None or spec.loader is None:
        raise RuntimeError(f"cannot load {handle.name}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    os.unlink(handle.name)
    return short, module.project_batch


def block_time(call: Callable[[], Any], inner: int) -> float:
    t0 = time.perf_counter()
    for _ in range(inner):
        call()
    return (time.perf_counter() - t0) / inner


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--min-block-ms", type=float, default=2.0)
    parser.add_argument("--baseline", metavar="REV", help="also time this git revision")
    args = parser.parse_args()
    impls: dict[str, Callable[..., Any]] = {"working tree": project_batch}
    if args.baseline:
        short, baseline = load_baseline(args.baseline)
        impls[f"baseline {short}"] = baseline
    OSQP_US = osqp_us()
    load_start = os.getloadavg()[0]
    rows: list[list[object]] = []
    per_set: dict[tuple[str, str, bool], list[float]] = {}  # total time, instances
    for name, groups in stacks().items():
        for n, (J, v, w, lb, ub) in groups:
            for bounded in (False, True):
                kw = {"lb": lb, "ub": ub} if bounded else {}
                calls = {label: functools.partial(f, J, v, w, **kw) for label, f in impls.items()}
                inner = {
                    label: max(1, int(np.ceil(args.min_block_ms * 1e-3 / block_time(c, 1))))
                    for label, c in calls.items()
                }
                best = dict.fromkeys(calls, np.inf)
                for _ in range(args.repeats):  # interleaved: every implementation per round
                    for label, c in calls.items():
                        best[label] = min(best[label], block_time(c, inner[label]))
                for label, t in best.items():
                    batch = len(v)
                    rows.append([name, n, batch, bounded, label, t * 1e6, t * 1e6 / batch])
                    total = per_set.setdefault((name, label, bounded), [0.0, 0.0])
                    total[0] += t
                    total[1] += batch
                    print(
                        f"{name:8s} n={n} B={batch:4d} bounded={bounded!s:5s} {label:16s} "
                        f"{t * 1e6:8.1f} µs/call {t * 1e6 / batch:7.3f} µs/inst",
                        flush=True,
                    )
    load_end = os.getloadavg()[0]
    header = [
        "set",
        "fingers",
        "instances",
        "bounded",
        "implementation",
        "us_per_call",
        "us_per_instance",
    ]
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_table_csv(RESULTS / "project_batch_timing.csv", header, rows, digits=6)
    lines = [
        "# `project_batch` per instance on the QP benchmark's stacks",
        "",
        stamp(),
        "",
        f"Best of {args.repeats} blocks of calls (each >= {args.min_block_ms:g} ms) per stack; "
        f"load average {load_start:.2f} at the start and {load_end:.2f} at the end on "
        f"{os.cpu_count()} cores. The goal is {OSQP_US / GOAL:.3f} µs per instance: {GOAL:.0f}× "
        f"faster than a qpsolvers call of OSQP ({OSQP_US:.0f} µs per step, the median over the "
        "unbounded sets in `benchmarks/results/qp_benchmark.csv`).",
        "",
        "## Per set (sum of its calls over its instances)",
        "",
        "| set | bounds | implementation | µs per instance | goal met |",
        "|---|---|---|---|---|",
    ]
    pooled: dict[str, list[float]] = {}
    for (name, label, bounded), (total, count) in per_set.items():
        us = total * 1e6 / count
        met = "—" if bounded else ("yes" if us <= OSQP_US / GOAL else "no")
        lines.append(f"| {name} | {'box' if bounded else 'none'} | {label} | {us:.3f} | {met} |")
        if not bounded:
            acc = pooled.setdefault(label, [0.0, 0.0])
            acc[0] += total
            acc[1] += count
    lines += [
        "",
        "Pooled over the unbounded instances (mean time per step, what the QP "
        "benchmark's headline shifted geometric mean approaches for times far below its "
        "10 µs shift):",
        "",
    ]
    for label, (total, count) in pooled.items():
        us = total * 1e6 / count
        lines.append(f"- {label}: {us:.3f} µs per instance, {OSQP_US / us:.0f}× the OSQP call.")
    lines += [
        "",
        "## Per stack",
        "",
        "| set | fingers | instances | bounds | implementation | µs per call | µs per instance |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, n, batch, bounded, label, call_us, inst_us in rows:
        lines.append(
            f"| {name} | {n} | {batch} | {'box' if bounded else 'none'} | {label} "
            f"| {call_us:.1f} | {inst_us:.3f} |"
        )
    lines.append("")
    atomic_write_text(RESULTS / "project_batch_timing.md", "\n".join(lines))


if __name__ == "__main__":
    main()
