"""The per-step RB/NRB QP benchmark: every way to solve it, timed and judged side by side.

Test sets (seeded, SI units): the thesis' card over ``q`` from 0 to 90°, random planar grasps
with 2 to 6 fingers, random spatial grasps with 3 to 5 fingers, each with and without a box
``|V_j| <= b_j`` on the object twist (``b`` drawn so that some bounds are active). Methods
(:func:`default_methods`): every installed qpsolvers backend at the tight settings of
:mod:`planner.qp`, OSQP also at its own default tolerance, the library's
:func:`~planner.decomposition.solve_decomposition`, a persistent OSQP workspace updated per
instance, CasADi's ``conic`` plugins called through a compiled function buffer, the closed
form :func:`~planner.decomposition.project` and the batched
:func:`~planner.decomposition.project_batch`.

Correctness is judged against a reference, not by a solver's status: the closed form for
unbounded instances; for bounded ones a tight solve on which two independent backends agree
to 1e-10 and whose projected-gradient KKT residual vanishes. A solution is *correct* if
``|x − x_ref| / max(1, |x_ref|) <= 1e-8`` (2-norms, ``x`` the object twist in SI).

Backends that may crash the interpreter (CasADi's ``hpipm`` segfaults on this QP) are
probed in a subprocess first; a crash there marks the method failed on every instance
without running it in-process.

Entry point: :func:`run_qp_benchmark` (used by ``benchmarks/qp_benchmark.py``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..exceptions import InputError, UnknownNameError
from ..io import atomic_write_text
from ..qp import _quiet_stdout
from .qp_methods import Prepared, QPMethod, default_methods
from .qp_report import headline, render_markdown, summarise
from .qp_sets import QPSet, bounded_sets_left_out, error, make_sets
from .report import write_table_csv

__all__ = [
    "CSV_COLUMNS",
    "SETTINGS",
    "Prepared",
    "QPBenchResult",
    "QPBenchSettings",
    "QPMethod",
    "QPSet",
    "default_methods",
    "make_sets",
    "run_qp_benchmark",
]

CSV_COLUMNS = ("set", "instance", "method", "settings", "success", "correct", "error", "time_s")
"""Columns of ``qp_benchmark.csv``: one row per set × instance × method."""


@dataclass(frozen=True)
class QPBenchSettings:
    """A preset: how many instances, how they are timed, how results are judged.

    Attributes:
        name: Preset name (recorded in the report).
        card_instances: Card instances, ``q`` evenly from 0 to 90°.
        planar_per_size: Random planar grasps per finger count (2 to 6).
        spatial_per_size: Random spatial grasps per finger count (3 to 5).
        repeats: Timing passes over a set; each instance keeps its best pass.
        min_block_s: A stateless method's call is repeated until one timed block lasts at
            least this long [s] (the block's mean is the pass' time).
        time_limit_s: Time [s] charged to a failure in the shifted geometric means.
        shift_s: Shift of the geometric means [s] (qpbenchmark: 10 µs).
        accuracy: Largest error ``|x − x_ref| / max(1, |x_ref|)`` counted as correct.
        seed: Seed of ``numpy.random.default_rng`` for the random sets and bounds.
        probe_timeout_s: Wall-clock limit [s] of one subprocess probe of risky backends.
    """

    name: str
    card_instances: int
    planar_per_size: int
    spatial_per_size: int
    repeats: int
    min_block_s: float
    time_limit_s: float = 1e-2
    shift_s: float = 1e-5
    accuracy: float = 1e-8
    seed: int = 20261213
    probe_timeout_s: float = 120.0


SETTINGS: dict[str, QPBenchSettings] = {
    "default": QPBenchSettings(
        "default",
        card_instances=1000,
        planar_per_size=100,
        spatial_per_size=100,
        repeats=7,
        min_block_s=2e-4,
    ),
    "quick": QPBenchSettings(
        "quick",
        card_instances=24,
        planar_per_size=4,
        spatial_per_size=4,
        repeats=3,
        min_block_s=5e-5,
    ),
}
"""Named presets (``--settings default|quick``)."""


@dataclass(frozen=True)
class QPBenchResult:
    """What :func:`run_qp_benchmark` measured and wrote.

    Attributes:
        rows: The CSV rows (see :data:`CSV_COLUMNS`).
        summary: Per method label: ``success_rate``, ``correct_rate``, ``sgm_success_s``,
            ``sgm_correct_s``, ``median_s`` over all sets it ran on.
        headline: The headline ratios and the times behind them [s].
        probes: Per risky method label: ``None`` if its probe passed, else why it failed.
        csv_path, markdown_path: The files written.
        left_out: Per test set that was not run: why (e.g. too few reference backends).
    """

    rows: list[tuple[Any, ...]]
    summary: dict[str, dict[str, float]]
    headline: dict[str, float | str]
    probes: dict[str, str | None]
    csv_path: Path
    markdown_path: Path
    left_out: dict[str, str]


# --- probing risky backends in a subprocess ------------------------------------------------

_PROBE_CHILD = r"""
import importlib, json, sys
items, data, log = json.loads(sys.argv[1]), sys.argv[2], sys.argv[3]
with open(log, "a") as out:
    for index, (target, args) in items:
        out.write(f"start {index}\n"); out.flush()
        module, _, name = target.partition(":")
        try:
            getattr(importlib.import_module(module), name)(data, *args)
        except BaseException as exc:
            text = f"{type(exc).__name__}: {exc}".replace("\n", " ")[:300]
            out.write(f"fail {index} {text}\n")
        else:
            out.write(f"ok {index}\n")
        out.flush()
