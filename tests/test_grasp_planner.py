"""Planner(grasp).plan(Goal): any planar grasp, goals reachable by construction.

Each goal is where the grasp's own simulation (its fingertips' prescribed motions) ends, so
it is reachable; each plan is then checked by re-simulating the *saved plan file* on the
grasp it names (the converged simulator on the exact contact law, a second method beside
the planner's RK4 steps of the smoothed law).
"""

import dataclasses
import json
import time

import numpy as np
import pytest

from planner import (
    ConvexPolygon,
    Disc,
    Finger,
    FingertipMotion,
    Goal,
    InputError,
    PlanarGrasp,
    Planner,
    Rectangle,
    Support,
    UnreachableGoalError,
    load_grasp,
    load_plan,
    simulate_grasp,
)

move = FingertipMotion.constant


def rectangle_three_fingers():
    """A 60 × 40 mm rectangle under three fingers of unequal μ, f_n and λ."""
    return PlanarGrasp(
        shape=Rectangle(0.06, 0.04),
        fingers=(
            Finger(contact=[0.0, 0.015], mu=0.8, fn=1.0, lam=3e-3, motion=move([0.004, 0.0])),
            Finger(contact=[-0.02, -0.012], mu=0.6, fn=1.5, lam=2e-3, motion=move([-0.002, 0.001])),
            Finger(contact=[0.022, -0.01], mu=0.7, fn=0.8, lam=4e-3, motion=move([0.0, -0.002])),
        ),
        name="rectangle",
    )


def hexagon_four_fingers_on_a_table():
    """A hexagon under four unequal fingers, on a table, pushed by a constant load."""
    a = np.arange(6) * np.pi / 3
    return PlanarGrasp(
        shape=ConvexPolygon(0.03 * np.stack([np.cos(a), np.sin(a)], -1)),
        fingers=(
            Finger(contact=[0.015, 0.0], mu=0.9, fn=2.0, lam=3e-3, motion=move([0.0, 0.004])),
            Finger(contact=[-0.012, 0.004], mu=0.7, fn=1.2, lam=2e-3, motion=move([0.0, -0.003])),
            Finger(contact=[0.0, 0.015], mu=0.5, fn=1.0, lam=4e-3, motion=move([-0.002, 0.0])),
            Finger(
                contact=[0.002, -0.016], mu=0.8, fn=0.7, lam=2.5e-3, motion=move([0.001, 0.001])
            ),
        ),
        support=Support(mu=0.3, radius=0.01),
        mass=0.05,
        external_wrench=[0.05, 0.0, 0.0],
        name="hexagon",
    )


def disc_two_fingers():
    return PlanarGrasp(
        shape=Disc(0.025),
        fingers=(
            Finger(contact=[0.01, 0.0], mu=0.9, fn=2.0, lam=3e-3, motion=move([0.0, 0.004])),
            Finger(contact=[-0.012, 0.002], mu=0.6, fn=1.0, lam=2e-3, motion=move([0.0, -0.002])),
        ),
        name="disc",
    )


def triangle_two_fingers():
    """A triangle under two unequal fingers."""
    return PlanarGrasp(
        shape=ConvexPolygon([[0.03, -0.02], [0.0, 0.03], [-0.03, -0.02]]),
        fingers=(
            Finger(contact=[0.008, 0.0], mu=0.8, fn=1.5, lam=3e-3, motion=move([0.0, 0.003])),
            Finger(contact=[-0.008, -0.005], mu=0.5, fn=1.0, lam=2e-3, motion=move([0.001, 0.0])),
        ),
        name="triangle",
    )


def reverified(plan, tmp_path):
    """The saved plan file's own re-simulation (what ``planner verify`` runs)."""
    path = plan.save(tmp_path / "plan.json")
    return load_plan(path).verify()


