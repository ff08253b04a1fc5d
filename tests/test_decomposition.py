"""The RB/NRB split: QP backends, closed form and batched solve agree with each other and
with the thesis' eq. A.4–A.5, and the projection has the properties of one."""

from __future__ import annotations

import numpy as np
import pytest

from planner.decomposition import (
    build_decomposition_qp,
    card_decomposition,
    card_slip_decomposition,
    pinned_point_constraint,
    project,
    project_batch,
    solve_decomposition,
)
from planner.exceptions import InputError, SolverError, UnknownNameError
from planner.kinematics import contact_weights, planar_grasp_jacobian
from planner.qp import available_qp_solvers

from .grasps import random_planar_grasp, random_spatial_grasp

# Its outcome depends on optional extras; CI runs it again with ".[dev]" (-m extras).
pytestmark = pytest.mark.extras
SOLVERS = available_qp_solvers()
# Agreement with the closed form, relative to the twist's size, each backend at the tight
# settings of planner.qp (the bar is 1e-8 for OSQP).
TOLERANCE = {
    "osqp": 1e-9,
    "clarabel": 1e-8,
    "daqp": 1e-10,
    "quadprog": 1e-10,
    "proxqp": 1e-8,
    "piqp": 1e-8,
    "highs": 1e-8,
}

R, V_SPEED = 0.015, 0.003  # the thesis' card: contacts 15 mm from the centre, 3 mm/s


def card(q: float, beta: float, r: float = R):
    """J, v, W for the card turned clockwise by q, finger velocity at beta in the local frame."""
    pts = np.array([[r * np.sin(q), r * np.cos(q)], [-r * np.sin(q), -r * np.cos(q)]])
    J = planar_grasp_jacobian(pts, [-q, -q])
    a, b = V_SPEED * np.cos(beta), V_SPEED * np.sin(beta)
    return J, np.array([a, b, 0.0, -a, -b, 0.0]), contact_weights(r, 2)


Q_GRID = np.radians([0.0, 10.0, 33.0, 60.0, 89.0])


@pytest.mark.parametrize("q", Q_GRID)
@pytest.mark.parametrize("beta", [0.0, 0.7, 2.0])
def test_card_closed_form_a4_a5_at_every_q(q, beta):
    J, v, W = card(q, beta)
    a, b = V_SPEED * np.cos(beta), V_SPEED * np.sin(beta)
    # Eq. A.4-A.5 as printed, for finger 1; finger 2 mirrors it through the centre.
    v_rb = np.array([0.5 * a, 0.0, -a / (2 * R)])
    v_nrb = np.array([0.5 * a, b, a / (2 * R)])
    expected_rb = np.r_[v_rb, -v_rb[:2], v_rb[2]]
    expected_nrb = np.r_[v_nrb, -v_nrb[:2], v_nrb[2]]
    np.testing.assert_allclose(
        np.r_[card_decomposition(V_SPEED, beta, R)], np.r_[v_rb, v_nrb], atol=1e-18
    )
    d = project(J, v, W)
    np.testing.assert_allclose(d.rigid, expected_rb, atol=1e-15)
    np.testing.assert_allclose(d.nonrigid, expected_nrb, atol=1e-15)
    batch = project_batch(J[None], v[None], W)
    np.testing.assert_allclose(batch.rigid[0], expected_rb, atol=1e-15)
    for solver in SOLVERS:
        s = solve_decomposition(J, v, W, solver=solver)
        np.testing.assert_allclose(
            s.rigid, expected_rb, atol=TOLERANCE[solver] * V_SPEED, err_msg=solver
        )


