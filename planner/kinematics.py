r"""Contact frames, grasp Jacobians and the weighting matrices of the RB/NRB split.

Frames and signs, stated once for the package:

- **World frame.** Planar problems live in the world ``xy`` plane with ``z`` up; angles and
  spins are counter-clockwise (about ``+z``) positive. Spatial problems use a right-handed
  world frame.
- **Object twist** ``V``: planar ``(v_x, v_y, ω)`` [m/s, m/s, rad/s]; spatial
  ``(v_x, v_y, v_z, ω_x, ω_y, ω_z)``. ``v`` is the velocity of the object's *reference point*
  ``p`` (an argument, default the origin), all components in the world frame.
- **Contact frame** ``(l, m, n)``: origin at the contact point, ``n`` the object's *outward*
  surface normal (the finger pushes along ``-n``), ``l, m`` spanning the tangent plane,
  right-handed. A planar object is touched on its face (the thesis' card), so ``n = +z``
  and the frame is ``l, m`` rotated by the frame angle ``φ`` from the world ``x, y``.
- **Contact twist** ``(u_l, u_m, ω_n)``: a velocity in the tangent plane [m/s] and a spin
  about ``n`` [rad/s], in the contact frame. The grasp Jacobian ``J`` maps an object twist to
  the contact twists of the object's material points at the contacts, i.e. to what each
  fingertip's twist would be if it were glued to the object (thesis eq. A.1–A.2).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import finite_array, positive_array
from .exceptions import InputError

__all__ = [
    "contact_frame",
    "contact_weights",
    "cross",
    "nrb_characteristic_length",
    "planar_grasp_jacobian",
    "rotation_2d",
    "spatial_grasp_jacobian",
]


def rotation_2d(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices for counter-clockwise angles [rad]; shape ``(..., 2, 2)``."""
    a = finite_array("angle", angle)
    c, s = np.cos(a), np.sin(a)
    out = np.empty((*a.shape, 2, 2))  # filled in place: stacking cost more than the trig
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1] = c, -s, s, c
    return out


def planar_grasp_jacobian(
    contact_points: ArrayLike,
    frame_angles: ArrayLike,
    reference_point: ArrayLike = (0.0, 0.0),
) -> NDArray[np.float64]:
    r"""Grasp Jacobian of a planar object touched on its face by ``n`` soft fingers.

    Row block ``i`` is

    .. math::

        J_i = \begin{bmatrix} R(φ_i)^T & R(φ_i)^T \begin{bmatrix} -(c_{iy}-p_y) \\
        c_{ix}-p_x \end{bmatrix} \\ 0\ 0 & 1 \end{bmatrix},

    the thesis' eq. A.1–A.2 for two fingers.

    Args:
        contact_points: ``(..., n, 2)`` contact points ``c_i`` in the world frame [m].
        frame_angles: ``(..., n)`` angles ``φ_i`` of the contact frames' ``l`` axes from the
            world ``x`` axis [rad].
        reference_point: ``(..., 2)`` the point ``p`` whose velocity the object twist gives [m];
            its leading axes broadcast against those of ``contact_points``.

    Returns:
        ``(..., 3n, 3)`` Jacobian; leading axes broadcast (one Jacobian per step of a motion).

    Raises:
        InputError: If an array has the wrong shape or non-finite entries, or the leading axes
            of ``reference_point`` and ``contact_points`` do not broadcast.
    """
    c = finite_array("contact_points", contact_points, last_dim=2)
    if c.ndim < 2:
        raise InputError("contact_points", f"array of shape {c.shape}", "shape (..., n, 2)")
    phi = finite_array("frame_angles", frame_angles)
    p = finite_array("reference_point", reference_point, last_dim=2)
    if phi.shape != c.shape[:-1]:
        raise InputError(
            "frame_angles",
            f"array of shape {phi.shape}",
            f"shape {c.shape[:-1]} (one angle per contact point)",
        )
    _leading_shape(c, p)  # the leading axes must broadcast
    return _planar_jacobian(c - p[..., None, :], np.cos(phi), np.sin(phi))


