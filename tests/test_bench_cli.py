"""``planner bench qp|nlp|all``: files written, a progress bar on stderr, clean errors."""

from __future__ import annotations

import dataclasses

import pytest

import planner.bench.nlp as nlp_bench
import planner.bench.qp as qp_bench
from planner.bench.qp_sets import bounded_sets_left_out
from planner.cli import main

TINY_QP = dataclasses.replace(
    qp_bench.SETTINGS["quick"],
    card_instances=3,
    planar_per_size=1,
    spatial_per_size=1,
    repeats=1,
    min_block_s=1e-6,
)
TINY_NLP = nlp_bench.NLPBenchSettings(
    "quick", knots=(10,), goal_sets=("card-rotation",), goals_per_set=1, methods=("ipopt",)
)


@pytest.fixture(autouse=True)
def _tiny_presets(monkeypatch):
    # The CLI resolves --settings by name: swap the quick presets for tiny ones.
    monkeypatch.setitem(qp_bench.SETTINGS, "quick", TINY_QP)
    monkeypatch.setitem(nlp_bench.SETTINGS, "quick", TINY_NLP)


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.extras
def test_bench_qp_writes_its_files(tmp_path, capsys):
    code, out, err = run(capsys, "bench", "qp", "--settings", "quick", "-o", str(tmp_path))
    assert code == 0
    assert (tmp_path / "qp_benchmark.csv").is_file()
    assert (tmp_path / "qp_benchmark.md").read_text().startswith("# The per-step")
    assert "qp osqp_over_batch:" in out
    assert "\r[" in err  # the progress bar
    bar, *notes = err.rstrip().split("\n")[1:]
    done, total = bar.rsplit("] ", 1)[1].split("/")
    assert done == total
    # Sets left out (too few QP backends installed) are said, each with the reason.
    left_out = [line for line in notes if line.startswith("qp benchmark left out ")]
    assert len(left_out) == len(notes)
    if bounded_sets_left_out() is not None:
        assert len(left_out) == 3  # all three bounded sets, none of which can be made


def test_bench_all_writes_both_and_the_old_out_spelling_says_it_is_deprecated(tmp_path, capsys):
    code, out, err = run(capsys, "bench", "all", "--settings", "quick", "--out", str(tmp_path))
    assert code == 0
    assert err.splitlines()[-1] == (
        "planner: warning: --out is deprecated and goes in the next release: use -o/--output DIR"
    )
    for name in ("qp_benchmark", "nlp_benchmark"):
        assert (tmp_path / f"{name}.csv").is_file()
        assert (tmp_path / f"{name}.md").is_file()
    assert "nlp default_correct_rate: 1" in out


def test_bench_into_a_file_is_an_error_with_one_line(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("")
    code, out, err = run(capsys, "bench", "nlp", "--settings", "quick", "-o", str(target))
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert err.startswith("planner: error:")
    assert "-o/--output" in err


def test_bench_unknown_benchmark_or_preset_is_a_usage_error(capsys):
    for argv in (["bench", "lp"], ["bench", "qp", "--settings", "fast"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
    capsys.readouterr()


def test_bench_nlp_in_worker_processes(tmp_path, capsys):
    code, out, _ = run(
        capsys, "bench", "nlp", "--settings", "quick", "--jobs", "2", "-o", str(tmp_path)
    )
    assert code == 0
    assert "nlp default_correct_rate: 1" in out
    assert "run in 2 worker processes" in (tmp_path / "nlp_benchmark.md").read_text()


@pytest.mark.parametrize(("option", "value"), [("--jobs", "0"), ("--scheduler", "not-an-address")])
def test_bench_bad_sweep_options_are_one_line(tmp_path, capsys, option, value):
    code, _, err = run(capsys, "bench", "nlp", "--settings", "quick", option, value)
    assert code == 2
    assert "Traceback" not in err
    (line,) = [x for x in err.splitlines() if x.startswith("planner: error")]
    assert option.lstrip("-") in line
