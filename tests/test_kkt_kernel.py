"""planner.kkt_kernel: the Newton step's interval blocks eliminated in C agree with numpy's
elimination (a batched LAPACK solve), fail where numpy's fails, and are optional.

The reference is the numpy path of :class:`planner.kkt_newton.KKTNewton` (itself checked
against a dense solve of the whole KKT system in ``tests/test_kkt_newton.py``).
"""

from __future__ import annotations

import numpy as np
import pytest

import planner.kkt_kernel as kkt_kernel
from planner.kkt_newton import CONSTRAINT_REGULARISATION, PRIMAL_REGULARISATION, KKTNewton
from planner.planning import CardPlanner

pytestmark = pytest.mark.skipif(
    kkt_kernel.available() is None, reason="the kernel could not be compiled here"
)

OPTIONS = [
    {"contact_goal": True},  # 18 kept unknowns per block
    {"objective": "slip", "fn_bounds": (0.5, 2.0)},  # planned normal forces
    {"allow_spin": True},  # spinning fingertips
]


def _iterate(options, knots=6, seed=0):
    """A planner's Newton solver and the KKT values, right-hand side and kept system at a
    perturbed straight-line guess (a generic iterate: no block is special)."""
    planner = CardPlanner(knots=knots, **options)
    newton = KKTNewton(planner.nlp)
    nlp = planner.nlp
    contacts = np.array([[0.004, 0.016], [-0.004, -0.016]])
    goal = planner._goal(np.radians(-30), contacts if nlp.contact_goal else None, None)
    initial, T = planner._simulated_guess(goal, None)
    params = nlp.parameters(
        goal.theta, T, contacts_goal=goal.contacts, position_goal=None, smoothing=3e-5
    )
    rng = np.random.default_rng(seed)
    x = nlp.pack(initial) * (1 + 0.01 * rng.standard_normal(newton.nv))
    lam_g = rng.standard_normal(newton.ng)
    _, _, _, jnz = newton._first(x, params)
    (hnz,) = newton._hessian(x, params, lam_g)
    values = np.concatenate((jnz, hnz))
    r_A = rng.standard_normal(newton._eliminated.shape)
    ab = np.zeros(newton._nS * newton._ldab)
    ab[newton._C.target] = values[newton._C.source]
    r_S = rng.standard_normal(newton._nS)
    return newton, values, r_A, ab, r_S


def _diagonal(newton, damping):
    return np.where(newton._block_is_variable, damping, -CONSTRAINT_REGULARISATION)


@pytest.mark.parametrize("options", OPTIONS)
@pytest.mark.parametrize("damping", [PRIMAL_REGULARISATION, 1e-3])
def test_the_kernel_eliminates_as_numpy_does(options, damping):
    newton, values, r_A, ab, r_S = _iterate(options)
    assert newton._kernel is not None
    ab_np, r_S_np = ab.copy(), r_S.copy()
    reference = newton._eliminated_in_numpy(values, damping, r_A, ab_np, r_S_np)
    solved = newton._kernel.eliminator(values, _diagonal(newton, damping), r_A, ab, r_S)
    assert reference is not None
    assert solved is not None
    scale = np.abs(reference).max()
    assert np.abs(solved - reference).max() <= 1e-11 * scale
    # The band's updated entries and the kept right-hand side (ab's other entries untouched).
    assert np.abs(ab - ab_np).max() <= 1e-11 * np.abs(ab_np).max()
    assert np.abs(r_S - r_S_np).max() <= 1e-11 * np.abs(r_S_np).max()
    # The blocks' solutions themselves: A_k Z_k = [B_k | r_k] to rounding.
    N, E = newton.N, solved.shape[1]
    nL = solved.shape[2] - 1
    A = np.zeros(N * E * E)
    A[newton._A.target] = values[newton._A.source]
    A[newton._A_diagonal] += np.tile(_diagonal(newton, damping), N)
    B = np.zeros(N * E * nL)
    B[newton._B.target] = values[newton._B.source]
    right = np.concatenate([B.reshape(N, E, nL), r_A[:, :, None]], axis=2)
    residual = A.reshape(N, E, E) @ solved - right
    assert np.abs(residual).max() <= 1e-10 * np.abs(right).max()


