r"""Force-direction control of a planar object (the thesis' ch. 2 scheme).

Each finger keeps its tangential force along a given world direction ``e_i``; its
fingertip does not spin. At an instant, with the object's pose and the contact points
known:

1. **Limit surface + equilibrium fix the wrenches.** Every contact slides, so its wrench is
   on the ellipse, ``w_i = F_i (cos φ_i e_i, λ_i sin φ_i)`` with ``|φ_i| < π/2`` (the force
   points along ``+e_i``), and ``Σ J_iᵀ w_i + w_ext = 0`` fixes the angles ``φ_i``
   (Gauss–Newton, least squares, accepted only when the residual vanishes). These are 3
   equations in ``n`` angles: the answer is refused as not unique where their Jacobian
   ``∂r/∂φ`` has rank < ``n`` at the solution — always for ``n >= 4`` fingers (the card's two
   fingers along ±X give rank 2: its force-y row vanishes identically, which is fine).
2. **The flow rule fixes the slips.** ``s_i = κ'_i (cos φ_i e_i, sin φ_i / λ_i)`` with
   ``κ'_i >= 0``; the fingertip does not spin, so the spin slip is ``−ω`` and
   ``κ'_i = −λ_i ω / sin φ_i``.
3. **The RB/NRB criterion fixes the object's translation**, which neither equilibrium nor
   the flow rule determines: the object twist is the one whose fingertip velocities
   ``u_i = J_i V + s_i`` are smallest in the weighted norm of eq. A.3 — the weighted least
   squares of :mod:`planner.decomposition`. For the symmetric card it leaves the centre at rest.
4. **The fingertip speed sets the rate**: everything is linear in ``ω``, scaled so that the
   driving finger moves at the given speed.

Body-frame convention: the object twist ``V = (v_x, v_y, ω)`` is in the object's own
frame at its origin, contact frames are aligned with the object's axes, so the slip's
tangential part is the rate at which the contact point moves over the object.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from ._validation import finite_array, positive_scalar
from .exceptions import InputError, PlannerError
from .kinematics import contact_weights, planar_grasp_jacobian, rotation_2d

__all__ = ["ForceDirectionInstant", "directions_in_body", "solve_force_direction"]

_EDGE = np.pi / 2 - 1e-12  # |φ| < π/2: the tangential force points along +e_i


@dataclass(frozen=True)
class ForceDirectionInstant:
    """Solution of one force-direction-controlled instant (body frame, SI).

    Attributes:
        object_twist: ``(3,)`` ``(v_x, v_y, ω)`` of the object in its own frame [m/s, rad/s].
        fingertip_twists: ``(n, 3)`` fingertip twists, object frame axes (spin 0).
        slips: ``(n, 3)`` slip twists (fingertip relative to object).
        wrenches: ``(n, 3)`` wrenches of the fingers on the object, object-frame axes.
        angles: ``(n,)`` limit-surface angles ``φ_i`` [rad].
        equilibrium_residual: Largest equilibrium residual over ``F_max`` (or ``F_max·ℓ``).
    """

    object_twist: NDArray[np.float64]
    fingertip_twists: NDArray[np.float64]
    slips: NDArray[np.float64]
    wrenches: NDArray[np.float64]
    angles: NDArray[np.float64]
    equilibrium_residual: float


def solve_force_direction(
    contact_points: NDArray[np.float64],
    directions_body: NDArray[np.float64],
    force: NDArray[np.float64],
    lam: NDArray[np.float64],
    speed: float,
    *,
    external_wrench: NDArray[np.float64] | None = None,
    driving_finger: int = 0,
    angles_guess: NDArray[np.float64] | None = None,
) -> ForceDirectionInstant:
    """Solve one instant of force-direction control.

    Args:
        contact_points: ``(n, 2)`` contact points in the object frame [m].
        directions_body: ``(n, 2)`` force directions in the object frame (normalised here).
        force: ``(n,)`` ``μ f_n`` per finger [N].
        lam: ``(n,)`` λ per finger [m], > 0.
        speed: Speed of the driving finger's tip [m/s], > 0.
        external_wrench: ``(3,)`` other loads on the object, object frame [N, N·m].
        driving_finger: Index of the finger whose speed is ``speed``.
        angles_guess: Start for the limit-surface angles (the previous instant's).

    Raises:
        InputError: A bad argument (shape, NaN, a zero direction, ``force``, ``lam`` or
            ``speed`` not > 0, ``driving_finger`` out of range), or force directions that do
            not determine the motion (``directions_body``: the equilibrium's Jacobian with
            respect to the ``n`` angles has rank < ``n``, always so for ``n >= 4``).
        PlannerError: If no sliding equilibrium exists with these force directions.
    """
    c, e, F, L, wext, guess0 = _checked_inputs(
        contact_points, directions_body, force, lam, external_wrench, angles_guess
    )
    n = c.shape[0]
    speed = positive_scalar("speed", speed)
    if (
        isinstance(driving_finger, bool)
        or not isinstance(driving_finger, (int, np.integer))
        or not 0 <= driving_finger < n
    ):
        raise InputError("driving_finger", driving_finger, f"an integer finger index 0..{n - 1}")
    J = planar_grasp_jacobian(c, np.zeros(n))
    Jt = J.T.reshape(3, n, 3)  # Jt[:, i, :] = J_iᵀ
    length = float(max(np.linalg.norm(c, axis=1).max(), L.max()))
    scale = np.array([1.0, 1.0, 1.0 / length]) / F.max()

    # |f_i| = F_i cos φ_i is written F_i − 2F_i sin²(φ_i/2), and ΣF_i e_i is summed on its own:
    # near alignment (φ → 0) cos φ rounds to 1 and the force balance would lose the small
    # differences that keep the solution symmetric.
    base = np.einsum("kij,ij->k", Jt[:, :, :2], F[:, None] * e) + wext
    # Each finger's wrench moves along a fixed direction per unit of its deficit and of its
    # moment: the residual and its Jacobian are sums of those columns (no stacking per call).
    along_e = -np.einsum("kij,ij->ki", Jt[:, :, :2], e)  # (3, n): a unit force deficit
    along_m = Jt[:, :, 2]  # (3, n): a unit moment
    FL = F * L

    def wrenches(phi: NDArray[np.float64]) -> NDArray[np.float64]:
        mag = F - 2.0 * F * np.sin(phi / 2) ** 2
        return np.stack([mag * e[:, 0], mag * e[:, 1], F * L * np.sin(phi)], 1)

    def residual(phi: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        sin = np.sin(phi)
        deficit = 2.0 * F * np.sin(phi / 2) ** 2
        r = base + along_e @ deficit + along_m @ (FL * sin)
        d = along_e * (F * sin) + along_m * (FL * np.cos(phi))
        return r * scale, d * scale[:, None]

    phi, res = _gauss_newton(residual, np.zeros(n) if guess0 is None else guess0)
    if res > 1e-10 and guess0 is not None:
        phi, res = _gauss_newton(residual, np.zeros(n))
    if res > 1e-10:
        fit = least_squares(
            lambda p: residual(p)[0],
            np.zeros(n),
            jac=lambda p: residual(p)[1],
            bounds=(-np.pi / 2, np.pi / 2),
            xtol=1e-15,
            ftol=1e-15,
            gtol=1e-15,
        )
        phi, res = _gauss_newton(residual, fit.x)
    if res > 1e-10:
        raise PlannerError(
            f"no sliding equilibrium with the given force directions (residual {res:.3g}): the "
            "contacts cannot all slide with their forces along those directions"
        )
    # Uniqueness: the angles are n unknowns fixed by the 3 equilibrium equations. Where the
    # equations' Jacobian ∂r/∂φ has rank < n at the solution, the solution is not isolated
    # (n >= 4 fingers: always) and the force directions do not determine the motion.
    rank = int(np.linalg.matrix_rank(residual(phi)[1]))
    if rank < n:
        raise InputError(
            "directions_body",
            f"{n} force directions",
            f"force directions that determine the motion: {n} unknown limit-surface angles but "
            f"only {rank} independent equilibrium equations at the solution, so the sliding "
            "equilibrium (and the object's twist) is not unique",
        )
    w = wrenches(phi)
    # Slips per unit object spin (ω = 1): κ'_i = −λ_i / sin φ_i,
    # s_i = κ'_i (cos φ_i e_i, sin φ_i / λ_i).
    sin = np.sin(phi)
    if np.any(np.abs(sin) < 1e-300):
        raise PlannerError(
            "a finger transmits no moment: the object does not turn (fingers aligned)"
        )
    kap = -L / sin
    if not (np.all(kap > 0) or np.all(kap < 0)):
        raise PlannerError("the fingers' moments disagree in sign: no common sense of rotation")
    s1 = np.stack([kap * np.cos(phi) * e[:, 0], kap * np.cos(phi) * e[:, 1], -np.ones(n)], 1)
    # Translation by the RB/NRB criterion: least |u|_W over (v_x, v_y) with ω = 1.
    W = contact_weights(np.maximum(np.linalg.norm(c, axis=1), L))
    rot = J[:, 2] + s1.reshape(-1)
    A = J[:, :2] * np.sqrt(W)[:, None]
    v = np.linalg.lstsq(A, -(rot * np.sqrt(W)), rcond=None)[0]
    V1 = np.array([v[0], v[1], 1.0])
    u1 = (J @ V1).reshape(n, 3) + s1
    tip = float(np.hypot(u1[driving_finger, 0], u1[driving_finger, 1]))
    if not tip > 1e-12 * float(np.abs(u1[:, :2]).max()):
        raise PlannerError(
            f"the driving finger {driving_finger} does not move: its speed cannot set the rate"
        )
    omega = speed / tip * (1.0 if kap[0] > 0 else -1.0)
    return ForceDirectionInstant(V1 * omega, u1 * omega, s1 * omega, w, phi, res)


def _checked_inputs(
    contact_points: Any,
    directions_body: Any,
    force: Any,
    lam: Any,
    external_wrench: Any,
    angles_guess: Any,
) -> tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64] | None,
]:
    """Validate :func:`solve_force_direction`'s arrays; the directions come back unit."""
    c = finite_array("contact_points", contact_points, ndim=2, last_dim=2)
    n = c.shape[0]
    if n == 0:
        raise InputError("contact_points", "no contacts", "shape (n, 2) with n >= 1")
    e = _unit_directions("directions_body", directions_body, n)
    F = _per_finger("force", force, n)
    if np.any(F <= 0):
        raise InputError("force", F.tolist(), "μ f_n > 0 per finger (sliding contacts)")
    L = _per_finger("lam", lam, n)
    if np.any(L <= 0):
        raise InputError("lam", L.tolist(), "λ > 0 for force-direction control (soft fingers)")
    if external_wrench is None:
        wext = np.zeros(3)
    else:
        wext = finite_array("external_wrench", external_wrench)
        if wext.shape != (3,):
            raise InputError("external_wrench", f"array of shape {wext.shape}", "shape (3,)")
    guess = None
    if angles_guess is not None:
        guess = _per_finger("angles_guess", angles_guess, n)
    return c, e, F, L, wext, guess


def _per_finger(name: str, value: Any, n: int) -> NDArray[np.float64]:
    arr = finite_array(name, value)
    if arr.shape != (n,):
        raise InputError(name, f"array of shape {arr.shape}", f"shape ({n},): one per finger")
    return arr


def _unit_directions(name: str, value: Any, n: int) -> NDArray[np.float64]:
    """``(n, 2)`` directions, checked finite and non-zero, scaled to unit length."""
    e = finite_array(name, value, ndim=2, last_dim=2)
    if e.shape != (n, 2):
        raise InputError(name, f"array of shape {e.shape}", f"shape ({n}, 2): one per finger")
    big = np.abs(e).max(axis=1, keepdims=True)
    if np.any(big == 0):
        zero = np.flatnonzero(big[:, 0] == 0).tolist()
        raise InputError(name, f"zero-length direction(s) at {zero}", "non-zero directions")
    e = e / big  # scaled first, so that tiny directions do not underflow in the norm
    return np.asarray(e / np.linalg.norm(e, axis=1, keepdims=True))


def _gauss_newton(residual: Any, phi: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """Damped Gauss–Newton on the equilibrium residual over |φ| < π/2."""
    phi = np.clip(np.asarray(phi, dtype=float), -_EDGE, _EDGE)
    r, d = residual(phi)
    cost = float(r @ r)
    for _ in range(60):
        step = np.linalg.lstsq(d, -r, rcond=None)[0]
        t = 1.0
        while t > 1e-6:
            trial = np.clip(phi + t * step, -_EDGE, _EDGE)
            r_t, d_t = residual(trial)
            if float(r_t @ r_t) < cost or cost == 0.0:
                break
            t *= 0.5
        else:
            break
        moved = np.abs(trial - phi).max()
        phi, r, d, cost = trial, r_t, d_t, float(r_t @ r_t)
        if moved < 1e-15 or cost < 1e-30:
            break
    return phi, float(np.abs(r).max())


def directions_in_body(directions_world: NDArray[np.float64], theta: float) -> NDArray[np.float64]:
    """World force directions ``(n, 2)`` expressed in the object frame at angle ``theta`` [rad]."""
    return np.asarray(directions_world @ rotation_2d(theta))