"""


def _probe_data(sets: Sequence[QPSet], path: Path) -> None:
    arrays: dict[str, Any] = {"names": np.array([s.name for s in sets])}
    for s in sets:
        d = s.instances[0]
        arrays[f"{s.name}:P"] = np.asarray(d.problem.P)
        arrays[f"{s.name}:q"] = np.asarray(d.problem.q, dtype=float)
        arrays[f"{s.name}:lb"] = np.full(s.k, -np.inf) if d.lb is None else d.lb
        arrays[f"{s.name}:ub"] = np.full(s.k, np.inf) if d.ub is None else d.ub
    np.savez(path, **arrays)


def _probe(
    methods: Sequence[QPMethod], sets: Sequence[QPSet], timeout: float
) -> dict[str, str | None]:
    """Run every method's probe in subprocesses; a crash ends one child, the next goes on."""
    risky = [(i, m) for i, m in enumerate(methods) if m.probe is not None]
    verdict: dict[str, str | None] = {}
    if not risky:
        return verdict
    with tempfile.TemporaryDirectory(prefix="planner-qp-probe-") as tmp:
        data, log = Path(tmp) / "data.npz", Path(tmp) / "log.txt"
        _probe_data(sets, data)
        pending = risky
        while pending:
            log.write_text("")
            items = [(i, [m.probe[0], list(m.probe[1])]) for i, m in pending if m.probe]
            try:
                proc = subprocess.run(
                    [sys.executable, "-c", _PROBE_CHILD, json.dumps(items), str(data), str(log)],
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                    timeout=timeout,
                    check=False,
                )
                ending = _exit_text(proc.returncode)
            except subprocess.TimeoutExpired:
                ending = f"timed out after {timeout:g} s"
            started: int | None = None
            for line in log.read_text().splitlines():
                word, _, rest = line.partition(" ")
                index, _, text = rest.partition(" ")
                label = methods[int(index)].label
                if word == "start":
                    started = int(index)
                elif word == "ok":
                    verdict[label], started = None, None
                elif word == "fail":
                    verdict[label], started = f"probe raised {text}", None
            done = {methods[i].label for i, _ in pending} & set(verdict)
            if started is not None:
                verdict[methods[started].label] = f"probe {ending}"
                done.add(methods[started].label)
            elif not done:  # the child died before starting anything: give up on all
                for _, m in pending:
                    verdict[m.label] = f"probe process {ending}"
                break
            pending = [(i, m) for i, m in pending if m.label not in verdict]
    return verdict