def test_card_batch_over_the_whole_quarter_turn():
    qs = np.linspace(0, np.pi / 2, 1000)
    cards = [card(q, 0.4) for q in qs]
    d = project_batch(
        np.stack([c[0] for c in cards]), np.stack([c[1] for c in cards]), contact_weights(R, 2)
    )
    a = V_SPEED * np.cos(0.4)
    np.testing.assert_allclose(
        d.rigid[:, :3], np.broadcast_to([0.5 * a, 0.0, -a / (2 * R)], (1000, 3)), atol=1e-15
    )
    np.testing.assert_allclose(d.orthogonality_residual(), 0.0, atol=1e-15)


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_methods_agree_on_random_planar_grasps(n, rng):
    for _ in range(5):
        J, v, W = random_planar_grasp(rng, n)
        check_agreement(J, v, W)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_methods_agree_on_random_spatial_grasps(n, rng):
    for _ in range(5):
        J, v, W = random_spatial_grasp(rng, n)
        check_agreement(J, v, W)


def check_agreement(J, v, W):
    scale = np.abs(v).max()
    ref = project(J, v, W)
    batch = project_batch(J[None], v[None], W)
    np.testing.assert_allclose(batch.rigid[0], ref.rigid, atol=1e-12 * scale)
    for solver in SOLVERS:
        s = solve_decomposition(J, v, W, solver=solver)
        np.testing.assert_allclose(
            s.rigid, ref.rigid, atol=TOLERANCE[solver] * scale, err_msg=solver
        )


@pytest.mark.parametrize("kind", ["planar", "spatial"])
def test_projection_is_idempotent_and_w_orthogonal(kind, rng):
    J, v, W = (random_planar_grasp if kind == "planar" else random_spatial_grasp)(rng, 4)
    d = project(J, v, W)
    Wm = np.diag(W)
    scale = v @ Wm @ v
    assert abs(d.rigid @ Wm @ d.nonrigid) < 1e-13 * scale
    again = project(J, d.rigid, W)
    np.testing.assert_allclose(again.rigid, d.rigid, atol=1e-14)
    np.testing.assert_allclose(project(J, d.nonrigid, W).rigid, 0.0, atol=1e-14)
    assert d.orthogonality_residual() < 1e-14
    assert d.range_residual() < 1e-15
    # Pythagoras in the W-norm: the RB fraction and the two norms add up.
    assert d.rb_norm() ** 2 + d.nrb_norm() ** 2 == pytest.approx(scale, rel=1e-12)
    assert d.nrb_cost() == pytest.approx(0.5 * d.nrb_norm() ** 2, rel=1e-14)


def test_rigid_motion_has_no_nrb_part(rng):
    J, _, W = random_spatial_grasp(rng, 3)
    V = rng.normal(size=6)
    d = project(J, J @ V, W)
    np.testing.assert_allclose(d.nonrigid, 0.0, atol=1e-13)
    np.testing.assert_allclose(d.object_twist, V, rtol=1e-10)
    assert d.rb_fraction() == pytest.approx(1.0)
    zero = project(J, np.zeros(9), W)
    np.testing.assert_array_equal(zero.rigid, 0.0)
    assert zero.rb_fraction() == 0.0


def test_split_ignores_the_weights_scale_but_not_their_shape(rng):
    J, v, W = random_planar_grasp(rng, 3)
    a = project(J, v, W)
    b = project(J, v, 1e4 * W)
    np.testing.assert_allclose(a.rigid, b.rigid, atol=1e-15)
    c = project(J, v, contact_weights(0.05, 3))
    assert np.abs(c.rigid - a.rigid).max() > 1e-6


def test_full_weight_matrix_equals_its_diagonal(rng):
    J, v, W = random_planar_grasp(rng, 3)
    np.testing.assert_allclose(project(J, v, np.diag(W)).rigid, project(J, v, W).rigid, atol=1e-16)


