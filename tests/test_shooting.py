"""The plan NLP's own forward simulation (rollout) and the shooting start built on it.

References: the NLP's own constraints (a rollout must satisfy its dynamics and equilibrium
exactly), central finite differences (its final state's derivative), the converged
simulator on the exact contact law (a second method), and the re-simulation of a plan.
"""

import dataclasses
import time

import numpy as np
import pytest

from planner import (
    Disc,
    Finger,
    FingertipMotion,
    Goal,
    PlanarGrasp,
    Planner,
    Rectangle,
    simulate_grasp,
)
from planner.plan_rollout import rollout
from planner.shooting import shoot

EPS = 3e-6  # [m/s] the planner's last smoothing


def rectangle(speeds=((0.003, 0.001), (-0.002, 0.002), (0.001, -0.003))):
    contacts = ([0.0, 0.015], [-0.02, -0.012], [0.022, -0.01])
    params = ((0.8, 1.0, 3e-3), (0.6, 1.5, 2e-3), (0.7, 0.8, 4e-3))
    return PlanarGrasp(
        shape=Rectangle(0.06, 0.04),
        fingers=tuple(
            Finger(contact=c, mu=m, fn=f, lam=lam, motion=FingertipMotion.constant(v))
            for c, (m, f, lam), v in zip(contacts, params, speeds, strict=True)
        ),
    )


def disc(speeds=((0.0001, 0.0028), (0.0011, 0.0019))):
    return PlanarGrasp(
        shape=Disc(0.025),
        fingers=(
            Finger(
                contact=[0.01, 0.0],
                mu=0.9,
                fn=2.0,
                lam=3e-3,
                motion=FingertipMotion.constant(speeds[0]),
            ),
            Finger(
                contact=[-0.012, 0.002],
                mu=0.6,
                fn=1.0,
                lam=2e-3,
                motion=FingertipMotion.constant(speeds[1]),
            ),
        ),
    )


def constant_controls(grasp, nlp):
    """The grasp's own constant fingertip velocities as the NLP's (scaled) controls."""
    nu, N = nlp.variables.layout["U"][1]
    U = np.zeros((nu, N))
    for i, f in enumerate(grasp.fingers):
        U[2 * i : 2 * i + 2] = f.motion.twists[0, :2, None] * 1e3
    return U


def goal_of(trajectory_end, nlp, theta):
    """The NLP parameters whose goal is where the rollout ended."""
    X = trajectory_end
    contacts = X[3:].reshape(-1, 2) / 1e3
    return nlp.parameters(theta, 1.0, contacts_goal=contacts, smoothing=EPS)


@pytest.mark.parametrize("make", [rectangle, disc])
def test_a_rollout_satisfies_the_nlps_dynamics_and_equilibrium(make):
    grasp = make()
    nlp = Planner(grasp, knots=20).nlp(Goal(contacts={0: grasp.fingers[0].contact}))
    arrays = rollout(nlp, constant_controls(grasp, nlp), 1.0, EPS)
    end = arrays["X"][:, -1]
    _, worst, where = nlp.evaluate(arrays, goal_of(end, nlp, float(end[2])))
    # Equilibrium in N and N·mm, continuity in mm: the Newton tolerance, not the solver's.
    assert worst < 1e-8, where


@pytest.mark.parametrize("make", [rectangle, disc])
def test_a_rollout_ends_where_the_converged_simulator_does(make):
    grasp = make()
    nlp = Planner(grasp, knots=40).nlp(Goal(rotation=0.0))
    end = rollout(nlp, constant_controls(grasp, nlp), 1.0, EPS)["X"][:, -1]
    exact = simulate_grasp(grasp, 1.0)
    assert end[2] == pytest.approx(exact.pose[-1, 2], abs=np.radians(0.01))
    np.testing.assert_allclose(end[3:] / 1e3, exact.contacts_body[-1].reshape(-1), atol=0.02e-3)


@pytest.mark.parametrize("make", [rectangle, disc])
def test_the_rollouts_derivative_is_its_finite_difference(make):
    grasp = make()
    nlp = Planner(grasp, knots=10).nlp(Goal(rotation=0.0))
    U = constant_controls(grasp, nlp)
    nu, N = U.shape
    dU = np.zeros((N, nu, nu))
    dU[:, np.arange(nu), np.arange(nu)] = 1.0  # one parameter per control row
    dX = rollout(nlp, U, 1.0, EPS, control_derivative=dU)["dX"]
    step = 1e-5  # [mm/s]
    for j in range(nu):
        up, down = U.copy(), U.copy()
        up[j] += step
        down[j] -= step
        fd = rollout(nlp, up, 1.0, EPS)["X"][:, -1] - rollout(nlp, down, 1.0, EPS)["X"][:, -1]
        np.testing.assert_allclose(dX[:, j], fd / (2 * step), atol=1e-7 * np.max(np.abs(dX)))


def test_shooting_finds_controls_that_reach_a_reachable_contact_goal():
    grasp = disc()
    exact = simulate_grasp(grasp, 1.0)
    goal = Goal(contacts=dict(enumerate(exact.contacts_body[-1]))).checked(2)
    nlp = Planner(grasp, knots=20, max_speed=0.012).nlp(goal)
    start = np.zeros(nlp.variables.layout["U"][1])  # from rest: nothing in common with the goal's
    shot = shoot(nlp, goal, 1.0, start, smoothing=EPS, deadline=time.perf_counter() + 60)
    assert shot is not None
    end = shot.arrays["X"][3:, -1].reshape(-1, 2) / 1e3
    np.testing.assert_allclose(end, exact.contacts_body[-1], atol=0.01e-3)
    # The shot is a point of the NLP: its constraints hold but for the goal's last 10 µm.
    params = nlp.parameters(0.0, 1.0, contacts_goal=exact.contacts_body[-1], smoothing=EPS)
    assert nlp.evaluate(shot.arrays, params)[1] < 0.01


def test_shooting_gives_up_at_its_deadline():
    grasp = disc()
    goal = Goal(contacts={0: [0.005, 0.005], 1: [-0.005, -0.005]}).checked(2)
    nlp = Planner(grasp, knots=20).nlp(goal)
    t0 = time.perf_counter()
    shot = shoot(nlp, goal, 1.0, np.zeros(nlp.variables.layout["U"][1]), smoothing=EPS, deadline=t0)
    assert shot is None
    assert time.perf_counter() - t0 < 1.0


@pytest.mark.parametrize("make", [rectangle, disc])
def test_a_contacts_only_goal_is_planned_and_verified(make, tmp_path):
    from planner import load_plan

    grasp = make()
    exact = simulate_grasp(grasp, 1.0)
    goal = Goal(contacts=dict(enumerate(exact.contacts_body[-1])))
    still = dataclasses.replace(
        grasp,
        fingers=tuple(
            dataclasses.replace(f, motion=FingertipMotion.constant([0.0, 0.0]))
            for f in grasp.fingers
        ),
    )
    plan = Planner(still, knots=20, max_speed=0.012).plan(goal, duration=1.0)
    assert isinstance(plan.solver["optimal"], bool)
    check = load_plan(plan.save(tmp_path / "plan.json")).verify()
    assert check.ok
    assert check.contact_error < 0.2e-3
