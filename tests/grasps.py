"""Random grasps for tests (seeded by the caller's generator)."""

from __future__ import annotations

import numpy as np

from planner.kinematics import (
    contact_frame,
    contact_weights,
    planar_grasp_jacobian,
    spatial_grasp_jacobian,
)
from planner.surfaces import Ellipsoid


def random_planar_grasp(rng: np.random.Generator, n: int):
    """(J, v, W) for n face contacts on a planar object, lengths in m, speeds in m/s."""
    points = rng.uniform(-0.03, 0.03, (n, 2))
    angles = rng.uniform(-np.pi, np.pi, n)
    ref = rng.uniform(-0.01, 0.01, 2)
    J = planar_grasp_jacobian(points, angles, ref)
    v = np.concatenate([np.r_[rng.normal(0, 3e-3, 2), rng.normal(0, 0.1)] for _ in range(n)])
    W = contact_weights(rng.uniform(0.005, 0.03, n))
    return J, v, W


def random_spatial_grasp(rng: np.random.Generator, n: int):
    """(J, v, W) for n soft contacts on the thesis' ellipsoid (SI)."""
    body = Ellipsoid(0.03, 0.03, 0.05)
    z = rng.uniform(0.005, 0.045, n)
    psi = rng.uniform(-np.pi, np.pi, n)
    points = body.point_at(z, psi)
    frames = contact_frame(body.normal(points))
    J = spatial_grasp_jacobian(points, frames, rng.uniform(-0.01, 0.01, 3))
    v = np.concatenate([np.r_[rng.normal(0, 3e-3, 2), rng.normal(0, 0.1)] for _ in range(n)])
    W = contact_weights(0.02, n)
    return J, v, W
