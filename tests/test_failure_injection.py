"""Failure injection: a solver's bad day ends in the package's error, never in a result."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner.exceptions import InputError
from planner.plan import PlanningError
from planner.spatial_nlp import HemiPlanProblem, build_hemi_plan_nlp
from planner.spatial_plan import SpatialPlan, SpatialVerification
from planner.spatial_planning import HemiEllipsoidPlanner


@pytest.fixture(scope="module")
def small() -> HemiEllipsoidPlanner:
    return HemiEllipsoidPlanner(knots=6)


def test_a_solver_stopped_after_one_iteration_raises_with_its_status(small):
    stopped = HemiEllipsoidPlanner(knots=6)
    stopped.nlp = build_hemi_plan_nlp(
        stopped.problem, 6, objective="effort", solver_options={"ipopt.max_iter": 1}
    )
    with pytest.raises(PlanningError) as info:
        stopped.plan(np.radians(-10.0), 0.03)
    assert info.value.status == "Maximum_Iterations_Exceeded"
    assert np.isfinite(info.value.worst_violation)
    assert info.value.worst_violation > 0.0
    assert info.value.worst_constraint  # which constraint it is


def test_a_plan_that_fails_its_replay_is_never_returned(small, monkeypatch):
    def failing(self, **_):
        return SpatialVerification(1.0, 1.0, 1.0, 0.0, "end of schedule", False)

    monkeypatch.setattr(SpatialPlan, "verify", failing)
    with pytest.raises(PlanningError, match="verification"):
        small.plan(np.radians(-10.0), 0.03, warm=False)


def test_contradictory_bounds_are_refused_before_any_solve(small):
    for bounds in [(0.03, 0.02), (0.0, 0.04), (0.01, 0.06), (0.045, 0.048)]:
        problem = dataclasses.replace(small.problem, height_bounds=bounds)
        with pytest.raises(InputError, match="height_bounds"):
            build_hemi_plan_nlp(problem, 6)
    with pytest.raises(InputError, match="max_speed"):
        build_hemi_plan_nlp(dataclasses.replace(small.problem, max_speed=0.0), 6)
    with pytest.raises(InputError, match="min_support_force"):
        build_hemi_plan_nlp(dataclasses.replace(small.problem, min_support_force=-1.0), 6)
    assert isinstance(small.problem, HemiPlanProblem)


def test_a_replay_that_cannot_hold_the_load_is_a_failed_verification(small):
    # Fingertips that pull the contacts up the surface much faster than planned lift the
    # object off its lifter: the replay says so instead of raising.
    plan = small.plan(np.radians(-10.0), 0.03, verify=False)
    wild = dataclasses.replace(plan, velocity=plan.velocity * 0 + np.array([0.0, 0.2]))
    check = wild.verify()
    assert not check.ok
    assert "lifts off" in check.termination
    # Fingertips that drag the contacts down run them off the object's base: also a failure.
    down = dataclasses.replace(plan, velocity=plan.velocity * 0 + np.array([0.0, -0.2]))
    check = down.verify()
    assert not check.ok
    assert check.termination == "a contact left the object"