def test_rank_deficient_jacobian_still_has_a_unique_rb_part(rng):
    # One soft contact on a spatial object: J is 3 x 6, rank 3; every contact twist is rigid.
    J, v, W = random_spatial_grasp(rng, 1)
    d = project(J, v, W)
    np.testing.assert_allclose(d.rigid, v, atol=1e-15)
    batch = project_batch(J[None], v[None], W)
    np.testing.assert_allclose(batch.rigid[0], v, atol=1e-15)
    np.testing.assert_allclose(batch.object_twist[0], d.object_twist, atol=1e-12)
    for solver in SOLVERS:
        s = solve_decomposition(J, v, W, solver=solver)
        np.testing.assert_allclose(
            s.rigid, v, atol=TOLERANCE[solver] * np.abs(v).max(), err_msg=solver
        )
    # Constraints on an undetermined twist are refused with the remedy named.
    with pytest.raises(InputError, match="full column rank"):
        build_decomposition_qp(J, v, W, lb=-np.ones(6), ub=np.ones(6))
    # project() takes equalities on any grasp: fixing the undetermined part makes v_h unique.
    A = np.linalg.svd(J)[2][3:]  # a basis of null(J)
    fixed = project(J, v, W, A=A, b=np.zeros(3))
    np.testing.assert_allclose(fixed.rigid, v, atol=1e-15)
    np.testing.assert_allclose(A @ fixed.object_twist, 0.0, atol=1e-15)


def test_batch_with_mixed_rank_instances(rng):
    # Nearly and exactly rank-deficient instances in one batch take the SVD path.
    grasps = [random_spatial_grasp(rng, n) for n in (1, 2, 3, 1, 4)]
    Js = [np.pad(J, ((0, 12 - J.shape[0]), (0, 0))) for J, _, _ in grasps]
    vs = [np.pad(v, (0, 12 - v.size)) for _, v, _ in grasps]
    W = contact_weights(0.02, 4)
    d = project_batch(np.stack(Js), np.stack(vs), W)
    for i in range(5):
        ref = project(Js[i], vs[i], W)
        np.testing.assert_allclose(d.rigid[i], ref.rigid, atol=1e-14)


def test_pinned_centre_of_rotation(rng):
    J, v, W = card(0.3, 0.9)
    pin = np.array([0.004, -0.002])
    A, b = pinned_point_constraint(pin)
    d = project(J, v, W, A=A, b=b)
    # The pinned point does not move: velocity of the object at pin is v + ω ẑ × pin.
    vh = d.object_twist
    np.testing.assert_allclose(vh[:2] + vh[2] * np.array([-pin[1], pin[0]]), 0.0, atol=1e-15)
    for solver in SOLVERS:
        s = solve_decomposition(J, v, W, solver=solver, A=A, b=b)
        np.testing.assert_allclose(
            s.rigid, d.rigid, atol=TOLERANCE[solver] * V_SPEED, err_msg=solver
        )
    # Pinning the card's centre changes nothing here: the free optimum already turns about it.
    free = project(J, v, W)
    centred = project(J, v, W, A=pinned_point_constraint([0.0, 0.0])[0], b=np.zeros(2))
    np.testing.assert_allclose(centred.rigid, free.rigid, atol=1e-16)


def test_bounds_agree_with_the_active_set_closed_form():
    J, v, W = card(0.3, 0.2)
    free = project(J, v, W)
    omega_free = free.object_twist[2]
    cap = 0.5 * abs(omega_free)
    lb, ub = np.array([-1.0, -1.0, -cap]), np.array([1.0, 1.0, cap])
    # With the spin bound active, the optimum is the equality-constrained one (ω at the bound
    # on the side of the free optimum), and its multiplier has the sign of an active bound.
    bound = np.sign(omega_free) * cap
    active = project(J, v, W, A=[[0.0, 0.0, 1.0]], b=[bound])
    for solver in SOLVERS:
        s = solve_decomposition(J, v, W, solver=solver, lb=lb, ub=ub)
        np.testing.assert_allclose(
            s.object_twist, active.object_twist, atol=TOLERANCE[solver], err_msg=solver
        )


