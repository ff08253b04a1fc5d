r"""The elliptic soft-finger limit surface (thesis eq. 2.1 and 3.2).

.. math::

    |f_t|^2 + \frac{m_n^2}{\lambda^2} \le (\mu f_n)^2,
    \qquad \lambda = \frac{m_{n,\max}}{\mu f_n}\ [\mathrm{m}],

with dissipation :math:`D(s) = \mu f_n \sqrt{|s_t|^2 + \lambda^2 s_\omega^2}` and flow rule
:math:`w = \nabla D(s)`. ``λ = 0`` is the hard (point, Coulomb) finger, handled without
dividing by zero: it transmits no moment and leaves the spin slip free.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import nonnegative_array, nonnegative_scalar
from ..exceptions import InputError
from .base import ContactState, LimitSurface

__all__ = ["EllipticLimitSurface"]


class EllipticLimitSurface(LimitSurface):
    r"""Elliptic limit surface of one soft contact or of a stack of contacts.

    ``mu``, ``fn`` and ``lam`` broadcast against each other and against the leading axes of
    the wrench and slip arrays, so ``n`` contacts are one object with parameter arrays of
    shape ``(n,)`` and wrenches of shape ``(n, 3)``.

    Args:
        mu: Coulomb friction coefficient μ >= 0 [-].
        fn: Normal force f_n >= 0 [N] (the finger pushes on the object).
        lam: λ = m_n,max / (μ f_n) >= 0 [m]; 0 gives the hard finger.
    """

    def __init__(self, mu: ArrayLike, fn: ArrayLike, lam: ArrayLike) -> None:
        self.mu = nonnegative_array("mu", mu)
        self.fn = nonnegative_array("fn", fn)
        self.lam = nonnegative_array("lam", lam)
        try:
            np.broadcast_shapes(self.mu.shape, self.fn.shape, self.lam.shape)
        except ValueError as exc:
            raise InputError(
                "mu, fn, lam",
                f"shapes {self.mu.shape}, {self.fn.shape}, {self.lam.shape}",
                "shapes that broadcast together",
            ) from exc

    @classmethod
    def from_max_moment(
        cls, mu: ArrayLike, fn: ArrayLike, mn_max: ArrayLike
    ) -> EllipticLimitSurface:
        """Build from the maximum normal moment ``mn_max`` [N·m] instead of λ.

        Raises:
            InputError: If ``mu·fn`` is zero where ``mn_max`` is not (λ undefined).
        """
        mu_a = nonnegative_array("mu", mu)
        fn_a = nonnegative_array("fn", fn)
        mn_a = nonnegative_array("mn_max", mn_max)
        force = mu_a * fn_a
        if np.any((force == 0.0) & (mn_a > 0.0)):
            raise InputError("mn_max", mn_max, "0 wherever mu*fn is 0 (lambda = mn_max/(mu*fn))")
        lam = np.divide(mn_a, force, out=np.zeros(np.broadcast(mn_a, force).shape), where=force > 0)
        return cls(mu_a, fn_a, lam)

    @classmethod
    def hard_finger(cls, mu: ArrayLike, fn: ArrayLike) -> EllipticLimitSurface:
        """The point-contact Coulomb limit (λ = 0): no moment about the normal."""
        return cls(mu, fn, 0.0)

    @property
    def max_force(self) -> NDArray[np.float64]:
        """Largest transmissible tangential force μ f_n [N]."""
        return self.mu * self.fn

    @property
    def max_moment(self) -> NDArray[np.float64]:
        """Largest transmissible normal moment λ μ f_n [N·m]."""
        return self.lam * self.mu * self.fn

    def gauge(self, wrench: ArrayLike) -> NDArray[np.float64]:
        w = self._as_vectors("wrench", wrench)
        force, moment = self.max_force, self.max_moment
        ft = np.hypot(w[..., 0], w[..., 1])
        mn = np.abs(w[..., 2])
        ft, mn, force, moment = np.broadcast_arrays(ft, mn, force, moment)
        # Components the contact cannot carry at all (moment on a hard finger, any load at
        # zero normal force) put the wrench infinitely far outside.
        a = _safe_ratio(ft, force)
        b = _safe_ratio(mn, moment)
        return np.asarray(np.hypot(a, b), dtype=float)

    def gauge_gradient(self, wrench: ArrayLike) -> NDArray[np.float64]:
        w = self._as_vectors("wrench", wrench)
        g = self.gauge(w)
        force, moment = self.max_force, self.max_moment
        shape = np.broadcast_shapes(g.shape, np.shape(force))
        force = np.broadcast_to(force, shape)
        moment = np.broadcast_to(moment, shape)
        w = np.broadcast_to(w, (*shape, 3))
        g = np.broadcast_to(g, shape)
        out = np.zeros((*shape, 3))
        ok = np.isfinite(g) & (g > 0.0)
        out[..., 0] = np.where(ok, w[..., 0] / np.where(ok, force**2 * g, 1.0), 0.0)
        out[..., 1] = np.where(ok, w[..., 1] / np.where(ok, force**2 * g, 1.0), 0.0)
        has_moment = ok & (moment > 0.0)
        out[..., 2] = np.where(
            has_moment, w[..., 2] / np.where(has_moment, moment**2 * g, 1.0), 0.0
        )
        return out

    def dissipation(self, slip: ArrayLike) -> NDArray[np.float64]:
        s = self._as_vectors("slip", slip)
        return np.asarray(self.max_force * self._slip_norm(s), dtype=float)

    def wrench_from_slip(self, slip: ArrayLike) -> NDArray[np.float64]:
        s = self._as_vectors("slip", slip)
        norm = self._slip_norm(s)
        lam = self.lam
        scale = np.divide(
            self.max_force,
            norm,
            out=np.zeros(np.broadcast(norm, self.max_force).shape),
            where=np.broadcast_to(norm > 0.0, np.broadcast(norm, self.max_force).shape),
        )
        shape = scale.shape
        out = np.empty((*shape, 3))
        s = np.broadcast_to(s, (*shape, 3))
        out[..., 0] = scale * s[..., 0]
        out[..., 1] = scale * s[..., 1]
        out[..., 2] = scale * np.broadcast_to(lam, shape) ** 2 * s[..., 2]
        return out

    def slip_direction(self, wrench: ArrayLike, *, tol: float = 1e-9) -> NDArray[np.float64]:
        r"""Unit slip twist for a boundary wrench: ``s ∝ (f_t, m_n/λ²)``.

        Scaled so that :math:`\sqrt{|s_t|^2 + \lambda^2 s_\omega^2} = 1` (then
        ``D(s) = μ f_n``); units ``[-, -, 1/m]``. On a hard finger the spin is free and
        returned as 0.

        Raises:
            InputError: If a wrench is not on the surface within ``tol`` (relative, on the gauge).
        """
        tol = nonnegative_scalar("tol", tol)
        w = self._as_vectors("wrench", wrench)
        state = self.classify(w, tol=tol)
        if np.any(state != int(ContactState.SLIDE)):
            g = self.gauge(w)
            raise InputError(
                "wrench",
                f"gauge values in [{g.min():.6g}, {g.max():.6g}]",
                f"wrenches on the limit surface (gauge 1 within tol={tol:g})",
            )
        force, lam = np.broadcast_arrays(self.max_force, self.lam)
        shape = np.broadcast_shapes(force.shape, w.shape[:-1])
        force = np.broadcast_to(force, shape)
        lam = np.broadcast_to(lam, shape)
        w = np.broadcast_to(w, (*shape, 3))
        out = np.empty((*shape, 3))
        out[..., 0] = w[..., 0] / force
        out[..., 1] = w[..., 1] / force
        soft = lam > 0.0
        out[..., 2] = np.where(soft, w[..., 2] / np.where(soft, lam**2 * force, 1.0), 0.0)
        # Re-normalise: the slip lies on the surface only to within tol.
        norm = np.sqrt(out[..., 0] ** 2 + out[..., 1] ** 2 + lam**2 * out[..., 2] ** 2)
        return out / norm[..., None]

    def _slip_norm(self, s: NDArray[np.float64]) -> NDArray[np.float64]:
        # sqrt(|s_t|² + λ² s_ω²) [m/s]: the translational speed that dissipates as much.
        return np.asarray(
            np.sqrt(s[..., 0] ** 2 + s[..., 1] ** 2 + self.lam**2 * s[..., 2] ** 2), dtype=float
        )

    def __repr__(self) -> str:
        return f"EllipticLimitSurface(mu={self.mu!r}, fn={self.fn!r}, lam={self.lam!r})"


def _safe_ratio(x: NDArray[np.float64], limit: NDArray[np.float64]) -> NDArray[np.float64]:
    """``x / limit`` with 0/0 = 0 and x/0 = inf for x > 0."""
    out = np.zeros(np.broadcast(x, limit).shape)
    pos = limit > 0.0
    np.divide(x, limit, out=out, where=pos)
    out[~pos & (x > 0.0)] = np.inf
    return out
