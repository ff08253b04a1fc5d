r"""Contact-pressure model of a soft fingertip and the limit surface it implies.

The power-law family of Xydas & Kao (1999), with the pressure-integration limit surface of
Howe & Cutkosky (1996):

- contact disc radius :math:`a = \delta f_n^{\gamma}` [m], ``δ > 0`` [m/N^γ],
  ``0 <= γ <= 1/3`` (``γ = 1/3`` is Hertz);
- pressure :math:`p(\rho) = p_0 (1 - \rho^k)^{1/k}` on :math:`\rho = r/a \in [0, 1]`, zero
  outside, with :math:`p_0` such that :math:`\int p\,dA = f_n`. ``k = 2`` is Hertz
  (:math:`\sqrt{1-\rho^2}`), ``k = math.inf`` the uniform disc;
- Coulomb friction ``μ p`` per unit area, opposing the local slip, so
  :math:`m_{n,\max} = c_k \mu f_n a` with :math:`c_k = B(3/k, 1+1/k) / B(2/k, 1+1/k)`
  (:func:`moment_ratio`) and :math:`\lambda = m_{n,\max}/(\mu f_n) = c_k \delta f_n^{\gamma}`.

Wrenches are those the finger applies to the object, as in :mod:`planner.friction.base`.
:meth:`PowerLawPressure.exact_limit_curve` integrates the friction density over pure
rotations of the finger relative to the object about a centre of rotation (COR) at distance
``c`` from the contact centre (``c = 0``: pure spin, ``c → ∞``: pure translation).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import quad
from scipy.optimize import minimize_scalar
from scipy.special import betaln, ellipe, elliprd

from .._validation import finite_scalar, nonnegative_array, nonnegative_scalar, positive_scalar
from ..exceptions import InputError, SolverError
from .elliptic import EllipticLimitSurface

__all__ = ["K_MIN", "LimitCurve", "PowerLawPressure", "moment_ratio", "uniform_disc_max_moment"]

_GRID_SPAN = 1e4  # COR distances c/a sampled on a log grid over [1/_GRID_SPAN, _GRID_SPAN].
_FIT_GRID = 41  # points of that grid from which elliptic_fit_error brackets its worst point

#: Smallest pressure exponent ``k`` :class:`PowerLawPressure` accepts. The pressure
#: ``(1 − ρ^k)^(1/k)`` concentrates at the contact centre as ``k → 0``: the share of the load
#: within ``1e-4 a`` of it, inside the smallest COR distance sampled, is 1e-5 at ``k = 0.2``,
#: 0.3 % at ``k = 0.1`` and 33 % at ``k = 0.05``, where the exact limit curve comes out wrong;
#: below ``k ≈ 0.0025`` the normalisation ``∫(1 − ρ^k)^(1/k) ρ dρ`` underflows to 0.
K_MIN = 0.2

# Below this k, c_k ≈ 0.707 exp(-0.3398/k) < 1e-1400 is under the smallest float: 0.0 is its
# correctly rounded value.
_K_UNDERFLOW = 1e-4


def _exponent(value: Any, minimum: float = 0.0) -> float:
    """Validate the pressure exponent ``k``: a number > 0 and >= ``minimum``, or ``math.inf``."""
    if isinstance(value, (int, float, np.integer, np.floating)) and value == math.inf:
        return math.inf
    k = positive_scalar("k", value)
    if k < minimum:
        raise InputError("k", value, f"a number >= {minimum:g}, or math.inf (uniform pressure)")
    return k


def _radial_moment(k: float, m: int) -> float:
    """``∫₀¹ (1-ρ^k)^(1/k) ρ^m dρ = B((m+1)/k, 1+1/k) / k`` (``1/(m+1)`` for ``k = inf``)."""
    if math.isinf(k):
        return 1.0 / (m + 1)
    return math.exp(float(betaln((m + 1) / k, 1.0 + 1.0 / k)) - math.log(k))


def moment_ratio(k: float) -> float:
    r"""Dimensionless :math:`c_k = m_{n,\max} / (\mu f_n a)` of the power-law pressure.

    :math:`c_k = B(3/k, 1+1/k) / B(2/k, 1+1/k)`, computed from log-beta functions so it
    stays accurate for large ``k``. It increases with ``k`` from 0 (``k → 0``) through
    ``3π/16`` (Hertz, ``k = 2``) to ``2/3`` (uniform, ``k = inf``). For small ``k``,
    ``c_k ≈ exp(−(10 ln 2 − 6 ln 3)/k)/√2 = 0.707 exp(−0.3398/k)``: it underflows to ``0.0``
    (its correctly rounded value) for ``k`` below about ``4.6e-4``, and ``0.0`` is returned
    without evaluating the betas for ``k < 1e-4``, where their arguments ``3/k`` would
    overflow. (:class:`PowerLawPressure` itself needs ``k >= K_MIN``.)

    Args:
        k: Pressure exponent > 0, or ``math.inf`` [-].

    Returns:
        ``c_k`` [-], finite and >= 0.

    Raises:
        InputError: If ``k`` is not a number > 0 or ``inf``.
    """
    k = _exponent(k)
    if math.isinf(k):
        return 2.0 / 3.0
    if k < _K_UNDERFLOW:
        return 0.0
    return math.exp(float(betaln(3.0 / k, 1.0 + 1.0 / k) - betaln(2.0 / k, 1.0 + 1.0 / k)))


def uniform_disc_max_moment(mu: ArrayLike, fn: ArrayLike, radius: ArrayLike) -> NDArray[np.float64]:
    r"""Largest normal moment of a uniformly pressed disc: :math:`M_b = \tfrac23 \mu R F_b`.

    This is the thesis' support moment (eq. B.4). The thesis sets ``(2/3) μ R = 1 cm`` and
    writes ``M_b = F_b``, which is dimensionally inconsistent; this function keeps the factor.

    Args:
        mu: Friction coefficient μ >= 0 [-].
        fn: Normal force F_b >= 0 [N].
        radius: Disc radius R >= 0 [m].

    Returns:
        ``M_b`` [N·m], broadcast over the arguments.

    Raises:
        InputError: If an argument is negative or not finite, or the shapes do not broadcast.
    """
    mu_a = nonnegative_array("mu", mu)
    fn_a = nonnegative_array("fn", fn)
    r_a = nonnegative_array("radius", radius)
    try:
        np.broadcast_shapes(mu_a.shape, fn_a.shape, r_a.shape)
    except ValueError as exc:
        raise InputError(
            "mu, fn, radius",
            f"shapes {mu_a.shape}, {fn_a.shape}, {r_a.shape}",
            "shapes that broadcast together",
        ) from exc
    return np.asarray(moment_ratio(math.inf) * mu_a * fn_a * r_a, dtype=float)


@dataclass(frozen=True)
class LimitCurve:
    """Exact limit curve of one contact, sampled over the COR distance.

    Attributes:
        cor_distance: ``(n,)`` COR distance ``c`` from the contact centre [m], increasing from
            0 to ``inf``.
        tangential_force: ``(n,)`` tangential force magnitude ``|f_t|`` [N].
        normal_moment: ``(n,)`` moment about the contact normal ``|m_n|`` [N·m].
    """

    cor_distance: NDArray[np.float64]
    tangential_force: NDArray[np.float64]
    normal_moment: NDArray[np.float64]


class PowerLawPressure:
    r"""Soft fingertip with power-law contact pressure and load-dependent contact radius.

    Args:
        mu: Friction coefficient μ >= 0 [-].
        delta: Radius coefficient δ > 0 [m/N^γ], so that ``a = δ f_n^γ``.
        gamma: Radius exponent γ in ``[0, 1/3]`` [-] (1/3 is Hertz).
        k: Pressure exponent >= :data:`K_MIN` (0.2), or ``math.inf`` for uniform pressure [-]
            (2 is Hertz).

    Raises:
        InputError: If a parameter is outside its range.
    """

    def __init__(self, mu: float, delta: float, gamma: float, k: float = 2.0) -> None:
        self.mu = nonnegative_scalar("mu", mu)
        self.delta = positive_scalar("delta", delta)
        self.gamma = finite_scalar("gamma", gamma)
        if not 0.0 <= self.gamma <= 1.0 / 3.0:
            raise InputError("gamma", gamma, "a number in [0, 1/3] (1/3 is Hertz)")
        self.k = _exponent(k, K_MIN)
        self.c_k = moment_ratio(self.k)

    def radius(self, fn: ArrayLike) -> NDArray[np.float64]:
        """Contact disc radius ``a = δ f_n^γ`` [m] for normal forces ``fn`` >= 0 [N].

        ``γ = 0`` gives ``a = δ`` for every load, ``fn = 0`` included.
        """
        fn_a = nonnegative_array("fn", fn)
        return np.asarray(self.delta * fn_a**self.gamma, dtype=float)

    def pressure(self, rho: ArrayLike, fn: ArrayLike) -> NDArray[np.float64]:
        """Contact pressure [Pa] at normalised radius ``rho = r/a`` >= 0 [-].

        Args:
            rho: Normalised radii; the pressure is 0 for ``rho > 1``.
            fn: Normal force >= 0 [N]; broadcasts against ``rho``.

        Returns:
            Pressure [Pa], integrating to ``fn`` over the disc.
        """
        rho_a = nonnegative_array("rho", rho)
        fn_a = nonnegative_array("fn", fn)
        try:
            np.broadcast_shapes(rho_a.shape, fn_a.shape)
        except ValueError as exc:
            raise InputError(
                "rho, fn", f"shapes {rho_a.shape}, {fn_a.shape}", "shapes that broadcast"
            ) from exc
        a = self.radius(fn_a)
        area = 2.0 * np.pi * a**2 * _radial_moment(self.k, 1)
        p0 = np.divide(fn_a, area, out=np.zeros(np.shape(area)), where=area > 0.0)
        return np.asarray(p0 * self._shape(rho_a), dtype=float)

    def max_moment(self, fn: ArrayLike) -> NDArray[np.float64]:
        """Largest normal moment ``m_n,max = c_k μ f_n a`` [N·m] for ``fn`` >= 0 [N]."""
        fn_a = nonnegative_array("fn", fn)
        return np.asarray(self.c_k * self.mu * fn_a * self.radius(fn_a), dtype=float)

    def lam(self, fn: ArrayLike) -> NDArray[np.float64]:
        """``λ = m_n,max / (μ f_n) = c_k δ f_n^γ`` [m] for ``fn`` >= 0 [N]."""
        return np.asarray(self.c_k * self.radius(fn), dtype=float)

    def limit_surface(self, fn: ArrayLike) -> EllipticLimitSurface:
        """Elliptic limit surface with this model's intercepts ``μ f_n`` and ``m_n,max``.

        Args:
            fn: Normal force(s) >= 0 [N]; an array gives a stack of contacts.
        """
        fn_a = nonnegative_array("fn", fn)
        return EllipticLimitSurface(self.mu, fn_a, self.lam(fn_a))

    def exact_limit_curve(self, fn: float, n: int = 81) -> LimitCurve:
        """Exact limit curve by integrating the friction density over pure rotations.

        The COR distances are ``0``, ``n`` values of ``c/a`` log-spaced over ``[1e-4, 1e4]``,
        and ``inf``; the two end points are exact: ``(0, m_n,max)`` and ``(μ f_n, 0)``.

        Args:
            fn: Normal force > 0 [N].
            n: Number of log-spaced interior COR distances, >= 1.

        Returns:
            The sampled curve, ``n + 2`` points.

        Raises:
            InputError: If ``fn`` is not > 0 or ``n`` is not an integer >= 1.
        """
        fn = positive_scalar("fn", fn)
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise InputError("n", n, "an integer >= 1")
        a = float(self.radius(fn))
        u = np.geomspace(1.0 / _GRID_SPAN, _GRID_SPAN, int(n))
        ft_hat, mn_hat = np.array([self._normalised_point(float(ui)) for ui in u]).T
        force = self.mu * fn
        return LimitCurve(
            cor_distance=np.concatenate(([0.0], a * u, [np.inf])),
            tangential_force=np.concatenate(([0.0], force * ft_hat, [force])),
            normal_moment=np.concatenate(([self.c_k * force * a], force * a * mn_hat, [0.0])),
        )

    def elliptic_fit_error(self, fn: float, n: int = 41) -> float:
        """Largest relative radial error of the elliptic limit surface against the exact curve.

        The maximum of ``|gauge − 1|`` along the exact curve, where ``gauge`` is that of the
        ellipse with the same intercepts (``μ f_n``, ``m_n,max``): ``0.03`` means the exact
        curve lies within 3 % of the ellipse along rays from the origin. The curve is sampled at
        a fixed internal grid of 41 COR distances ``c/a`` log-spaced over ``[1e-4, 1e4]``, plus
        the ``n`` of :meth:`exact_limit_curve`; the worst sample is then refined by a bounded
        search over ``log(c/a)`` between its neighbours. The bracket always comes from the
        internal grid (or a finer one), so the result does not depend on ``n``, ``n = 1``
        included. It depends on ``k`` only, not on ``μ``, ``δ``, ``γ`` or ``fn``. (Numerically,
        for 0.5 <= k <= inf the exact curve lies inside the ellipse, worst at a COR distance
        near ``a``: 0.0600 at ``c ≈ 0.686 a`` for Hertz, 0.0658 at ``c ≈ 0.766 a`` uniform.)

        Args:
            fn: Normal force > 0 [N].
            n: Number of extra interior COR distances sampled (as in
                :meth:`exact_limit_curve`), an integer >= 1.

        Returns:
            The relative error [-].

        Raises:
            InputError: If ``μ = 0`` (no limit surface to compare), ``fn`` is not > 0 or ``n``
                is not an integer >= 1.
        """
        if self.mu == 0.0:
            raise InputError("mu", self.mu, "mu > 0 to compare limit curves")
        fn = positive_scalar("fn", fn)
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise InputError("n", n, "an integer >= 1")
        surface = self.limit_surface(fn)
        force, a = self.mu * fn, float(self.radius(fn))

        def point_error(log_u: float) -> float:
            ft_hat, mn_hat = self._normalised_point(math.exp(log_u))
            wrench = np.array([force * ft_hat, 0.0, force * a * mn_hat])
            return abs(float(surface.gauge(wrench)) - 1.0)

        # The end points c = 0 and c = inf lie exactly on both curves and are left out.
        span = math.log(_GRID_SPAN)
        log_u = np.union1d(np.linspace(-span, span, _FIT_GRID), np.linspace(-span, span, int(n)))
        errors = np.array([point_error(float(x)) for x in log_u])
        worst = int(np.argmax(errors))
        step = 2.0 * span / (_FIT_GRID - 1)
        lo = float(log_u[worst - 1]) if worst > 0 else float(log_u[0]) - step
        hi = float(log_u[worst + 1]) if worst < len(log_u) - 1 else float(log_u[-1]) + step
        best = minimize_scalar(
            lambda x: -point_error(float(x)),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-6},
        )
        return max(float(errors[worst]), -float(best.fun))

    def _shape(self, rho: NDArray[np.float64]) -> NDArray[np.float64]:
        """Unnormalised pressure ``(1 − ρ^k)^(1/k)`` on ``[0, 1]``, zero outside."""
        inside = rho <= 1.0
        if math.isinf(self.k):
            return inside.astype(float)
        base = np.clip(1.0 - np.minimum(rho, 1.0) ** self.k, 0.0, 1.0)
        return np.where(inside, base ** (1.0 / self.k), 0.0)

    def _normalised_point(self, u: float) -> tuple[float, float]:
        """``(f_t / (μ f_n), m_n / (μ f_n a))`` for a COR at ``c = u a``, ``u > 0``."""

        k = self.k

        def weight(rho: float) -> float:  # ρ (1 − ρ^k)^(1/k), scalar fast path of _shape
            return rho if math.isinf(k) else rho * max(1.0 - rho**k, 0.0) ** (1.0 / k)

        def ft_density(rho: float) -> float:
            return weight(rho) * _ring_integrals(rho, u)[0]

        def mn_density(rho: float) -> float:
            return weight(rho) * _ring_integrals(rho, u)[1]

        # I1 and I2 have a (ρ−c)·log|ρ−c| kink at ρ = c: split the radial interval there.
        breaks = [0.0, u, 1.0] if u < 1.0 else [0.0, 1.0]
        norm = 2.0 * np.pi * _radial_moment(self.k, 1)
        out = []
        for density in (ft_density, mn_density):
            total = 0.0
            for lo, hi in itertools.pairwise(breaks):
                total += _quad(density, lo, hi)
            out.append(total / norm)
        return out[0], out[1]


def _quad(func: Any, lo: float, hi: float) -> float:
    """``quad`` with its warnings turned into :class:`SolverError` when the error is large."""
    result = quad(func, lo, hi, epsabs=1e-13, epsrel=1e-10, limit=200, full_output=1)
    value, err = float(result[0]), float(result[1])
    if len(result) > 3 and err > 1e-6 * max(abs(value), 1e-12):
        raise SolverError("scipy.integrate.quad", result[2].get("ier", "?"), str(result[3]))
    return value


def _ring_integrals(rho: float, c: float) -> tuple[float, float]:
    r"""Angular integrals ``(I1, I2)`` of a ring of radius ``rho`` about a COR at ``c``.

    ``I1 = ∫(c − ρ cos φ)/d dφ`` [-] and ``I2 = ∫(ρ² − ρ c cos φ)/d dφ`` [length of ρ, c] over
    ``[0, 2π]``, ``d² = ρ² + c² − 2ρc cos φ``. From ``∫d dφ = 4(ρ+c)E(m)`` and
    ``∫dφ/d = 4K(m)/(ρ+c)``, ``m = 4ρc/(ρ+c)²``, the descending Landen transformation to
    ``q = (min(ρ,c)/max(ρ,c))²`` removes the cancellation between the two terms:

    - ``c <= ρ``: ``I1 = 4 (c/ρ) B(q)``, ``I2 = 4 ρ E(q)``;
    - ``c >= ρ``: ``I1 = 4 E(q)``, ``I2 = 4 (ρ²/c) B(q)``;

    with ``B(q) = (E − (1−q)K)/q = (1−q) R_D(0, 1, 1−q)/3`` (Carlson), ``B(1) = E(1) = 1``.
    """
    if rho <= 0.0:
        return 2.0 * np.pi, 0.0
    big, small = max(rho, c), min(rho, c)
    q = (small / big) ** 2
    p = (big - small) * (big + small) / big**2  # 1 − q without cancellation
    e = float(ellipe(q))
    b = p * float(elliprd(0.0, 1.0, p)) / 3.0 if p > 0.0 else 1.0
    if c <= rho:
        return 4.0 * (c / rho) * b, 4.0 * rho * e
    return 4.0 * e, 4.0 * rho**2 / c * b
