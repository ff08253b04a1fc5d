"""The fuzz script (benchmarks/fuzz.py) on a slice: no crash, no NaN, the same answers twice."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

FUZZ = Path(__file__).resolve().parents[1] / "benchmarks" / "fuzz.py"


@pytest.fixture(scope="module")
def fuzz_module():
    sys.path.insert(0, str(FUZZ.parent))
    try:
        spec = importlib.util.spec_from_file_location("fuzz_script", FUZZ)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.path.remove(str(FUZZ.parent))


def test_generated_bad_inputs_are_refused_and_reproducible(fuzz_module, tmp_path):
    seeds = fuzz_module.seed_files(tmp_path)
    first, faults = fuzz_module.fuzz(270, 7, seeds)
    again, _ = fuzz_module.fuzz(270, 7, seeds)
    assert faults == []
    assert first == again
    targets = {name for name, _ in first}
    assert targets == set(fuzz_module.TARGETS)
    # Most generated inputs are bad, and were refused with the package's own errors.
    assert sum(v for (_, o), v in first.items() if o == "refused") > 200
