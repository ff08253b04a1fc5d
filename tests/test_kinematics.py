"""Grasp Jacobians against finite differences of rigid motion; contact frames."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from planner.exceptions import InputError
from planner.kinematics import (
    contact_frame,
    contact_weights,
    planar_grasp_jacobian,
    rotation_2d,
    spatial_grasp_jacobian,
)
from planner.surfaces import Ellipsoid


def skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def test_planar_jacobian_matches_finite_difference_of_a_rigid_motion(rng):
    n = 4
    points = rng.uniform(-0.03, 0.03, (n, 2))
    angles = rng.uniform(-np.pi, np.pi, n)
    ref = rng.uniform(-0.01, 0.01, 2)
    V = np.r_[rng.normal(0, 1e-2, 2), rng.normal(0, 0.5)]
    J = planar_grasp_jacobian(points, angles, ref)

    def material_points(t: float) -> np.ndarray:
        return ref + V[:2] * t + (points - ref) @ rotation_2d(V[2] * t).T

    h = 1e-6
    vel = (material_points(h) - material_points(-h)) / (2 * h)
    expected = np.concatenate([np.r_[rotation_2d(angles[i]).T @ vel[i], V[2]] for i in range(n)])
    np.testing.assert_allclose(J @ V, expected, rtol=1e-7, atol=1e-12)


def test_planar_jacobian_is_the_thesis_a1_a2():
    r, q = 0.015, 0.4
    # Card turned clockwise by q: contacts at (±r sin q, ±r cos q), frames at −q.
    J = planar_grasp_jacobian(
        [[r * np.sin(q), r * np.cos(q)], [-r * np.sin(q), -r * np.cos(q)]], [-q, -q]
    )
    c, s = np.cos(q), np.sin(q)
    # A.1/A.2 with v_h in the card's own frame, so rotate it to the world first.
    to_world = np.eye(3)
    to_world[:2, :2] = rotation_2d(-q)
    np.testing.assert_allclose(J[:3] @ to_world, [[1, 0, -r], [0, 1, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(J[3:] @ to_world, [[1, 0, r], [0, 1, 0], [0, 0, 1]], atol=1e-15)
    assert c**2 + s**2 == pytest.approx(1.0)


def test_spatial_jacobian_matches_finite_difference_of_a_rigid_motion(rng):
    body = Ellipsoid(0.03, 0.03, 0.05)
    points = body.point_at(rng.uniform(0.0, 0.045, 3), rng.uniform(-np.pi, np.pi, 3))
    frames = contact_frame(body.normal(points))
    ref = rng.uniform(-0.01, 0.01, 3)
    v, w = rng.normal(0, 1e-2, 3), rng.normal(0, 0.5, 3)
    J = spatial_grasp_jacobian(points, frames, ref)

    def material_points(t: float) -> np.ndarray:
        return ref + v * t + (points - ref) @ expm(skew(w) * t).T

    h = 1e-6
    vel = (material_points(h) - material_points(-h)) / (2 * h)
    expected = np.concatenate(
        [
            np.r_[frames[i][:, 0] @ vel[i], frames[i][:, 1] @ vel[i], frames[i][:, 2] @ w]
            for i in range(3)
        ]
    )
    np.testing.assert_allclose(J @ np.r_[v, w], expected, rtol=1e-7, atol=1e-12)


def test_batched_jacobians_equal_one_at_a_time(rng):
    points = rng.uniform(-0.03, 0.03, (5, 3, 2))
    angles = rng.uniform(-np.pi, np.pi, (5, 3))
    J = planar_grasp_jacobian(points, angles)
    for k in range(5):
        np.testing.assert_array_equal(J[k], planar_grasp_jacobian(points[k], angles[k]))


def test_contact_frames_on_the_ellipsoid(rng):
    body = Ellipsoid(0.03, 0.03, 0.05)
    points = body.point_at(rng.uniform(0.001, 0.049, 50), rng.uniform(-np.pi, np.pi, 50))
    assert np.all(body.contains(points, tol=1e-12))
    normals = body.normal(points)
    # Normal against a finite-difference gradient of F.
    h = 1e-7
    fd = np.stack(
        [(body.value(points + h * e) - body.value(points - h * e)) / (2 * h) for e in np.eye(3)], -1
    )
    np.testing.assert_allclose(normals, fd / np.linalg.norm(fd, axis=1, keepdims=True), atol=1e-7)
    R = contact_frame(normals)
    np.testing.assert_allclose(
        np.einsum("nki,nkj->nij", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-14
    )
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)
    np.testing.assert_allclose(R[..., 2], normals, atol=1e-15)
    np.testing.assert_allclose(R[:, 2, 0], 0.0, atol=1e-15)  # l is horizontal
    assert np.all(R[:, 2, 1] > 0)  # m points up the surface on the upper half
    # Angle α between m and z follows the meridian slope (thesis App. B.2).
    r = np.hypot(points[:, 0], points[:, 1])
    theta = np.arctan(0.03**2 * points[:, 2] / (0.05**2 * r))
    np.testing.assert_allclose(np.arccos(R[:, 2, 1]), theta, atol=1e-12)


def test_contact_frame_degenerate_reference_falls_back():
    R = contact_frame([0.0, 0.0, 2.0])
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(R[:, 2], [0, 0, 1])


def test_weights_are_thesis_a3():
    np.testing.assert_array_equal(contact_weights(0.015, 2), [1, 1, 0.015**2, 1, 1, 0.015**2])
    np.testing.assert_array_equal(contact_weights([1.0, 2.0]), [1, 1, 1, 1, 1, 4])


@pytest.mark.parametrize(
    ("call", "argument"),
    [
        (lambda: planar_grasp_jacobian([[0, 0]], [0, 0]), "frame_angles"),
        (lambda: planar_grasp_jacobian([0, 0, 0], [0]), "contact_points"),
        (lambda: planar_grasp_jacobian([[np.nan, 0]], [0]), "contact_points"),
        (lambda: spatial_grasp_jacobian([[0, 0, 1]], [2 * np.eye(3)]), "contact_frames"),
        (lambda: contact_frame([0, 0, 0]), "normal"),
        (lambda: contact_weights(-1.0, 2), "characteristic_length"),
        (lambda: contact_weights(0.01), "n_contacts"),
        (lambda: Ellipsoid(0.03, 0.03, 0.05).point_at(0.06, 0.0), "height"),
        (lambda: Ellipsoid(0.03, -1, 0.05), "b"),
    ],
)
def test_bad_input_names_the_argument(call, argument):
    with pytest.raises(InputError, match=argument):
        call()
