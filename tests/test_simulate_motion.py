"""Planar finite motion under motion control (fingertip velocities given)."""

from __future__ import annotations

import numpy as np
import pytest

from planner.exceptions import LoadNotHeldError
from planner.friction import ContactState
from planner.kinematics import rotation_2d
from planner.simulate import simulate_planar_motion

C0 = np.array([[0.0, 0.015], [0.0, -0.015]])
PARAMS = {"mu": [0.38, 0.38], "fn": [1.0, 1.0], "lam": [0.0065, 0.0065]}


def test_rigid_grasp_moves_the_object_without_slip():
    # Fingertips that translate and spin as if glued to a card turning at 0.2 rad/s about a
    # point p and drifting at (1, 2) mm/s: the card follows exactly, nothing slips.
    omega, drift, p = 0.2, np.array([1e-3, 2e-3]), np.array([0.004, -0.002])

    def velocity(t: float) -> np.ndarray:
        centre = p + drift * t
        points = centre + (C0 - p) @ rotation_2d(omega * t).T
        return drift + omega * np.stack([-(points[:, 1] - centre[1]), points[:, 0] - centre[0]], 1)

    tr = simulate_planar_motion(
        contacts_body=C0,
        fingertip_velocity=velocity,
        duration=2.0,
        fingertip_spin=[omega, omega],
        **PARAMS,
    )
    assert np.all(tr.states == ContactState.STICK)
    np.testing.assert_allclose(
        tr.contacts_body, np.broadcast_to(C0, tr.contacts_body.shape), atol=1e-12
    )
    assert tr.rotation[-1] == pytest.approx(omega * 2.0, rel=1e-9)
    expected_origin = p + drift * 2.0 + (-p) @ rotation_2d(omega * 2.0).T
    np.testing.assert_allclose(tr.pose[-1, :2], expected_origin, atol=1e-12)
    assert tr.max_residual() < 1e-8


def test_pushing_fingers_turn_and_slide_the_card_physically():
    v = np.array([[0.003, 0.0], [-0.003, 0.0]])
    tr = simulate_planar_motion(contacts_body=C0, fingertip_velocity=v, duration=5.0, **PARAMS)
    assert tr.rotation[-1] < -0.3  # pushing the top right and the bottom left turns it clockwise
    assert np.all(tr.states[1:] == ContactState.SLIDE)
    assert tr.max_residual() < 1e-8
    # Mirror symmetry of the grasp: the centre stays, the contacts stay opposite.
    np.testing.assert_allclose(tr.pose[:, :2], 0.0, atol=1e-14)
    np.testing.assert_allclose(tr.contacts_body[:, 0], -tr.contacts_body[:, 1], atol=1e-14)


def test_rate_independence_under_motion_control():
    v = np.array([[0.003, 0.001], [-0.003, 0.0005]])
    slow = simulate_planar_motion(contacts_body=C0, fingertip_velocity=v, duration=4.0, **PARAMS)
    fast = simulate_planar_motion(
        contacts_body=C0, fingertip_velocity=4 * v, duration=1.0, **PARAMS
    )
    np.testing.assert_allclose(fast.pose[-1], slow.pose[-1], atol=1e-10)
    np.testing.assert_allclose(fast.contacts_body[-1], slow.contacts_body[-1], atol=1e-12)


def test_converged_and_euler_agree_as_the_step_shrinks():
    v = np.array([[0.003, 0.0], [-0.003, 0.0]])
    ref = simulate_planar_motion(contacts_body=C0, fingertip_velocity=v, duration=3.0, **PARAMS)
    errors = [
        abs(
            simulate_planar_motion(
                contacts_body=C0, fingertip_velocity=v, duration=3.0, mode="thesis", dt=dt, **PARAMS
            ).rotation[-1]
            - ref.rotation[-1]
        )
        for dt in (0.2, 0.1, 0.05)
    ]
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 1.6) & (ratios < 2.5))


def test_a_load_beyond_the_limit_surfaces_is_reported_with_the_instant():
    with pytest.raises(LoadNotHeldError, match=r"t = 0"):
        simulate_planar_motion(
            contacts_body=C0,
            fingertip_velocity=np.zeros((2, 2)),
            duration=1.0,
            external_wrench_world=[1.0, 0.0, 0.0],
            **PARAMS,
        )


def test_the_edge_ends_the_motion():
    v = np.array([[0.0, 0.003], [0.0, -0.003]])  # pull the fingers apart along y
    tr = simulate_planar_motion(
        contacts_body=C0, fingertip_velocity=v, duration=10.0, half_extent=(0.018, 0.024), **PARAMS
    )
    assert tr.termination == "contact reached the edge"
    assert np.abs(tr.contacts_body[-1, :, 1]).max() == pytest.approx(0.024, abs=1e-12)
