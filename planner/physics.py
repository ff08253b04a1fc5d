r"""The quasistatic contact conditions, written once as CasADi expressions.

The same functions serve the instantaneous solvers (:mod:`planner.quasistatic`), the
residual checks of trajectories, and the planner's NLP over a horizon. They work on CasADi
symbols (``SX``/``MX``) and on numbers (``DM`` or numpy arrays).

Per contact, with slip ``s = (s_x, s_y, s_ω)`` (finger relative to object), wrench
``w = (f_x, f_y, m_n)`` (finger on object, contact frame), flow multiplier ``κ >= 0``,
``F = μ f_n`` [N] and ``λ`` [m] (see :mod:`planner.friction.elliptic`):

- **limit surface** ``g = F² − |f|² − m²/λ² >= 0`` [N²] (λ is a parameter, never a variable,
  so the division is by a constant; for the hard finger, λ = 0, the margin is ``F² − |f|²``
  and the moment must vanish, see :func:`hard_finger_moment`);
- **flow rule** ``s_t − κ f = 0`` and ``λ² s_ω − κ m = 0`` (the slip is normal to the
  surface at ``w``; κ has units [m/(N·s)]);
- **complementarity** ``κ·g = 0``: a contact either sticks (``κ = 0``, so ``s = 0``) or
  slides on the surface (``g = 0``).

Compatibility ``u = J V + s`` (fingertip twist = object material twist + slip) and
equilibrium ``Jᵀ w + w_ext = 0`` use the grasp Jacobian of :mod:`planner.kinematics`.
The dissipation ``D(s) = F·sqrt(|s_t|² + λ² s_ω²)`` is the support function of the
surface (the largest :func:`power` ``wᵀs`` of a wrench inside it); its smoothed form
``F·sqrt(|s_t|² + λ² s_ω² + ε²)`` is what the minimum-dissipation solver minimises. The
conditions above are also the KKT conditions of the dual, *maximum-power* problem: maximise
``Σ w_iᵀ s_i`` at the prescribed twist over wrenches inside their limit surfaces and in
equilibrium, the object twist being the equilibrium's multiplier and ``κ_i`` the limit
surfaces' (what the complementarity solver solves).
"""

from __future__ import annotations

from typing import Any

import casadi as ca

__all__ = [
    "complementarity",
    "dissipation",
    "equilibrium_residual",
    "flow_residual",
    "flow_wrench",
    "hard_finger_moment",
    "limit_margin",
    "power",
    "slip_from_compatibility",
]

Expr = Any  # a CasADi SX/MX/DM expression or a numpy array


def _t(s: Expr) -> tuple[Expr, Expr, Expr]:
    return s[0], s[1], s[2]


def limit_margin(w: Expr, force: Expr, lam: float) -> Expr:
    """``F² − f_x² − f_y² − m_n²/λ²`` [N²]: >= 0 inside or on the limit surface.

    For ``λ = 0`` (hard finger) it is ``F² − f_x² − f_y²``; the moment is then constrained
    separately to zero (:func:`hard_finger_moment`).

    Args:
        w: Contact wrench ``(f_x [N], f_y [N], m_n [N·m])``.
        force: ``F = μ f_n`` [N].
        lam: ``λ`` [m], a number >= 0.
    """
    fx, fy, mn = _t(w)
    margin = force**2 - fx**2 - fy**2
    return margin - mn**2 / lam**2 if float(lam) > 0 else margin


def hard_finger_moment(w: Expr) -> Expr:
    """``m_n`` [N·m]: must be zero on a hard finger (λ = 0), which transmits no moment."""
    return _t(w)[2]


def flow_residual(s: Expr, w: Expr, kappa: Expr, lam: Expr) -> Expr:
    """``(s_x − κ f_x, s_y − κ f_y, λ² s_ω − κ m_n)`` [m/s, m/s, m²/s]: zero under the flow rule."""
    sx, sy, sw = _t(s)
    fx, fy, mn = _t(w)
    return ca.vertcat(sx - kappa * fx, sy - kappa * fy, lam**2 * sw - kappa * mn)


def complementarity(kappa: Expr, w: Expr, force: Expr, lam: float) -> Expr:
    """``κ·g`` [N·m/s]: zero when the contact sticks (κ = 0) or slides on the surface (g = 0)."""
    return kappa * limit_margin(w, force, lam)


def dissipation(s: Expr, force: Expr, lam: Expr, eps: Expr = 0.0) -> Expr:
    """``F·sqrt(|s_t|² + λ² s_ω² + ε²)`` [W]; ``ε`` [m/s] = 0 gives the exact ``D(s)``."""
    sx, sy, sw = _t(s)
    return force * ca.sqrt(sx**2 + sy**2 + lam**2 * sw**2 + eps**2)


def flow_wrench(s: Expr, force: Expr, lam: Expr, eps: Expr = 0.0) -> Expr:
    """``∇D_ε(s)`` [N, N, N·m]: the wrench transmitted while slipping with ``s`` (ε > 0)."""
    sx, sy, sw = _t(s)
    norm = ca.sqrt(sx**2 + sy**2 + lam**2 * sw**2 + eps**2)
    return force * ca.vertcat(sx, sy, lam**2 * sw) / norm


def power(s: Expr, w: Expr) -> Expr:
    """``wᵀ s`` [W]: the power of the wrench ``w`` on the slip ``s``; its maximum over the
    limit surface is the dissipation ``D(s)`` (the principle of maximum dissipation)."""
    return ca.dot(w, s)


def slip_from_compatibility(u: Expr, jacobian: Expr, twist: Expr) -> Expr:
    """``s = u − J V``: the fingertips' twists relative to the object's material points."""
    return u - ca.mtimes(jacobian, twist)


def equilibrium_residual(jacobian: Expr, wrenches: Expr, external: Expr) -> Expr:
    """``Jᵀ w + w_ext`` [N, N, N·m (planar)]: zero in quasistatic equilibrium.

    Args:
        jacobian: ``(3n, k)`` grasp Jacobian (its transpose maps contact wrenches to the
            object wrench at the twist's reference point).
        wrenches: ``(3n,)`` stacked contact wrenches (finger on object).
        external: ``(k,)`` the external wrench on the object (gravity, applied loads, and
            the normal forces of spatial contacts, which ``J`` does not carry).
    """
    return ca.mtimes(ca.transpose(jacobian), wrenches) + external
