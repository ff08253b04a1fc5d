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


@pytest.mark.parametrize("q", [0.0, 0.4, 1.0, 1.3, -0.7])
def test_planar_jacobian_is_the_thesis_a1_a2(q):
    # Card turned clockwise by q: contacts at (±r sin q, ±r cos q), frame angles −q. J maps
    # the world-frame object twist to the contacts' local frames, which is A.1 / A.2.
    r = 0.015
    J = planar_grasp_jacobian(
        [[r * np.sin(q), r * np.cos(q)], [-r * np.sin(q), -r * np.cos(q)]], [-q, -q]
    )
    # Typed from the thesis as printed (App. A.1, eq. A.1 and A.2).
    a1 = [[np.cos(q), -np.sin(q), -r], [np.sin(q), np.cos(q), 0], [0, 0, 1]]
    a2 = [[np.cos(q), -np.sin(q), r], [np.sin(q), np.cos(q), 0], [0, 0, 1]]
    np.testing.assert_allclose(J[:3], a1, rtol=0, atol=1e-15)
    np.testing.assert_allclose(J[3:], a2, rtol=0, atol=1e-15)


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
    # A batch of reference points against one set of contacts, and one against a batch.
    refs = rng.uniform(-0.01, 0.01, (5, 2))
    J = planar_grasp_jacobian(points[0], angles[0], refs)
    assert J.shape == (5, 9, 3)
    for k in range(5):
        np.testing.assert_array_equal(J[k], planar_grasp_jacobian(points[0], angles[0], refs[k]))
    np.testing.assert_array_equal(
        planar_grasp_jacobian(points, angles, refs[0]),
        planar_grasp_jacobian(points, angles, np.broadcast_to(refs[0], (5, 2))),
    )


def test_batched_spatial_jacobians_broadcast_the_reference_point(rng):
    body = Ellipsoid(0.03, 0.03, 0.05)
    points = body.point_at(rng.uniform(0.0, 0.045, 3), rng.uniform(-np.pi, np.pi, 3))
    frames = contact_frame(body.normal(points))
    refs = rng.uniform(-0.01, 0.01, (4, 3))
    J = spatial_grasp_jacobian(points, frames, refs)
    assert J.shape == (4, 9, 6)
    for k in range(4):
        np.testing.assert_array_equal(J[k], spatial_grasp_jacobian(points, frames, refs[k]))


def test_point_at_broadcasts_height_against_azimuth():
    body = Ellipsoid(0.03, 0.03, 0.05)
    pts = body.point_at([[0.01], [0.02]], [0.0, 1.0, 2.0])
    assert pts.shape == (2, 3, 3)
    # x = r sin ψ, y = r cos ψ with r = a sqrt(1 − z²/c²) (thesis App. C.2).
    r = 0.03 * np.sqrt(1 - (0.02 / 0.05) ** 2)
    np.testing.assert_allclose(pts[1, 1], [r * np.sin(1.0), r * np.cos(1.0), 0.02], rtol=1e-15)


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
    # θ = atan((b²/c²) z/r), the elevation of the normal above the horizontal (thesis App.
    # B.2), is the angle between m and z; α = 90° − θ is the angle between n and z.
    r = np.hypot(points[:, 0], points[:, 1])
    theta = np.arctan(0.03**2 * points[:, 2] / (0.05**2 * r))
    np.testing.assert_allclose(np.arccos(R[:, 2, 1]), theta, atol=1e-12)
    np.testing.assert_allclose(np.arccos(R[:, 2, 2]), np.pi / 2 - theta, atol=1e-12)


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
        (lambda: Ellipsoid(0.03, 0.03, 0.05).point_at([0.01, 0.02], [0, 1, 2]), "height, azimuth"),
        (lambda: Ellipsoid(0.03, 0.03, 0.05).contains([0, 0, 0.05], tol=-1), "tol"),
        (lambda: Ellipsoid(0.03, 0.03, 0.05).contains([0, 0, 0.05], tol=np.nan), "tol"),
        (
            lambda: planar_grasp_jacobian(np.zeros((4, 2, 2)), np.zeros((4, 2)), np.zeros((3, 2))),
            "reference_point",
        ),
        (
            lambda: spatial_grasp_jacobian(
                np.zeros((4, 1, 3)), np.broadcast_to(np.eye(3), (4, 1, 3, 3)), np.zeros((3, 3))
            ),
            "reference_point",
        ),
        (lambda: Ellipsoid(0.03, -1, 0.05), "b"),
    ],
)
def test_bad_input_names_the_argument(call, argument):
    with pytest.raises(InputError, match=argument):
        call()


def test_cross_is_numpys_with_broadcasting():
    # The entry-by-entry product the contact frames and spatial Jacobians use.
    from planner.kinematics import cross

    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(4, 1, 3)), rng.normal(size=(5, 3))
    np.testing.assert_allclose(cross(a, b), np.cross(a, b), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(cross([1.0, 0, 0], [0, 1.0, 0]), [0.0, 0.0, 1.0])
