"""Tests of planner.friction.pressure against independent references.

References: closed forms derived by hand (Hertz p0 = 3 f_n / (2π a²), c_2 = 3π/16,
c_inf = 2/3, small/large-COR asymptotes, c_k from log-gamma functions and its small-k Stirling
asymptote), direct scipy quadrature, brute-force 2-D sums and a direct 2-D quadrature in polar
coordinates about the centre of rotation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import minimize_scalar
from scipy.special import ellipe, roots_jacobi, roots_legendre

from planner.exceptions import InputError
from planner.friction.pressure import (
    K_MIN,
    PowerLawPressure,
    _ring_integrals,
    moment_ratio,
    uniform_disc_max_moment,
)

MU, DELTA, GAMMA, FN = 0.7, 0.012, 1.0 / 3.0, 2.5


def _quad(func, lo, hi, **kwargs):
    """scipy quad without warnings (pytest turns them into errors); checks its error estimate."""
    kwargs.setdefault("epsabs", 1e-14)
    kwargs.setdefault("epsrel", 1e-12)
    kwargs.setdefault("limit", 400)
    value, err, *_ = quad(func, lo, hi, full_output=1, **kwargs)
    assert err < 1e-9 * max(abs(value), 1e-3)
    return value


def _shape(k):
    if math.isinf(k):
        return lambda rho: 1.0
    return lambda rho: max(1.0 - rho**k, 0.0) ** (1.0 / k)


# --- c_k --------------------------------------------------------------------------------------


def test_moment_ratio_closed_values():
    assert moment_ratio(2) == pytest.approx(3 * math.pi / 16, abs=1e-12)
    assert moment_ratio(math.inf) == pytest.approx(2 / 3, abs=1e-12)
    # k = 1: triangular p ∝ 1 − ρ gives (∫(1−ρ)ρ²)/(∫(1−ρ)ρ) = (1/12)/(1/6).
    assert moment_ratio(1) == pytest.approx(0.5, abs=1e-12)
    assert moment_ratio(1e12) == pytest.approx(2 / 3, abs=1e-9)


@pytest.mark.parametrize("k", [0.5, 1.0, 2.0, 3.0, 7.5, 20.0])
def test_moment_ratio_matches_quadrature(k):
    g = _shape(k)
    pts = [1 - 1 / k, 1 - 0.1 / k] if k > 1 else None
    num = _quad(lambda r: g(r) * r**2, 0, 1, points=pts)
    den = _quad(lambda r: g(r) * r, 0, 1, points=pts)
    assert moment_ratio(k) == pytest.approx(num / den, rel=1e-9)


@pytest.mark.parametrize("k", [1e-3, 3e-3, 0.01, 0.05])
def test_moment_ratio_small_k_matches_log_gamma_and_stirling(k):
    # c_k = Γ(3x)Γ(3x+1) / (Γ(4x+1)Γ(2x)), x = 1/k (the betas written out), and Stirling's
    # c_k ≈ exp(−(10 ln 2 − 6 ln 3) x)/√2 for large x.
    x = 1 / k
    log_c = (
        2 * math.lgamma(3 * x) + math.log(3 * x) - math.lgamma(4 * x) - math.log(4 * x)
        - math.lgamma(2 * x)
    )  # fmt: skip
    assert moment_ratio(k) == pytest.approx(math.exp(log_c), rel=1e-9)
    stirling = math.exp(-(10 * math.log(2) - 6 * math.log(3)) * x) / math.sqrt(2)
    assert moment_ratio(k) == pytest.approx(stirling, rel=0.02 * k)  # error O(k)


def test_moment_ratio_tiny_k_underflows_to_zero_not_nan():
    # c_k < exp(−0.33/k) / √2: below the smallest float for k < 4.5e-4.
    for k in (4.5e-4, 1e-4, 1e-20, 1e-308, 5e-324):
        assert moment_ratio(k) == 0.0
    ks = np.geomspace(1e-308, 1.0, 200)
    c = np.array([moment_ratio(k) for k in ks])
    assert np.all(np.isfinite(c))
    assert np.all(np.diff(c) >= 0)


def test_moment_ratio_monotone():
    ks = np.geomspace(0.1, 1e6, 60)
    c = np.array([moment_ratio(k) for k in ks])
    assert np.all(np.diff(c) > 0)
    above = c[ks >= 2]
    assert np.all(above >= 3 * math.pi / 16 - 1e-15)
    assert np.all(above < 2 / 3)


# --- pressure, radius, lambda -----------------------------------------------------------------


@pytest.mark.parametrize("k", [0.7, 1.0, 2.0, 5.0, math.inf])
@pytest.mark.parametrize("fn", [0.3, 4.0])
def test_pressure_integrates_to_fn(k, fn):
    model = PowerLawPressure(MU, DELTA, GAMMA, k)
    a = float(model.radius(fn))
    total = _quad(lambda r: 2 * math.pi * r * float(model.pressure(r / a, fn)), 0, a)
    assert total == pytest.approx(fn, rel=1e-9)


def test_pressure_reference_values():
    a = float(PowerLawPressure(MU, DELTA, GAMMA, 2).radius(FN))
    hertz = PowerLawPressure(MU, DELTA, GAMMA, 2).pressure([0.0, 0.6, 1.0, 1.5], FN)
    p0 = 3 * FN / (2 * math.pi * a**2)
    np.testing.assert_allclose(hertz, [p0, 0.8 * p0, 0.0, 0.0], rtol=1e-12, atol=1e-9)
    uniform = PowerLawPressure(MU, DELTA, GAMMA, math.inf).pressure([0.0, 0.99, 1.0, 1.01], FN)
    pu = FN / (math.pi * a**2)
    np.testing.assert_allclose(uniform, [pu, pu, pu, 0.0], rtol=1e-12)


def test_radius_and_lambda_scale_with_fn():
    model = PowerLawPressure(MU, DELTA, 0.25, 3.0)
    fn = np.array([0.1, 1.0, 7.0])
    np.testing.assert_allclose(model.radius(fn), DELTA * fn**0.25, rtol=1e-14)
    np.testing.assert_allclose(model.lam(fn), moment_ratio(3.0) * DELTA * fn**0.25, rtol=1e-14)
    np.testing.assert_allclose(
        model.max_moment(fn), moment_ratio(3.0) * MU * fn * DELTA * fn**0.25, rtol=1e-14
    )
    surface = model.limit_surface(fn)
    np.testing.assert_allclose(surface.max_moment, model.max_moment(fn), rtol=1e-14)
    np.testing.assert_allclose(surface.max_force, MU * fn, rtol=1e-14)


# --- angular integrals ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("rho", "c"),
    [
        (0.3, 0.7),
        (0.7, 0.3),
        (0.5, 0.5),
        (0.5, 0.5 + 1e-6),
        (0.5, 0.5 - 1e-6),
        (1e-3, 0.4),
        (0.9, 1e-4),
        (0.2, 50.0),
    ],
)
def test_ring_integrals_match_phi_quadrature(rho, c):
    def d(phi):
        return math.sqrt(rho**2 + c**2 - 2 * rho * c * math.cos(phi))

    pts = [0.0]
    i1 = _quad(lambda f: (c - rho * math.cos(f)) / d(f), -math.pi, math.pi, points=pts)
    i2 = _quad(lambda f: (rho**2 - rho * c * math.cos(f)) / d(f), -math.pi, math.pi, points=pts)
    got1, got2 = _ring_integrals(rho, c)
    assert got1 == pytest.approx(i1, rel=1e-9, abs=1e-12)
    assert got2 == pytest.approx(i2, rel=1e-9, abs=1e-12)
    if rho != c:  # the textbook forms the module's Landen-transformed ones come from
        m = 4 * rho * c / (rho + c) ** 2
        assert _quad(d, -math.pi, math.pi, points=pts) == pytest.approx(
            4 * (rho + c) * ellipe(m), rel=1e-9
        )


# --- exact limit curve ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("k", "small_c_slope", "large_c_coeff"),
    # ft/(μ fn) ≈ (c/a) ∫g dρ / (2 ∫gρ dρ); mn/(μ fn a) ≈ (∫gρ³ dρ / (2 ∫gρ dρ)) / (c/a).
    [(math.inf, 1.0, 0.25), (2.0, 3 * math.pi / 8, 0.2)],
)
def test_exact_curve_end_points(k, small_c_slope, large_c_coeff):
    model = PowerLawPressure(MU, DELTA, GAMMA, k)
    curve = model.exact_limit_curve(FN, n=3)  # c/a = 1e-4, 1, 1e4
    a, force, mn_max = float(model.radius(FN)), MU * FN, float(model.max_moment(FN))
    c, ft, mn = curve.cor_distance, curve.tangential_force, curve.normal_moment
    assert (c[0], ft[0], mn[0]) == (0.0, 0.0, pytest.approx(mn_max, rel=1e-14))
    assert (c[-1], ft[-1], mn[-1]) == (math.inf, pytest.approx(force, rel=1e-14), 0.0)
    np.testing.assert_allclose(c[1:-1] / a, [1e-4, 1.0, 1e4], rtol=1e-12)
    assert mn[1] == pytest.approx(mn_max, rel=1e-6)
    assert ft[1] / force == pytest.approx(small_c_slope * 1e-4, rel=1e-6)
    assert ft[-2] == pytest.approx(force, rel=1e-6)
    assert mn[-2] / (force * a) == pytest.approx(large_c_coeff * 1e-4, rel=1e-6)


def _brute_force_wrench(pressure, a, c, n=1500):
    """|f_t| and m_n of μ p over the disc, slip = z × (x − C), C = (c, 0): polar midpoint sum."""
    dr, dphi = a / n, math.pi / n
    r = (np.arange(n) + 0.5) * dr
    phi = (np.arange(2 * n) + 0.5) * dphi
    R, P = np.meshgrid(r, phi, indexing="ij")
    x, y = R * np.cos(P), R * np.sin(P)
    dist = np.hypot(x - c, y)
    ux, uy = -y / dist, (x - c) / dist
    w = MU * pressure(R / a) * R * dr * dphi
    return math.hypot((w * ux).sum(), (w * uy).sum()), (w * (x * uy - y * ux)).sum()


@pytest.mark.parametrize("k", [2.0, math.inf])
def test_exact_curve_matches_2d_quadrature(k):
    model = PowerLawPressure(MU, DELTA, GAMMA, k)
    a = float(model.radius(FN))

    def pressure(rho):  # textbook normalisations, independent of the module's betas
        if math.isinf(k):
            return np.full_like(rho, FN / (math.pi * a**2))
        return 3 * FN / (2 * math.pi * a**2) * np.sqrt(np.clip(1 - rho**2, 0, None))

    curve = model.exact_limit_curve(FN, n=9)  # c/a = 10^-4 ... 10^4, index 4 is c = a
    for i in (4, 5):  # c/a = 0.1 and 1
        ft_ref, mn_ref = _brute_force_wrench(pressure, a, float(curve.cor_distance[i]))
        assert curve.tangential_force[i] == pytest.approx(ft_ref, rel=1e-4)
        assert curve.normal_moment[i] == pytest.approx(mn_ref, rel=1e-4)


@pytest.mark.parametrize("k", [K_MIN, 0.7, 2.0, math.inf])
def test_exact_curve_monotone_and_convex(k):
    model = PowerLawPressure(MU, DELTA, GAMMA, k)
    curve = model.exact_limit_curve(FN, n=25)
    x = curve.tangential_force / (MU * FN)
    y = curve.normal_moment / float(model.max_moment(FN))
    assert np.all(np.diff(curve.cor_distance) > 0)
    assert np.all(np.diff(x) > 0)
    assert np.all(np.diff(y) < 0)
    dx, dy = np.diff(x), np.diff(y)
    cross = dx[:-1] * dy[1:] - dy[:-1] * dx[1:]  # clockwise turns bound a convex set
    assert np.all(cross <= 1e-12)


def _direct_point(k, c, n_psi=128, n_s=40):
    """(|f_t|, m_n) / (μ f_n, μ f_n a) of a rotation about a COR at (c a, 0), 0 < c < 1.

    Direct 2-D quadrature of μ p over the disc in polar coordinates (s, ψ) about the COR, where
    the slip direction is simply (−sin ψ, cos ψ): a = 1, μ f_n = 1, textbook pressures 3/(2π)
    sqrt(1 − ρ²) (Hertz) and 1/π (uniform). The disc is s ∈ [0, s₊(ψ)], s± = −c cos ψ ±
    sqrt(1 − c² sin²ψ), and 1 − ρ² = (s₊ − s)(s − s₋): Gauss–Jacobi nodes with weight
    (1 − t)^½ take the Hertz edge singularity, Gauss–Legendre the uniform disc, and the
    trapezoidal rule (exponentially accurate for a smooth periodic integrand) the angle ψ.
    Independent of the module's ring integrals, Landen transformation and betas.
    """
    psi = 2 * np.pi * (np.arange(n_psi) + 0.5) / n_psi
    root = np.sqrt(1 - (c * np.sin(psi)) ** 2)
    s_hi, s_lo = -c * np.cos(psi) + root, -c * np.cos(psi) - root
    if math.isinf(k):
        t, w = roots_legendre(n_s)
    else:
        t, w = roots_jacobi(n_s, 0.5, 0.0)
    s = s_hi[:, None] * (1 + t) / 2
    if math.isinf(k):
        p = np.full_like(s, 1 / np.pi)
    else:  # sqrt((s₊ − s)(s − s₋)) with (s₊ − s)^½ = (s₊/2)^½ (1 − t)^½ in the weight
        p = 3 / (2 * np.pi) * np.sqrt(s_hi[:, None] / 2) * np.sqrt(s - s_lo[:, None])
    density = w * p * (s_hi[:, None] / 2) * s * (2 * np.pi / n_psi)  # × ds dψ, area s ds dψ
    fx = np.sum(density * -np.sin(psi)[:, None])
    fy = np.sum(density * np.cos(psi)[:, None])
    mn = np.sum(density * (c * np.cos(psi)[:, None] + s))  # (x − 0) × slip direction
    return math.hypot(fx, fy), float(mn)


@pytest.mark.parametrize(
    # Reference values from a separate direct 2-D quadrature (a reviewer's, independent of this
    # code and of _direct_point): Hertz 0.0600010 at c ≈ 0.686 a, uniform 0.0657948 at 0.766 a.
    ("k", "c_k", "printed_error", "printed_c"),
    [(2.0, 3 * math.pi / 16, 0.0600010, 0.686), (math.inf, 2 / 3, 0.0657948, 0.766)],
)
def test_elliptic_fit_error_matches_direct_quadrature(k, c_k, printed_error, printed_c):
    def direct_error(c):  # |gauge − 1| against the ellipse with intercepts 1 and c_k
        ft, mn = _direct_point(k, c)
        return abs(math.hypot(ft, mn / c_k) - 1)

    # The direct reference's own checks: it is exact at c → 0 (pure spin, m_n = c_k), and
    # doubling its nodes changes nothing at this accuracy.
    assert _direct_point(k, 1e-12)[1] == pytest.approx(c_k, rel=1e-13)
    np.testing.assert_allclose(_direct_point(k, 0.7), _direct_point(k, 0.7, 256, 80), rtol=1e-13)
    best = minimize_scalar(
        lambda c: -direct_error(c), bounds=(0.2, 0.98), method="bounded", options={"xatol": 1e-9}
    )
    assert 0.25 < best.x < 0.95  # an interior maximum of the bracket
    reference = -best.fun
    assert reference == pytest.approx(printed_error, abs=2e-6)
    assert best.x == pytest.approx(printed_c, abs=1e-3)

    model = PowerLawPressure(MU, DELTA, GAMMA, k)
    err = model.elliptic_fit_error(FN)
    assert err == pytest.approx(reference, abs=1e-9)
    assert err == pytest.approx(printed_error, abs=2e-6)
    # Dimensionless: another μ, δ, γ, f_n give the same error.
    other = PowerLawPressure(0.2, 0.05, 0.1, k).elliptic_fit_error(0.3, n=11)
    assert other == pytest.approx(err, abs=1e-10)
    # Not smaller than the error at any sampled point of the exact curve.
    curve = model.exact_limit_curve(FN, n=11)
    ft, mn = curve.tangential_force, curve.normal_moment
    gauge = model.limit_surface(FN).gauge(np.stack((ft, 0 * ft, mn), axis=-1))
    assert err >= np.max(np.abs(gauge - 1)) - 1e-12


@pytest.mark.parametrize("n", [1, 2, 3, 100])
def test_elliptic_fit_error_does_not_depend_on_n(n):
    # n = 1 samples c = 1e-4 a only, far from the worst point near c ≈ 0.69 a.
    model = PowerLawPressure(MU, DELTA, GAMMA, 2.0)
    assert model.elliptic_fit_error(FN, n=n) == pytest.approx(0.0600010, abs=2e-6)


def test_uniform_disc_max_moment():
    fn, radius = np.array([0.5, 2.0]), 0.015
    expected = moment_ratio(math.inf) * MU * fn * radius
    np.testing.assert_allclose(uniform_disc_max_moment(MU, fn, radius), expected, rtol=1e-15)
    np.testing.assert_allclose(uniform_disc_max_moment(MU, fn, radius), 2 / 3 * MU * fn * radius)
    # γ = 0 keeps the disc radius at δ, the thesis' fixed-radius uniform disc.
    fixed = PowerLawPressure(MU, radius, 0.0, math.inf)
    np.testing.assert_allclose(fixed.max_moment(fn), expected, rtol=1e-14)
    with pytest.raises(InputError, match=r"^mu, fn, radius="):
        uniform_disc_max_moment([MU, MU], [1.0, 2.0, 3.0], radius)


# --- bad input --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"gamma": 0.5}, "gamma"),
        ({"gamma": -0.1}, "gamma"),
        ({"k": 0}, "k"),
        ({"k": -math.inf}, "k"),
        ({"k": math.nan}, "k"),
        ({"k": K_MIN / 2}, "k"),
        ({"k": 1e-308}, "k"),
        ({"delta": -1.0}, "delta"),
        ({"delta": 0.0}, "delta"),
        ({"mu": -0.1}, "mu"),
    ],
)
def test_bad_parameters(kwargs, name):
    params = {"mu": MU, "delta": DELTA, "gamma": GAMMA, "k": 2.0} | kwargs
    with pytest.raises(InputError, match=rf"^{name}="):
        PowerLawPressure(**params)


def test_bad_inputs_to_methods():
    model = PowerLawPressure(MU, DELTA, GAMMA, 2.0)
    with pytest.raises(InputError, match=r"^fn="):
        model.radius(math.nan)
    with pytest.raises(InputError, match=r"^fn="):
        model.limit_surface([1.0, -1.0])
    with pytest.raises(InputError, match=r"^fn="):
        model.exact_limit_curve(0.0)
    with pytest.raises(InputError, match=r"^n="):
        model.exact_limit_curve(FN, n=0)
    with pytest.raises(InputError, match=r"^n="):
        model.elliptic_fit_error(FN, n=0)
    with pytest.raises(InputError, match=r"^rho="):
        model.pressure(-0.5, FN)
    with pytest.raises(InputError, match=r"^k="):
        moment_ratio(0)
    with pytest.raises(InputError, match=r"^mu="):
        PowerLawPressure(0.0, DELTA, GAMMA).elliptic_fit_error(FN)
    with pytest.raises(InputError, match=r"^radius="):
        uniform_disc_max_moment(MU, FN, -1.0)
