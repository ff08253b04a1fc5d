"""Plan-to-goal for a user's spatial grasp: ``Planner(spatial_grasp).plan(Goal(...))``.

The grasp is the built-in ``problems/ellipsoid_on_table.toml``: an ellipsoid on a table,
four fingers of unequal μ, f_n and λ at two heights. Goals are reachable by construction
(the final state of the grasp's own prescribed motion, simulated by the converged
simulator); plans are checked by re-simulating the saved plan file.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import pytest

from planner import problems
from planner.exceptions import InputError, UnreachableGoalError
from planner.grasp_file import load_grasp
from planner.grasp_planner import Goal, Planner
from planner.plan import load_plan
from planner.plan_rollout import rollout
from planner.simulate_spatial import simulate_spatial_grasp
from planner.spatial_grasp_nlp import SpatialPlanProblem, build_spatial_grasp_nlp
from planner.spatial_grasp_plan import SpatialGraspPlan

from .nlp_derivatives import assert_assembled_derivatives_match, build_twice

GRASP_FILE = Path(problems.__file__).parent / "ellipsoid_on_table.toml"


@pytest.fixture(scope="module")
def grasp():
    return load_grasp(GRASP_FILE)[0]


@pytest.fixture(scope="module")
def motion(grasp):
    """The converged simulator's motion of the grasp under its own fingertip motions."""
    return simulate_spatial_grasp(grasp, 1.0)


@pytest.fixture(scope="module")
def planner(grasp):
    return Planner(grasp)


def _yaw(q):
    return float(2.0 * np.arctan2(q[3], q[0]))


def test_the_nlps_own_physics_is_the_simulators_as_the_smoothing_vanishes(grasp, motion):
    # A second method: the NLP's stages (a convex potential's minimum, and the support's
    # force from vertical equilibrium) against the simulator's instant solver.
    problem = SpatialPlanProblem.from_grasp(grasp, max_speed=0.01)
    nlp = build_spatial_grasp_nlp(problem, 20)
    twists = np.array([f.motion.twists[0, :2] for f in grasp.fingers])
    U = np.tile(twists.reshape(-1, 1) * 1e3, (1, 20))
    errors = []
    for eps in (3e-5, 3e-6, 3e-8):
        X = rollout(nlp, U, 1.0, eps)["X"][:, -1]
        errors.append(
            max(
                abs(X[2] - _yaw(motion.quaternion[-1])) * 30.0,  # the arc at 30 mm [mm]
                float(np.max(np.abs(X[:2] - motion.position[-1, :2] * 1e3))),
                float(np.max(np.abs(X[3:] - motion.contacts_body[-1].ravel() * 1e3))),
            )
        )
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-6  # [mm]


def test_the_nlps_assembled_derivatives_equal_casadis_of_the_whole_graph(monkeypatch, grasp):
    import planner.spatial_grasp_nlp as module

    problem = SpatialPlanProblem.from_grasp(grasp, max_speed=0.01)
    built = []
    reference, captured = build_twice(
        monkeypatch,
        module,
        lambda: built.append(
            build_spatial_grasp_nlp(
                problem, 3, contact_goal=(1,), height_goal=(0,), translation_goal=True
            )
        ),
    )
    nlp, opts = captured[0]
    b = built[-1]
    rng = np.random.default_rng(5)
    points = []
    for _ in range(2):
        x = rng.uniform(-1.0, 1.0, nlp["x"].numel())
        start, (rows, cols) = b.variables.layout["X"]
        X = b.initial_state()[:, None] + rng.uniform(-0.5, 0.5, (rows, cols))
        x[start : start + rows * cols] = X.reshape(-1, order="F")
        vs, (vr, vc) = b.variables.layout["V"]
        V = rng.uniform(-1.0, 1.0, (vr, vc))
        V[3] = rng.uniform(0.5, 2.0, vc)  # the support's force [N]
        x[vs : vs + vr * vc] = V.reshape(-1, order="F")
        points.append((x, rng.uniform(0.1, 1.0, nlp["p"].numel())))
    assert_assembled_derivatives_match(nlp, opts, points, rng, reference)


def test_a_yaw_goal_is_planned_and_the_saved_file_re_simulates_to_it(planner, motion, tmp_path):
    goal = _yaw(motion.quaternion[-1])
    plan = planner.plan(Goal(rotation=goal))
    assert isinstance(plan, SpatialGraspPlan)
    assert plan.verification.ok
    assert abs(plan.yaw[-1] - goal) < 1e-8  # the NLP's goal row
    path = plan.save(tmp_path / "plan.json")
    loaded = load_plan(path)
    assert isinstance(loaded, SpatialGraspPlan)
    np.testing.assert_array_equal(loaded.velocity, plan.velocity)
    check = loaded.verify()  # the saved controls, re-simulated on the grasp in the file
    assert check.ok
    assert check.yaw_error < np.radians(0.1)
    assert check.termination == "end of the motion"
    # The planned support force carries the weight and the fingers' vertical pushes.
    assert np.all(plan.support_force > 0)
    # Altered controls no longer reach the goal: finger 1 moved 1 mm/s more up the surface.
    velocity = loaded.velocity.copy()
    velocity[:, 0, 1] += 1e-3
    altered = dataclasses.replace(loaded, velocity=velocity)
    assert not altered.verify().ok


def test_contact_height_goals_are_planned_and_verified(planner, motion):
    final = motion.contacts_body[-1]
    heights = {0: float(final[0, 2]), 3: float(final[3, 2])}
    plan = planner.plan(Goal(heights=heights))
    assert plan.verification.ok
    for i, z in heights.items():
        assert abs(plan.contacts_body[-1, i, 2] - z) < 1e-9
    assert plan.verification.goal_contact_error < 0.2e-3
    # Every knot's contacts lie on the surface (the motion is tangent to it).
    solid = planner.grasp.solid
    gap = np.abs(solid.value(plan.contacts_body.reshape(-1, 3)))
    assert float(np.max(gap)) < 1e-6
    # A plan that says it reaches a height its motion does not is refused.
    wrong = dict(plan.goal, heights=plan.goal["heights"] + np.r_[1e-3, 0, 0, 1e-3])
    assert not dataclasses.replace(plan, goal=wrong).verify().ok


def test_goals_out_of_reach_or_malformed_are_refused_at_once(planner, grasp):
    hi = planner.problem.height_bounds[1]
    start = time.perf_counter()
    with pytest.raises(UnreachableGoalError, match=r"finger2 .*height"):
        planner.plan(Goal(heights={1: hi + 1e-3}))
    assert time.perf_counter() - start < 1.0
    with pytest.raises(InputError, match=r"goal\.contacts"):
        planner.plan(Goal(contacts={0: (0.0, 0.0, 0.0)}))  # the centre: off the surface
    with pytest.raises(InputError, match=r"goal\.contacts"):
        planner.plan(Goal(contacts={0: (0.01, 0.0)}))  # a planar point on a solid
    no_support = dataclasses.replace(grasp, support=None)
    with pytest.raises(InputError, match="support"):
        Planner(no_support)


def test_heights_are_no_goal_of_a_planar_grasp():
    planar = load_grasp(Path(problems.__file__).parent / "three_finger_rectangle.toml")[0]
    with pytest.raises(InputError, match=r"goal\.heights"):
        Planner(planar).plan(Goal(heights={0: 0.01}))