@pytest.mark.parametrize("options", OPTIONS)
def test_the_back_substitution_is_numpys(options):
    newton, values, r_A, ab, r_S = _iterate(options)
    solved = newton._kernel.eliminator(values, _diagonal(newton, 1e-3), r_A, ab, r_S)
    assert solved is not None
    y = np.random.default_rng(4).standard_normal(newton._nS)
    nL = solved.shape[2] - 1
    reference = solved[:, :, nL] - np.einsum("kij,kj->ki", solved[:, :, :nL], y[newton._local])
    z = newton._kernel.eliminator.back(solved, y)
    assert np.abs(z - reference).max() <= 1e-12 * np.abs(reference).max()
    with pytest.raises(ValueError, match="do not fit"):
        newton._kernel.eliminator.back(solved[:, :-1], y)


def test_a_singular_block_fails_as_numpys_does():
    newton, values, r_A, ab, r_S = _iterate(OPTIONS[0])
    # No regularisation and one interval's equilibrium rows zero: a zero column in A_k.
    diagonal = np.zeros(newton._block_is_variable.size)
    k = 2
    rows = newton._eliminated[k, 12:24] - newton.nv
    values = values.copy()
    values[np.flatnonzero(np.isin(newton._jr, rows))] = 0.0
    assert newton._kernel.eliminator(values, diagonal, r_A, ab, r_S) is None
    # LAPACK finds the same block singular.
    A = np.zeros(newton.N * 27 * 27)
    A[newton._A.target] = values[newton._A.source]
    block = A.reshape(newton.N, 27, 27)[k, :24, :24]
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.solve(block, np.ones(24))


def test_a_step_with_a_nan_hessian_fails_both_ways():
    newton, values, _, _, _ = _iterate(OPTIONS[0])
    x = np.zeros(newton.nv)
    x[newton._fixed_mask] = newton.lbx[newton._fixed_mask]
    lam = np.zeros(newton.ng)
    nJ = newton._jr.size
    jnz, hnz = values[:nJ], values[nJ:].copy()
    hnz[5] = np.nan
    gf, g = np.zeros(newton.nv), np.zeros(newton.ng)
    for kernel in (newton._kernel, None):
        newton._kernel = kernel
        assert newton._step(x, np.zeros(newton.nv), lam, gf, g, jnz, hnz) is None


def test_arrays_the_kernel_cannot_read_raw_are_refused():
    newton, values, r_A, ab, r_S = _iterate(OPTIONS[0])
    diagonal = _diagonal(newton, PRIMAL_REGULARISATION)
    with pytest.raises(TypeError, match="contiguous float64"):
        newton._kernel.eliminator(values[::2], diagonal, r_A, ab, r_S)
    with pytest.raises(TypeError, match="contiguous float64"):
        newton._kernel.eliminator(values.astype(np.float32), diagonal, r_A, ab, r_S)
    with pytest.raises(ValueError, match="do not fit"):
        newton._kernel.eliminator(values, diagonal, r_A[:-1], ab, r_S)


def test_blocks_too_large_for_the_kernel_are_left_to_numpy():
    empty = np.zeros(0, dtype=np.int64)
    assert (
        kkt_kernel.Eliminator.build(
            3, kkt_kernel.MAX_BLOCK + 1, 4, empty, empty, empty, empty, empty, empty
        )
        is None
    )


def test_without_the_kernel_newton_eliminates_in_numpy(monkeypatch):
    # No compiled library (no compiler, or PLANNER_COMPILE=0): the Newton solver is built
    # without the kernel and re-solves a neighbour as before.
    monkeypatch.setattr(kkt_kernel, "_kernel", None)
    monkeypatch.setattr(kkt_kernel, "_loaded", True)
    planner = CardPlanner(knots=6, contact_goal=True)
    contacts = np.array([[0.004, 0.016], [-0.004, -0.016]])
    planner.plan(np.radians(-30), contacts, verify=False)
    newton = planner._newton_solver()
    assert newton is not None
    assert newton._kernel is None
    plan = planner.plan(np.radians(-31), contacts, verify=False)
    assert plan.solver["status"] == "Newton_Converged"


