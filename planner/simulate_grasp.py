"""Simulate a user's planar grasp (:class:`~planner.grasp.PlanarGrasp`) over time.

The grasp's fingers, support and load become the motion-controlled instants of
:func:`planner.simulate.simulate_planar_motion`; the motion ends when a contact reaches the
outline's edge (:mod:`planner.shapes`) or at the end of its duration.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validation import positive_scalar
from .exceptions import InputError
from .grasp import PlanarGrasp
from .simulate import simulate_planar_motion
from .trajectory import PlanarTrajectory

__all__ = ["simulate_grasp"]


def simulate_grasp(
    grasp: PlanarGrasp,
    duration: float,
    *,
    mode: str = "converged",
    dt: float = 0.01,
    rtol: float = 1e-10,
) -> PlanarTrajectory:
    """Simulate ``grasp`` under its fingertips' prescribed motions.

    Args:
        grasp: The object, fingers, support and load.
        duration: Length of the motion [s], > 0.
        mode: ``"converged"`` (adaptive, error-controlled) or ``"thesis"`` (explicit Euler
            with step ``dt``).
        dt: Euler step [s] (thesis mode only).
        rtol: Relative tolerance of the adaptive integrator, in (0, 1).

    Returns:
        The trajectory; its ``problem`` holds the grasp's name and outline (for plots) and
        its ``lam`` the fingers' λ at their normal forces.

    Raises:
        InputError: A bad argument (named).
        LoadNotHeldError: If at some instant the contacts cannot hold the load (with the time).
    """
    if not isinstance(grasp, PlanarGrasp):
        raise InputError("grasp", type(grasp).__name__, "a PlanarGrasp")
    duration = positive_scalar("duration", duration)
    fingers = grasp.fingers
    if all(f.motion.is_constant for f in fingers):
        twists = grasp.fingertip_twists(0.0)
        velocity: Any = twists[:, :2].copy()
        spin: Any = twists[:, 2].copy()
    else:

        def velocity(t: float) -> NDArray[np.float64]:
            return grasp.fingertip_twists(t)[:, :2]

        def spin(t: float) -> NDArray[np.float64]:
            return grasp.fingertip_twists(t)[:, 2]

    support = grasp.support
    extra: dict[str, Any] = {}
    if support is not None:
        extra = {
            "support": (support.mu, grasp.support_load, support.radius),
            "support_center": tuple(support.center),
            "support_lam": support.lam,
        }
    wext = grasp.external_wrench
    return simulate_planar_motion(
        contacts_body=grasp.contacts,
        fingertip_velocity=velocity,
        fingertip_spin=spin,
        mu=grasp.mu,
        fn=grasp.fn,
        lam=grasp.lam,
        duration=duration,
        pose=tuple(grasp.pose),
        external_wrench_world=wext if wext.any() else None,
        shape=grasp.shape,
        mode=mode,
        dt=dt,
        rtol=rtol,
        problem={"name": grasp.name or "grasp", "shape": grasp.shape.to_dict()},
        **extra,
    )
