"""Newton's method on the card NLP's KKT conditions (planner.kkt_newton), and its use by
the card planner for warm plans.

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
    planner.plan(np.radians(-55), CONTACTS, verify=False)
    return planner, dict(planner._last)


def _start(planner, last, theta):
    goal = planner._goal(theta, CONTACTS, None)
    T = planner._duration(goal, None)
    initial, multipliers = _retimed(last, T, planner.problem)
    params = planner.nlp.parameters(theta, T, contacts_goal=CONTACTS, smoothing=3e-6)
    return goal, T, initial, multipliers, params


def _kkt_residuals(nlp, x, lam_x, lam_g, params):
    """Stationarity, constraint and bound violations from the NLP's own CasADi functions."""
    d = nlp.derivatives
    _, gf = d["grad_f"](x, params)
    g, J = d["jac_g"](x, params)
    gf, g = np.asarray(gf).ravel(), np.asarray(g).ravel()
    J = np.asarray(J)  # dense: N = 10
    stationarity = gf + J.T @ lam_g + lam_x
    lbg, ubg = nlp.constraints.bounds()
    primal = max(np.max(np.maximum(lbg - g, g - ubg)), np.max(nlp.variables.lower - x))
    primal = max(primal, np.max(x - nlp.variables.upper))
    return np.abs(stationarity).max() / (1 + np.abs(gf).max()), primal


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
    dual, primal = _kkt_residuals(nlp, raw["x"], raw["lam_x"], raw["lam_g"], params)
    assert dual < 1e-6
    assert primal < 1e-7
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


def test_the_step_is_the_whole_kkt_systems(neighbour):
    """The reduced step (eliminated blocks, banded LU) against a dense solve of the whole
    regularised KKT system with the same active set, at an iterate where fingertip speed
    bounds are active (a small speed limit) and rows and bounds are pinned."""
    planner, last = neighbour
    nlp = planner.nlp
    newton = KKTNewton(nlp)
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
    # agree to the system's conditioning (about 1e12 here: the smoothed physics is nearly
    # flat along the slips).
    backward = np.abs(K @ ours - rhs).max() / (np.abs(K).max() * np.abs(ours).max())
    assert backward < 1e-12
    for a, b in ((ours[:nv], dense[:nv]), (ours[nv:], dense[nv:])):
        assert np.abs(a - b).max() <= 1e-6 * np.abs(b).max()
    # Inactive rows' multipliers are exactly zero; the step holds the active bounds.
    assert np.all(lam_g_new[~active_g] == 0.0)
    assert np.array_equal(at_bound, active_x)
    assert np.allclose(x_new[active_x], b_x[active_x], rtol=0.0, atol=1e-12)


def test_the_same_goal_converges_at_once(neighbour):
    planner, last = neighbour
    nlp = planner.nlp
    params = nlp.parameters(
        np.radians(-55), last["duration"], contacts_goal=CONTACTS, smoothing=3e-6
    )
    raw = KKTNewton(nlp).solve(params, last["x"], last["lam_x"], last["lam_g"])
    assert raw["success"]
    assert raw["iterations"] <= 2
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
    plan = planner.plan(np.radians(-20), CONTACTS)  # verified inside plan()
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


def test_the_retimed_plan_is_the_same_motion():
    """Rate independence: the neighbour's plan over a 30% longer time, every rate scaled,
    keeps its continuity exactly and its equilibrium up to the smoothing."""
    planner = CardPlanner(knots=10)
    planner.plan(np.radians(-40), verify=False)
    last = planner._last
    nlp = planner.nlp
    T = 1.3 * last["duration"]
    initial, _ = _retimed(last, T, planner.problem)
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


def test_nlps_it_does_not_apply_to_are_refused():
    with pytest.raises(InputError, match="objective 'time'"):
        KKTNewton(CardPlanner(knots=5, objective="time").nlp)
    planner = CardPlanner(knots=5)
    newton = KKTNewton(planner.nlp)
    x = planner.nlp.variables.midpoint()
    params = planner.nlp.parameters(-0.5, 1.0, smoothing=3e-6)
    with pytest.raises(InputError, match="primal_tol"):
        newton.solve(params, x, np.zeros_like(x), np.zeros(newton.ng), primal_tol=0.0)