@pytest.mark.parametrize(
    "make",
    [
        rectangle_three_fingers,
        hexagon_four_fingers_on_a_table,
        disc_two_fingers,
        triangle_two_fingers,
    ],
)
def test_a_rotation_and_position_goal_is_planned_and_holds_on_re_simulation(make, tmp_path):
    grasp = make()
    reached = simulate_grasp(grasp, 1.0)
    assert reached.termination == "end of the motion"
    goal = Goal(rotation=float(reached.pose[-1, 2]), position=reached.pose[-1, :2])
    plan = Planner(grasp, knots=20).plan(goal)
    assert plan.verification is not None
    assert plan.verification.ok
    assert plan.pose[-1, 2] == pytest.approx(goal.rotation, abs=1e-9)
    np.testing.assert_allclose(plan.pose[-1, :2], goal.position, atol=1e-9)
    check = reverified(plan, tmp_path)
    assert check.ok
    assert check.rotation_error < np.radians(0.1)
    assert check.position_error < 0.2e-3
    assert check.max_residual < 1e-6
    # The plan's speeds keep to the bound it was made under.
    assert np.max(np.linalg.norm(plan.velocity, axis=-1)) <= 0.012 * (1 + 1e-6)


def test_a_rotation_and_contact_goal_on_a_table_moves_the_contact_there(tmp_path):
    grasp, _ = load_grasp("problems/pentagon_on_table.toml")
    reached = simulate_grasp(grasp, 2.0)
    goal = Goal(rotation=float(reached.pose[-1, 2]), contacts={0: reached.contacts_body[-1, 0]})
    plan = Planner(grasp, knots=20).plan(goal)
    # Finger 0 ends at its goal; the others are free and end elsewhere.
    saved = json.loads(plan.save(tmp_path / "p.json").read_text())
    assert saved["goal"]["contacts"][1:] == [None, None]
    loaded = load_plan(tmp_path / "p.json")
    np.testing.assert_allclose(loaded.goal["contacts"][0], goal.contacts[0])
    check = loaded.verify()
    assert check.ok
    assert check.contact_error < 0.2e-3
    # Printed, a plan is one line: its goal in words (fingers named as in its file).
    text = repr(plan)
    assert "\n" not in text
    assert f"θ = {np.degrees(goal.rotation):+.3f}°, contacts of finger1;" in text
    assert "verification: holds" in text


def test_a_plan_whose_controls_were_altered_fails_its_verification(tmp_path):
    grasp = rectangle_three_fingers()
    reached = simulate_grasp(grasp, 1.0)
    plan = Planner(grasp, knots=20).plan(Goal(rotation=float(reached.pose[-1, 2])))
    altered = dataclasses.replace(plan, velocity=plan.velocity * 1.2)
    assert not reverified(altered, tmp_path).ok


def test_the_planner_is_re_solved_for_a_second_goal():
    grasp = disc_two_fingers()
    planner = Planner(grasp, knots=20)
    for turn in (0.1, 0.2):
        plan = planner.plan(Goal(rotation=turn))
        assert plan.verification.ok
    assert planner.nlp(Goal(rotation=0.1)) is planner.nlp(Goal(rotation=0.2))  # built once


# --- refused at once, with the reason ------------------------------------------------------


def two_equal_fingers(contacts=([0.0, 0.01], [0.0, -0.01])):
    return PlanarGrasp(
        shape=Rectangle(0.036, 0.048),
        fingers=tuple(
            Finger(contact=c, mu=0.5, fn=1.0, lam=2e-3, motion=move([0.0, 0.0])) for c in contacts
        ),
    )


