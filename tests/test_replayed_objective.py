"""A plan's objective on its re-simulated motion, and referred to the goal.

References are independent of the code under test: closed forms for constant and rigid
motions, convergence of the NLP's knot sum to the integral under refinement, and finite
differences of re-simulated objectives between neighbouring goals for the multipliers'
sensitivity.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner.exceptions import InputError, UnknownNameError
from planner.kinematics import rotation_2d
from planner.planning import CardPlanner
from planner.simulate import simulate_planar_motion

from .test_simulate_motion import C0, PARAMS, rigid_grasp_motion


def test_a_rigid_grasp_wastes_no_motion_and_slips_nowhere():
    tr, (omega, drift, p) = rigid_grasp_motion()
    effort = tr.objective_integral("effort")
    assert tr.objective_integral("nrb") < 1e-12 * effort
    assert tr.objective_integral("slip") < 1e-9
    # The fingertips' speeds from the motion's definition, integrated by a fine midpoint rule.
    # The simulator's adaptive steps are few on a rigid motion (it is exact there), and
    # Simpson's rule over them resolves the speeds' variation to ~1e-5.
    t = np.linspace(0.0, 2.0, 20001)
    mid = 0.5 * (t[1:] + t[:-1])
    speed2 = 0.0
    for c in C0:
        offset = np.einsum("kij,j->ki", rotation_2d(omega * mid), c - p)
        v = drift + omega * np.stack([-offset[:, 1], offset[:, 0]], 1)
        speed2 = speed2 + np.sum(v**2, axis=1)
    assert len(tr.t) < 20
    assert effort == pytest.approx(float(np.sum(speed2) * (t[1] - t[0])), rel=1e-4)
    assert tr.objective_integral("time") == pytest.approx(2.0, rel=1e-12)


def test_constant_fingertip_velocities_have_the_closed_form_effort():
    v = np.array([[0.003, 0.001], [-0.003, 0.0005]])
    tr = simulate_planar_motion(contacts_body=C0, fingertip_velocity=v, duration=1.5, **PARAMS)
    assert tr.objective_integral("effort") == pytest.approx(1.5 * float(np.sum(v**2)), rel=1e-12)
    # Sliding fingertips: the slip integral is at least the contacts' path length on the card.
    path = float(np.sum(np.linalg.norm(np.diff(tr.contacts_body, axis=0), axis=-1)))
    assert tr.objective_integral("slip") >= path * (1 - 1e-9)
    assert tr.objective_integral("nrb") > 0.0


def test_bad_objective_arguments_are_refused():
    tr, _ = rigid_grasp_motion()
    with pytest.raises(UnknownNameError, match="objective"):
        tr.objective_integral("distance")
    with pytest.raises(InputError, match="characteristic_length"):
        tr.objective_integral("nrb", [0.01])
    with pytest.raises(InputError, match="characteristic_length"):
        tr.objective_integral("nrb", [0.01, -1.0])


@pytest.fixture(scope="module")
def planner() -> CardPlanner:
    return CardPlanner(knots=20)


def test_the_nlp_sum_converges_to_the_re_simulated_integral(planner):
    # The NLP sums the objective at each interval's start (first order in the step), the
    # verification integrates it along the re-simulated motion: halving the step halves the gap.
    theta = np.radians(-45.0)
    T = planner.plan(theta, verify=False).t[-1]
    gaps, replayed = [], []
    for knots in (20, 40):
        plan = CardPlanner(knots=knots).plan(theta, duration=T, verify=False)
        check = plan.verify()
        assert check.ok
        gaps.append(plan.objective["value"] - check.objective)
        replayed.append(check.objective)
    assert gaps[0] > 0.0
    assert gaps[1] > 0.0
    assert gaps[1] / gaps[0] == pytest.approx(0.5, abs=0.1)
    # The plans themselves converge faster (their re-simulated objectives approach the
    # continuous optimum from above at second order: 3.4e-3, 8.6e-4, 1.9e-4 from N = 25 to
    # 200 here), so the re-simulated values of the two plans differ by less than the finer
    # plan's knot-sum error: it measures the plan, not its discretisation.
    assert replayed[0] > replayed[1]
    assert replayed[0] - replayed[1] < gaps[1]


def test_the_goal_sensitivity_is_the_finite_difference_of_re_simulated_objectives(planner):
    theta, d = np.radians(-45.0), np.radians(0.25)
    plan = planner.plan(theta, verify=False)
    T = plan.t[-1]
    up, down = (planner.plan(theta + s, duration=T, verify=False).verify() for s in (d, -d))
    slope = (up.objective - down.objective) / (2 * d)
    assert plan.objective["goal_sensitivity"]["theta"] == pytest.approx(slope, rel=0.02)
    assert plan.objective["goal_sensitivity"]["contacts"] is None


def test_the_contact_goal_sensitivity_is_the_finite_difference_too():
    # The contacts moved symmetrically, as the grasp is (moving one alone is a goal the
    # symmetric physics barely reaches): the directional derivative along the move.
    planner = CardPlanner(knots=20, contact_goal=True)
    theta, goal = np.radians(-30.0), np.array([[0.003, 0.015], [-0.003, -0.015]])
    plan = planner.plan(theta, goal, verify=False)
    T = plan.t[-1]
    sensitivity = np.asarray(plan.objective["goal_sensitivity"]["contacts"])
    assert sensitivity.shape == (2, 2)
    d = 1e-4
    for axis in (0, 1):
        step = np.zeros_like(goal)
        step[:, axis] = (d, -d)
        up, down = (
            planner.plan(theta, goal + s * step, duration=T, verify=False).verify() for s in (1, -1)
        )
        slope = (up.objective - down.objective) / (2 * d)
        assert float(np.sum(sensitivity * step)) / d == pytest.approx(slope, rel=0.01)


def test_a_plan_that_misses_the_goal_is_referred_to_it(planner):
    # Plans for −45.3° and −45.15° held to a −45° goal: they spend more than the −45° plan by
    # about the sensitivity times the miss. Referred to −45° they cost what the −45° plan
    # costs, up to the second-order term (falling with the miss squared) and the error of the
    # NLP's sensitivity at N = 20 times the miss: the error falls faster than the miss.
    theta = np.radians(-45.0)
    exact = planner.plan(theta, verify=False)
    T = exact.t[-1]
    a = exact.verify()
    assert a.goal_corrected_objective == pytest.approx(a.objective, rel=1e-6)
    errors = []
    for miss in np.radians([-0.3, -0.15]):
        over = planner.plan(theta + miss, duration=T, verify=False)
        b = dataclasses.replace(over, goal={**over.goal, "theta": theta}).verify()
        assert not b.ok  # off the goal it names
        assert b.objective - a.objective > 5e-3 * a.objective * abs(miss) / np.radians(0.3)
        errors.append(abs(b.goal_corrected_objective - a.objective))
    assert errors[0] < 1.5e-4 * a.objective  # vs the uncorrected miss, 1.3%
    assert 0.2 < errors[1] / errors[0] < 0.45


def test_without_a_sensitivity_the_correction_is_not_invented(planner):
    plan = planner.plan(np.radians(-30.0), verify=False)
    bare = dataclasses.replace(plan, objective={"name": "nrb", "value": plan.objective["value"]})
    check = bare.verify()
    assert np.isfinite(check.objective)
    assert np.isnan(check.goal_corrected_objective)
    nameless = dataclasses.replace(plan, objective={})
    assert np.isnan(nameless.verify().objective)


def test_an_effort_plan_replays_its_own_objective():
    # Effort is Σ|u|² with u held over each interval: the NLP's knot sum is then exact, and
    # the re-simulated integral (SI, times 1e6 to the NLP's mm units) must equal it.
    planner = CardPlanner(knots=20, contact_goal=True, objective="effort")
    plan = planner.plan(0.0, [[0.003, 0.017], [-0.003, -0.017]], duration=6.0, verify=False)
    check = plan.verify()
    assert check.ok
    assert check.objective == pytest.approx(plan.objective["value"], rel=1e-9)
    exact = 1e6 * float(np.sum(np.diff(plan.t)[:, None, None] * plan.velocity**2))
    assert check.objective == pytest.approx(exact, rel=1e-9)
