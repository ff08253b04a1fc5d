"""A spatial grasp's contact geometry as one CasADi function of its state.

From the contact points (object frame) and the object's orientation it gives each contact's
frame ``[l m n]`` (:func:`planner.kinematics.contact_frame`'s convention: ``n = ∇F/|∇F|``,
``l = (e_z × n)/|e_z × n|`` horizontal, ``m = n × l``), the soft-finger grasp Jacobian
(:func:`planner.kinematics.spatial_grasp_jacobian`'s rows, a support's contact last) and
the load on the object but the support's normal force: the fingers' pushes ``−f_n n`` with
their moments, the weight and the external wrench, in the object frame. One generated
function call replaces some forty numpy calls per simulator stage; the numpy functions it
restates are the reference it is tested against.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .kinematics import contact_frame

__all__ = ["GraspGeometry", "geometry_expressions"]


def _unit(v: ca.SX) -> ca.SX:
    return v / ca.norm_2(v)


def _rotate_inverse(q: ca.SX, v: ca.SX) -> ca.SX:
    """``Rᵀ v`` for the unit quaternion ``q = (w, x, y, z)``: world to object frame."""
    w, u = q[0], q[1:4]
    return v + 2.0 * ca.cross(u, ca.cross(u, v) - w * v)


def geometry_expressions(
    grasp: Any, points: ca.SX, q: ca.SX, length: float = 1.0
) -> tuple[list[ca.SX], ca.SX, ca.SX]:
    """The frames, the Jacobian and the load but the support's normal force of ``grasp`` at
    the contact points ``points`` ``(3, n)`` and the quaternion ``q`` (symbols or numbers),
    as CasADi expressions: what :class:`GraspGeometry` evaluates and what the spatial plan NLP
    (:mod:`planner.spatial_grasp_nlp`) is built on.

    ``length`` is the unit of ``points`` per metre (1e3: millimetres); the moments of the
    load are then in N·(that unit).
    """
    n = grasp.n_fingers
    q_unit = q / ca.norm_2(q)
    x = ca.SX.sym("x", 3)
    value = grasp.solid.value_expr(x / length)
    gradient = ca.Function("gradient", [x], [ca.gradient(value, x)])
    ez, ex = ca.SX([0.0, 0.0, 1.0]), ca.SX([1.0, 0.0, 0.0])
    rows, frames = [], []
    force, moment = ca.SX.zeros(3), ca.SX.zeros(3)
    for i in range(n):
        c = points[:, i]
        nrm = _unit(gradient(c))
        side = ca.cross(ez, nrm)
        # Where n is vertical, e_x × n, as contact_frame does.
        side = ca.if_else(ca.norm_2(side) < 1e-9, ca.cross(ex, nrm), side)
        l = _unit(side)
        m = ca.cross(nrm, l)
        frames.append(ca.horzcat(l, m, nrm))
        rows += [
            ca.horzcat(l.T, ca.cross(c, l).T),
            ca.horzcat(m.T, ca.cross(c, m).T),
            ca.horzcat(ca.SX.zeros(1, 3), nrm.T),
        ]
        push = -float(grasp.fingers[i].fn) * nrm
        force += push
        moment += ca.cross(c, push)
    if grasp.mass:
        weight = _rotate_inverse(q_unit, ca.SX([0.0, 0.0, -grasp.weight]))
        force += weight
        moment += ca.cross(ca.SX(grasp.center_of_mass * length), weight)
    wext = grasp.external_wrench
    if np.any(wext):
        force += _rotate_inverse(q_unit, ca.SX(wext[:3]))
        moment += _rotate_inverse(q_unit, ca.SX(wext[3:] * length))
    if grasp.support is not None:
        base = ca.SX(grasp.support.point * length)
        # The support's frame: contact_frame's for the normal −e_z (out of the base).
        frame = contact_frame(np.array([0.0, 0.0, -1.0]))
        bl, bm, bn = (ca.SX(frame[:, j]) for j in range(3))
        rows += [
            ca.horzcat(bl.T, ca.cross(base, bl).T),
            ca.horzcat(bm.T, ca.cross(base, bm).T),
            ca.horzcat(ca.SX.zeros(1, 3), bn.T),
        ]
    return frames, ca.vertcat(*rows), ca.vertcat(force, moment)


class GraspGeometry:
    """The generated geometry of one spatial grasp (its solid, fingers and support).

    Call it with the state's contact points ``(n, 3)`` [m] and quaternion ``(4,)``: it
    returns the frames ``(n, 3, 3)``, the Jacobian ``(3(n + s), 6)`` (``s`` = 1 with a
    support) and the load ``(6,)`` [N, N·m] without the support's normal force.
    """

    def __init__(self, grasp: Any) -> None:
        n = grasp.n_fingers
        self.n = n
        points = ca.SX.sym("c", 3, n)
        q = ca.SX.sym("q", 4)
        frames, J, load = geometry_expressions(grasp, points, q)
        self._fn = ca.Function(
            "grasp_geometry",
            [points, q],
            [ca.vertcat(*[ca.reshape(f, 9, 1) for f in frames]), J, load],
        )

    def __call__(
        self, points: NDArray[np.float64], quaternion: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        frames, J, load = self._fn(points.T, quaternion)
        # CasADi reshapes column-major: each 9-block is [l; m; n] as columns.
        f = frames.full().reshape(self.n, 3, 3).transpose(0, 2, 1)
        return f, J.full(), load.full().ravel()
