"""Benchmark sweeps: in process, over worker processes, on a local Dask cluster."""

from __future__ import annotations

import os

import pytest

from planner.bench.sweep import default_jobs, run_sweep, sweep_label
from planner.exceptions import InputError


def _square_and_pid(x: int) -> tuple[int, int]:
    return x * x, os.getpid()


def test_in_process_keeps_order_and_progress() -> None:
    seen: list[tuple[int, int]] = []
    out = run_sweep(_square_and_pid, [3, 1, 2], jobs=1, progress=lambda d, t: seen.append((d, t)))
    assert [r[0] for r in out if r is not None] == [9, 1, 4]
    assert {r[1] for r in out if r is not None} == {os.getpid()}
    assert seen == [(1, 3), (2, 3), (3, 3)]


def test_worker_processes_run_elsewhere_in_order(monkeypatch: pytest.MonkeyPatch) -> None:
    # Spawned workers import this module by name, with this process' sys.path.
    monkeypatch.syspath_prepend(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    out = run_sweep(_square_and_pid, list(range(6)), jobs=2)
    assert [r[0] for r in out if r is not None] == [x * x for x in range(6)]
    pids = {r[1] for r in out if r is not None}
    assert os.getpid() not in pids  # really run in workers
    assert 1 <= len(pids) <= 2


def test_spent_budget_skips_the_rest() -> None:
    import time

    def slow(x: int) -> int:
        time.sleep(0.05)
        return x

    out = run_sweep(slow, list(range(10)), jobs=1, budget_s=0.12)
    ran = [x for x in out if x is not None]
    assert 1 <= len(ran) < 10
    assert out[: len(ran)] == ran
    assert all(x is None for x in out[len(ran) :])


@pytest.mark.parametrize("jobs", [0, -1, 1.5, True, "2"])
def test_bad_jobs_named(jobs: object) -> None:
    with pytest.raises(InputError, match="jobs"):
        run_sweep(_square_and_pid, [1], jobs=jobs)  # type: ignore[arg-type]


def test_bad_budget_and_scheduler_named() -> None:
    with pytest.raises(InputError, match="budget_s"):
        run_sweep(_square_and_pid, [1], budget_s=0)
    with pytest.raises(InputError, match="scheduler"):
        run_sweep(_square_and_pid, [1], scheduler=42)


def test_labels() -> None:
    assert sweep_label(1) == "this process"
    assert sweep_label(3) == "3 worker processes"
    assert sweep_label(None) == sweep_label(default_jobs())
    assert sweep_label(2, "tcp://h:1") == "Dask scheduler tcp://h:1"


@pytest.mark.extras
def test_local_dask_cluster() -> None:
    distributed = pytest.importorskip("distributed", reason="dask.distributed not installed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        out = run_sweep(_square_and_pid, [2, 3, 2], scheduler=cluster)
        assert [r[0] for r in out if r is not None] == [4, 9, 4]
        out = run_sweep(_square_and_pid, [5], scheduler=cluster.scheduler_address)
        assert out[0] is not None
        assert out[0][0] == 25


@pytest.mark.extras
def test_unreachable_scheduler_is_an_input_error(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("distributed", reason="dask.distributed not installed")
    monkeypatch.setattr("planner.bench.sweep.CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(InputError, match="scheduler"):
        run_sweep(_square_and_pid, [1], scheduler="tcp://127.0.0.1:9")


def _thread_setting(_: int) -> str | None:
    return os.environ.get("OMP_NUM_THREADS")


def test_workers_are_single_threaded_unless_told(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    assert run_sweep(_thread_setting, [0, 1], jobs=2) == ["1", "1"]
    assert "OMP_NUM_THREADS" not in os.environ  # this process is left as it was
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert run_sweep(_thread_setting, [0, 1], jobs=2) == ["3", "3"]