def _planar_jacobian(
    r: NDArray[np.float64], cos: NDArray[np.float64] | float, sin: NDArray[np.float64] | float
) -> NDArray[np.float64]:
    """:func:`planar_grasp_jacobian` of checked arrays: contact points ``r`` ``(..., n, 2)``
    relative to the reference point [m], ``cos φ_i`` and ``sin φ_i`` broadcasting to
    ``(..., n)`` (the simulator's stages: thousands of Jacobians a motion)."""
    n = r.shape[-2]
    if isinstance(cos, float) and isinstance(sin, float):  # one frame angle for all (cheaper)
        lead = r.shape[:-2]
    else:
        lead = np.broadcast_shapes(r.shape[:-1], np.shape(cos))[:-1]
    # Row block i: [R(φ)ᵀ, R(φ)ᵀ (ẑ × r)] over [0 0 1], with ẑ × r = (−r_y, r_x), written
    # entry by entry (the products of small stacked matrices cost more than the arithmetic).
    J = np.zeros((*lead, n, 3, 3))
    J[..., 0, 0], J[..., 0, 1] = cos, sin
    J[..., 1, 0], J[..., 1, 1] = -sin, cos
    J[..., 0, 2] = -cos * r[..., 1] + sin * r[..., 0]
    J[..., 1, 2] = sin * r[..., 1] + cos * r[..., 0]
    J[..., 2, 2] = 1.0
    return J.reshape(*lead, 3 * n, 3)


def _leading_shape(c: NDArray[np.float64], p: NDArray[np.float64]) -> tuple[int, ...]:
    """Broadcast of the leading axes of contact points ``(..., n, d)`` and a point ``(..., d)``."""
    try:
        return np.broadcast_shapes(c.shape[:-2], p.shape[:-1])
    except ValueError as exc:
        raise InputError(
            "reference_point",
            f"array of shape {p.shape}",
            f"shape (..., {p.shape[-1]}) whose leading axes broadcast with those of the "
            f"contact points {c.shape[:-2]} (contact_points of shape {c.shape})",
        ) from exc


