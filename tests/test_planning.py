"""Plan-to-goal for the card: plans solve, verify by re-simulation, and fail loudly."""

from __future__ import annotations

import numpy as np
import pytest

from planner.exceptions import InputError
from planner.plan import PlanningError, load_plan
from planner.planning import CardPlanner


@pytest.fixture(scope="module")
def rotation_planner() -> CardPlanner:
    return CardPlanner(knots=25)


@pytest.fixture(scope="module")
def contact_planner() -> CardPlanner:
    return CardPlanner(knots=25, contact_goal=True)


@pytest.mark.parametrize("degrees", [-60.0, -10.0, -75.0])
def test_rotation_goals_verify_by_re_simulation(rotation_planner, degrees):
    plan = rotation_planner.plan(np.radians(degrees))
    check = plan.verify()
    assert check.ok
    assert np.degrees(check.rotation_error) < 0.1
    assert check.contact_error < 0.2e-3
    assert plan.pose[-1, 2] == pytest.approx(np.radians(degrees), abs=1e-8)
    # Contacts stay on the card (with the margin).
    assert np.all(np.abs(plan.contacts_body[..., 0]) <= 0.018)
    assert np.all(np.abs(plan.contacts_body[..., 1]) <= 0.024)


def test_a_re_solve_reuses_the_built_nlp(rotation_planner):
    before = rotation_planner.nlp
    solves = before.solves
    rotation_planner.plan(np.radians(-40.0))
    assert rotation_planner.nlp is before
    assert before.solves > solves


@pytest.mark.parametrize(
    ("degrees", "goal"),
    [
        (-45.0, [[0.004, 0.012], [-0.004, -0.012]]),
        (-60.0, [[0.006, 0.018], [-0.006, -0.018]]),
    ],
)
def test_rotation_with_contact_goals(contact_planner, degrees, goal):
    plan = contact_planner.plan(np.radians(degrees), goal, warm=False)
    np.testing.assert_allclose(plan.contacts_body[-1], goal, atol=1e-9)
    check = plan.verify()
    assert check.ok
    assert check.contact_error < 0.2e-3


def test_contacts_moved_with_the_card_held_still():
    planner = CardPlanner(knots=25, contact_goal=True, objective="effort")
    goal = [[0.003, 0.018], [-0.003, -0.018]]
    plan = planner.plan(0.0, goal, duration=6.0)
    assert plan.verify().ok
    np.testing.assert_allclose(plan.contacts_body[-1], goal, atol=1e-9)
    assert abs(plan.pose[-1, 2]) < 1e-8


def test_spinning_fingertips_turn_the_card_without_slip():
    # With fingertip spin as a control, turning the card with no change of contacts is a rigid
    # motion: the contacts do not move on the card and nothing slides.
    planner = CardPlanner(knots=25, contact_goal=True, allow_spin=True)
    start = [[0.0, 0.015], [0.0, -0.015]]
    plan = planner.plan(np.radians(-40.0), start)
    np.testing.assert_allclose(
        plan.contacts_body, np.broadcast_to(start, plan.contacts_body.shape), atol=1e-6
    )
    # The fingertips spin with the card, to within the NLP's smoothing of the dissipation
    # (ε/λ = 3 µm/s / 6.5 mm ≈ 5e-4 rad/s); the exact re-simulation below sees no slip.
    np.testing.assert_allclose(
        plan.spin, np.broadcast_to(plan.object_twist[:, 2:3], plan.spin.shape), atol=5e-4
    )
    assert plan.verify().ok


def test_the_objective_is_no_worse_than_the_thesis_motion(rotation_planner):
    # The thesis' own motion to −60° is a feasible point of the same NLP: the optimum's weighted
    # NRB cost must not exceed it.
    goal = np.radians(-60.0)
    plan = rotation_planner.plan(goal)
    guess, _ = rotation_planner._guess(goal, None)
    # Evaluate the thesis motion's cost with the planner's own objective: sum over the knots of
    # h · ½|v_nrb|²_W, the RB/NRB split computed by planner.decomposition.
    from planner.decomposition import project_batch
    from planner.kinematics import contact_weights, planar_grasp_jacobian

    def nrb_cost(contacts_body, velocity_body, h):
        J = planar_grasp_jacobian(contacts_body, np.zeros(contacts_body.shape[:2]))
        twists = np.concatenate([velocity_body, np.zeros((*velocity_body.shape[:2], 1))], -1)
        W = contact_weights(np.full(2, 0.015))
        d = project_batch(J, twists.reshape(len(twists), -1) * 1e3, W * np.r_[1, 1, 1e6, 1, 1, 1e6])
        return float(np.sum(h * d.nrb_cost()))

    h = float(plan.t[1] - plan.t[0])
    R = np.stack(
        [np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]]) for a in plan.pose[:-1, 2]]
    )
    planned = nrb_cost(plan.contacts_body[:-1], np.einsum("kij,knj->kni", R, plan.velocity), h)
    X, U = guess["X"], guess["U"]
    cb = (X[3:, :-1].T / 1e3).reshape(-1, 2, 2)
    Rg = np.stack([np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]]) for a in X[2, :-1]])
    vel = (U.T / 1e3).reshape(-1, 2, 2)
    thesis_cost = nrb_cost(cb, np.einsum("kij,knj->kni", Rg, vel), h)
    assert planned <= thesis_cost * (1 + 1e-6)


def test_an_unreachable_goal_raises_with_the_solver_status():
    planner = CardPlanner(knots=25, contact_goal=True)
    with pytest.raises(PlanningError) as info:
        planner.plan(np.radians(-30.0), [[0.0, 0.030], [0.0, -0.030]])  # outside the card
    assert info.value.status
    assert info.value.worst_constraint


def test_bad_goals_are_refused(rotation_planner):
    with pytest.raises(InputError, match="theta"):
        rotation_planner.plan(float("nan"))
    with pytest.raises(InputError, match="contacts"):
        rotation_planner.plan(-0.5, [[0.0, 0.01], [0.0, -0.01]])


def test_plan_file_round_trip_and_validation(tmp_path, rotation_planner):
    plan = rotation_planner.plan(np.radians(-50.0))
    path = plan.save(tmp_path / "plan.json")
    import json

    doc = json.loads(path.read_text())
    assert doc["format"] == "planner.plan/1"
    assert len(doc["t"]) == plan.knots + 1
    assert set(doc["fingers"][0]) >= {
        "name",
        "mu",
        "lam",
        "position",
        "velocity",
        "normal_force",
        "force",
        "moment",
    }
    assert doc["solver"]["success"] is True
    back = load_plan(path)
    np.testing.assert_allclose(back.velocity, plan.velocity)
    assert back.verify().ok
    for name, text in {
        "format": path.read_text().replace("planner.plan/1", "planner.plan/2"),
        "truncated": path.read_text()[:200],
        "nan": path.read_text().replace('"t": [', '"t": [NaN, ', 1),
    }.items():
        bad = tmp_path / f"{name}.json"
        bad.write_text(text)
        with pytest.raises(InputError):
            load_plan(bad)