def test_slip_decomposition_rederives_a6_a7(rng):
    for _ in range(10):
        q, beta = rng.uniform(0, np.pi / 2), rng.uniform(-np.pi, np.pi)
        omega = rng.normal(0, 0.2)
        J, v, W = card(q, beta)
        V = np.array([0.0, 0.0, omega])  # the card spins about its centre
        slip = v - J @ V  # fingertip relative to the card
        d = project(J, slip, W)
        s_rb, s_nrb = card_slip_decomposition(V_SPEED, beta, R, omega)
        # Derived by hand (the printed A.6-A.7 are not dimensionally consistent): the NRB part
        # of the slip is the fingertips' NRB part, the RB part is J (v_h - V).
        a, b = V_SPEED * np.cos(beta), V_SPEED * np.sin(beta)
        np.testing.assert_allclose(
            s_rb, [0.5 * a + omega * R, 0.0, -a / (2 * R) - omega], atol=1e-18
        )
        np.testing.assert_allclose(s_nrb, [0.5 * a, b, a / (2 * R)], atol=1e-18)
        np.testing.assert_allclose(d.rigid[:3], s_rb, atol=1e-15)
        np.testing.assert_allclose(d.nonrigid[:3], s_nrb, atol=1e-15)
        # The NRB part of the slip is the NRB part of the fingertip motion.
        np.testing.assert_allclose(d.nonrigid, project(J, v, W).nonrigid, atol=1e-15)


def test_build_is_pure_and_checks_shapes(rng):
    J, v, W = random_planar_grasp(rng, 2)
    p = build_decomposition_qp(J, v, W, lb=[-1, -1, -1], ub=[1, 1, 1])
    np.testing.assert_allclose(p.P, J.T @ np.diag(W) @ J)
    np.testing.assert_allclose(p.q, -J.T @ (W * v))
    p.check_constraints()
    with pytest.raises(InputError, match="contact_twists"):
        build_decomposition_qp(J, v[:-1], W)
    with pytest.raises(InputError, match="weights"):
        build_decomposition_qp(J, v, -W)
    with pytest.raises(InputError, match="weights"):
        build_decomposition_qp(J, v, np.diag(W) + np.triu(np.ones((6, 6)), 1))
    with pytest.raises(InputError, match="lb"):
        build_decomposition_qp(J, v, W, lb=[1, 1, 1], ub=[0, 0, 0])
    with pytest.raises(InputError, match="b"):
        build_decomposition_qp(J, v, W, A=[[1, 0, 0]])


def test_unknown_solver_lists_the_installed_ones(rng):
    J, v, W = random_planar_grasp(rng, 2)
    with pytest.raises(UnknownNameError, match="osqp") as info:
        solve_decomposition(J, v, W, solver="no-such-solver")
    assert set(SOLVERS) <= set(info.value.valid)


@pytest.mark.parametrize("solver", SOLVERS)
def test_infeasible_constraints_raise_with_the_backend_status(solver, rng):
    J, v, W = random_planar_grasp(rng, 2)
    with pytest.raises(SolverError) as info:
        solve_decomposition(
            J, v, W, solver=solver, lb=[0, 0, 0], ub=[1, 1, 1], A=[[1, 0, 0]], b=[-1.0]
        )
    assert info.value.solver == solver
    assert info.value.status


def test_an_iteration_limit_is_a_failure_not_a_solution(rng):
    J, v, W = random_planar_grasp(rng, 4)
    with pytest.raises(SolverError, match="osqp") as info:
        solve_decomposition(
            J,
            v,
            W,
            solver="osqp",
            settings={"max_iter": 1},
            lb=-np.ones(3) * 1e-4,
            ub=np.ones(3) * 1e-4,
        )
    assert "max" in str(info.value.status).lower() or "KKT" in str(info.value)


def _bounded_stack(rng, make, n, batch=40):
    """A stack of random grasps with box bounds drawn around the unconstrained optimum, so
    that some bounds are active and some are not."""
    Js, vs, Ws = zip(*(make(rng, n) for _ in range(batch)), strict=True)
    J, v = np.stack(Js), np.stack(vs)
    W = np.stack([np.diag(w) if np.ndim(w) == 2 else w for w in Ws])
    free = project_batch(J, v, W).object_twist
    span = np.abs(free) + 1e-4
    lb = free - span * rng.uniform(-0.8, 1.5, free.shape)
    ub = np.maximum(lb, free + span * rng.uniform(-0.8, 1.5, free.shape))
    lb[rng.random(free.shape) < 0.2] = -np.inf
    return J, v, W, lb, ub