def test_newton_re_solves_the_same_with_and_without_the_kernel():
    """A warm plan by Newton's method: the same steps and the same plan either way."""
    planner = CardPlanner(knots=10, contact_goal=True)
    contacts = np.array([[0.006, 0.018], [-0.006, -0.018]])
    planner.plan(np.radians(-55), contacts, verify=False)
    last = planner._last
    newton = planner._newton_solver()
    kernel = newton._kernel
    plans = []
    for each in (kernel, None):
        newton._kernel = each
        planner._last = last
        plans.append(planner.plan(np.radians(-58), contacts, verify=False))
    newton._kernel = kernel
    compiled, numpy = plans
    assert compiled.solver["status"] == numpy.solver["status"] == "Newton_Converged"
    assert compiled.solver["iterations"] == numpy.solver["iterations"]
    assert compiled.objective["value"] == pytest.approx(numpy.objective["value"], rel=1e-9)
    assert compiled.verify().ok


def _generic_point(options, seed=0):
    """A Newton solver and an iterate where rows and bounds are active on both sides and
    others inactive: a perturbed guess, random multipliers of both signs, the speed limit
    lowered below a quarter of the rows' speeds."""
    newton, _, _, _, _ = _iterate(options, seed=seed)
    planner_nlp = newton.nlp
    rng = np.random.default_rng(seed + 1)
    contacts = np.array([[0.004, 0.016], [-0.004, -0.016]])
    planner = CardPlanner(knots=6, **options)
    goal = planner._goal(np.radians(-30), contacts if planner_nlp.contact_goal else None, None)
    initial, T = planner._simulated_guess(goal, None)
    params = planner_nlp.parameters(
        goal.theta, T, contacts_goal=goal.contacts, position_goal=None, smoothing=3e-5
    )
    x = planner_nlp.pack(initial) * (1 + 0.01 * rng.standard_normal(newton.nv))
    x[newton._fixed_mask] = newton.lbx[newton._fixed_mask]
    lam_g = rng.standard_normal(newton.ng)
    lam_x = rng.standard_normal(newton.nv) * (rng.random(newton.nv) < 0.3)
    _, gf, g, jnz = newton._first(x, params)
    speed = np.array(
        ["speed" in planner_nlp.constraints.name(r) for r in range(newton.ng)], dtype=bool
    )
    newton.ubg = np.where(speed, np.percentile(g[speed], 25), newton.ubg)
    (hnz,) = newton._hessian(x, params, lam_g)
    return newton, x, lam_x, lam_g, gf, g, jnz, hnz


@pytest.mark.parametrize("options", OPTIONS)
@pytest.mark.parametrize("damping", [PRIMAL_REGULARISATION, 1e-3])
def test_the_kernels_whole_step_is_numpys(options, damping):
    """The compiled step (active sets, right-hand side, band, pinned rows, elimination, the
    new iterate) against numpy's at the same iterate: the same active sets exactly, the
    same step to rounding (the two eliminations round differently)."""
    newton, x, lam_x, lam_g, gf, g, jnz, hnz = _generic_point(options)
    kernel = newton._kernel
    compiled = newton._step(x, lam_x, lam_g, gf, g, jnz, hnz, damping)
    newton._kernel = None
    reference = newton._step(x, lam_x, lam_g, gf, g, jnz, hnz, damping)
    newton._kernel = kernel
    assert compiled is not None
    assert reference is not None
    (x_c, at_c, lam_c), (x_n, at_n, lam_n) = compiled, reference
    assert at_c.dtype == np.bool_
    np.testing.assert_array_equal(at_c, at_n)
    assert 0 < np.count_nonzero(at_n) < at_n.size  # some bounds active, some not
    assert np.count_nonzero(lam_n == 0.0) > 0  # inactive rows, their multipliers exactly 0
    np.testing.assert_array_equal(lam_c == 0.0, lam_n == 0.0)
    dx = np.abs(x_n - x).max()
    assert np.abs(x_c - x_n).max() <= 1e-8 * dx
    assert np.abs(lam_c - lam_n).max() <= 1e-8 * np.abs(lam_n).max()


