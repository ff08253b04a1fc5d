"""planner.compiled: CasADi functions as cached native code, with a loud, safe fallback."""

from __future__ import annotations

import os
import stat
import warnings

import casadi as ca
import numpy as np
import pytest

import planner.compiled as compiled_module
from planner.compiled import CompileWarning, compiled, compiler

needs_compiler = pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A private, empty cache; no warning remembered from earlier tests."""
    monkeypatch.setenv("PLANNER_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("PLANNER_COMPILE", raising=False)
    monkeypatch.setattr(compiled_module, "_warned", set())
    return tmp_path / "cache"


def _sparse_function(name: str = "f", power: float = 3.0) -> ca.Function:
    # Sparse in and out, several inputs, a nonlinear body: what the interval derivatives are.
    x, y = ca.SX.sym("x", 4), ca.SX.sym("y")
    out = ca.vertcat(ca.sin(x[0]) * y, x[1] ** power, 0, ca.exp(x[2] - x[3]))
    jac = ca.jacobian(out, x)
    return ca.Function(name, [x, y], [out, jac])


def _libraries(cache) -> list[str]:
    return sorted(p.name for p in cache.glob("*.so")) if cache.exists() else []


@needs_compiler
def test_compiled_function_equals_the_interpreted_one(cache, rng):
    source = _sparse_function()
    native = compiled(source)
    assert native is not source  # compiled: not the fallback
    (library,) = _libraries(cache)
    assert library.startswith("f_")
    for i in range(source.n_out()):
        assert native.sparsity_out(i) == source.sparsity_out(i)
    for _ in range(5):
        x, y = rng.normal(size=4), rng.normal()
        for a, b in zip(native(x, y), source(x, y), strict=True):
            np.testing.assert_allclose(np.asarray(a.full()), np.asarray(b.full()), rtol=1e-14)


@needs_compiler
def test_a_library_is_compiled_once_and_then_loaded(cache, monkeypatch):
    compiled(_sparse_function())
    (library,) = cache.glob("*.so")
    before = library.stat().st_mtime_ns

    def no_compile(*args, **kwargs):
        raise AssertionError("compiled again although the library is cached")

    monkeypatch.setattr(compiled_module, "_compile", no_compile)
    native = compiled(_sparse_function())
    assert native(np.ones(4), 2.0)[0].full()[1, 0] == pytest.approx(1.0)
    assert library.stat().st_mtime_ns == before


@needs_compiler
def test_functions_of_one_name_but_different_bodies_get_their_own_libraries(cache):
    cubic, square = compiled(_sparse_function(power=3.0)), compiled(_sparse_function(power=2.0))
    assert len(_libraries(cache)) == 2
    x = np.array([0.1, 2.0, 0.3, 0.4])
    assert cubic(x, 1.0)[0].full()[1, 0] == pytest.approx(8.0)
    assert square(x, 1.0)[0].full()[1, 0] == pytest.approx(4.0)


def test_compile_off_returns_the_function_itself_silently(cache, monkeypatch, recwarn):
    monkeypatch.setenv("PLANNER_COMPILE", "0")
    source = _sparse_function()
    assert compiled(source) is source
    assert not _libraries(cache)
    assert not [w for w in recwarn if issubclass(w.category, CompileWarning)]


def test_no_compiler_warns_once_and_falls_back(cache, monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-anywhere")
    source = _sparse_function()
    with pytest.warns(CompileWarning, match="no C compiler found"):
        assert compiled(source) is source
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert compiled(source) is source  # the same reason is not repeated
    assert not _libraries(cache)


def test_a_failing_compiler_warns_and_leaves_no_partial_library(cache, tmp_path, monkeypatch):
    broken = tmp_path / "broken-cc"
    broken.write_text("#!/bin/sh\necho 'broken-cc: internal error' >&2\nexit 1\n")
    broken.chmod(broken.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv("CC", str(broken))
    source = _sparse_function()
    with pytest.warns(CompileWarning, match="compiling f failed.*broken-cc: internal error"):
        assert compiled(source) is source
    assert cache.exists()
    # Nothing half-written left behind (only the lock that serialises compiles).
    assert [f for f in os.listdir(cache) if not f.endswith(".lock")] == []


@needs_compiler
def test_an_unloadable_library_warns_and_falls_back(cache):
    compiled(_sparse_function())
    (library,) = cache.glob("*.so")
    library.write_bytes(b"not a shared library")
    source = _sparse_function()
    with pytest.warns(CompileWarning, match="loading the compiled f failed"):
        assert compiled(source) is source


@needs_compiler
def test_the_card_nlp_evaluates_its_interval_derivatives_as_native_code(cache):
    from planner.planning import CardPlanner

    CardPlanner(knots=3)
    names = {lib.rsplit("_", 1)[0] for lib in _libraries(cache)}
    # The interval's values (the NLP's f and g, IPOPT's every iteration) and its derivatives.
    assert {"interval", "interval_jac", "interval_hess"} <= names