@pytest.mark.parametrize(
    ("make", "n"),
    [
        (random_planar_grasp, 2),
        (random_planar_grasp, 5),
        (random_spatial_grasp, 3),
        (random_spatial_grasp, 5),
    ],
)
def test_bounded_batch_matches_the_qp_and_its_kkt(rng, make, n):
    J, v, W, lb, ub = _bounded_stack(rng, make, n)
    d = project_batch(J, v, W, lb=lb, ub=ub)
    assert d.method == "batch"  # the active-set iteration settled every instance
    active = 0
    for i in range(len(v)):
        ref = solve_decomposition(J[i], v[i], W[i], lb=lb[i], ub=ub[i])
        scale = max(1.0, float(np.linalg.norm(ref.object_twist)))
        assert np.linalg.norm(d.object_twist[i] - ref.object_twist) <= 1e-8 * scale
        x = d.object_twist[i]
        assert np.all(x >= lb[i] - 1e-15)
        assert np.all(x <= ub[i] + 1e-15)
        # KKT by hand: the gradient of ½|v − Jx|²_W vanishes along every free component
        # and points out of the box at every active one.
        Wi = np.diag(W[i]) if W.ndim == 2 else W[i]
        grad = J[i].T @ Wi @ (J[i] @ x - v[i])
        tol = 1e-9 * (np.abs(J[i].T @ Wi @ v[i]) + 1e-12)
        at_ub, at_lb = np.isclose(x, ub[i], rtol=1e-12), np.isclose(x, lb[i], rtol=1e-12)
        assert np.all(np.abs(grad[~(at_ub | at_lb)]) <= tol[~(at_ub | at_lb)])
        assert np.all(grad[at_ub & ~at_lb] <= tol[at_ub & ~at_lb])
        assert np.all(grad[at_lb & ~at_ub] >= -tol[at_lb & ~at_ub])
        active += int(np.sum(at_ub | at_lb))
    assert active > 0  # the draw really exercised the bounds


def test_bounded_batch_hands_unsettled_instances_to_the_qp(rng, monkeypatch):
    import planner.decomposition as dec

    J, v, W, lb, ub = _bounded_stack(rng, random_planar_grasp, 3, batch=10)
    exact = project_batch(J, v, W, lb=lb, ub=ub)
    original = dec._box_active_set
    # An iteration allowed no step leaves every instance with an active bound unsettled.
    monkeypatch.setattr(dec, "_box_active_set", lambda *a: original(*a, max_iter=0))
    handed = project_batch(J, v, W, lb=lb, ub=ub)
    assert handed.method == "batch+qp:osqp"
    np.testing.assert_allclose(handed.object_twist, exact.object_twist, atol=1e-9)


def test_bounded_batch_bad_bounds_are_named(rng):
    J, v, W, lb, ub = _bounded_stack(rng, random_planar_grasp, 3, batch=4)
    with pytest.raises(InputError, match="lb"):
        project_batch(J, v, W, lb=ub + 1.0, ub=ub)
    with pytest.raises(InputError, match="ub"):
        project_batch(J, v, W, ub=np.ones(5))
    with pytest.raises(InputError, match="lb"):
        project_batch(J, v, W, lb=np.full(3, np.nan))
    # Bounds shared by every instance broadcast.
    shared = project_batch(J, v, W, lb=np.full(3, -1e-3), ub=np.full(3, 1e-3))
    assert np.all(np.abs(shared.object_twist) <= 1e-3 + 1e-15)
    # A rank-deficient instance has no unique bounded answer: refused, not guessed.
    J_bad = J.copy()
    J_bad[0] = 0.0
    with pytest.raises(InputError, match="jacobian"):
        project_batch(J_bad, v, W, lb=lb, ub=ub)