@pytest.mark.parametrize("options", OPTIONS)
def test_the_kernels_residual_is_numpys(options):
    """The KKT residual and its verdict, and the bounds' multipliers of a new iterate, as
    numpy computes them: the same numbers (the same operations in the same order), at a
    generic iterate, with wrong-signed multipliers, with bounds violated, and with NaN or
    infinity in a variable, a multiplier or a constraint value (infinite residual)."""
    newton, x, lam_x, lam_g, gf, g, jnz, _ = _generic_point(options)
    kernel = newton._kernel
    rng = np.random.default_rng(7)
    at_bound = rng.random(newton.nv) < 0.2
    cases = [(x, lam_x, lam_g, g), (x, -lam_x, -lam_g, g)]
    beyond = x.copy()
    beyond[~newton._fixed_mask] += 1.0  # bounds violated wherever finite
    cases.append((beyond, lam_x, lam_g, g))
    for array, index in ((x, 0), (lam_g, 2), (g, 3)):
        for bad in (np.nan, np.inf):
            case = [x, lam_x, lam_g, g]
            case[index] = array.copy()
            case[index][3] = bad
            cases.append(tuple(case))
    tolerances = [(1e-6, 1e-6), (1e-2, 1e-3)]
    infinite = 0
    for xc, lx, lg, gc in cases:
        for tol in tolerances:
            for bound in (None, at_bound):
                newton._kernel = kernel
                c = newton._measure(xc, lx, bound, lg, gf, gc, jnz, tol)
                newton._kernel = None
                n = newton._measure(xc, lx, bound, lg, gf, gc, jnz, tol)
                assert c[0] == n[0] or (np.isnan(c[0]) and np.isnan(n[0]))
                assert c[1] == n[1]
                np.testing.assert_array_equal(c[2], n[2])
                infinite += c[0] == np.inf
    newton._kernel = kernel
    assert infinite == 6 * len(tolerances) * 2  # every NaN or infinity case


def test_the_kernel_reads_bounds_replaced_or_changed_in_place():
    """Bounds replaced by other arrays, or changed in place, are the ones the kernel uses."""
    newton, x, lam_x, lam_g, gf, g, jnz, _ = _generic_point(OPTIONS[0])
    tol = (1e-6, 1e-6)

    def both():
        c = newton._measure(x, lam_x, None, lam_g, gf, g, jnz, tol)
        kernel, newton._kernel = newton._kernel, None
        n = newton._measure(x, lam_x, None, lam_g, gf, g, jnz, tol)
        newton._kernel = kernel
        return c[0], n[0]

    first = both()
    assert first[0] == first[1]
    newton.ubg = newton.ubg - 5.0  # a new array: every finite upper bound violated
    replaced = both()
    assert replaced[0] == replaced[1] > first[0]
    newton.ubg += 10.0  # in place
    changed = both()
    assert changed[0] == changed[1] != replaced[0]
    # Bounds of another dtype are copied, at every call: a change in place is seen.
    newton.ubg = newton.ubg.astype(np.float32)
    assert both()[0] == both()[1]
    newton.ubg -= 10.0
    single = both()
    assert single[0] == single[1] > changed[0]
    with pytest.raises(ValueError, match="do not fit"):
        newton._kernel._bind((newton.lbx[:-1], newton.ubx, newton.lbg, newton.ubg))


