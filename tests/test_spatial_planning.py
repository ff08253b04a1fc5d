"""Plan-to-goal for the hemi-ellipsoid: the NLP's geometry, plans that replay, honest failures."""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest

from planner.exceptions import InputError, UnknownNameError
from planner.kinematics import contact_frame
from planner.plan import PlanningError
from planner.problems import hemi_ellipsoid
from planner.spatial import FingertipSchedule, HemiEllipsoidSetup, simulate_hemi_ellipsoid
from planner.spatial_nlp import hemi_geometry, objective_weights, surface_rates
from planner.spatial_plan import load_spatial_plan
from planner.spatial_planning import HemiEllipsoidPlanner
from planner.surfaces import Ellipsoid

from .nlp_derivatives import assert_assembled_derivatives_match, build_twice


@pytest.fixture(scope="module")
def planner() -> HemiEllipsoidPlanner:
    return HemiEllipsoidPlanner(knots=25)


@pytest.fixture(scope="module")
def thesis_end():
    tr = simulate_hemi_ellipsoid()
    q = tr.quaternion[-1]
    return tr, 2.0 * np.arctan2(q[3], q[0])


def test_symbolic_geometry_matches_the_surface_and_frames(rng):
    # The NLP's CasADi geometry against the numpy surface and contact frame it restates.
    body = Ellipsoid(0.03, 0.025, 0.05)
    z, psi = ca.SX.sym("z"), ca.SX.sym("psi")
    p, R, t_z, t_psi = hemi_geometry((body.a, body.b, body.c), z, psi)
    f = ca.Function("g", [z, psi], [p, R, t_z, t_psi])
    for _ in range(20):
        zi, pi = rng.uniform(0.002, 0.045), rng.uniform(-np.pi, np.pi)
        point, frame, tz, tp = (np.asarray(v) for v in f(zi, pi))
        np.testing.assert_allclose(point.ravel(), body.point_at(zi, pi), atol=1e-15)
        np.testing.assert_allclose(frame, contact_frame(body.normal(point.ravel())), atol=1e-12)
        # The tangents are the surface point's derivatives (central differences).
        dz, dp = 1e-7, 1e-7
        fd_z = (body.point_at(zi + dz, pi) - body.point_at(zi - dz, pi)) / (2 * dz)
        fd_p = (body.point_at(zi, pi + dp) - body.point_at(zi, pi - dp)) / (2 * dp)
        np.testing.assert_allclose(tz.ravel(), fd_z, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(tp.ravel(), fd_p, rtol=1e-6, atol=1e-9)
        # Moving at a tangent velocity, the surface coordinates change at the rates given.
        rates = np.array([0.3, -0.7])
        w = tz.ravel() * rates[0] + tp.ravel() * rates[1]
        got = [float(v) for v in surface_rates(ca.DM(w), ca.DM(tz), ca.DM(tp))]
        np.testing.assert_allclose(got, rates, rtol=1e-10)


def test_a_schedule_of_the_thesis_motion_replays_it():
    tr = simulate_hemi_ellipsoid()
    N = 7
    schedule = FingertipSchedule(
        np.linspace(0.0, tr.t[-1], N + 1), np.tile([-0.005, 0.0], (N, 3, 1))
    )
    replay = simulate_hemi_ellipsoid(schedule=schedule)
    assert replay.termination == "end of schedule"
    np.testing.assert_allclose(replay.heights[-1], tr.heights[-1], atol=1e-9)
    np.testing.assert_allclose(replay.quaternion[-1], tr.quaternion[-1], atol=1e-9)
    assert replay.max_residual() < 1e-9


def test_a_schedule_replay_converges_under_a_tighter_tolerance():
    # Long intervals (the thesis' 40° in two), where error control matters: the replay at
    # the default tolerance is the one at a thousand times tighter, to that tolerance.
    N = 2
    schedule = FingertipSchedule(
        np.linspace(0.0, 7.0, N + 1),
        np.stack([np.tile([-0.005 + 0.001 * k, 0.0005 * k], (3, 1)) for k in range(N)]),
    )
    default = simulate_hemi_ellipsoid(schedule=schedule)
    fine = simulate_hemi_ellipsoid(schedule=schedule, rtol=1e-12)
    assert fine.t.size > default.t.size
    at = np.searchsorted(fine.t, schedule.t - 1e-12)
    ends = np.searchsorted(default.t, schedule.t - 1e-12)
    np.testing.assert_allclose(default.t[ends], schedule.t, rtol=0, atol=1e-12)
    for name, atol in (("quaternion", 1e-8), ("heights", 1e-10), ("azimuths", 1e-8)):
        got, want = getattr(default, name)[ends], getattr(fine, name)[at]
        np.testing.assert_allclose(got, want, rtol=0, atol=atol, err_msg=name)
    assert default.max_residual() < 1e-9


def test_bad_schedules_are_refused():
    with pytest.raises(InputError, match=r"schedule\.t"):
        FingertipSchedule(np.array([0.0, 1.0, 0.5]), np.zeros((2, 3, 2)))
    with pytest.raises(InputError, match=r"schedule\.velocity"):
        FingertipSchedule(np.array([0.0, 1.0]), np.zeros((1, 3, 3)))
    with pytest.raises(InputError, match=r"schedule\.spin"):
        FingertipSchedule(np.array([0.0, 1.0]), np.zeros((1, 3, 2)), np.zeros((2, 3)))
    with pytest.raises(InputError, match=r"schedule\.velocity"):
        simulate_hemi_ellipsoid(schedule=FingertipSchedule([0.0, 1.0], np.zeros((1, 4, 2))))


def test_the_thesis_end_state_plans_with_less_effort_than_the_thesis(planner, thesis_end):
    tr, yaw = thesis_end
    # verify=False, then one replay here: the planner's own check is the same replay.
    plan = planner.plan(yaw, tr.heights[-1], duration=float(tr.t[-1]), warm=False, verify=False)
    assert plan.verification is None  # not verified: no check travels with it
    check = plan.verify()
    assert check.ok
    assert np.degrees(check.yaw_error) < 0.1
    assert check.contact_error < 0.2e-3
    # The thesis' fingertips move at v along l for the whole motion: its effort is exactly
    # T · n · v² (mm²/s · s in the NLP's units), a feasible point of the same NLP.
    p = hemi_ellipsoid.make()
    thesis_effort = float(tr.t[-1]) * 3 * (p.v * 1e3) ** 2
    assert plan.objective["value"] <= thesis_effort * (1 + 1e-6)
    # Limits and the goal hold in the returned arrays.
    assert np.all(np.linalg.norm(plan.velocity, axis=-1) <= 3 * p.v * (1 + 1e-6))
    assert abs(plan.pose[-1, 2] - yaw) < 1e-8
    np.testing.assert_allclose(plan.heights[-1], tr.heights[-1], atol=1e-9)
    assert np.all(plan.support_force >= 0.5 - 1e-9)


@pytest.mark.parametrize(("degrees", "heights"), [(-20.0, 0.025), (-30.0, [0.03, 0.02, 0.025])])
def test_rotation_and_height_goals_replay(planner, degrees, heights):
    plan = planner.plan(np.radians(degrees), heights, verify=False)
    check = plan.verify()
    assert check.ok
    np.testing.assert_allclose(plan.heights[-1], np.broadcast_to(heights, (3,)), atol=1e-9)
    assert check.height_error < 0.2e-3
    # Printed, a plan is one line that names its goal (not its arrays).
    text = repr(plan)
    assert "\n" not in text
    assert f"yaw = {degrees:+.3f}°" in text
    assert "verification: not verified here" in text


def test_a_re_solve_reuses_the_built_nlp(planner):
    before, solves = planner.nlp, planner.nlp.solves
    planner.plan(np.radians(-22.0), 0.025, verify=False)
    assert planner.nlp is before
    assert before.solves > solves


def test_a_warm_start_solves_at_the_sharp_end_from_the_last_plan():
    # Its own planner: the module's fixture carries whatever plan the other tests left.
    planner = HemiEllipsoidPlanner(knots=25)
    cold = planner.plan(np.radians(-25.0), 0.025, warm=False, verify=False)
    sharp = HemiEllipsoidPlanner.SMOOTHING[-1]
    assert cold.solver["smoothing"] == sharp
    # The same goal again: the previous plan and its multipliers are the solution already.
    hot = planner.plan(np.radians(-25.0), 0.025, verify=False)
    assert hot.solver["iterations"] <= 3
    assert hot.solver["smoothing"] == sharp
    assert hot.objective["value"] == pytest.approx(cold.objective["value"], rel=1e-8)
    np.testing.assert_allclose(hot.velocity, cold.velocity, atol=1e-9)  # [m/s]
    # A goal 5° away: one solve at the sharp end (the ladder from the guess took 150
    # iterations), a plan that replays and an objective no worse than a cold plan's.
    warm = planner.plan(np.radians(-20.0), 0.025, verify=False)
    assert warm.solver["iterations"] < 60
    assert warm.solver["smoothing"] == sharp
    check = warm.verify()
    assert check.ok, check
    assert abs(warm.pose[-1, 2] - np.radians(-20.0)) < 1e-8
    np.testing.assert_allclose(warm.heights[-1], 0.025, atol=1e-9)


def test_the_last_start_is_the_monotone_barrier_rule():
    # Where every start fails under IPOPT's adaptive barrier rule (seen on one machine for
    # −20° at N = 100), the planner tries the simulator's guess once more under the monotone
    # rule, in its own NLP, and that plan is verified like any other. Here the adaptive
    # solves fail at once, so the route is taken on every machine.
    planner = HemiEllipsoidPlanner(knots=10)
    adaptive = planner.nlp
    failed = {
        "success": False,
        "status": "Forced_Failure",
        "solve_time_s": 0.0,
        "iterations": 0,
        "worst_violation": float("nan"),
        "worst_constraint": "",
    }
    adaptive.solve = lambda *args, **kwargs: dict(failed)
    plan = planner.plan(np.radians(-20.0), 0.025, warm=False, verify=False)
    assert planner._monotone is not None
    assert planner._monotone is not adaptive
    assert planner._monotone.solves > 0
    assert planner.nlp is adaptive  # the planner's own NLP stays in place
    check = plan.verify()
    assert check.ok, check
    assert abs(plan.pose[-1, 2] - np.radians(-20.0)) < 1e-8
    np.testing.assert_allclose(plan.heights[-1], 0.025, atol=1e-9)


@pytest.mark.parametrize(
    "options",
    [
        {"objective": "effort"},
        {"objective": {"nrb": 1.0, "effort": 1e-3, "slip": 0.5}, "allow_spin": True},
        {"objective": "time"},
        {"objective": "slip", "setup": HemiEllipsoidSetup(support_force=4.0)},
    ],
)
def test_the_nlps_assembled_derivatives_equal_casadis_of_the_whole_graph(monkeypatch, options):
    # As for the card: IPOPT gets a gradient, Jacobian and Hessian assembled from one
    # interval's derivatives; they must equal CasADi's derivatives of the whole NLP graph.
    import planner.spatial_nlp as nlp_module

    planners = []
    # The reference: CasADi's derivatives of the interpreted graph (see the card's test).
    reference, captured = build_twice(
        monkeypatch, nlp_module, lambda: planners.append(HemiEllipsoidPlanner(knots=3, **options))
    )
    built = planners[-1]
    assert len(captured) == 3  # cold, warm, from a neighbour: the same derivatives
    nlp, opts = captured[0]
    for _, other in captured[1:]:
        assert other["hess_lag"] is opts["hess_lag"]
    rng = np.random.default_rng(11)
    start, (rows, cols) = built.nlp.variables.layout["X"]
    heights = start + np.arange(3, 6)[:, None] + rows * np.arange(cols)[None, :]  # [mm]
    points = []
    for _ in range(3):
        # Heights inside the surface (the geometry has a square root), angles and speeds O(1).
        xv = rng.uniform(-1.0, 1.0, nlp["x"].numel())
        xv[heights.ravel()] = rng.uniform(10.0, 30.0, heights.size)
        points.append((xv, rng.uniform(0.1, 1.0, nlp["p"].numel())))
    assert_assembled_derivatives_match(nlp, opts, points, rng, reference)


def test_plan_file_round_trip_and_validation(tmp_path, planner):
    plan = planner.plan(np.radians(-20.0), 0.025, verify=False)
    path = plan.save(tmp_path / "hemi.json")
    doc = json.loads(path.read_text())
    assert doc["format"] == "planner.plan/1"
    assert doc["problem"]["name"] == "hemi-ellipsoid"
    assert set(doc["fingers"][0]) >= {"position", "velocity", "height", "normal_force", "force"}
    back = load_spatial_plan(path)
    np.testing.assert_allclose(back.velocity, plan.velocity)
    np.testing.assert_allclose(back.contacts_world(), plan.contacts_world())
    for name, text in {
        "missing": path.read_text().replace('"support"', '"suport"'),
        "nan": path.read_text().replace('"t": [', '"t": [NaN, ', 1),
        "shape": json.dumps({**doc, "object": {**doc["object"], "z": [0.0]}}),
    }.items():
        bad = tmp_path / f"{name}.json"
        bad.write_text(text)
        with pytest.raises(InputError):
            load_spatial_plan(bad)


def test_an_unreachable_goal_raises_with_the_solver_status():
    # A half turn in a second is beyond fingertips limited to 15 mm/s on a 3 cm object.
    small = HemiEllipsoidPlanner(knots=6)
    with pytest.raises(PlanningError) as info:
        small.plan(np.radians(-180.0), 0.03, duration=1.0)
    assert info.value.status
    assert info.value.worst_constraint


def test_bad_goals_and_options_are_refused(planner):
    with pytest.raises(InputError, match="yaw"):
        planner.plan(float("nan"), 0.02)
    with pytest.raises(InputError, match=r"radians, \|yaw\| <= 2π"):
        planner.plan(-30, 0.02)  # degrees meant: never planned as -30 rad
    with pytest.raises(InputError, match="heights"):
        planner.plan(-0.3, [0.02, 0.02])
    with pytest.raises(InputError, match="heights_goal"):
        planner.plan(-0.3, 0.049)  # above the highest allowed contact
    with pytest.raises(UnknownNameError):
        objective_weights({"nrb": 1.0, "speed": 1.0})
    with pytest.raises(InputError):
        objective_weights({"time": 1.0, "effort": 1.0})
    with pytest.raises(InputError):
        objective_weights({"effort": -1.0})


def test_a_homotopy_stage_from_the_last_stage_stops_at_its_own_iteration_limit(monkeypatch):
    # A stage started from the previous stage's solution (the warm solver) runs under
    # IPOPT_STAGE_OPTIONS' limit, not IPOPT's 1000: made 2 here, the second stage stops there
    # and the planner keeps the first stage's plan.
    import planner.spatial_nlp as spatial_nlp

    monkeypatch.setattr(spatial_nlp, "IPOPT_STAGE_OPTIONS", {"ipopt.max_iter": 2})
    planner = HemiEllipsoidPlanner(knots=6)
    stages = planner._homotopy(
        planner.nlp, np.radians(-20.0), np.full(3, 0.025), *_guess_and_time(planner)
    )
    assert planner._failed["status"] == "Maximum_Iterations_Exceeded"
    assert planner._failed["smoothing"] == planner.SMOOTHING[1]
    assert [raw["smoothing"] for raw in stages] == [planner.SMOOTHING[0]]


def _guess_and_time(planner):
    guess, T = planner._guess(np.radians(-20.0), None)
    return T, guess, None