# --- project_batch's fast paths --------------------------------------------------------------


def _stack(rng, make, n, batch):
    Js, vs, Ws = zip(*(make(rng, n) for _ in range(batch)), strict=True)
    return np.stack(Js), np.stack(vs), np.stack(Ws)


def _random_spd(rng, batch, k, cond):
    """SPD matrices with eigenvalues spread log-uniformly over [1/cond, 1] and scaled rows,
    so that the entries span several orders of magnitude (as J'WJ does: m/s against rad/s)."""
    Q = np.linalg.qr(rng.normal(size=(batch, k, k)))[0]
    eig = np.exp(rng.uniform(-np.log(cond), 0.0, (batch, k)))
    eig[:, 0], eig[:, -1] = 1.0, 1.0 / cond
    S = np.exp(rng.uniform(-5.0, 2.0, (batch, k)))
    P = S[:, :, None] * (Q * eig[:, None, :]) @ np.swapaxes(Q, 1, 2) * S[:, None, :]
    return 0.5 * (P + np.swapaxes(P, 1, 2))


@pytest.mark.parametrize("k", [1, 2, 3, 4, 5, 6])
@pytest.mark.parametrize("cond", [10.0, 1e6, 1e10])
def test_batched_ldl_solve_matches_lapack(rng, k, cond):
    import planner.decomposition as dec

    P = _random_spd(rng, 200, k, cond)
    rhs = rng.normal(size=(200, k))
    # The written-out k = 3 solve (what _spd_solve picks for k = 3) and the row-wise one for
    # any k, against LAPACK's LU.
    for solve in (dec._spd_solve, dec._ldl_solve):
        with np.errstate(all="ignore"):
            x, pivots = solve(P, rhs)
        ref = np.linalg.solve(P, rhs[..., None])[..., 0]
        # Both solves are backward stable, and insensitive to the symmetric diagonal scaling
        # S: their difference is bounded by ~cond rounding errors.
        err = np.linalg.norm(x - ref, axis=1) / np.linalg.norm(ref, axis=1)
        assert np.all(err <= 50 * cond * np.finfo(float).eps)
        # The pivots are the squared diagonal of the Cholesky factor (the small ones of an
        # ill-conditioned matrix to its condition number times the rounding error).
        L = np.linalg.cholesky(P)
        diag = np.diagonal(L, axis1=1, axis2=2)
        np.testing.assert_allclose(pivots.T, diag**2, rtol=100 * cond * np.finfo(float).eps)
        # Well posed: every instance's Cholesky pivots within 1e-7 of each other.
        assert dec._well_posed(x, pivots) == np.all(diag.min(1) > 1e-7 * diag.max(1))


def test_batched_ldl_flags_singular_and_indefinite_matrices(rng):
    import planner.decomposition as dec

    P = _random_spd(rng, 6, 3, 10.0)
    P[1] = 0.0  # no information at all
    P[2] = np.outer([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])  # rank 1
    P[3, 2, 2] = -1.0  # indefinite
    rhs = rng.normal(size=(6, 3))
    for k_solve in (dec._spd_solve, dec._ldl_solve):
        with np.errstate(all="ignore"):
            x, pivots = k_solve(P, rhs)
        assert not dec._well_posed(x, pivots)
        assert dec._well_posed(x[[0, 4, 5]], pivots[:, [0, 4, 5]])
    # A stack whose instances differ in scale by far more than the pivot ratio, each one
    # well posed: the stack-wide shortcut fails, the per-instance check passes.
    wide = P[[0, 4, 5]] * np.array([1e-12, 1.0, 1e12])[:, None, None]
    x, pivots = dec._spd_solve(wide, rhs[[0, 4, 5]])
    assert pivots.min() < 1e-14 * pivots.max()
    assert dec._well_posed(x, pivots)