def test_the_kernels_sign_test_is_numpys_at_a_kkt_point():
    """At a solution, bound multipliers put on controls that are off their bounds, with the
    gradient shifted so that stationarity still holds: only the sign test fails. The
    residual is then that part, the same number both ways, and no convergence."""
    planner = CardPlanner(knots=6, contact_goal=True)
    contacts = np.array([[0.004, 0.016], [-0.004, -0.016]])
    planner.plan(np.radians(-30), contacts, verify=False)
    last = planner._last
    newton = planner._newton_solver()
    params = planner.nlp.parameters(
        np.radians(-30), last["duration"], contacts_goal=contacts, smoothing=3e-6
    )
    solved = newton.solve(params, last["x"], last["lam_x"], last["lam_g"])
    assert solved["success"]
    x, lam_x, lam_g = solved["x"], solved["lam_x"].copy(), solved["lam_g"]
    _, gf, g, jnz = newton._first(x, params)
    start, shape = planner.nlp.variables.layout["U"]
    controls = np.arange(start, start + int(np.prod(shape)))
    off = controls[np.abs(x[controls] - newton.ubx[controls]) > 1e-3]
    assert off.size > 10
    pushed = np.random.default_rng(3).uniform(0.5, 2.0, off.size)  # "at the upper bound"
    lam_x[off] += pushed
    gf = gf.copy()
    gf[off] -= pushed  # stationarity kept
    kernel = newton._kernel
    results = []
    for each in (kernel, None):
        newton._kernel = each
        results.append(newton._measure(x, lam_x, None, lam_g, gf, g, jnz, (1e-6, 1e-6)))
    newton._kernel = kernel
    (rc, cc, _), (rn, cn, _) = results
    assert rc == rn
    assert not cc
    assert not cn
    # The sign part is the residual: the largest wrong multiplier over the dual scale.
    scale = 1e-6 * (1 + np.abs(gf).max())
    assert rn == pytest.approx(np.abs(lam_x[off]).max() / scale, rel=1e-12)


def test_arrays_too_short_for_the_step_kernel_are_refused():
    """The C code reads by index: a per-call array shorter than the layout reads, or a
    layout that points outside its arrays, is refused before any C runs."""
    newton, x, lam_x, lam_g, gf, g, jnz, hnz = _generic_point(OPTIONS[0])
    kernel = newton._kernel
    values = np.concatenate((jnz, hnz))
    bounds = (newton.lbx, newton.ubx, newton.lbg, newton.ubg)
    reg = CONSTRAINT_REGULARISATION
    with pytest.raises(ValueError, match="values has"):
        kernel.system(values[:-5], x, lam_x, lam_g, gf, g, bounds, 1e-9, reg)
    with pytest.raises(ValueError, match="lam_g has"):
        kernel.system(values, x, lam_x, lam_g[:-1], gf, g, bounds, 1e-9, reg)
    with pytest.raises(ValueError, match="jnz has"):
        kernel.residual(x, lam_x, None, lam_g, gf, g, jnz[:-1], bounds, (1e-6, 1e-6))
    with pytest.raises(ValueError, match="at_bound has"):
        kernel.residual(x, None, np.zeros(3, bool), lam_g, gf, g, jnz, bounds, (1e-6, 1e-6))
    system = kernel.system(values, x, lam_x, lam_g, gf, g, bounds, 1e-9, reg)
    assert system is not None
    _, _, solved, _, row_active = system
    with pytest.raises(ValueError, match="y has"):
        kernel.update(solved, np.zeros(3), x, row_active)
    with pytest.raises(ValueError, match="do not fit"):
        kernel.update(solved[:-1], np.zeros(newton._nS), x, row_active)
    # A layout pointing outside its arrays.
    layout = dict(kernel._arrays)
    layout.update({k: kernel.sizes[k] for k in ("nv", "ng", "nS", "ldab", "width")})
    layout["kept"] = layout["kept"].copy()
    layout["kept"][0] = kernel.sizes["nv"] + kernel.sizes["ng"]
    with pytest.raises(ValueError, match="kept points outside"):
        kkt_kernel.StepKernel.build(kernel.eliminator, **layout)
