"""The elliptic soft-finger limit surface: membership, normality, maximum dissipation."""

from __future__ import annotations

import numpy as np
import pytest

from planner.exceptions import InputError
from planner.friction import ContactState, EllipticLimitSurface

MU, FN, MN_MAX = 0.38, 1.0, 0.00247  # the thesis' card (MODEL.md §4)


def random_slips(rng: np.random.Generator, n: int) -> np.ndarray:
    s = rng.normal(size=(n, 3))
    s[:, :2] *= 1e-3  # m/s
    s[:, 2] *= 0.2  # rad/s
    return s


def boundary_wrenches(
    surface: EllipticLimitSurface, n: int, rng: np.random.Generator
) -> np.ndarray:
    """Points of the ellipse by its parametrisation (independent of the gauge)."""
    t = rng.uniform(0, np.pi, n)
    u = rng.uniform(0, 2 * np.pi, n)
    F, M = float(surface.max_force), float(surface.max_moment)
    return np.stack([F * np.sin(t) * np.cos(u), F * np.sin(t) * np.sin(u), M * np.cos(t)], -1)


def test_lambda_from_max_moment_matches_thesis_value():
    surface = EllipticLimitSurface.from_max_moment(MU, FN, MN_MAX)
    assert float(surface.lam) == pytest.approx(0.0065, rel=1e-3)
    assert float(surface.max_moment) == pytest.approx(MN_MAX, rel=1e-12)


@pytest.mark.parametrize("lam", [0.0065, 0.02, 1e-4, 0.0])
def test_flow_rule_wrench_lies_on_the_surface(lam, rng):
    surface = EllipticLimitSurface(MU, FN, lam)
    s = random_slips(rng, 200)
    w = surface.wrench_from_slip(s)
    np.testing.assert_allclose(surface.gauge(w), 1.0, atol=1e-12)
    assert np.all(surface.classify(w) == ContactState.SLIDE)


@pytest.mark.parametrize("lam", [0.0065, 0.02, 1e-4])
def test_slip_is_normal_to_the_surface_at_its_wrench(lam, rng):
    surface = EllipticLimitSurface(MU, FN, lam)
    s = random_slips(rng, 100)
    w = surface.wrench_from_slip(s)
    # The outward normal of |f|²/F² + m²/M² = 1 is (f/F², m/M²); the slip must be a
    # positive multiple of it (thesis §2.2, property 3).
    F, M = MU * FN, lam * MU * FN
    normal = np.concatenate([w[:, :2] / F**2, w[:, 2:] / M**2], axis=1)
    cos = np.sum(normal * s, 1) / np.linalg.norm(normal, axis=1) / np.linalg.norm(s, axis=1)
    np.testing.assert_allclose(cos, 1.0, atol=1e-12)
    # slip_direction inverts the flow rule: same direction as s.
    d = surface.slip_direction(w)
    np.testing.assert_allclose(np.cross(d, s), 0.0, atol=1e-12 * np.abs(s).max() * np.abs(d).max())
    assert np.all(np.sum(d * s, 1) > 0)
    # |s|_λ normalisation: the unit slip dissipates mu*fn.
    np.testing.assert_allclose(surface.dissipation(d), MU * FN, rtol=1e-12)


@pytest.mark.parametrize("lam", [0.0065, 0.03, 0.0])
def test_flow_rule_maximises_dissipation(lam, rng):
    surface = EllipticLimitSurface(MU, FN, lam)
    s = random_slips(rng, 50)
    w_star = surface.wrench_from_slip(s)
    others = boundary_wrenches(surface, 40000, rng)
    best = np.max(others @ s.T, axis=0)  # max over boundary wrenches, per slip
    D = surface.dissipation(s)
    np.testing.assert_allclose(np.sum(w_star * s, 1), D, rtol=1e-12)
    assert np.all(best <= D * (1 + 1e-12))
    assert np.all(best >= D * (1 - 5e-3))  # the dense sample gets close to the maximum


def test_dissipation_gradient_matches_finite_differences(rng):
    surface = EllipticLimitSurface(MU, FN, 0.0065)
    for s in random_slips(rng, 20):
        grad = surface.wrench_from_slip(s)
        fd = np.zeros(3)
        for i in range(3):
            h = 1e-6 * max(abs(s[i]), 1e-3)
            e = np.zeros(3)
            e[i] = h
            fd[i] = (surface.dissipation(s + e) - surface.dissipation(s - e)) / (2 * h)
        np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-10)