def _exit_text(code: int) -> str:
    if code < 0:
        try:
            return f"crashed the interpreter ({signal.Signals(-code).name})"
        except ValueError:
            return f"crashed the interpreter (signal {-code})"
    return f"exited with status {code}"


# --- running and timing ------------------------------------------------------------------


@dataclass
class _Outcome:
    times: NDArray[np.float64]
    x: list[NDArray[np.float64] | None]
    failure: str = ""


def _measure(method: QPMethod, qpset: QPSet, settings: QPBenchSettings) -> _Outcome:
    """Time ``method`` on every instance of ``qpset``; failures are recorded, never raised."""
    count = len(qpset.instances)
    out = _Outcome(np.full(count, np.nan), [None] * count)
    with warnings.catch_warnings(), _quiet_stdout():
        warnings.simplefilter("ignore")
        try:
            prep = method.prepare(qpset)
        except Exception as exc:  # a backend that cannot even be set up fails everywhere
            out.failure = f"set-up raised {type(exc).__name__}: {exc}"
            return out
        if prep.batched:
            _time_batch(prep, settings, out, count)
        else:
            _time_each(prep, method.stateful, settings, out, count)
    return out


def _time_batch(prep: Prepared, settings: QPBenchSettings, out: _Outcome, count: int) -> None:
    best, ret = np.inf, None
    try:
        for _ in range(settings.repeats):
            t0 = time.perf_counter()
            ret = prep.call(-1)
            best = min(best, time.perf_counter() - t0)
        out.times[:] = best / count
        out.x = [_checked_x(prep.outcome(i, ret)) for i in range(count)]
    except Exception as exc:
        out.failure = f"raised {type(exc).__name__}: {exc}"


def _time_each(
    prep: Prepared, stateful: bool, settings: QPBenchSettings, out: _Outcome, count: int
) -> None:
    inner = 1
    if not stateful:  # calibrate on the first instance: a block lasts >= min_block_s
        try:
            t0 = time.perf_counter()
            prep.call(0)
            once = time.perf_counter() - t0
            inner = int(min(10_000, max(1, np.ceil(settings.min_block_s / max(once, 1e-9)))))
        except Exception:
            inner = 1
    failed = np.zeros(count, dtype=bool)
    for rep in range(settings.repeats):
        for i in range(count):
            if failed[i]:
                continue
            try:
                t0 = time.perf_counter()
                for _ in range(inner):
                    ret = prep.call(i)
                elapsed = (time.perf_counter() - t0) / inner
                if rep == settings.repeats - 1:
                    out.x[i] = _checked_x(prep.outcome(i, ret))
            except Exception as exc:
                failed[i] = True
                out.x[i] = None
                if not out.failure:
                    out.failure = f"raised {type(exc).__name__}: {exc}"
                continue
            out.times[i] = np.fmin(out.times[i], elapsed)


def _checked_x(x: Any) -> NDArray[np.float64] | None:
    if x is None:
        return None
    arr = np.asarray(x, dtype=float).reshape(-1)
    return arr if np.all(np.isfinite(arr)) else None