@pytest.mark.parametrize(
    ("make", "n"),
    [
        (random_planar_grasp, 2),
        (random_planar_grasp, 4),
        (random_planar_grasp, 6),
        (random_spatial_grasp, 2),
        (random_spatial_grasp, 3),
        (random_spatial_grasp, 5),
    ],
)
def test_batch_matches_least_squares_and_every_weight_layout(rng, make, n):
    J, v, w = _stack(rng, make, n, 60)
    d = project_batch(J, v, w)
    assert d.method == "batch"
    # Independent reference: least squares on W^½ J, instance by instance.
    s = np.sqrt(w)
    ref = np.stack(
        [np.linalg.lstsq(J[i] * s[i][:, None], v[i] * s[i], rcond=None)[0] for i in range(60)]
    )
    scale = np.abs(ref).max(axis=1, keepdims=True)
    # Normal equations: the error grows with cond(J'WJ) = cond(W^½J)², up to ~1e4 here.
    assert np.all(np.abs(d.object_twist - ref) <= 1e-11 * scale)
    for i in (0, 31, 59):
        one = project(J[i], v[i], w[i])
        np.testing.assert_allclose(d.rigid[i], one.rigid, atol=1e-13 * np.abs(v[i]).max())
    np.testing.assert_allclose(d.rigid + d.nonrigid, v, atol=1e-18)
    # The same split from the full matrices, stacked or shared, and from a shared diagonal:
    # other sums and another LDLᵀ (the diagonal is solved in C where compiled), so they
    # agree to the normal equations' perturbation bound, 10 cond(JᵀWJ) ε relative.
    W = w[:, :, None] * np.eye(w.shape[1])
    cond = np.linalg.cond(np.swapaxes(J, 1, 2) @ W @ J)[:, None]
    agree = 10.0 * cond * np.finfo(float).eps * scale
    for other in (project_batch(J, v, W), project_batch(J, v, list(W))):
        assert other.weights_given.ndim == 3
        assert np.all(np.abs(other.object_twist - d.object_twist) <= agree)
    shared_diag = project_batch(J, v, w[0])
    shared_full = project_batch(J, v, W[0])
    cond_0 = np.linalg.cond(np.swapaxes(J, 1, 2) @ W[0] @ J)[:, None]
    assert np.all(
        np.abs(shared_full.object_twist - shared_diag.object_twist)
        <= 10.0 * cond_0 * np.finfo(float).eps * scale
    )
    # A Jacobian shared by every instance broadcasts like a stacked one.
    np.testing.assert_array_equal(
        project_batch(J[0], v, w).object_twist,
        project_batch(np.repeat(J[:1], 60, 0), v, w).object_twist,
    )


def test_parts_are_j_vh_and_the_rest_from_every_method(rng):
    # The RB/NRB parts are formed on first read: they are J v_h and v − J v_h, and they add
    # back to the given twists, for the batch, the closed form and the QP alike.
    J, v, w = _stack(rng, random_spatial_grasp, 4, 6)
    batch = project_batch(J, v, w)
    np.testing.assert_array_equal(batch.contact_twists, v)
    np.testing.assert_allclose(
        batch.rigid, np.einsum("bij,bj->bi", J, batch.object_twist), rtol=0, atol=1e-16
    )
    np.testing.assert_allclose(batch.rigid + batch.nonrigid, v, rtol=0, atol=1e-16)
    W = np.diag(w[0])  # the first instance's weights as a matrix
    for d in (project(J[0], v[0], W), solve_decomposition(J[0], v[0], W)):
        np.testing.assert_array_equal(d.contact_twists, v[0])
        np.testing.assert_allclose(d.rigid, J[0] @ d.object_twist, rtol=0, atol=1e-16)
        np.testing.assert_allclose(d.rigid + d.nonrigid, v[0], rtol=0, atol=1e-16)
        np.testing.assert_allclose(d.rigid, batch.rigid[0], rtol=0, atol=1e-9 * np.abs(v).max())


