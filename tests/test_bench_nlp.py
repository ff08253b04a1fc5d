"""The plan-NLP benchmark on a tiny preset: files, columns, correctness judged by
re-simulation, and methods that fail being recorded instead of ending the run."""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pytest

from planner.bench.nlp import CSV_COLUMNS, SETTINGS, NLPBenchSettings, _timed, run_nlp_benchmark
from planner.bench.nlp_report import growth_exponent
from planner.bench.nlp_sets import NLPMethod, Outcome, Runner, baseline_method, library_method
from planner.exceptions import InputError, UnknownNameError

TINY = NLPBenchSettings(
    "tiny",
    knots=(10,),
    goal_sets=("card-rotation",),
    goals_per_set=1,
    time_limit_s=5.0,
    repeats=3,
)


class _Crashing:
    """A planner whose solver dies with a backend's own error (not a PlannerError)."""

    def plan(self, *args, **kwargs):
        raise RuntimeError("deliberate backend crash")


FAKES = [
    library_method("no-such-solver", note="an unknown solver name: the build raises"),
    NLPMethod("fake:crash", "raises", lambda goal_set, knots: Runner(_Crashing(), goal_set, 0.0)),
]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("nlp")
    calls = []
    methods = [library_method("ipopt"), baseline_method(TINY.time_limit_s), *FAKES]
    result = run_nlp_benchmark(
        TINY, out, progress=lambda done, total: calls.append((done, total)), methods=methods
    )
    with open(result.csv_path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    return result, rows, calls


def test_csv_has_the_long_format_columns(run):
    result, rows, _ = run
    with open(result.csv_path, newline="") as handle:
        assert tuple(next(csv.reader(handle))) == CSV_COLUMNS
    assert len(rows) == len(result.rows)
    starts = {(r["method"], r["start"]) for r in rows}
    assert starts == {
        ("ipopt", "cold"),
        ("ipopt", "warm"),
        ("ipopt", "hot"),
        ("ipopt", "track"),
        ("baseline", "cold"),
        ("no-such-solver", "cold"),
        ("no-such-solver", "warm"),
        ("no-such-solver", "hot"),
        ("no-such-solver", "track"),
        ("fake:crash", "cold"),
        ("fake:crash", "warm"),
        ("fake:crash", "hot"),
        ("fake:crash", "track"),
    }
    assert {r["goal_set"] for r in rows} == {"card-rotation"}
    assert {r["knots"] for r in rows} == {"10"}


def test_the_library_default_plans_are_correct(run):
    _, rows, _ = run
    mine = [r for r in rows if r["method"] == "ipopt"]
    assert all(r["success"] == "1" and r["correct"] == "1" for r in mine)
    assert all(float(r["solve_s"]) > 0 and float(r["build_s"]) > 0 for r in mine)
    # A hot start re-solves the goal's own plan: started at its solution, Newton's method (or
    # IPOPT) may need no iteration at all.
    assert all(int(r["iterations"]) > 0 for r in mine if r["start"] != "hot")
    assert all(int(r["iterations"]) >= 0 for r in mine)


def test_correct_flags_agree_with_the_verification(run):
    _, rows, _ = run
    for r in rows:
        if r["success"] == "1":
            within = (
                float(r["rotation_error"]) <= np.radians(0.1)
                and float(r["contact_error"]) <= 0.2e-3
            )
            assert (r["correct"] == "1") == within, r
        else:
            assert r["correct"] == "0"


def test_plans_carry_their_re_simulated_objectives(run):
    result, rows, _ = run
    for r in rows:
        if r["success"] != "1":
            assert np.isnan(float(r["replayed_objective"])), r
            continue
        # The NLP's knot sum is first order in the step: at N = 10 within a few percent
        # (the baseline's Euler sum: 0.8% at N = 25, so about 2% here).
        nlp, replayed = float(r["objective"]), float(r["replayed_objective"])
        assert replayed == pytest.approx(nlp, rel=0.05), r
        # Referred to the goal: the miss is within 0.1° for a correct plan, so the
        # correction is small; a plan that stops short is charged for it (larger).
        corrected = float(r["goal_corrected_objective"])
        assert np.isfinite(corrected), r
        if r["correct"] == "1":
            assert corrected == pytest.approx(replayed, rel=0.01), r
    if "objective_pairs" in result.headline:
        assert result.headline["objective_pairs"] == result.headline["both_correct_pairs"]


def test_failing_methods_are_recorded_as_failures(run):
    result, rows, _ = run
    for name, why in (("no-such-solver", "build raised"), ("fake:crash", "RuntimeError")):
        picked = [r for r in rows if r["method"] == name]
        assert picked
        assert all(r["success"] == "0" and r["correct"] == "0" for r in picked)
        assert all(why in r["status"] for r in picked if r["start"] not in ("hot", "track"))
        # A goal with no cold plan has nothing to re-solve from: said so, not crashed.
        assert all(r["status"] for r in picked if r["start"] in ("hot", "track"))
        assert result.summary[(name, 10, "cold")]["sgm_s"] == pytest.approx(TINY.time_limit_s)


def test_report_records_machine_versions_and_goals(run):
    result, _, _ = run
    text = result.markdown_path.read_text()
    assert text.startswith("# The plan NLP")
    for part in ("Generated ", "casadi ", "cores", "## The issue's goals", "baseline"):
        assert part in text
    assert "baseline_over_default" in result.headline
    assert result.headline["default_correct_everywhere"] is True


def test_progress_reaches_its_total(run):
    _, _, calls = run
    assert calls[-1][0] == calls[-1][1] == 4


def test_growth_exponent_is_the_log_log_slope():
    preset = dataclasses.replace(TINY, knots=(25, 50, 100))
    rows = [
        ("s", "g", n, "cold", "m", True, True, 1, 0.1, 1e-3 * n**1.5, 0.0) for n in (25, 50, 100)
    ]
    slope, lo, hi = growth_exponent(rows, "m", preset, {"s"})
    assert slope == pytest.approx(1.5)
    assert (lo, hi) == (25, 100)


def test_bad_presets_raise_the_package_errors(tmp_path):
    with pytest.raises(UnknownNameError, match="'default', 'quick'"):
        run_nlp_benchmark("fast", tmp_path)
    with pytest.raises(UnknownNameError, match="card-rotation"):
        run_nlp_benchmark(dataclasses.replace(TINY, goal_sets=("nope",)), tmp_path)
    with pytest.raises(InputError, match=r"settings\.knots"):
        run_nlp_benchmark(dataclasses.replace(TINY, knots=(1,)), tmp_path)
    with pytest.raises(UnknownNameError, match=r"settings\.methods"):
        run_nlp_benchmark(dataclasses.replace(SETTINGS["quick"], methods=("nope",)), tmp_path)


class _ScriptedRunner:
    """Plans that take the given times; records the previous plan each one started from."""

    def __init__(self, times, plan="a plan"):
        self.times, self.plan, self.last, self.started_from = list(times), plan, "neighbour", []

    def previous(self):
        return self.last

    def restore(self, previous):
        self.last = previous

    def run(self, angle, target, warm):
        self.started_from.append(self.last)
        self.last = f"plan {len(self.started_from)}"
        return Outcome(self.plan, self.times.pop(0), 0.0, 3, "ok")


def test_a_fast_start_is_timed_again_from_the_same_previous_plan():
    runner = _ScriptedRunner([0.3, 0.1, 0.2, 0.5, 0.4])
    outcome = _timed(runner, (0.0, None), repeats=5, budget_s=10.0)
    assert runner.started_from == ["neighbour"] * 5  # restored before every run
    assert outcome.solve_s == pytest.approx(0.3)  # the median of the five
    assert outcome.iterations == 3
    # The budget stops it: 0.3 s, then 0.1 s reaches 0.35 s; the median of the two.
    runner = _ScriptedRunner([0.3, 0.1, 0.2])
    assert _timed(runner, (0.0, None), repeats=5, budget_s=0.35).solve_s == pytest.approx(0.2)
    assert len(runner.started_from) == 2
    # A failed start is not repeated.
    runner = _ScriptedRunner([0.3, 0.1], plan=None)
    assert _timed(runner, (0.0, None), repeats=5, budget_s=10.0).solve_s == pytest.approx(0.3)
    assert len(runner.started_from) == 1


def test_a_runner_restores_the_plan_its_planner_starts_from():
    planner = type("P", (), {"_last": {"x": 1}})()
    runner = Runner(planner, None, 0.0)
    before = runner.previous()
    planner._last = {"x": 2}
    runner.restore(before)
    assert planner._last == {"x": 1}
    assert Runner(object(), None, 0.0).previous() is None  # a planner without warm starts
