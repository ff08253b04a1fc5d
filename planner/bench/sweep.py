"""Run a benchmark's independent units of work in worker processes, or on a Dask cluster.

A sweep is a list of picklable *items* and a module-level *task* ``task(item) -> result``.
:func:`run_sweep` runs them

- in this process when ``jobs == 1`` (no pickling, custom objects allowed);
- over ``jobs`` local worker processes otherwise (``spawn``: each worker is a fresh
  interpreter, so CasADi and the solvers' global state are never shared through a fork);
- on a Dask cluster when ``scheduler`` names one (``"tcp://host:8786"``, or a
  ``distributed.Client`` / ``LocalCluster`` object), e.g. to hand the same sweep to a cluster.
  Needs ``pip install 'planner[dask]'``, and planner installed on the workers.

Results come back in the items' order. A wall-clock ``budget_s`` stops handing out work once
spent; the items not started are reported as ``None`` (the caller lists them as skipped).

Timing benchmarks measure each unit inside its worker, so concurrent units only share the
machine: with at most one worker per core (the default) a unit's timings are those of one
core, and the workers start with ``OMP_NUM_THREADS`` (and the BLAS thread counts) at 1 unless
the user set them, so that a solver's own threads do not oversubscribe the cores. The report
records the worker count.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

from ..exceptions import InputError

__all__ = ["CONNECT_TIMEOUT_S", "default_jobs", "run_sweep", "sweep_label"]

CONNECT_TIMEOUT_S = 10.0
"""How long [s] to wait for a Dask scheduler to answer before refusing its address."""

T = TypeVar("T")
R = TypeVar("R")


def default_jobs() -> int:
    """One worker process per CPU core this process may use (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _checked_jobs(jobs: Any) -> int:
    if jobs is None:
        return default_jobs()
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise InputError("jobs", jobs, "None (one per core) or an integer >= 1")
    return int(jobs)


def sweep_label(jobs: Any = None, scheduler: Any = None) -> str:
    """How a sweep runs, in words, for a report: ``"2 worker processes"``, ``"Dask at …"``."""
    if scheduler is not None:
        where = scheduler if isinstance(scheduler, str) else type(scheduler).__name__
        return f"Dask scheduler {where}"
    n = _checked_jobs(jobs)
    return "this process" if n == 1 else f"{n} worker processes"


def _dask_client(scheduler: Any) -> tuple[Any, bool]:
    """A ``distributed.Client`` for ``scheduler`` and whether this call owns (closes) it."""
    try:
        import distributed
    except ImportError as exc:
        raise InputError(
            "scheduler",
            scheduler,
            "a Dask scheduler address, which needs dask.distributed: pip install 'planner[dask]'",
        ) from exc
    if isinstance(scheduler, distributed.Client):
        return scheduler, False
    if isinstance(scheduler, str) and scheduler.strip():
        try:
            return distributed.Client(scheduler, timeout=CONNECT_TIMEOUT_S), True
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(
                "scheduler", scheduler, f"the address of a running Dask scheduler ({exc})"
            ) from exc
    if hasattr(scheduler, "scheduler_address"):  # a LocalCluster or similar
        return distributed.Client(scheduler), True
    raise InputError(
        "scheduler", scheduler, "an address such as 'tcp://host:8786', a Client or a cluster"
    )


def run_sweep(
    task: Callable[[T], R],
    items: Sequence[T],
    *,
    jobs: int | None = None,
    scheduler: Any = None,
    budget_s: float | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[R | None]:
    """Run ``task`` on every item; results in the items' order, ``None`` for skipped items.

    Args:
        task: A module-level function (picklable) of one item.
        items: The units of work (picklable unless ``jobs == 1``).
        jobs: Worker processes; ``None``: :func:`default_jobs`; 1: run here, in order.
        scheduler: A Dask scheduler address or client/cluster; overrides ``jobs``.
        budget_s: Wall-clock budget [s]: once spent, no further item is started.
        progress: Called as ``progress(done, total)`` as items finish (or are skipped).

    Raises:
        InputError: Invalid ``jobs``, ``budget_s`` or ``scheduler``, or Dask missing.
        Exception: Whatever ``task`` raises (tasks record their own failures as results).
    """
    n_jobs = _checked_jobs(jobs)
    if budget_s is not None and (
        isinstance(budget_s, bool) or not isinstance(budget_s, (int, float)) or not budget_s > 0
    ):
        raise InputError("budget_s", budget_s, "None or a number > 0")
    total = len(items)
    results: list[R | None] = [None] * total
    t0 = time.perf_counter()
    done = 0

    def spent() -> bool:
        return budget_s is not None and time.perf_counter() - t0 > budget_s

    def tick() -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total)

    if scheduler is None and (n_jobs == 1 or total <= 1):
        for i, item in enumerate(items):
            if not spent():
                results[i] = task(item)
            tick()
        return results

    if scheduler is not None:
        client, owned = _dask_client(scheduler)
        try:
            return _run_dask(client, task, items, results, spent, tick)
        finally:
            if owned:
                client.close()

    context = multiprocessing.get_context("spawn")
    with (
        _single_threaded_children(),
        cf.ProcessPoolExecutor(max_workers=min(n_jobs, total), mp_context=context) as pool,
    ):
        # Hand out at most one item per worker ahead, so a spent budget stops new work.
        pending: dict[cf.Future[R], int] = {}
        queue = list(range(total))
        while queue or pending:
            while queue and len(pending) < n_jobs and not spent():
                i = queue.pop(0)
                pending[pool.submit(task, items[i])] = i
            if spent():
                for _ in queue:
                    tick()
                queue.clear()
            if not pending:
                break
            finished, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            for future in finished:
                results[pending.pop(future)] = future.result()
                tick()
    return results


_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def _single_threaded_children() -> Iterator[None]:
    """Workers start with one thread per numerical library (unless the user set a count):
    one worker per core, so threads inside a worker (MUMPS, BLAS) only oversubscribe."""
    unset = [name for name in _THREAD_VARIABLES if name not in os.environ]
    for name in unset:
        os.environ[name] = "1"
    try:
        yield
    finally:
        for name in unset:
            os.environ.pop(name, None)


def _run_dask(
    client: Any,
    task: Callable[[T], R],
    items: Sequence[T],
    results: list[R | None],
    spent: Callable[[], bool],
    tick: Callable[[], None],
) -> list[R | None]:
    from distributed import as_completed

    # pure=False: equal items (a repeated unit) are separate runs, never a cached result.
    futures = client.map(task, list(items), pure=False)
    index = {f.key: i for i, f in enumerate(futures)}
    for future in as_completed(futures):
        if spent():
            for other in futures:
                if not other.done():
                    other.cancel()
        if future.cancelled():
            tick()
            continue
        results[index[future.key]] = future.result()
        tick()
    return results
