"""Property-based tests (hypothesis, derandomised): the physics holds for generated inputs.

Each property draws parameters from their physical ranges; the random grasps come from a
numpy generator seeded by hypothesis, so every run tries the same inputs.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.decomposition import project, project_batch, solve_decomposition
from planner.friction import ContactState, EllipticLimitSurface
from planner.kinematics import planar_grasp_jacobian, rotation_2d
from planner.plan import load_plan
from planner.planning import CardPlanner
from planner.quasistatic import MotionInstant, solve_instant

from .grasps import random_planar_grasp, random_spatial_grasp

PROPERTY = settings(derandomize=True, max_examples=200, deadline=None)
SLOW = settings(derandomize=True, max_examples=40, deadline=None)

mu = st.floats(0.1, 2.0)
fn = st.floats(0.05, 20.0)
lam = st.floats(1e-4, 0.05)
component = st.floats(-1.0, 1.0).filter(lambda x: abs(x) > 1e-3)
seed = st.integers(0, 2**32 - 1)


@PROPERTY
@given(mu, fn, lam, component, component, component)
def test_the_flow_rule_wrench_lies_on_the_surface_and_is_its_normal(m, f, l, sx, sy, sw):
    surface = EllipticLimitSurface(m, f, l)
    slip = np.array([sx * 1e-2, sy * 1e-2, sw])  # m/s, m/s, rad/s
    w = surface.wrench_from_slip(slip)
    assert surface.gauge(w) == pytest.approx(1.0, abs=1e-9)
    assert int(surface.classify(w)) == ContactState.SLIDE
    # The slip is along the surface's outward normal at w (maximum dissipation).
    normal = surface.gauge_gradient(w)
    cosine = normal @ slip / (np.linalg.norm(normal) * np.linalg.norm(slip))
    # Normal and slip live in different units; compare in the metric where they are parallel.
    direction = surface.slip_direction(w)
    np.testing.assert_allclose(direction / np.linalg.norm(direction), slip / np.linalg.norm(slip))
    assert cosine > 0.0


@PROPERTY
@given(mu, fn, lam, component, component, component, seed)
def test_the_flow_rule_dissipates_the_most(m, f, l, sx, sy, sw, s):
    surface = EllipticLimitSurface(m, f, l)
    slip = np.array([sx * 1e-2, sy * 1e-2, sw])
    w = surface.wrench_from_slip(slip)
    power = float(w @ slip)
    assert power == pytest.approx(float(surface.dissipation(slip)), rel=1e-12)
    # Any other wrench on the surface dissipates no more (the support function).
    others = np.random.default_rng(s).normal(size=(200, 3)) * np.r_[1e-2, 1e-2, 1.0]
    boundary = surface.wrench_from_slip(others)
    assert np.all(boundary @ slip <= power * (1 + 1e-12) + 1e-15)


@PROPERTY
@given(mu, fn, lam, component, component, component)
def test_the_wrench_is_the_gradient_of_the_dissipation(m, f, l, sx, sy, sw):
    surface = EllipticLimitSurface(m, f, l)
    slip = np.array([sx * 1e-2, sy * 1e-2, sw])
    w = surface.wrench_from_slip(slip)
    h = 1e-6 * np.abs(slip).max()
    fd = np.array(
        [
            (surface.dissipation(slip + h * e) - surface.dissipation(slip - h * e)) / (2 * h)
            for e in np.eye(3)
        ]
    )
    np.testing.assert_allclose(fd, w, rtol=1e-5, atol=1e-7 * np.abs(w).max())


@PROPERTY
@given(mu, fn, lam, st.floats(0.0, 3.0), st.floats(-np.pi, np.pi), st.floats(-1, 1))
def test_membership_verdicts_follow_the_gauge(m, f, l, scale, angle, split):
    surface = EllipticLimitSurface(m, f, l)
    F = m * f
    # A wrench at `scale` times the surface: |f| = scale·F·√(1 − split²), m/λ = scale·F·split.
    t = np.sqrt(1 - split**2)
    w = scale * F * np.array([np.cos(angle) * t, np.sin(angle) * t, split * l])
    assert float(surface.gauge(w)) == pytest.approx(scale, rel=1e-9, abs=1e-12)
    verdict = int(surface.classify(w))
    if scale < 1 - 1e-6:
        assert verdict == ContactState.STICK
    elif scale > 1 + 1e-6:
        assert verdict == ContactState.OUTSIDE
    elif abs(scale - 1) < 1e-12:
        assert verdict == ContactState.SLIDE


@PROPERTY
@given(st.integers(2, 6), seed)
def test_the_planar_projection_is_idempotent_and_w_orthogonal(n, s):
    J, v, w = random_planar_grasp(np.random.default_rng(s), n)
    W = np.diag(w) if np.ndim(w) == 1 else w
    d = project(J, v, W)
    np.testing.assert_allclose(d.rigid + d.nonrigid, v, atol=1e-15)
    scale = float(np.sqrt(v @ W @ v))
    assert abs(d.rigid @ W @ d.nonrigid) <= 1e-10 * scale**2
    again = project(J, d.rigid, W)
    np.testing.assert_allclose(again.nonrigid, 0.0, atol=1e-12 * scale)
    np.testing.assert_allclose(again.rigid, d.rigid, atol=1e-12 * scale)
    # The NRB part is W-orthogonal to every rigid motion, not only to the RB part.
    assert np.all(np.abs(J.T @ W @ d.nonrigid) <= 1e-10 * scale * np.abs(J.T @ W).max())


@SLOW
@given(st.integers(2, 6), st.integers(3, 5), seed)
def test_qp_closed_form_and_batch_agree_planar_and_spatial(n_planar, n_spatial, s):
    rng = np.random.default_rng(s)
    for J, v, W in (random_planar_grasp(rng, n_planar), random_spatial_grasp(rng, n_spatial)):
        closed = project(J, v, W)
        qp = solve_decomposition(J, v, W)
        batch = project_batch(J[None], v[None], np.diag(W))
        scale = np.abs(v).max()
        np.testing.assert_allclose(qp.rigid, closed.rigid, atol=1e-8 * scale)
        np.testing.assert_allclose(batch.rigid[0], closed.rigid, atol=1e-10 * scale)


def _instant(s: int, n: int, speed: float = 1.0, turn: float = 0.0) -> MotionInstant:
    """A random motion-controlled planar instant, optionally scaled and turned in the world."""
    rng = np.random.default_rng(s)
    points = rng.uniform(-0.03, 0.03, (n, 2))
    angles = rng.uniform(-np.pi, np.pi, n)
    u = np.stack([np.r_[rng.normal(0, 3e-3, 2), rng.normal(0, 0.1)] for _ in range(n)])
    surfaces = EllipticLimitSurface(
        rng.uniform(0.2, 1, n), rng.uniform(0.5, 2, n), rng.uniform(0.002, 0.01, n)
    )
    R = rotation_2d(turn)
    J = planar_grasp_jacobian(points @ R.T, angles + turn)
    return MotionInstant(J, speed * u.reshape(-1), surfaces)


@SLOW
@given(st.integers(2, 4), seed, st.floats(0.1, 10.0))
def test_instants_are_rate_independent(n, s, c):
    # Quasistatic friction has no time scale: faster fingertips give a proportionally faster
    # motion with the same wrenches.
    base = solve_instant(_instant(s, n))
    fast = solve_instant(_instant(s, n, speed=c))
    scale = np.abs(base.object_twist).max() + 1e-12
    np.testing.assert_allclose(fast.object_twist, c * base.object_twist, atol=1e-7 * c * scale)
    sliding = base.states == ContactState.SLIDE
    np.testing.assert_allclose(fast.wrenches[sliding], base.wrenches[sliding], atol=1e-6)
    assert base.max_residual() < 1e-8
    assert fast.max_residual() < 1e-8


@SLOW
@given(st.integers(2, 4), seed, st.floats(-np.pi, np.pi))
def test_instants_are_frame_invariant(n, s, turn):
    # Turning the whole problem in the world (contact points and frames; the fingertip twists
    # are in the contact frames, which turn with it) turns the object's velocity the same way
    # and leaves its spin, the contact wrenches and the contact states unchanged.
    base = solve_instant(_instant(s, n))
    turned = solve_instant(_instant(s, n, turn=turn))
    R = rotation_2d(turn)
    scale = np.abs(base.object_twist).max() + 1e-12
    np.testing.assert_allclose(
        turned.object_twist[:2], R @ base.object_twist[:2], atol=1e-7 * scale
    )
    assert turned.object_twist[2] == pytest.approx(base.object_twist[2], abs=1e-7 * scale)
    np.testing.assert_array_equal(turned.states, base.states)
    sliding = base.states == ContactState.SLIDE
    np.testing.assert_allclose(turned.wrenches[sliding], base.wrenches[sliding], atol=1e-6)


def _sticking(s: int, n: int, speed: float = 1.0, turn: float = 0.0):
    """A motion-controlled instant in which contact 0 must stick, and the twist it forces.

    Fingertip 0 moves exactly with a random rigid object twist ``V`` and presses a hundred
    times harder than the others, whose fingertips move at random: its limit surface holds
    every load the others can put on the object, so it sticks and the object moves with ``V``.
    """
    rng = np.random.default_rng(s)
    points = rng.uniform(-0.03, 0.03, (n, 2))
    angles = rng.uniform(-np.pi, np.pi, n)
    V = np.r_[rng.normal(0, 3e-3, 2), rng.normal(0, 0.1)]  # object frame
    J0 = planar_grasp_jacobian(points, angles)
    u = np.concatenate(
        [J0[:3] @ V, *[np.r_[rng.normal(0, 3e-3, 2), rng.normal(0, 0.1)] for _ in range(n - 1)]]
    )
    fn = np.r_[100.0 * rng.uniform(1, 2), rng.uniform(0.5, 1, n - 1)]
    surfaces = EllipticLimitSurface(rng.uniform(0.5, 1, n), fn, rng.uniform(0.002, 0.01, n))
    R = rotation_2d(turn)
    J = planar_grasp_jacobian(points @ R.T, angles + turn)
    return MotionInstant(J, speed * u, surfaces), speed * V


@SLOW
@given(st.integers(2, 4), seed, st.floats(0.1, 10.0), st.floats(-np.pi, np.pi))
def test_forced_sticking_holds_rate_independent_and_frame_invariant(n, s, c, turn):
    instant, V = _sticking(s, n)
    base = solve_instant(instant)
    assert base.states[0] == ContactState.STICK
    # The sticking contact carries the object: no slip there, the object moves with it.
    np.testing.assert_allclose(base.object_twist, V, atol=1e-9 * np.abs(V).max())
    assert base.max_residual() < 1e-8
    # Its wrench lies strictly inside its limit surface (it is what the others push with).
    assert float(instant.surfaces.gauge(base.wrenches)[0]) < 1.0 - 1e-6
    # Rate independence: c times faster fingertips, c times faster object, the same wrenches.
    fast = solve_instant(_sticking(s, n, speed=c)[0])
    np.testing.assert_array_equal(fast.states, base.states)
    np.testing.assert_allclose(fast.object_twist, c * V, atol=1e-9 * c * np.abs(V).max())
    np.testing.assert_allclose(fast.wrenches, base.wrenches, atol=1e-7)
    assert fast.max_residual() < 1e-8
    # Frame invariance: the turned problem's object velocity turns, the rest is unchanged.
    turned = solve_instant(_sticking(s, n, turn=turn)[0])
    R = rotation_2d(turn)
    np.testing.assert_array_equal(turned.states, base.states)
    scale = np.abs(V).max()
    np.testing.assert_allclose(turned.object_twist[:2], R @ V[:2], atol=1e-9 * scale)
    assert turned.object_twist[2] == pytest.approx(V[2], abs=1e-9 * scale)
    np.testing.assert_allclose(turned.wrenches, base.wrenches, atol=1e-7)
    assert turned.max_residual() < 1e-8


_PLANNERS: dict[str, CardPlanner] = {}


@settings(derandomize=True, max_examples=6, deadline=None)
@given(st.floats(-60.0, -15.0), st.booleans())
def test_every_plan_for_a_reachable_card_goal_passes_verify(degrees, warm):
    # Rotations between 15° and 60° clockwise are within the thesis' 77° reach; 10 knots keep
    # each solve short. The planner verifies before it returns: re-verify independently, with
    # the file's round trip, so a plan that slipped through would show here.
    planner = _PLANNERS.setdefault("card", CardPlanner(knots=10))
    theta = np.radians(degrees)
    plan = planner.plan(theta, warm=warm)
    assert plan.pose[-1, 2] == pytest.approx(theta, abs=1e-8)
    check = plan.verify()
    assert check.ok, check
    assert check.rotation_error < np.radians(0.1)
    assert check.contact_error < 0.2e-3
    assert np.all(np.abs(plan.contacts_body[..., 0]) <= planner.card.width / 2)
    assert np.all(np.abs(plan.contacts_body[..., 1]) <= planner.card.height / 2)
    with tempfile.TemporaryDirectory() as folder:
        again = load_plan(plan.save(Path(folder) / "plan.json"))
    assert again.verify().ok