def test_parts_do_not_follow_the_callers_twists_changed_later(rng):
    # The parts are formed on first read, but from the twists as given to the split.
    J, v, w = _stack(rng, random_planar_grasp, 3, 4)
    expected = project_batch(J, v.copy(), w).nonrigid
    for d, given in ((project_batch(J, v, w), v), (project(J[0], v[0], np.diag(w[0])), v[0])):
        given_before = given.copy()
        given[:] = 0.0  # the caller reuses its buffer
        np.testing.assert_array_equal(d.contact_twists, given_before)
        reference = expected if d.nonrigid.ndim == 2 else expected[0]
        np.testing.assert_allclose(d.nonrigid, reference, rtol=0, atol=1e-15)
        given[:] = given_before


def test_batch_keeps_the_diagonal_and_builds_w_on_demand(rng):
    J, v, w = _stack(rng, random_planar_grasp, 3, 20)
    d = project_batch(J, v, w)
    assert d.weights_given.shape == (20, 9)
    W = np.stack([np.diag(wi) for wi in w])
    np.testing.assert_array_equal(d.weights, W)
    full = project_batch(J, v, W)
    # The diagonal shortcuts of the norms and residuals agree with the matrix forms.
    for name in ("nrb_cost", "rb_norm", "nrb_norm", "rb_fraction"):
        np.testing.assert_allclose(getattr(d, name)(), getattr(full, name)(), rtol=1e-13)
    assert np.all(d.orthogonality_residual() < 1e-16)
    np.testing.assert_allclose(
        d.orthogonality_residual(), full.orthogonality_residual(), rtol=0, atol=1e-17
    )
    shared = project_batch(J, v, w[0])
    np.testing.assert_array_equal(shared.weights, np.broadcast_to(np.diag(w[0]), (20, 9, 9)))
    # An empty stack is an empty split.
    empty = project_batch(J[:0], v[:0], w[0])
    assert empty.object_twist.shape == (0, 3)
    assert empty.weights.shape == (0, 9, 9)


def test_batch_bad_inputs_name_the_argument(rng):
    J, v, w = _stack(rng, random_planar_grasp, 2, 5)
    bad_twists = v.copy()
    bad_twists[1, 2] = np.nan
    bad_jacobian = J.copy()
    bad_jacobian[3, 0, 1] = np.inf
    cases = [
        ((J, bad_twists, w), "contact_twists"),
        ((J, v[0], w), "contact_twists"),
        ((J, "abc", w), "contact_twists"),
        ((bad_jacobian, v, w), "jacobian"),
        ((J[:, :5], v, w), "jacobian"),
        ((J[:, :, :0], v, w), "jacobian"),
        ((None, v, w), "jacobian"),
        ((J, v, -w), "weights"),
        ((J, v, w * np.array([1.0, 0.0, 1.0, 1.0, 1.0, 1.0])), "weights"),
        ((J, v, np.where(w == w.max(), np.inf, w)), "weights"),
        ((J, v, np.full_like(w, np.nan)), "weights"),
        ((J, v, w[:, :5]), "weights"),
        ((J, v, "abc"), "weights"),
        ((J, v, {"a": 1}), "weights"),
        ((J, v, np.ones((6, 6)) + np.triu(np.ones((6, 6)), 1)), "weights"),
        # The first bad argument is named, in argument order.
        ((J[:, :5], bad_twists, w), "contact_twists"),
        ((bad_jacobian, v, -w), "jacobian"),
    ]
    for args, name in cases:
        with pytest.raises(InputError) as info:
            project_batch(*args)
        assert info.value.args[0].startswith(f"{name}="), (name, str(info.value))


def test_bounded_batch_is_the_same_from_the_full_weight_matrices(rng):
    J, v, w, lb, ub = _bounded_stack(rng, random_spatial_grasp, 4, batch=30)
    diag = project_batch(J, v, w, lb=lb, ub=ub)
    full = project_batch(J, v, w[:, :, None] * np.eye(w.shape[1]), lb=lb, ub=ub)
    assert diag.method == full.method == "batch"
    scale = np.abs(diag.object_twist).max(axis=1, keepdims=True)
    assert np.all(np.abs(full.object_twist - diag.object_twist) <= 1e-12 * scale)