def cross(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """``a × b`` of ``(..., 3)`` vectors, broadcast: ``np.cross`` without its axis handling,
    which cost more than the products on the three-vectors of a simulation's instants."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], -1)


def contact_frame(normal: ArrayLike, reference: ArrayLike = (0.0, 0.0, 1.0)) -> NDArray[np.float64]:
    r"""Contact frame ``[l m n]`` (as columns) from an outward surface normal.

    ``l = (r × n)/|r × n|`` is horizontal for the default reference ``r = +z``, and
    ``m = n × l`` points up the surface (for an ellipsoid: along the meridian towards the
    pole). Where ``n`` is parallel to ``r`` the world ``x`` axis is used as reference instead.

    On the thesis' hemi-ellipsoid (ch. 3, App. B.2), with the normal's elevation above the
    horizontal ``θ = atan((b²/c²) z/y)`` (B.2, contact in the ``YZ`` plane) and
    ``α = 90° − θ``: ``m`` makes the angle ``θ`` with ``z``, and ``α`` is the angle between
    the normal ``n`` and ``z`` (equivalently, between ``m`` and the horizontal), as in eq. 3.4
    (``f_n1 = −f_n (0, sin α, cos α)``; at the equator ``α = 90°`` and the normal force is
    horizontal). The thesis' nomenclature line "α: angle between axes m_i and Z" contradicts
    its own B.2 and eq. 3.4.

    Args:
        normal: ``(..., 3)`` outward normals (any nonzero length).
        reference: ``(3,)`` reference direction fixing the frame's rotation about ``n``.

    Returns:
        ``(..., 3, 3)`` rotation matrices whose columns are ``l, m, n`` in the world frame.
    """
    nv = finite_array("normal", normal, last_dim=3)
    ref = finite_array("reference", reference, last_dim=3, ndim=1)
    # Scaled by the largest component first: |n|² of a huge normal would overflow to inf.
    big = np.max(np.abs(nv), axis=-1, keepdims=True)
    if np.any(big == 0.0):
        raise InputError("normal", "a zero vector", "nonzero normals")
    ref_big = float(np.max(np.abs(ref)))
    if ref_big == 0.0:
        raise InputError("reference", reference, "a nonzero direction")
    n = _unit(nv / big)
    ref = _unit(ref / ref_big)
    l = cross(ref, n)
    degenerate = _length(l) < 1e-9
    if np.any(degenerate):
        l = np.where(degenerate[..., None], cross(np.array([1.0, 0.0, 0.0]), n), l)
        still = _length(l) < 1e-9
        l = np.where(still[..., None], cross(np.array([0.0, 1.0, 0.0]), n), l)
    l = _unit(l)
    m = cross(n, l)
    return np.stack([l, m, n], -1)


def _length(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """``|v|`` over the last axis (of moderate entries: no overflow guard)."""
    return np.sqrt((v * v).sum(axis=-1))


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    return v / _length(v)[..., None]


def spatial_grasp_jacobian(
    contact_points: ArrayLike,
    contact_frames: ArrayLike,
    reference_point: ArrayLike = (0.0, 0.0, 0.0),
) -> NDArray[np.float64]:
    r"""Soft-finger grasp Jacobian of a spatial object.

    Row block ``i`` maps ``V = (v, ω)`` to ``(lᵀu, mᵀu, nᵀω)`` with
    ``u = v + ω × (c_i − p)``: the tangential velocity and the spin about the normal of the
    object's material point at contact ``i``. The normal velocity (zero while the contact
    holds) is not a row.

    Args:
        contact_points: ``(..., n, 3)`` contact points in the world frame [m].
        contact_frames: ``(..., n, 3, 3)`` frames with columns ``l, m, n`` (see
            :func:`contact_frame`); must be rotation matrices.
        reference_point: ``(..., 3)`` the point whose velocity the object twist gives [m];
            its leading axes broadcast against those of ``contact_points``.

    Returns:
        ``(..., 3n, 6)`` Jacobian; leading axes broadcast.

    Raises:
        InputError: If an array has the wrong shape or non-finite entries, a frame is not a
            rotation, or the leading axes of ``reference_point`` and ``contact_points`` do not
            broadcast.
    """
    c = finite_array("contact_points", contact_points, last_dim=3)
    if c.ndim < 2:
        raise InputError("contact_points", f"array of shape {c.shape}", "shape (..., n, 3)")
    R = finite_array("contact_frames", contact_frames)
    if R.shape != (*c.shape, 3):
        raise InputError(
            "contact_frames",
            f"array of shape {R.shape}",
            f"shape {(*c.shape, 3)} (one 3x3 frame per contact point)",
        )
    orth = np.einsum("...ki,...kj->...ij", R, R) - np.eye(3)
    if np.any(np.abs(orth) > 1e-9) or np.any(np.linalg.det(R) < 0.0):
        raise InputError(
            "contact_frames",
            "matrices that are not rotations",
            "orthonormal right-handed frames [l m n] as columns",
        )
    p = finite_array("reference_point", reference_point, last_dim=3)
    lead = _leading_shape(c, p)
    n = c.shape[-2]
    r = c - p[..., None, :]
    R = np.broadcast_to(R, (*lead, n, 3, 3))
    l, m, nrm = R[..., 0], R[..., 1], R[..., 2]
    J = np.zeros((*lead, n, 3, 6))
    # u = v + ω × r, so eᵀu = eᵀv + (r × e)ᵀω.
    J[..., 0, :3] = l
    J[..., 0, 3:] = cross(r, l)
    J[..., 1, :3] = m
    J[..., 1, 3:] = cross(r, m)
    J[..., 2, 3:] = nrm
    return J.reshape(*lead, 3 * n, 6)


def nrb_characteristic_length(contacts_body: ArrayLike, lam: ArrayLike) -> NDArray[np.float64]:
    """The plan objective's length per contact, ``r_i = max(|c_i|, λ_i)`` [m] (``(n,)``): the
    spin weight of the NRB norm (:func:`contact_weights`), taken at the motion's start.

    Args:
        contacts_body: ``(n, 2)`` contact points in the object frame [m].
        lam: ``(n,)`` λ [m] per contact.
    """
    c = finite_array("contacts_body", contacts_body)
    return np.asarray(np.maximum(np.linalg.norm(c, axis=-1), finite_array("lam", lam)))


def contact_weights(
    characteristic_length: ArrayLike, n_contacts: int | None = None
) -> NDArray[np.float64]:
    r"""Diagonal weights of the RB/NRB norm, ``diag(1, 1, r²)`` per contact (thesis eq. A.3).

    The weight ``r²`` [m²] on the spin makes ``uᵀWu`` a squared speed [m²/s²], so
    translation and spin compare in one norm.

    Args:
        characteristic_length: ``r`` [m] > 0, one for all contacts or ``(n,)``, one per contact.
        n_contacts: Number of contacts when ``characteristic_length`` is a scalar.

    Returns:
        ``(3n,)`` diagonal of ``W`` (pass it, or ``np.diag`` of it, as ``weights``).
    """
    r = positive_array("characteristic_length", characteristic_length)
    if r.ndim == 0:
        if (
            n_contacts is None
            or isinstance(n_contacts, bool)
            or not isinstance(n_contacts, int)
            or n_contacts < 1
        ):
            raise InputError(
                "n_contacts", n_contacts, "a positive integer when the length is a scalar"
            )
        r = np.full(n_contacts, float(r))
    elif r.ndim != 1 or (n_contacts is not None and r.shape[0] != n_contacts):
        raise InputError(
            "characteristic_length",
            f"array of shape {r.shape}",
            "a scalar or one length per contact",
        )
    with np.errstate(over="ignore", under="ignore"):
        squared = r**2
    if not np.all(np.isfinite(squared) & (squared > 0.0)):
        raise InputError(
            "characteristic_length", r.tolist()[:4], "lengths [m] whose squares are finite and > 0"
        )
    w = np.ones((r.shape[0], 3))
    w[:, 2] = squared
    return w.reshape(-1)