def test_gauge_gradient_matches_finite_differences(rng):
    surface = EllipticLimitSurface(MU, FN, 0.0065)
    for w in boundary_wrenches(surface, 20, rng) * rng.uniform(0.3, 2.0, (20, 1)):
        grad = surface.gauge_gradient(w)
        fd = np.zeros(3)
        for i, h in enumerate([1e-7, 1e-7, 1e-9]):
            e = np.zeros(3)
            e[i] = h
            fd[i] = (surface.gauge(w + e) - surface.gauge(w - e)) / (2 * h)
        np.testing.assert_allclose(grad, fd, rtol=1e-5)


def test_classify_inside_on_outside():
    surface = EllipticLimitSurface(MU, FN, 0.0065)
    F, M = MU * FN, 0.0065 * MU * FN
    w = np.array(
        [
            [0.5 * F, 0, 0],
            [0, 0, M],
            [F * np.cos(0.3), F * np.sin(0.3), 0],
            [0.8 * F, 0, 0.8 * M],
            [0, 0, 0],
        ]
    )
    assert surface.classify(w).tolist() == [
        ContactState.STICK,
        ContactState.SLIDE,
        ContactState.SLIDE,
        ContactState.OUTSIDE,
        ContactState.STICK,
    ]


def test_hard_finger_limit_without_division_by_zero(rng):
    hard = EllipticLimitSurface.hard_finger(MU, FN)
    # Any moment is outside a point contact; forces within the Coulomb circle are not.
    g = hard.gauge([[0.1, 0.0, 0.0], [0.1, 0.0, 1e-12], [0.0, 0.0, 0.0]])
    assert g[0] == pytest.approx(0.1 / MU)
    assert np.isinf(g[1])
    assert g[2] == 0.0
    s = random_slips(rng, 20)
    w = hard.wrench_from_slip(s)
    np.testing.assert_array_equal(w[:, 2], 0.0)
    np.testing.assert_allclose(np.linalg.norm(w[:, :2], axis=1), MU * FN, rtol=1e-12)
    np.testing.assert_allclose(hard.dissipation(s), MU * FN * np.linalg.norm(s[:, :2], axis=1))
    # A soft finger converges to it as λ → 0.
    soft = EllipticLimitSurface(MU, FN, 1e-9)
    np.testing.assert_allclose(soft.wrench_from_slip(s), w, atol=1e-12)
    d = hard.slip_direction(w)
    np.testing.assert_array_equal(d[:, 2], 0.0)


def test_zero_slip_gives_zero_wrench_and_no_warning():
    surface = EllipticLimitSurface(MU, FN, [0.0065, 0.0])
    np.testing.assert_array_equal(surface.wrench_from_slip(np.zeros((2, 3))), 0.0)
    np.testing.assert_array_equal(surface.gauge_gradient(np.zeros((2, 3))), 0.0)


def test_stacked_contacts_equal_one_at_a_time(rng):
    mu = rng.uniform(0.2, 1.0, 7)
    fn = rng.uniform(0.5, 5.0, 7)
    lam = rng.uniform(0.0, 0.02, 7)
    s = random_slips(rng, 7)
    stacked = EllipticLimitSurface(mu, fn, lam)
    w = stacked.wrench_from_slip(s)
    for i in range(7):
        single = EllipticLimitSurface(mu[i], fn[i], lam[i])
        np.testing.assert_allclose(w[i], single.wrench_from_slip(s[i]), rtol=1e-14)
        assert stacked.dissipation(s)[i] == pytest.approx(
            float(single.dissipation(s[i])), rel=1e-14
        )


@pytest.mark.parametrize(
    ("kwargs", "argument"),
    [
        ({"mu": -0.1, "fn": 1.0, "lam": 0.01}, "mu"),
        ({"mu": 0.3, "fn": np.nan, "lam": 0.01}, "fn"),
        ({"mu": 0.3, "fn": 1.0, "lam": -1.0}, "lam"),
        ({"mu": [0.3, 0.4], "fn": [1.0, 2.0, 3.0], "lam": 0.01}, "mu, fn, lam"),
    ],
)
def test_bad_parameters_name_the_argument(kwargs, argument):
    with pytest.raises(InputError, match=argument):
        EllipticLimitSurface(**kwargs)


def test_bad_wrench_and_interior_slip_direction_are_refused():
    surface = EllipticLimitSurface(MU, FN, 0.0065)
    with pytest.raises(InputError, match="wrench"):
        surface.gauge([1.0, 2.0])
    with pytest.raises(InputError, match="slip"):
        surface.dissipation([[np.inf, 0, 0]])
    with pytest.raises(InputError, match="on the limit surface"):
        surface.slip_direction([0.01, 0.0, 0.0])
    with pytest.raises(InputError, match="mn_max"):
        EllipticLimitSurface.from_max_moment(MU, 0.0, MN_MAX)
