"""The per-step RB/NRB QP benchmark on a tiny preset: files, methods, judged correctness,
and backends that fail or crash being recorded instead of ending the run."""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pytest

from planner.bench.qp import (
    CSV_COLUMNS,
    SETTINGS,
    Prepared,
    QPMethod,
    default_methods,
    make_sets,
    run_qp_benchmark,
)
from planner.bench.qp_sets import bounded_sets_left_out
from planner.bench.stats import penalised_times, shifted_geometric_mean
from planner.exceptions import InputError, UnknownNameError
from planner.qp import available_qp_solvers

# Its outcome depends on optional extras; CI runs it again with ".[dev]" (-m extras).
pytestmark = pytest.mark.extras
TINY = dataclasses.replace(
    SETTINGS["quick"],
    card_instances=3,
    planar_per_size=1,
    spatial_per_size=1,
    repeats=1,
    min_block_s=1e-6,
)
CLOSED_FORMS = ("planner:project [exact]", "planner:project_batch [exact]")
TIGHT_OSQP = ("qpsolvers:osqp [tight]", "osqp:workspace [tight]")
ALL_SETS = {"card", "card-bounded", "planar", "planar-bounded", "spatial", "spatial-bounded"}
# Bounded references need two backends that agree to 1e-10: daqp and quadprog (exact active
# sets) always do; ".[test]" installs only OSQP and Clarabel, which do on some sets only.
needs_bounded_sets = pytest.mark.skipif(
    not {"daqp", "quadprog"} <= set(available_qp_solvers()),
    reason='bounded sets need daqp and quadprog (pip install "planner[solvers]")',
)


def _raises_on_call(qpset):
    def call(i):
        raise RuntimeError("deliberate failure")

    return Prepared(call, lambda i, ret: ret)


def _raises_on_setup(qpset):
    raise RuntimeError("deliberate set-up failure")


def _no_solution(qpset):
    return Prepared(lambda i: None, lambda i, ret: None)