def _resolve(settings: str | QPBenchSettings) -> QPBenchSettings:
    if isinstance(settings, QPBenchSettings):
        preset = settings
    elif isinstance(settings, str) and settings in SETTINGS:
        preset = SETTINGS[settings]
    else:
        raise UnknownNameError("settings", str(settings), list(SETTINGS))
    for name in ("card_instances", "planar_per_size", "spatial_per_size", "repeats"):
        value = getattr(preset, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise InputError(f"settings.{name}", value, "a positive integer")
    for name in ("min_block_s", "time_limit_s", "shift_s", "accuracy", "probe_timeout_s"):
        value = getattr(preset, name)
        if not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
            raise InputError(f"settings.{name}", value, "a finite number > 0")
    return preset


def run_qp_benchmark(
    settings: str | QPBenchSettings = "default",
    out_dir: str | os.PathLike[str] = ".",
    *,
    progress: Callable[[int, int], None] | None = None,
    methods: Sequence[QPMethod] | None = None,
) -> QPBenchResult:
    """Run the per-step RB/NRB QP benchmark and write its CSV and Markdown report.

    Args:
        settings: A preset name (``"default"``, ``"quick"``; see :data:`SETTINGS`) or a
            :class:`QPBenchSettings` (e.g. ``dataclasses.replace(SETTINGS["quick"], ...)``).
        out_dir: Folder for ``qp_benchmark.csv`` and ``qp_benchmark.md`` (created if
            missing); files are written atomically.
        progress: Called as ``progress(done, total)`` after each unit of work (the probes,
            then each method on each set), e.g. to draw a progress bar.
        methods: The methods to run (default :func:`default_methods`).

    Returns:
        The rows, the per-method summary, the headline ratios and the paths written.

    Raises:
        UnknownNameError: Unknown preset name.
        InputError: Invalid preset values, an unusable ``out_dir``, or duplicate method labels.
    """
    preset = _resolve(settings)
    folder = Path(out_dir)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("out_dir", str(out_dir), f"a writable folder ({exc.strerror})") from exc
    chosen = list(default_methods() if methods is None else methods)
    labels = [m.label for m in chosen]
    if len(set(labels)) != len(labels):
        raise InputError("methods", labels, "methods with distinct name and settings")
    load_start = _load()
    t_start = time.perf_counter()
    sets = make_sets(preset)
    left_out = _left_out(sets)
    units = [(m, s) for s in sets for m in chosen if m.bounded or not s.bounded]
    total, done = len(units) + 1, 0
    probes = _probe(chosen, sets, preset.probe_timeout_s)
    done += 1
    if progress is not None:
        progress(done, total)
    rows: list[tuple[Any, ...]] = []
    failures: dict[str, str] = {}
    for method, qpset in units:
        reason = probes.get(method.label)
        if reason is not None:
            out = _Outcome(np.full(len(qpset.instances), np.nan), [None] * len(qpset.instances))
            out.failure = reason
        else:
            out = _measure(method, qpset, preset)
        if out.failure and method.label not in failures:
            failures[method.label] = f"{qpset.name}: {out.failure}"
        for i, inst in enumerate(qpset.instances):
            x = out.x[i]
            shaped = x is not None and x.shape == inst.reference.shape
            err = error(x, inst.reference) if x is not None and shaped else np.nan
            success = x is not None
            correct = bool(success and err <= preset.accuracy)
            rows.append(
                (qpset.name, i, method.name, method.settings, success, correct, err, out.times[i])
            )
        done += 1
        if progress is not None:
            progress(done, total)
    elapsed = time.perf_counter() - t_start
    summary = summarise(rows, preset)
    head = headline(rows, preset)
    # Six significant digits: far below timing noise and the 1e-8 correctness bar.
    folder_csv = write_table_csv(folder / "qp_benchmark.csv", CSV_COLUMNS, rows, digits=6)
    text = render_markdown(
        preset,
        sets,
        chosen,
        rows,
        summary,
        head,
        probes,
        failures,
        elapsed,
        (load_start, _load()),
        left_out,
    )
    md = atomic_write_text(folder / "qp_benchmark.md", text)
    return QPBenchResult(rows, summary, head, probes, folder_csv, md, left_out)


def _left_out(sets: Sequence[QPSet]) -> dict[str, str]:
    """The bounded sets :func:`make_sets` did not make, each with the reason."""
    made = {s.name for s in sets}
    missing = bounded_sets_left_out()
    why = missing or "no instance on which two reference backends agreed to 1e-10"
    return {
        f"{s.name}-bounded": why for s in sets if not s.bounded and f"{s.name}-bounded" not in made
    }


def _load() -> float:
    try:
        return float(os.getloadavg()[0])
    except OSError:
        return float("nan")
