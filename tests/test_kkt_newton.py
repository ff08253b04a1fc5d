"""Newton's method on the card NLP's KKT conditions (planner.kkt_newton), and its use by
the card planner for warm plans and the later stages of its smoothing homotopy.

References are independent of the code under test: IPOPT's solution of the same NLP from
the same start, a dense solve of the whole (regularised) KKT system for the step, the NLP's
own CasADi functions for the KKT residuals, and re-simulation (``plan.verify()``).
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.exceptions import InputError
from planner.kkt_newton import CONSTRAINT_REGULARISATION, PRIMAL_REGULARISATION, KKTNewton
from planner.planning import CardPlanner, _retimed

CONTACTS = np.array([[0.006, 0.018], [-0.006, -0.018]])


@pytest.fixture(scope="module")
def neighbour():
    """A contact-goal planner at N = 10 and its plan of −55° (the neighbour)."""
    planner = CardPlanner(knots=10, contact_goal=True)
    # IPOPT's plan down the whole homotopy: the step test's iterate, whose conditioning its
    # tolerances were measured at (Newton's later stages land elsewhere on the flat optimum).
    planner.NEWTON_STAGES = False
    planner.plan(np.radians(-55), CONTACTS, verify=False)
    planner.NEWTON_STAGES = True
    return planner, dict(planner._last)


def _start(planner, last, theta):
    goal = planner._goal(theta, CONTACTS, None)
    T = planner._duration(goal, None)
    initial, multipliers = _retimed(last, T, planner.nlp)
    params = planner.nlp.parameters(theta, T, contacts_goal=CONTACTS, smoothing=3e-6)
    return goal, T, initial, multipliers, params


def _kkt_residuals(nlp, x, lam_x, lam_g, params):
    """From the NLP's own CasADi functions: stationarity (relative), the largest constraint
    or bound violation, and the largest multiplier of a wrong sign or off its bound
    (CasADi's convention: λ > 0 pushes at an upper bound, λ < 0 at a lower one)."""
    d = nlp.derivatives
    _, gf = d["grad_f"](x, params)
    g, J = d["jac_g"](x, params)
    gf, g = np.asarray(gf).ravel(), np.asarray(g).ravel()
    J = np.asarray(J)  # dense: N = 10
    stationarity = gf + J.T @ lam_g + lam_x
    lbg, ubg = nlp.constraints.bounds()
    lbx, ubx = nlp.variables.lower, nlp.variables.upper
    primal = max(np.max(np.maximum(lbg - g, g - ubg)), np.max(lbx - x), np.max(x - ubx))
    wrong = 0.0
    for value, lam, lo, hi in ((g, lam_g, lbg, ubg), (x, lam_x, lbx, ubx)):
        free = lo < hi
        off_hi = (lam > 0) & ~(np.abs(value - hi) <= 1e-6) & free
        off_lo = (lam < 0) & ~(np.abs(value - lo) <= 1e-6) & free
        wrong = max(wrong, np.abs(lam[off_hi | off_lo]).max(initial=0.0))
    return np.abs(stationarity).max() / (1 + np.abs(gf).max()), primal, wrong


def test_a_neighbouring_goal_converges_to_ipopts_optimum(neighbour):
    planner, last = neighbour
    nlp = planner.nlp
    theta = np.radians(-58)
    goal, T, initial, (lam_x, lam_g), params = _start(planner, last, theta)
    newton = KKTNewton(nlp)
    raw = newton.solve(params, nlp.pack(initial), lam_x, lam_g)
    assert raw["success"], raw["status"]
    assert raw["status"] == "Newton_Converged"
    assert 1 <= raw["iterations"] <= 8
    # The KKT conditions, recomputed from the NLP's CasADi functions.
    dual, primal, wrong = _kkt_residuals(nlp, raw["x"], raw["lam_x"], raw["lam_g"], params)
    assert dual < 1e-6
    assert primal < 1e-6
    assert wrong < 1e-6
    # IPOPT from the same start, at its tight tolerance: the same point and objective.
    ipopt = nlp.solve(
        theta,
        T,
        contacts_goal=CONTACTS,
        initial=initial,
        multipliers=(lam_x, lam_g),
        smoothing=3e-6,
        warm_start=True,
    )
    assert ipopt["success"], ipopt["status"]
    # The same optimum value. (Not the same point: the smoothed optimum is flat, and the two
    # differ by up to about 1 mm/s in stage twists and controls where it is.)
    assert raw["f"] == pytest.approx(ipopt["f"], rel=1e-7)
    # The plan it makes turns the card to the goal under re-simulation.
    plan = planner._plan(raw, goal, T)
    check = plan.verify()
    assert check.ok, check


@pytest.mark.parametrize("elimination", ["compiled", "numpy"])
def test_the_step_is_the_whole_kkt_systems(neighbour, elimination):
    """The reduced step (eliminated blocks, banded LU) against a dense solve of the whole
    regularised KKT system with the same active set, at an iterate where fingertip speed
    bounds are active (a small speed limit) and rows and bounds are pinned; the blocks
    eliminated and the system assembled by the compiled kernel (planner.kkt_kernel), and by
    numpy."""
    planner, last = neighbour
    nlp = planner.nlp
    newton = KKTNewton(nlp)
    if elimination == "numpy":
        newton._kernel = None
    elif newton._kernel is None:
        pytest.skip("the kernel could not be compiled here")
    _, _, initial, (lam_x, lam_g), params = _start(planner, last, np.radians(-58))
    x = nlp.pack(initial)
    lbg, ubg = newton.lbg.copy(), newton.ubg.copy()
    # Lower the speed limit below most rows' speeds: those rows become active.
    speed = np.array(["speed" in nlp.constraints.name(r) for r in range(lbg.size)])
    g0 = np.asarray(nlp.derivatives["jac_g"](x, params)[0]).ravel()
    newton.ubg = np.where(speed, np.percentile(g0[speed], 25), ubg)
    _f, gf, g, jnz = newton._first(x, params)
    (hnz,) = newton._hessian(x, params, lam_g)
    step = newton._step(x, lam_x, lam_g, gf, g, jnz, hnz)
    assert step is not None
    x_new, at_bound, lam_g_new = step
    g_up, g_lo = newton._active(g, lam_g, newton.lbg, newton.ubg)
    # The test exercises active speed rows and pinned (inactive) ones.
    assert np.count_nonzero(g_up & speed) >= 3
    assert np.count_nonzero(~g_up & speed) >= 3
    x_up, x_lo = newton._active(x, lam_x, newton.lbx, newton.ubx)
    g_up |= newton._eq
    x_up |= newton._fixed_mask
    active_g, active_x = g_up | g_lo, x_up | x_lo
    nv, ng = newton.nv, newton.ng
    # The dense system on the unified index, every row written out.
    J = np.asarray(nlp.derivatives["jac_g"](x, params)[1])
    H = np.asarray(nlp.derivatives["hess_lag"](x, params, 1.0, lam_g))
    H = H + np.triu(H, 1).T
    K = np.block([[H + PRIMAL_REGULARISATION * np.eye(nv), J.T], [J, np.zeros((ng, ng))]])
    K[nv:, nv:] -= CONSTRAINT_REGULARISATION * np.eye(ng)
    b_g = np.where(g_up, newton.ubg, newton.lbg)
    rhs = np.r_[-gf, np.where(active_g, b_g - g - CONSTRAINT_REGULARISATION * lam_g, 0.0)]
    b_x = np.where(x_up, newton.ubx, newton.lbx)
    rhs[:nv][active_x] = (b_x - x)[active_x]
    for i in np.flatnonzero(np.r_[active_x, ~active_g]):
        K[i] = 0.0
        K[i, i] = 1.0
    dense = np.linalg.solve(K, rhs)
    ours = np.r_[x_new - x, lam_g_new]

    # Our step solves the dense system to rounding (backward error), and the two solutions
    # agree as far as the system's conditioning lets two backward-stable solves agree (its
    # condition number is about 1e12 here: the smoothed physics is nearly flat along the
    # slips, and a fixed tolerance would depend on which iterate the fixture's plan gave).
    def backward_error(solution):
        return np.abs(K @ solution - rhs).max() / (np.abs(K).max() * np.abs(solution).max())

    backward = backward_error(ours)
    assert backward < 1e-15  # measured 3e-18
    allowed = np.linalg.cond(K, np.inf) * max(backward, backward_error(dense), 1e-16)
    assert np.abs(ours - dense).max() <= allowed * np.abs(dense).max()
    # Inactive rows' multipliers are exactly zero; the step holds the active bounds.
    assert np.all(lam_g_new[~active_g] == 0.0)
    assert np.array_equal(at_bound, active_x)
    assert np.allclose(x_new[active_x], b_x[active_x], rtol=0.0, atol=1e-12)


@pytest.mark.parametrize(
    "options",
    [{"contact_goal": True}, {"objective": "slip", "fn_bounds": (0.5, 2.0)}, {"allow_spin": True}],
)
def test_the_kept_system_has_the_least_half_width(options):
    """Each eliminated block couples its interval's kept unknowns (state, controls and
    continuity multipliers) densely, so the band is at least that many minus one wide; the
    kept order reaches that bound (the step test checks that the band holds the whole system)."""
    planner = CardPlanner(knots=6, **options)
    newton = KKTNewton(planner.nlp)
    local = newton._local
    assert newton.kl == newton.ku == local.shape[1] - 1
    # Every interval's kept unknowns are consecutive in the kept order.
    assert np.all(local.max(axis=1) - local.min(axis=1) == local.shape[1] - 1)


def test_the_same_goal_converges_at_once(neighbour):
    planner, last = neighbour
    nlp = planner.nlp
    params = nlp.parameters(
        np.radians(-55), last["duration"], contacts_goal=CONTACTS, smoothing=3e-6
    )
    raw = KKTNewton(nlp).solve(params, last["x"], last["lam_x"], last["lam_g"])
    assert raw["success"]
    assert raw["iterations"] <= 2
    dual, primal, wrong = _kkt_residuals(nlp, raw["x"], raw["lam_x"], raw["lam_g"], params)
    assert dual < 1e-6
    assert primal < 1e-6
    assert wrong < 1e-6
    assert np.abs(raw["x"] - last["x"]).max() < 1e-3  # IPOPT stopped at its loose tolerance


def test_a_far_goal_is_reported_not_returned(neighbour):
    """Outside Newton's region of convergence the re-solve says so; the planner then plans
    with IPOPT, and the plan still verifies."""
    planner, last = neighbour
    nlp = planner.nlp
    _, _, initial, (lam_x, lam_g), params = _start(planner, last, np.radians(-20))
    raw = KKTNewton(nlp).solve(params, nlp.pack(initial), lam_x, lam_g)
    assert not raw["success"]
    assert raw["status"] in ("Newton_Diverged", "Maximum_Iterations_Exceeded", "Newton_Singular")
    planner._last = dict(last)
    planner.NEWTON_STAGES = False  # the warm path alone (see the spinning fingertips' test)
    try:
        plan = planner.plan(np.radians(-20), CONTACTS)  # verified inside plan()
    finally:
        planner.NEWTON_STAGES = True  # the fixture is the module's
    assert not plan.solver["status"].startswith("Newton")


def test_the_planner_re_solves_a_neighbour_by_newton():
    planner = CardPlanner(knots=10)
    reference = CardPlanner(knots=10)
    reference.NEWTON_RESOLVE = False
    for p in (planner, reference):
        p.plan(np.radians(-40), verify=False)
    plan = planner.plan(np.radians(-45))  # warm; verified inside plan()
    assert plan.solver["status"] == "Newton_Converged"
    check = plan.verify()
    assert check.ok
    assert check.rotation_error < np.radians(0.1)
    ipopt = reference.plan(np.radians(-45))
    assert not ipopt.solver["status"].startswith("Newton")
    assert plan.objective["value"] == pytest.approx(ipopt.objective["value"], rel=1e-6)


def test_later_homotopy_stages_are_solved_by_newton():
    """A cold contact-goal plan goes down the smoothing homotopy; the stages after the first
    start next to its solution and are solved by Newton's method. The plan is the one IPOPT
    makes down the same homotopy (the same optimum), and it holds under re-simulation
    (inside plan())."""
    theta = np.radians(-45)
    planner = CardPlanner(knots=10, contact_goal=True)
    reference = CardPlanner(knots=10, contact_goal=True)
    reference.NEWTON_STAGES = False
    resolve, tried = planner._newton_resolve, []

    def recorded(goal, T, initial, multipliers, smoothing=None):
        raw = resolve(goal, T, initial, multipliers, smoothing)
        tried.append((smoothing, raw["status"]))
        return raw

    planner._newton_resolve = recorded
    plan = planner.plan(theta, CONTACTS, warm=False)
    ipopt = reference.plan(theta, CONTACTS, warm=False)
    assert tried == [(eps, "Newton_Converged") for eps in CardPlanner.SMOOTHING[1:]]
    assert plan.solver["status"] == "Newton_Converged"
    assert not ipopt.solver["status"].startswith("Newton")
    assert plan.objective["value"] == pytest.approx(ipopt.objective["value"], rel=1e-6)


def test_a_failed_newton_stage_falls_back_to_ipopt_and_counts():
    """Where Newton's method does not converge at a stage, IPOPT solves the stage from the
    same start, and the plan's iterations and solver time add up both (here a Newton that
    always fails, at a set cost)."""
    planner = CardPlanner(knots=10, contact_goal=True)
    stages, attempts = [], []
    stage = planner._stage

    def failing(goal, T, initial, multipliers, smoothing=None):
        attempts.append(smoothing)
        return {
            "success": False,
            "status": "Newton_Diverged",
            "iterations": 3,
            "solve_time_s": 0.25,
        }

    def counted(*args, **kwargs):
        raw = stage(*args, **kwargs)
        stages.append((raw["iterations"], raw["solve_time_s"]))
        return raw

    planner._newton_resolve = failing
    planner._stage = counted
    plan = planner.plan(np.radians(-45), CONTACTS, warm=False)  # verified inside plan()
    # Every stage after the first was tried by Newton first, then solved by IPOPT.
    assert attempts == list(CardPlanner.SMOOTHING[1:])
    assert len(stages) == len(CardPlanner.SMOOTHING)
    assert not plan.solver["status"].startswith("Newton")
    assert plan.solver["iterations"] == sum(i for i, _ in stages) + 3 * len(attempts)
    assert plan.solver["solve_time_s"] == pytest.approx(
        sum(t for _, t in stages) + 0.25 * len(attempts), rel=1e-12
    )


def test_the_retimed_plan_is_the_same_motion():
    """Rate independence: the neighbour's plan over a 30% longer time, every rate scaled,
    keeps its continuity exactly and its equilibrium up to the smoothing."""
    planner = CardPlanner(knots=10)
    planner.plan(np.radians(-40), verify=False)
    last = planner._last
    nlp = planner.nlp
    T = 1.3 * last["duration"]
    initial, _ = _retimed(last, T, planner.nlp)
    before = nlp.parameters(np.radians(-40), last["duration"], smoothing=3e-6)
    after = nlp.parameters(np.radians(-40), T, smoothing=3e-6)
    jac_g = nlp.derivatives["jac_g"]
    g0 = np.asarray(jac_g(last["x"], before)[0]).ravel()
    g1 = np.asarray(jac_g(nlp.pack(initial), after)[0]).ravel()
    names = [nlp.constraints.name(r) for r in range(g0.size)]
    continuity = np.array([n.startswith("continuity") for n in names])
    equilibrium = np.array([n.startswith("equilibrium") for n in names])
    assert np.abs(g1[continuity]).max() < 1e-9 + np.abs(g0[continuity]).max()
    # Equilibrium [N, N·mm]: the smoothing ε is fixed while the slips shrink by 1/1.3.
    assert np.abs(g1[equilibrium]).max() < 1e-3
    # Speeds scale with the rates squared.
    speed = np.array([n.startswith("speed") for n in names])
    assert np.allclose(g1[speed], g0[speed] / 1.3**2, rtol=1e-12)


@pytest.mark.parametrize("objective", ["nrb", "slip"])
def test_the_retimed_multipliers_keep_stationarity(objective):
    """The objective scales as r (nrb: rates squared times the step) or not at all (slip:
    a one-homogeneous dissipation): the multipliers scaled to match keep the plan's
    stationarity as small as it was; scaled as the other objective's, they do not."""
    planner = CardPlanner(knots=10, objective=objective)
    planner.plan(np.radians(-40), verify=False)
    last = planner._last
    nlp = planner.nlp
    T = 1.3 * last["duration"]
    before = nlp.parameters(np.radians(-40), last["duration"], smoothing=3e-6)
    after = nlp.parameters(np.radians(-40), T, smoothing=3e-6)
    initial, (lam_x, lam_g) = _retimed(last, T, nlp)
    x = nlp.pack(initial)
    dual0 = _kkt_residuals(nlp, last["x"], last["lam_x"], last["lam_g"], before)[0]
    dual1 = _kkt_residuals(nlp, x, lam_x, lam_g, after)[0]
    r = last["duration"] / T
    other = r if objective == "slip" else 1.0  # the other objective's main scaling
    own = r if objective == "nrb" else 1.0
    wrong = _kkt_residuals(nlp, x, lam_x * other / own, lam_g * other / own, after)[0]
    assert dual1 < max(10 * dual0, 1e-4)
    assert wrong > 10 * dual1


@pytest.mark.parametrize("path", ["compiled", "numpy"])
def test_the_convergence_test_refuses_what_is_not_a_kkt_point(neighbour, path):
    """At the neighbour's own solution the test passes; a multiplier of the wrong sign, a
    bound violated, or a NaN anywhere (even in a variable nothing depends on) fails it;
    measured by the compiled kernel (planner.kkt_kernel) and by numpy."""
    planner, last = neighbour
    nlp = planner.nlp
    newton = KKTNewton(nlp)
    if path == "numpy":
        newton._kernel = None
    elif newton._kernel is None:
        pytest.skip("the kernel could not be compiled here")
    params = nlp.parameters(
        np.radians(-55), last["duration"], contacts_goal=CONTACTS, smoothing=3e-6
    )
    solved = newton.solve(params, last["x"], last["lam_x"], last["lam_g"])
    x, lam_x, lam_g = solved["x"], solved["lam_x"], solved["lam_g"]

    def verdict(x, lam_x, lam_g):
        _, gf, g, jnz = newton._first(x, params)
        return newton._measure(x, lam_x, None, lam_g, gf, g, jnz, (1e-6, 1e-6))[:2]

    assert verdict(x, lam_x, lam_g)[1]
    # A speed row pushed as if it were at its limit (it is not): stationarity then fails
    # too unless the bound multiplier absorbs it; either way it is no KKT point.
    speed = next(b for n, b, _ in nlp.constraints.blocks if n.startswith("speed"))
    pushed = lam_g.copy()
    pushed[speed] = 1.0
    assert not verdict(x, lam_x, pushed)[1]
    # A contact beyond the card's edge.
    start, _ = nlp.variables.layout["X"]
    outside = x.copy()
    outside[start + 3] = nlp.variables.upper[start + 3] + 1e-3
    assert not verdict(outside, lam_x, lam_g)[1]
    # A NaN in the NRB helper (the objective here depends on it) and one in a stage twist.
    for name in ("H", "V"):
        bad = x.copy()
        bad[nlp.variables.layout[name][0]] = np.nan
        residual, converged = verdict(bad, lam_x, lam_g)
        assert not converged
        assert residual == np.inf


def test_planned_normal_forces_re_solve_by_newton():
    """The normal-force controls' bounds go through the active sets too (slip objective,
    whose NRB helper is free)."""
    planner = CardPlanner(knots=10, objective="slip", fn_bounds=(0.5, 2.0))
    planner.plan(np.radians(-40), verify=False)
    plan = planner.plan(np.radians(-41))  # warm; verified inside plan()
    assert plan.solver["status"] == "Newton_Converged", plan.solver
    assert plan.verify().ok
    assert np.all(plan.normal_force >= 0.5 - 1e-6)
    assert np.all(plan.normal_force <= 2.0 + 1e-6)


def test_spinning_fingertips_fall_back_to_ipopt():
    """Spinning fingertips' plans stick (a rigid motion): the smoothed dissipation is then
    linear only within ε of zero slip, and Newton's method from a neighbour 1° away
    diverged. It says so, and the plan is IPOPT's, verified."""
    planner = CardPlanner(knots=10, contact_goal=True, allow_spin=True)
    planner.plan(np.radians(-40), CONTACTS, verify=False)
    last = dict(planner._last)
    goal = planner._goal(np.radians(-41), CONTACTS, None)
    T = planner._duration(goal, None)
    initial, multipliers = _retimed(last, T, planner.nlp)
    raw = planner._newton_resolve(goal, T, initial, multipliers)
    assert raw is not None
    assert not raw["success"]
    assert raw["status"] == "Newton_Diverged"
    planner._last = last
    # The warm path alone: were IPOPT's warm start to fail, the cold retry's later stages
    # would be Newton's (NEWTON_STAGES), and its status would say Newton.
    planner.NEWTON_STAGES = False
    plan = planner.plan(np.radians(-41), CONTACTS)  # verified inside plan()
    assert not plan.solver["status"].startswith("Newton")


def test_a_minimum_time_plan_warm_starts_as_it_was():
    """The minimum-time objective's duration is a variable: its warm start is not
    re-timed, and it plans with IPOPT."""
    planner = CardPlanner(knots=10, objective="time")
    planner.plan(np.radians(-40), verify=False)
    last = dict(planner._last)
    initial, (lam_x, lam_g) = _retimed(last, 0.5 * last["duration"], planner.nlp)
    assert np.array_equal(lam_x, last["lam_x"])
    for name, array in last["arrays"].items():
        assert np.array_equal(initial[name], array)
    assert np.array_equal(lam_g, last["lam_g"])
    plan = planner.plan(np.radians(-42))
    assert not plan.solver["status"].startswith("Newton")
    assert plan.verify().ok


def test_nlps_it_does_not_apply_to_are_refused():
    with pytest.raises(InputError, match="objective 'time'"):
        KKTNewton(CardPlanner(knots=5, objective="time").nlp)
    with pytest.raises(InputError, match="IPOPT"):
        KKTNewton(CardPlanner(knots=5, solver="sqpmethod").nlp)
    with pytest.raises(InputError, match="fixed controls"):
        KKTNewton(CardPlanner(knots=5, fn_bounds=(1.0, 1.0)).nlp)
    planner = CardPlanner(knots=5)
    newton = KKTNewton(planner.nlp)
    x = planner.nlp.variables.midpoint()
    params = planner.nlp.parameters(-0.5, 1.0, smoothing=3e-6)
    with pytest.raises(InputError, match="primal_tol"):
        newton.solve(params, x, np.zeros_like(x), np.zeros(newton.ng), primal_tol=0.0)


def test_the_helper_blocks_inverse_by_cofactors():
    from planner.kkt_newton import _inverse_3

    rng = np.random.default_rng(3)
    A = rng.normal(size=(7, 3, 3))
    M = A @ A.transpose(0, 2, 1) + 1e-9 * np.eye(3)  # SPD, and as small as δ I
    M[0] = 1e-9 * np.eye(3)
    inverse = _inverse_3(M)
    assert inverse is not None
    np.testing.assert_allclose(inverse @ M, np.broadcast_to(np.eye(3), M.shape), atol=1e-9)
    singular = M.copy()
    singular[2] = np.outer([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    assert _inverse_3(singular) is None
    nan = M.copy()
    nan[1, 0, 0] = np.nan
    assert _inverse_3(nan) is None


def test_the_transposed_jacobian_product_is_the_dense_ones(neighbour):
    """``Jᵀ λ`` from the Jacobian's nonzeros (a CSR view of ``Jᵀ``) against the dense ``J``
    of the NLP's own CasADi function."""
    planner, last = neighbour
    nlp = planner.nlp
    newton = KKTNewton(nlp)
    _, _, initial, _, params = _start(planner, last, np.radians(-58))
    x = nlp.pack(initial)
    _f, _gf, _g, jnz = newton._first(x, params)
    J = np.asarray(nlp.derivatives["jac_g"](x, params)[1])
    lam = np.random.default_rng(5).standard_normal(newton.ng)
    np.testing.assert_allclose(
        newton._jacobian_t(jnz, lam),
        J.T @ lam,
        rtol=0,
        atol=1e-12 * np.abs(J).max() * np.abs(lam).sum(),
    )