FAKES = [
    QPMethod("fake:raises", "none", _raises_on_call),
    QPMethod("fake:setup", "none", _raises_on_setup),
    QPMethod("fake:nothing", "none", _no_solution),
    # A probe that kills its interpreter: the method must never run in-process.
    QPMethod("fake:crash", "none", _raises_on_setup, probe=("crashprobe:crash", ())),
]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    probe_dir = tmp_path_factory.mktemp("probe")
    (probe_dir / "crashprobe.py").write_text("import os\n\ndef crash(data_path):\n    os.abort()\n")
    out = tmp_path_factory.mktemp("qp")
    calls = []
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(probe_dir))
        mp.setenv("PYTHONPATH", str(probe_dir))
        result = run_qp_benchmark(
            TINY,
            out,
            progress=lambda done, total: calls.append((done, total)),
            methods=[*default_methods(), *FAKES],
        )
    with open(result.csv_path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    return result, rows, calls


def _label(row):
    return f"{row['method']} [{row['settings']}]"


def test_csv_has_the_long_format_columns_and_every_method(run):
    result, rows, _ = run
    with open(result.csv_path, newline="") as handle:
        assert tuple(next(csv.reader(handle))) == CSV_COLUMNS
    labels = {_label(r) for r in rows}
    expected = {m.label for m in [*default_methods(), *FAKES]}
    assert labels == expected
    assert len(rows) == len(result.rows)
    # Every set is either run or reported as left out, with the reason.
    sets = {r["set"] for r in rows}
    assert sets | set(result.left_out) == ALL_SETS
    assert not sets & set(result.left_out)
    missing = bounded_sets_left_out()
    if missing is not None:  # too few backends: every bounded set is left out, for that reason
        assert set(result.left_out.values()) == {missing}
    if result.left_out:
        text = result.markdown_path.read_text()
        for name, why in result.left_out.items():
            assert f"**Left out: `{name}`**, {why}." in text


@needs_bounded_sets
def test_every_set_runs_where_daqp_and_quadprog_are_installed(run):
    result, rows, _ = run
    assert {r["set"] for r in rows} == ALL_SETS
    assert result.left_out == {}


def test_closed_forms_and_tight_osqp_are_correct_on_every_unbounded_instance(run):
    _, rows, _ = run
    for label in (*CLOSED_FORMS, *TIGHT_OSQP):
        picked = [r for r in rows if _label(r) == label and not r["set"].endswith("-bounded")]
        assert len(picked) == 3 + 5 + 3, label
        assert all(r["success"] == "1" and r["correct"] == "1" for r in picked), label
        assert all(float(r["time_s"]) > 0 for r in picked), label


@needs_bounded_sets
def test_only_the_batch_runs_on_bounded_sets_and_is_correct_there(run):
    # project() has no bounds; project_batch() takes them (active set, KKT-checked).
    _, rows, _ = run
    bounded = [r for r in rows if _label(r) in CLOSED_FORMS and r["set"].endswith("-bounded")]
    assert {_label(r) for r in bounded} == {"planner:project_batch [exact]"}
    assert all(r["correct"] == "1" for r in bounded)


def test_osqp_at_its_default_tolerance_is_not_correct_everywhere(run):
    _, rows, _ = run
    picked = [r for r in rows if _label(r) == "qpsolvers:osqp [default]"]
    assert any(r["success"] == "1" and r["correct"] == "0" for r in picked)


@pytest.mark.parametrize("label", [m.label for m in FAKES])
def test_failing_backends_are_recorded_as_failures(run, label):
    result, rows, _ = run
    picked = [r for r in rows if _label(r) == label]
    assert picked
    assert all(r["success"] == "0" and r["correct"] == "0" for r in picked)
    assert result.summary[label]["sgm_correct_s"] == pytest.approx(TINY.time_limit_s)


def test_a_crashing_probe_is_named_in_the_report(run):
    result, _, _ = run
    assert "SIGABRT" in (result.probes["fake:crash [none]"] or "")
    text = result.markdown_path.read_text()
    assert "`fake:crash [none]` subprocess probe: probe crashed the interpreter" in text


def test_report_records_machine_versions_and_headline(run):
    result, _, _ = run
    text = result.markdown_path.read_text()
    assert text.startswith("# The per-step RB/NRB QP")
    for part in ("Generated ", "qpsolvers ", "cores", "## Headline", "## Per set"):
        assert part in text
    assert result.headline["osqp_over_batch"] > 1.0
    assert result.headline["unbounded_default"] == "planner:project_batch [exact]"


def test_progress_reaches_its_total(run):
    _, _, calls = run
    assert calls[-1][0] == calls[-1][1]
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)


@needs_bounded_sets
def test_bounded_sets_have_active_bounds():
    for s in make_sets(TINY):
        if s.bounded:
            active = [np.any(np.isclose(np.abs(d.reference), d.ub, rtol=1e-9)) for d in s.instances]
            assert any(active), s.name


def test_bad_presets_raise_the_package_errors(tmp_path):
    with pytest.raises(UnknownNameError, match="'default', 'quick'"):
        run_qp_benchmark("fast", tmp_path)
    with pytest.raises(InputError, match=r"settings\.repeats"):
        run_qp_benchmark(dataclasses.replace(TINY, repeats=0), tmp_path)


def test_shifted_geometric_mean_and_penalty():
    assert shifted_geometric_mean([1e-5, 1e-5], 1e-5) == pytest.approx(1e-5)
    # (1 + 1)(3 + 1) = 8 -> sqrt(8) - 1
    assert shifted_geometric_mean([1.0, 3.0], 1.0) == pytest.approx(np.sqrt(8.0) - 1.0)
    np.testing.assert_array_equal(
        penalised_times([1e-6, np.nan, 2e-6, 5.0], [True, True, False, True], 1.0),
        [1e-6, 1.0, 1.0, 1.0],
    )
    with pytest.raises(InputError):
        shifted_geometric_mean([], 1e-5)