@pytest.mark.parametrize(
    ("make", "goal", "reason"),
    [
        (
            two_equal_fingers,
            Goal(contacts={0: [0.002, 0.010], 1: [-0.003, -0.012]}),
            "midpoint of their contacts stays at (0.000, 0.000) mm",
        ),
        (two_equal_fingers, Goal(contacts={0: [0.0, 0.03]}), "outside"),
        (
            lambda: two_equal_fingers(([0.01, 0.01], [0.01, -0.01])),
            Goal(contacts={0: [-0.015, 0.0]}),
            "finger2 (index 1) would end at (35.000, 0.000) mm",
        ),
        (
            lambda: dataclasses.replace(
                two_equal_fingers(), fingers=two_equal_fingers().fingers[:1]
            ),
            Goal(rotation=0.3),
            "the object cannot turn",
        ),
    ],
)
def test_an_unreachable_goal_is_refused_within_a_second_with_the_reason(make, goal, reason):
    planner = Planner(make(), knots=20)
    start = time.perf_counter()
    with pytest.raises(UnreachableGoalError, match="cannot be reached") as info:
        planner.plan(goal)
    assert time.perf_counter() - start < 1.0
    assert reason in str(info.value)
    assert info.value.remedy


def test_spinning_fingertips_lift_the_midpoint_refusal():
    planner = Planner(two_equal_fingers(), knots=20, allow_spin=True)
    from planner.reachability import check_reachable

    goal = Goal(contacts={0: [0.002, 0.010], 1: [-0.003, -0.012]}).checked(2)
    check_reachable(planner.grasp, planner.problem, goal)  # no refusal: spin moves it


@pytest.mark.parametrize(
    ("goal", "argument"),
    [
        (Goal(), "goal"),
        (Goal(rotation=float("nan")), "goal.rotation"),
        (Goal(position=[0.0]), "goal.position"),
        (Goal(contacts={5: [0.0, 0.0]}), "goal.contacts"),
        (Goal(contacts={0: [0.0, 0.0, 0.0]}), "goal.contacts[0]"),
    ],
)
def test_a_bad_goal_is_an_input_error_naming_it(goal, argument):
    with pytest.raises(InputError) as info:
        Planner(two_equal_fingers(), knots=20).plan(goal)
    assert info.value.args[0].startswith(argument) or argument in str(info.value)


def test_a_grasp_plan_is_not_replayed_in_the_cards_mujoco_model():
    from planner.mujoco_replay import plan_mjcf

    grasp = disc_two_fingers()
    plan = Planner(grasp, knots=20).plan(Goal(rotation=0.1))
    with pytest.raises(InputError, match="MuJoCo models of other grasps are not built yet"):
        plan_mjcf(plan)


@pytest.mark.parametrize(
    ("point", "words"),
    [
        ([0.045, 0.0], "5 mm outside"),  # along the long axis: 45 − 40 mm
        ([0.0, 0.03], "5 mm outside"),  # along the short axis: 30 − 25 mm
        ([0.0398, 0.0], "0.2 mm inside"),
    ],
)
def test_a_contact_goal_off_an_ellipse_is_refused_with_its_true_distance(point, words):
    from planner import Ellipse

    grasp = PlanarGrasp(
        shape=Ellipse(0.04, 0.025),
        fingers=(
            Finger(contact=[0.01, 0.0], mu=0.5, fn=1.0, lam=3e-3),
            Finger(contact=[-0.01, 0.0], mu=0.6, fn=1.0, lam=3e-3),
        ),
    )
    with pytest.raises(UnreachableGoalError) as info:
        Planner(grasp).plan(Goal(contacts={0: point}))
    assert "finger1 (index 0)'s contact goal" in str(info.value)
    assert words in str(info.value)


@pytest.mark.parametrize("make", [triangle_two_fingers, hexagon_four_fingers_on_a_table])
def test_a_contacts_only_goal_is_planned_and_its_file_holds(make, tmp_path):
    grasp = make()
    reached = simulate_grasp(grasp, 1.0)
    assert reached.termination == "end of the motion"
    goal = Goal(contacts=dict(enumerate(reached.contacts_body[-1])))
    plan = Planner(grasp, knots=20).plan(goal, duration=1.0)
    check = reverified(plan, tmp_path)
    assert check.ok
    np.testing.assert_allclose(plan.contacts_body[-1], reached.contacts_body[-1], atol=0.01e-3)
