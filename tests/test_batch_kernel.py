"""planner.batch_kernel: the unbounded batched RB/NRB solve in C agrees with numpy's, and
judges its inputs and instances as numpy's path does."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import planner.batch_kernel as batch_kernel
import planner.compiled as compiled_module
from planner import decomposition as dec
from planner.compiled import CompileWarning, compiler
from planner.decomposition import project_batch
from planner.exceptions import InputError

from .grasps import random_planar_grasp, random_spatial_grasp

needs_compiler = pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")


@pytest.fixture
def numpy_only(monkeypatch):
    """project_batch without the kernel (as where no compiler is found)."""
    monkeypatch.setattr(batch_kernel, "_kernel", None)
    monkeypatch.setattr(batch_kernel, "_loaded", True)


def _stack(rng, make, n, batch):
    Js, vs, Ws = zip(*(make(rng, n) for _ in range(batch)), strict=True)
    return np.stack(Js), np.stack(vs), np.stack(Ws)


def _numpy_split(J, v, w):
    """numpy's solve of the same stack: x and the pivots, and the perturbation bound of the
    normal equations (10 cond(JᵀWJ) ε, relative to each instance's largest |x|)."""
    _, _, _, P, rhs = dec._batch_normal_equations(J, v, w)
    x, pivots = dec._spd_solve(P, rhs)
    bound = 10.0 * np.linalg.cond(P) * np.finfo(float).eps
    return x, pivots, bound


@needs_compiler
@pytest.mark.parametrize(
    ("make", "n", "shared"),
    [
        (random_planar_grasp, 2, False),
        (random_planar_grasp, 5, True),
        (random_spatial_grasp, 3, False),
        (random_spatial_grasp, 4, True),
    ],
)
def test_the_kernel_solves_the_normal_equations_as_numpy_does(rng, make, n, shared):
    J, v, w = _stack(rng, make, n, 40)
    if shared:
        w = w[0]
    solved = batch_kernel.solve_normal_equations(J, v, w, dec._PIVOT_RATIO)
    assert solved is not None
    x, pivots, bound = _numpy_split(J, v, w)
    scale = np.abs(x).max(axis=1)
    assert np.all(np.abs(solved.x - x).max(axis=1) <= bound * scale)
    # A pivot D_j = P_jj − Σ… cancels: it agrees to ε cond(P) relative to P's diagonal.
    diagonal = np.abs(np.diagonal(dec._batch_normal_equations(J, v, w)[3], axis1=1, axis2=2))
    assert np.all(np.abs(solved.pivots - pivots) <= bound * diagonal.max(axis=1))
    assert (solved.bad_weights, solved.not_finite, solved.ill_posed) == (0, 0, 0)
    # project_batch takes the kernel's solution (unbounded, the usual call).
    kernel_split = project_batch(J, v, w)
    assert kernel_split.method == "batch"
    np.testing.assert_array_equal(kernel_split.object_twist, solved.x)


@needs_compiler
def test_any_object_twist_width_up_to_six_and_none_beyond(rng):
    # k = 4 runs the kernel's general loop (3 and 6 have their own unrolled copies).
    J = rng.normal(size=(30, 9, 4))
    v = rng.normal(size=(30, 9))
    w = rng.uniform(0.5, 2.0, size=(30, 9))
    solved = batch_kernel.solve_normal_equations(J, v, w, dec._PIVOT_RATIO)
    assert solved is not None
    x, _, bound = _numpy_split(J, v, w)
    assert np.all(np.abs(solved.x - x).max(axis=1) <= bound * np.abs(x).max(axis=1))
    wide = rng.normal(size=(30, 9, 7))
    assert batch_kernel.solve_normal_equations(wide, v, w, dec._PIVOT_RATIO) is None
    ref = np.stack(
        [
            np.linalg.lstsq(wide[i] * np.sqrt(w[i])[:, None], v[i] * np.sqrt(w[i]))[0]
            for i in range(30)
        ]
    )
    np.testing.assert_allclose(project_batch(wide, v, w).object_twist, ref, rtol=1e-9, atol=1e-12)


@needs_compiler
@pytest.mark.parametrize("k", [1, 2, 5])
def test_any_layout_and_width_is_solved_as_numpy_does(rng, k):
    # One instance; integer, Fortran-ordered, reversed and strided inputs: converted first.
    J = rng.integers(-3, 4, size=(1, 4 * k, k))
    J[0, :k] += 5 * np.eye(k, dtype=J.dtype)  # full column rank
    v = rng.normal(size=(1, 4 * k))
    w = rng.uniform(0.5, 2.0, size=8 * k)[::-2]  # a shared diagonal, negative stride
    reversed_rows = np.flip(np.ascontiguousarray(np.flip(J.astype(float), 1)), 1)
    for Jn in (J, np.asfortranarray(J), reversed_rows):
        solved = batch_kernel.solve_normal_equations(Jn, v, w, dec._PIVOT_RATIO)
        x, _, bound = _numpy_split(J.astype(float), v, w)
        assert np.all(np.abs(solved.x - x) <= bound[:, None] * np.abs(x).max())
        np.testing.assert_array_equal(project_batch(Jn, v, w).object_twist, solved.x)


@needs_compiler
def test_shapes_that_do_not_fit_are_refused_before_the_c_loop(rng):
    J = rng.normal(size=(5, 6, 3))
    v = rng.normal(size=(5, 6))
    for bad_v, bad_w in ((v[:, :4], np.ones(6)), (v, np.ones(4)), (v, np.ones((4, 6)))):
        with pytest.raises(InputError):
            batch_kernel.solve_normal_equations(J, bad_v, bad_w, dec._PIVOT_RATIO)


@needs_compiler
def test_the_kernel_counts_what_numpy_checks(rng):
    J, v, w = _stack(rng, random_planar_grasp, 3, 6)
    ratio = dec._PIVOT_RATIO

    def counts(J, v, w):
        solved = batch_kernel.solve_normal_equations(J, v, w, ratio)
        return solved.bad_weights, solved.not_finite, solved.ill_posed

    bad_w = w.copy()
    bad_w[1, 2], bad_w[4, 0] = 0.0, np.nan
    assert counts(J, v, bad_w)[0] == 2
    bad_J = J.copy()
    bad_J[2, 3, 1] = np.inf
    bad_v = v.copy()
    bad_v[5, 0] = np.nan
    assert counts(bad_J, v, w)[1] == 1
    assert counts(J, bad_v, w)[1] == 1
    # An instance whose contacts leave part of the object twist free (a zero column).
    deficient = J.copy()
    deficient[3, :, 2] = 0.0
    assert counts(deficient, v, w)[2] == 1
    # Nearly so: two columns parallel to 1e-9, every number finite, the pivots 1e-18 apart.
    near = J.copy()
    near[3, :, 2] = near[3, :, 1] * (1.0 + 1e-9 * rng.normal(size=near.shape[1]))
    solved = batch_kernel.solve_normal_equations(near, v, w, ratio)
    assert np.all(np.isfinite(solved.x))
    assert np.all(np.isfinite(solved.pivots))
    assert counts(near, v, w) == (0, 0, 1)
    assert not dec._well_posed(*dec._spd_solve(*dec._batch_normal_equations(near, v, w)[3:]))


@pytest.mark.parametrize("kernel", [True, False])
def test_bad_stacks_are_named_and_deficient_ones_solved_either_way(request, rng, kernel):
    if kernel:
        if compiler() is None:
            pytest.skip("no C compiler on this machine")
        assert batch_kernel.available() is not None
    else:
        request.getfixturevalue("numpy_only")
    J, v, w = _stack(rng, random_planar_grasp, 3, 6)
    for name, array, where, value in (
        ("jacobian", J, (2, 3, 1), np.inf),
        ("contact_twists", v, (5, 0), np.nan),
        ("weights", w, (1, 2), 0.0),
        ("weights", w, (4, 0), np.nan),
    ):
        bad = array.copy()
        bad[where] = value
        args = {"jacobian": J, "contact_twists": v, "weights": w, name: bad}
        with pytest.raises(InputError) as caught:
            project_batch(**args)
        assert caught.value.argument == name
    # A (nearly) rank-deficient instance: the whole stack through the pseudo-inverse, the
    # minimum-norm v_h (its free component zero) and the unique RB part.
    deficient = J.copy()
    deficient[3, :, 2] = 0.0
    split = project_batch(deficient, v, w)
    assert split.object_twist[3, 2] == 0.0
    s = np.sqrt(w[3])
    ref = np.linalg.lstsq(deficient[3] * s[:, None], v[3] * s, rcond=None)[0]
    np.testing.assert_allclose(split.object_twist[3], ref, rtol=1e-10, atol=1e-14)


def test_without_a_compiler_numpy_solves_and_says_so(rng, monkeypatch, tmp_path):
    monkeypatch.setenv("PLANNER_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("PLANNER_COMPILE", raising=False)
    monkeypatch.setattr(compiled_module, "_warned", set())
    monkeypatch.setattr(compiled_module, "compiler", lambda: None)
    monkeypatch.setattr(batch_kernel, "_kernel", None)
    monkeypatch.setattr(batch_kernel, "_loaded", False)
    J, v, w = _stack(rng, random_spatial_grasp, 3, 8)
    with pytest.warns(CompileWarning, match="numpy solves project_batch"):
        split = project_batch(J, v, w)
    x, _, _ = _numpy_split(J, v, w)
    np.testing.assert_array_equal(split.object_twist, x)  # numpy's own solve


@needs_compiler
def test_compile_off_solves_by_numpy_silently(rng, monkeypatch, tmp_path):
    # A compiler is there (a fresh cache, nothing warned yet): the switch alone keeps the
    # kernel out, and says nothing.
    monkeypatch.setenv("PLANNER_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("PLANNER_COMPILE", "0")
    monkeypatch.setattr(compiled_module, "_warned", set())
    monkeypatch.setattr(batch_kernel, "_kernel", None)
    monkeypatch.setattr(batch_kernel, "_loaded", False)
    J, v, w = _stack(rng, random_spatial_grasp, 3, 8)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        split = project_batch(J, v, w)
    assert batch_kernel.available() is None
    np.testing.assert_array_equal(split.object_twist, _numpy_split(J, v, w)[0])
    cache = tmp_path / "cache"
    assert not cache.exists() or not list(cache.glob("*.so"))  # nothing compiled
