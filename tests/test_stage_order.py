"""The card NLP in stage order (fatrop): the structure fatrop needs, and the same plans."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from planner.planning import CardPlanner
from planner.stage_order import StageOrderedSolver, stage_order


def _jacobian(nlp, rng):
    """The NLP's constraint Jacobian (dense) at a random point, in the NLP's order."""
    x_all, g_all = nlp.variables.vector(), nlp.constraints.vector()
    P = ca.symvar(g_all)
    params = [p for p in P if p.name() == "P"]
    jac = ca.Function("constraint_jacobian", [x_all, *params], [ca.jacobian(g_all, x_all)])
    x = rng.uniform(-1.0, 1.0, nlp.variables.size)
    p = rng.uniform(0.5, 1.5, params[0].numel()) if params else []
    return np.asarray(ca.DM(jac(x, *([p] if params else [])))), x_all


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"contact_goal": True},
        {"objective": "slip", "translation_goal": True},
        {"objective": "effort", "allow_spin": True, "fn_bounds": (0.5, 2.0)},
    ],
)
def test_the_stage_order_has_the_block_structure_fatrop_needs(options):
    # Independent of fatrop's own check: per stage, the gap-closing rows involve only that
    # stage's variables and, as the identity, the next state; every other row only its stage.
    knots = 5
    contact_goal = options.get("contact_goal", False)
    nlp = CardPlanner(knots=knots, **options).nlp
    order = stage_order(nlp.variables, nlp.constraints, knots)
    J, _ = _jacobian(nlp, np.random.default_rng(3))
    Js = J[np.ix_(order.g, order.x)]
    row = col = 0
    for k in range(knots + 1):
        nx, nu, ng = order.nx[k], order.nu[k], order.ng[k]
        stage = slice(col, col + nx + nu)
        if k < knots:
            gap = Js[row : row + nx]
            nxt = slice(col + nx + nu, col + 2 * nx + nu)
            np.testing.assert_array_equal(gap[:, nxt], np.eye(nx))
            outside = np.ones(Js.shape[1], dtype=bool)
            outside[stage] = outside[nxt] = False
            assert not np.any(gap[:, outside])
            assert np.any(gap[:, stage])  # the dynamics depend on the stage
            row += nx
        path = Js[row : row + ng]
        outside = np.ones(Js.shape[1], dtype=bool)
        outside[stage] = False
        assert not np.any(path[:, outside]), f"stage {k}: a row reaches another stage"
        row += ng
        col += nx + nu
    assert (row, col) == Js.shape
    # Stage 0 holds the initial state; the last stage the goals.
    names = [nlp.constraints.name(int(i)) for i in order.g]
    assert names[order.nx[1] : order.nx[1] + 7] == [f"initial_state[{i}]" for i in range(7)]
    last = "goal_translation" if "translation_goal" in options else "goal_rotation"
    assert names[-1].startswith("goal_contacts" if contact_goal else last)


def test_the_stage_ordered_solver_takes_and_returns_the_nlps_order():
    # A stand-in solver that returns its inputs shows the permutation both ways.
    nlp = CardPlanner(knots=4).nlp
    order = stage_order(nlp.variables, nlp.constraints, 4)
    seen = {}

    class Echo:
        def __call__(self, **args):
            seen.update(args)
            return {
                "x": args["x0"],
                "lam_x": args["lam_x0"],
                "g": args["lbg"],
                "lam_g": args["lam_g0"],
                "f": 1.0,
            }

        def stats(self):
            return {"success": True}

    wrapped = StageOrderedSolver(Echo(), order)
    x = np.arange(nlp.variables.size, dtype=float)
    g = np.arange(nlp.constraints.size, dtype=float)
    out = wrapped(x0=x, lam_x0=2 * x, lbg=g, lam_g0=3 * g, p=np.zeros(3))
    np.testing.assert_array_equal(seen["x0"], order.x)  # stage order: the NLP's indices
    np.testing.assert_array_equal(seen["lbg"], order.g)
    np.testing.assert_array_equal(out["x"], x)
    np.testing.assert_array_equal(out["lam_x"], 2 * x)
    np.testing.assert_array_equal(out["g"], g)
    np.testing.assert_array_equal(out["lam_g"], 3 * g)
    assert wrapped.stats() == {"success": True}


@pytest.mark.parametrize("degrees", [-45.0, -75.0])
def test_fatrop_in_stage_order_plans_what_ipopt_plans(degrees):
    # Two interior-point solvers with different linear algebra (a Riccati recursion against
    # MUMPS on the whole KKT matrix) on the same NLP: the same optimum, and a plan that holds.
    theta = np.radians(degrees)
    fatrop = CardPlanner(knots=25, solver="fatrop")
    assert isinstance(fatrop.nlp._variants[False, True], StageOrderedSolver)
    plan = fatrop.plan(theta, warm=False)
    reference = CardPlanner(knots=25).plan(theta, warm=False)
    assert plan.verify().ok
    assert plan.objective["value"] == pytest.approx(reference.objective["value"], rel=1e-5)
    np.testing.assert_allclose(plan.velocity, reference.velocity, atol=1e-5)  # [m/s]
    # The optimum is flat along the path: at −45° the two objectives agree to 1e-9 relative
    # while the poses differ by 1.5e-6 rad (IPOPT's point the lower objective).
    np.testing.assert_allclose(plan.pose, reference.pose, atol=5e-6)  # [rad], [m]
    # A neighbouring goal, warm-started from that plan.
    warm = fatrop.plan(theta + np.radians(5.0), warm=True)
    assert (True, True) in fatrop.nlp._variants  # the warm-start solver ran
    assert warm.verify().ok
    assert warm.pose[-1, 2] == pytest.approx(theta + np.radians(5.0), abs=1e-8)


def test_fatrop_without_stages_for_the_minimum_time_objective():
    # The duration is a variable of no stage: fatrop runs unstructured, as a general solver.
    nlp = CardPlanner(knots=3, objective="time", solver="fatrop").nlp
    assert not any(isinstance(s, StageOrderedSolver) for s in nlp._variants.values())
    assert not nlp._pending


def test_a_failed_build_stays_pending_and_the_wrong_size_is_a_solver_error():
    from planner.exceptions import SolverError

    planner = CardPlanner(knots=4, solver="fatrop")
    nlp = planner.nlp
    builds = iter([KeyboardInterrupt, nlp._pending[True, True]])

    def flaky():  # the first build is interrupted, the second goes through
        step = next(builds)
        if step is KeyboardInterrupt:
            raise KeyboardInterrupt
        return step()

    nlp._pending[True, True] = flaky
    with pytest.raises(KeyboardInterrupt):
        nlp._variant((True, True))
    assert (True, True) in nlp._pending  # not silently replaced by another variant
    assert nlp._variant((True, True)) is not nlp._variants[False, True]
    with pytest.raises(SolverError, match="lam_x0 has 5 entries"):
        nlp.solve(-0.3, 2.0, multipliers=(np.zeros(5), np.zeros(5)), warm_start=True)


def test_prepare_builds_the_solvers_a_plan_uses_and_no_others():
    # fatrop's variants are built on first use; prepare() builds the ones plans use (loose
    # ones, cold and warm, unless the planner is tight), so that no plan pays for a build.
    planner = CardPlanner(knots=4, solver="fatrop")
    assert set(planner.nlp._pending) == {(False, False), (True, False), (True, True)}
    planner.prepare()
    assert set(planner.nlp._pending) == {(False, False), (True, False)}
    solves = dict(planner.nlp._variants)
    planner.plan(np.radians(-20.0), warm=False)
    planner.plan(np.radians(-25.0), warm=True)
    assert planner.nlp._variants == solves  # nothing more was built


@pytest.mark.parametrize(
    ("options", "status", "success"),
    [({}, "Solve_Succeeded", True), ({"fatrop.max_iter": 3}, "Maximum_Iterations_Exceeded", False)],
)
def test_fatrops_outcome_is_named_as_ipopt_would_name_it(options, status, success):
    # CasADi reports every fatrop failure as "1"; the planner's ladder and error messages
    # need to know which (an iteration limit is not an infeasible problem).
    from planner.transcription import Constraints, Variables, nlp_solver_options, run_nlp_solver

    var = Variables(symbolic=ca.SX)
    x = var.add("x", 2, 1)
    con = Constraints()
    con.add("disc", x[0] ** 2 + x[1] ** 2, -np.inf, 4.0)
    rosenbrock = (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2
    nlp = {"x": var.vector(), "f": rosenbrock, "g": con.vector()}
    solver = ca.nlpsol("rosenbrock", "fatrop", nlp, nlp_solver_options("fatrop", options))
    raw = run_nlp_solver(solver, "fatrop", {"x0": [-1.2, 1.0]}, var, con)
    assert raw["status"] == status
    assert raw["success"] is success
    if success:
        np.testing.assert_allclose(raw["x"], [1.0, 1.0], atol=1e-6)
