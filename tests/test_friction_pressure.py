"""Tests of planner.friction.pressure against independent references.

References: closed forms derived by hand (Hertz p0 = 3 f_n / (2π a²), c_2 = 3π/16,
c_inf = 2/3, small/large-COR asymptotes), direct scipy quadrature and brute-force 2-D sums.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import ellipe

from planner.exceptions import InputError
from planner.friction.pressure import (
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


@pytest.mark.parametrize("k", [0.7, 2.0, math.inf])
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


@pytest.mark.parametrize("k", [2.0, math.inf])
def test_elliptic_fit_error_small_but_nonzero(k):
    model = PowerLawPressure(MU, DELTA, GAMMA, k)
    err = model.elliptic_fit_error(FN, n=11)
    assert 0.01 < err < 0.1
    # Dimensionless: another μ, δ, γ, f_n give the same error.
    other = PowerLawPressure(0.2, 0.05, 0.1, k).elliptic_fit_error(0.3, n=11)
    assert other == pytest.approx(err, rel=1e-7)
    # Not smaller than the error at any sampled point of the exact curve.
    curve = model.exact_limit_curve(FN, n=11)
    ft, mn = curve.tangential_force, curve.normal_moment
    gauge = model.limit_surface(FN).gauge(np.stack((ft, 0 * ft, mn), axis=-1))
    assert err >= np.max(np.abs(gauge - 1)) - 1e-12


def test_uniform_disc_max_moment():
    fn, radius = np.array([0.5, 2.0]), 0.015
    expected = moment_ratio(math.inf) * MU * fn * radius
    np.testing.assert_allclose(uniform_disc_max_moment(MU, fn, radius), expected, rtol=1e-15)
    np.testing.assert_allclose(uniform_disc_max_moment(MU, fn, radius), 2 / 3 * MU * fn * radius)
    # γ = 0 keeps the disc radius at δ, the thesis' fixed-radius uniform disc.
    fixed = PowerLawPressure(MU, radius, 0.0, math.inf)
    np.testing.assert_allclose(fixed.max_moment(fn), expected, rtol=1e-14)


# --- bad input --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"gamma": 0.5}, "gamma"),
        ({"gamma": -0.1}, "gamma"),
        ({"k": 0}, "k"),
        ({"k": -math.inf}, "k"),
        ({"k": math.nan}, "k"),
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
    with pytest.raises(InputError, match=r"^rho="):
        model.pressure(-0.5, FN)
    with pytest.raises(InputError, match=r"^k="):
        moment_ratio(0)
    with pytest.raises(InputError, match=r"^mu="):
        PowerLawPressure(0.0, DELTA, GAMMA).elliptic_fit_error(FN)
    with pytest.raises(InputError, match=r"^radius="):
        uniform_disc_max_moment(MU, FN, -1.0)
