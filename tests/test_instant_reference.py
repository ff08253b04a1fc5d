"""Planar instants against an independent reference: the minimum-dissipation SOCP in Clarabel.

The physics (:mod:`planner.physics`, :mod:`planner.friction.elliptic`): per contact the slip
is ``s = u − J V`` (fingertip twist less the object's material twist at the contact, in the
contact frame ``(l, m, n)``), its dissipation ``D(s) = μ f_n sqrt(s_l² + s_m² + λ² s_ω²)``,
and the object twist ``V`` minimises ``Σ D_i(u_i − J_i V) − w_extᵀ V`` (the load's power
enters linearly, so the reference stays exact with a load). Written as a second-order cone
program: minimise ``Σ t_i − w_extᵀ V`` subject to ``‖μ_i f_n,i (s_l, s_m, λ_i s_ω)‖ ≤ t_i``
(``(s_l, s_m)`` only for a hard finger, λ = 0), with the prescribed components as equalities;
solved here with Clarabel's own API, not through planner.

An interior-point method stops on the duality gap, and where the dissipation is smooth the
gap is quadratic in the twist's error: at gaps of 1e-10 Clarabel's twist is off by up to
3e-5 of the scale below (1e-6 at 1e-12, where more than half of the solves end
``AlmostSolved``). So the reference is Clarabel's answer made exact: its sticking set (the
cones at their apex) and its duals (the contact wrenches, ``w_i = −D_iᵀ z_i``) start a
Newton iteration, written here, on the optimality conditions of the SOCP, and the point it
reaches is accepted only with its certificate: equilibrium, the flow rule of every sliding
contact, zero slip and a wrench inside its limit surface at every sticking one. Those are
the KKT conditions of a convex problem, so the point is its minimum; where the minimum is
unique (checked by the reduced Hessian) it is the only answer planner may give.

Scales of the comparison: the grasp length ``L`` [m] is the largest distance of a contact
from the twist's reference point (or λ, if larger), the speed ``c`` [m/s] the largest
fingertip speed or spin times ``L``. Twist errors are ``|Δv| / c`` and ``L |Δω| / c``: the
error of the object's velocity at the contacts, relative to the fingertips' speed.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pytest
import scipy.sparse as sp

from planner.exceptions import InputError, LoadNotHeldError
from planner.friction import ContactState, EllipticLimitSurface
from planner.kinematics import planar_grasp_jacobian
from planner.quasistatic import (
    METHODS,
    MotionInstant,
    instant_residuals,
    solve_instant,
    solve_instant_twist,
)

clarabel = pytest.importorskip("clarabel")

TWIST_RTOL = 1e-8  # the agreement asked of planner's object twist, relative (scales above)


@dataclass
class Draw:
    """One random planar instant's data, SI units."""

    points: np.ndarray  # (n, 2) contact points [m]
    angles: np.ndarray  # (n,) contact-frame angles [rad]
    mu: np.ndarray  # (n,) [-]; 0: a frictionless finger
    fn: np.ndarray  # (n,) [N]
    lam: np.ndarray  # (n,) [m]; 0: a hard finger
    u: np.ndarray  # (3n,) fingertip twists [m/s, m/s, rad/s]
    wext: np.ndarray  # (3,) external wrench [N, N, N·m]
    prescribed: dict[int, float]

    @property
    def J(self) -> np.ndarray:  # noqa: N802 (the Jacobian, as in the formulas)
        return planar_grasp_jacobian(self.points, self.angles)

    def instant(self) -> MotionInstant:
        return MotionInstant(
            self.J,
            self.u,
            EllipticLimitSurface(self.mu, self.fn, self.lam),
            external_wrench=self.wext,
            prescribed=self.prescribed,
        )

    def scales(self) -> tuple[float, float]:
        """``(L [m], c [m/s])``: the grasp length and the fingertip speed."""
        L = max(float(np.hypot(*self.points.T).max()), float(self.lam.max()))
        u = self.u.reshape(-1, 3)
        c = max(float(np.abs(u[:, :2]).max()), L * float(np.abs(u[:, 2]).max()))
        for i, v in self.prescribed.items():
            c = max(c, abs(v) * (L if i == 2 else 1.0))
        return L, c


def draw(
    rng: np.random.Generator, *, load: bool = False, hard: bool = True, frictionless: bool = True
) -> Draw:
    """1–6 fingers within ±30 mm, μ in [0.2, 1] (0 with probability 0.15), f_n in [0.5, 5] N,
    λ in [0, 20 mm] (0 with probability 0.25), fingertips at ~3 mm/s and ~0.1 rad/s; with
    ``load``, an external wrench and (probability 0.3) one prescribed twist component."""
    n = int(rng.integers(1, 7))
    mu = rng.uniform(0.2, 1.0, n)
    if frictionless:
        mu = np.where(rng.random(n) < 0.15, 0.0, mu)
    lam = rng.uniform(0.0, 0.02, n) if hard else rng.uniform(0.002, 0.02, n)
    if hard:
        lam = np.where(rng.random(n) < 0.25, 0.0, lam)
    fn = rng.uniform(0.5, 5.0, n)
    u = np.column_stack([rng.normal(0, 3e-3, (n, 2)), rng.normal(0, 0.1, n)]).reshape(-1)
    wext, prescribed = np.zeros(3), {}
    if load:
        F = float((mu * fn).mean())
        wext = np.r_[rng.normal(0, 0.3 * F, 2), rng.normal(0, 0.3 * F * 0.02)]
        if rng.random() < 0.3:
            j = int(rng.integers(0, 3))
            prescribed = {j: float(rng.normal(0, 0.1 if j == 2 else 3e-3))}
    return Draw(rng.uniform(-0.03, 0.03, (n, 2)), rng.uniform(-np.pi, np.pi, n), mu, fn, lam, u,
                wext, prescribed)  # fmt: skip


@dataclass
class Reference:
    """The certified minimum: ``status`` is Clarabel's; the rest only where it solved."""

    status: str
    V: np.ndarray | None = None  # (3,) object twist [m/s, m/s, rad/s]
    value: float = np.nan  # minimum of Σ D_i − w_extᵀV [W]
    unique: bool = True  # whether V is the only minimiser
    sticking: tuple[int, ...] = ()  # contacts at rest relative to the object


class _Normalised:
    """The instant in units of ``L``, ``c`` and the largest ``μ f_n`` (numbers of order 1)."""

    def __init__(self, d: Draw) -> None:
        self.L, self.c = d.scales()
        F = d.mu * d.fn
        self.F0 = float(F.max()) if F.any() else 1.0
        self.ts = np.array([self.c, self.c, self.c / self.L])  # twist scale
        cs = np.tile(self.ts, d.mu.size)  # contact-twist scale (the same units)
        self.J = d.J * self.ts[None, :] / cs[:, None]
        self.u = d.u / cs
        self.F = F / self.F0
        self.lam = d.lam / self.L
        self.w = d.wext / np.array([self.F0, self.F0, self.F0 * self.L])
        self.friction = np.flatnonzero(self.F > 0)
        self.free = np.array([j not in d.prescribed for j in range(3)])
        self.v0 = np.array([d.prescribed.get(j, 0.0) for j in range(3)]) / self.ts

    def D(self, i: int) -> np.ndarray:  # noqa: N802 (D_i, as in the formulas)
        """``D_i`` with ``D(s) = ‖D_i s‖``: ``μ f_n diag(1, 1, λ)``, its spin row dropped on a
        hard finger (whose dissipation ignores the spin)."""
        rows = np.diag([1.0, 1.0, self.lam[i]])
        return self.F[i] * (rows if self.lam[i] > 0 else rows[:2])

    def slip(self, i: int, V: np.ndarray) -> np.ndarray:
        return self.u[3 * i : 3 * i + 3] - self.J[3 * i : 3 * i + 3] @ V

    def objective(self, V: np.ndarray) -> float:
        return sum(float(np.linalg.norm(self.D(i) @ self.slip(i, V))) for i in self.friction) - (
            float(self.w @ V)
        )


def _clarabel(p: _Normalised) -> tuple[str, np.ndarray, list[np.ndarray]]:
    """The SOCP in Clarabel's standard form ``min qᵀx, Ax + s = b, s ∈ K`` over
    ``x = (V, t)``: the cone rows ``s = (t_i, D_i (u_i − J_i V))``, equalities for the
    prescribed components. Returns the status, ``V`` and each contact's wrench from the duals
    (stationarity in ``V``: ``Σ J_iᵀ D_iᵀ z_i = w_ext``, so ``w_i = −D_iᵀ z_i`` balances)."""
    m = p.friction.size
    nx = 3 + m
    blocks, b, cones = [], [], []
    fixed = np.flatnonzero(~p.free)
    if fixed.size:
        rows = np.zeros((fixed.size, nx))
        rows[np.arange(fixed.size), fixed] = 1.0
        blocks.append(rows)
        b.append(p.v0[fixed])
        cones.append(clarabel.ZeroConeT(fixed.size))
    for j, i in enumerate(p.friction):
        D = p.D(i)
        top = np.zeros((1, nx))
        top[0, 3 + j] = -1.0
        rest = np.zeros((D.shape[0], nx))
        rest[:, :3] = D @ p.J[3 * i : 3 * i + 3]
        blocks += [top, rest]
        b += [np.zeros(1), D @ p.u[3 * i : 3 * i + 3]]
        cones.append(clarabel.SecondOrderConeT(1 + D.shape[0]))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    # 1e-10: the tightest gap every solve of the sweeps reaches as Solved (at 1e-12 most end
    # AlmostSolved at rounding); the Newton certificate below does the rest.
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    settings.max_iter = 200
    solver = clarabel.DefaultSolver(
        sp.csc_matrix((nx, nx)),
        np.r_[-p.w, np.ones(m)],
        sp.csc_matrix(np.vstack(blocks)),
        np.concatenate(b),
        cones,
        settings,
    )
    sol = solver.solve()
    z = np.asarray(sol.z)[fixed.size :]
    wrenches, at = [], 0
    for i in p.friction:
        D = p.D(i)
        zi = z[at + 1 : at + 1 + D.shape[0]]
        at += 1 + D.shape[0]
        wrenches.append(-(D.T @ zi))
    return str(sol.status), np.asarray(sol.x[:3], dtype=float), wrenches


def _kkt_point(
    p: _Normalised, V: np.ndarray, w: dict[int, np.ndarray], stuck: tuple[int, ...]
) -> tuple[np.ndarray, dict[int, np.ndarray]] | None:
    """Newton on the optimality conditions with the contacts ``stuck`` held: unknowns the free
    twist and the held contacts' wrenches (started at Clarabel's duals ``w``; a hard finger's
    moment is no unknown), equations equilibrium and the held contacts' slips (tangential only
    on a hard finger). The rest slide with ``w_i = F_i Λ s_i / |s_i|_Λ``. Steps are halved
    until the residual falls (a finger spinning in place is stiff). None where it fails."""
    E = np.eye(3)[:, p.free]
    kf = int(p.free.sum())
    slide = [i for i in p.friction if i not in stuck]
    comps = {i: [0, 1, 2] if p.lam[i] > 0 else [0, 1] for i in stuck}

    def system(x: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        Vx = p.v0 + E @ x[:kf]
        eq, deq = p.w.copy(), np.zeros((3, x.size))
        rows, drows = [], []
        at = kf
        for i in stuck:
            Ji, c = p.J[3 * i : 3 * i + 3], comps[i]
            wi = np.zeros(3)
            wi[c] = x[at : at + len(c)]
            eq += Ji.T @ wi
            deq[:, at : at + len(c)] = Ji.T[:, c]
            rows.append(p.slip(i, Vx)[c])
            row = np.zeros((len(c), x.size))
            row[:, :kf] = -(Ji @ E)[c]
            drows.append(row)
            at += len(c)
        for i in slide:
            Ji = p.J[3 * i : 3 * i + 3]
            Lw = np.array([1.0, 1.0, p.lam[i] ** 2])
            s = p.slip(i, Vx)
            r = float(np.sqrt(s @ (Lw * s)))
            if r == 0.0:
                return None
            eq += p.F[i] * Ji.T @ (Lw * s) / r
            H = p.F[i] * (np.diag(Lw) / r - np.outer(Lw * s, Lw * s) / r**3)
            deq[:, :kf] -= Ji.T @ H @ Ji @ E
        return np.concatenate([eq[p.free], *rows]), np.vstack([deq[p.free], *drows])

    x = np.concatenate([V[p.free], *[w[i][comps[i]] for i in stuck]])
    for _ in range(100):
        out = system(x)
        if out is None:
            return None
        residual, jac = out
        size = float(np.abs(residual).max(initial=0.0))
        if size < 1e-15:
            break
        step, t = np.linalg.lstsq(jac, -residual, rcond=None)[0], 1.0
        while t > 1e-10:
            trial = system(x + t * step)
            if trial is not None and np.abs(trial[0]).max(initial=0.0) < size:
                break
            t *= 0.5
        else:
            break  # the rounding floor: no step lowers the residual
        x = x + t * step
    # Equilibrium to 1e-12 of the largest μ f_n (rounding in the stiff directions of a
    # slowly slipping finger stops it above 1e-14): a twist error of 1e-12 / curvature.
    if size > 1e-12:
        return None
    at, held = kf, {}
    for i in stuck:
        held[i] = np.zeros(3)
        held[i][comps[i]] = x[at : at + len(comps[i])]
        at += len(comps[i])
    return p.v0 + E @ x[:kf], held


def _certified(p: _Normalised, V: np.ndarray, held: dict[int, np.ndarray], stuck) -> bool:
    """The KKT certificate: the held wrenches inside their limit surfaces, every sliding
    contact's slip nonzero (:func:`_kkt_point` met equilibrium and the held slips)."""
    for i in stuck:
        wi = held[i]
        size = np.hypot(wi[0], wi[1]) ** 2 + (wi[2] / p.lam[i] if p.lam[i] > 0 else 0.0) ** 2
        if np.sqrt(size) > p.F[i] * (1 + 1e-9):
            return False
    return all(np.linalg.norm(p.D(i) @ p.slip(i, V)) > 0 for i in p.friction if i not in stuck)


def _unique(p: _Normalised, V: np.ndarray, stuck: tuple[int, ...]) -> bool:
    """Whether ``V`` is the only minimiser: the sliding contacts' dissipation Hessian is
    positive definite on the free twists that keep the stuck contacts stuck (along a
    direction where it is singular every term is affine, and the minimum flat)."""
    E = np.eye(3)[:, p.free]
    rows = [
        (p.J[3 * i : 3 * i + 3] @ E)[c] for i in stuck for c in range(3) if c < 2 or p.lam[i] > 0
    ]
    if rows:
        A = np.vstack(rows)
        _, sv, vt = np.linalg.svd(A)
        rank = int((sv > 1e-10 * max(sv.max(initial=0.0), 1.0)).sum())
        N = vt[rank:].T
    else:
        N = np.eye(E.shape[1])
    if N.shape[1] == 0:
        return True
    H = np.zeros((N.shape[1], N.shape[1]))
    for i in p.friction:
        if i in stuck:
            continue
        Lw = np.array([1.0, 1.0, p.lam[i] ** 2])
        s = p.slip(i, V)
        r = float(np.sqrt(s @ (Lw * s)))
        Hs = p.F[i] * (np.diag(Lw) / r - np.outer(Lw * s, Lw * s) / r**3)
        B = p.J[3 * i : 3 * i + 3] @ E @ N
        H += B.T @ Hs @ B
    return bool(np.linalg.eigvalsh(H).min() > 1e-9 * max(np.abs(H).max(), 1.0))


def reference(d: Draw) -> Reference:
    """The exact minimum of ``d``'s SOCP, certified (see the module docstring)."""
    p = _Normalised(d)
    if not p.friction.size:
        return Reference("no friction")
    status, V, duals = _clarabel(p)
    if status != "Solved":
        return Reference(status)
    w = dict(zip(p.friction.tolist(), duals, strict=True))
    sizes = {i: float(np.linalg.norm(p.D(i) @ p.slip(i, V))) for i in p.friction}
    # Clarabel's twist is good to ~1e-4 here: a slip well above that slides, one far below
    # sticks; in between, each choice is tried and the certificate decides.
    sure = tuple(i for i in p.friction if sizes[i] < 1e-7)
    unsure = [i for i in p.friction if 1e-7 <= sizes[i] < 1e-3]
    for pick in itertools.chain.from_iterable(
        itertools.combinations(unsure, k) for k in range(len(unsure) + 1)
    ):
        stuck = tuple(sorted(sure + pick))
        found = _kkt_point(p, V, w, stuck)
        if found is not None and _certified(p, found[0], found[1], stuck):
            Vx = found[0]
            # The certified point must be Clarabel's minimum, made exact, not another.
            assert p.objective(Vx) <= p.objective(V) + 1e-9
            assert np.abs(Vx - V).max() < 3e-4  # (5e-5 at most in the sweeps)
            return Reference("Solved", Vx * p.ts, p.objective(Vx), _unique(p, Vx, stuck), stuck)
    raise AssertionError(
        f"no KKT point certifies Clarabel's answer (stuck {sure}, unsure {unsure})"
    )


def check_physics(d: Draw, sol) -> None:
    """planner's answer obeys the contact conditions, checked here from their definitions:
    wrenches inside their limit surfaces (zero on a frictionless finger, no moment on a hard
    one), the sliding ones on it along the slip, equilibrium, compatibility."""
    L, c = d.scales()
    F = d.mu * d.fn
    F0 = float(F.max()) if F.any() else 1.0
    w, s = sol.wrenches, sol.slips
    for i in range(d.mu.size):
        if F[i] == 0:
            assert np.abs(w[i]).max() == 0.0
            continue
        moment = w[i, 2] / d.lam[i] if d.lam[i] > 0 else 0.0
        if d.lam[i] == 0:
            assert w[i, 2] == 0.0
        assert np.hypot(np.hypot(w[i, 0], w[i, 1]), moment) <= F[i] * (1 + 1e-9)
    eq = d.J.T @ w.reshape(-1) + d.wext
    free = [j for j in range(3) if j not in d.prescribed]
    assert np.all(np.abs(eq[free]) <= 1e-9 * np.array([F0, F0, F0 * L])[free])
    rigid = (d.u - d.J @ sol.object_twist).reshape(-1, 3)
    for i in range(d.mu.size):
        if sol.states[i] == ContactState.SLIDE:
            np.testing.assert_allclose(s[i], rigid[i], rtol=0, atol=1e-12 * c / L)
        else:  # held: no tangential slip (a hard finger still spins)
            assert np.abs(rigid[i, :2]).max() <= 1e-6 * c
    assert sol.max_residual() < 1e-9


def twist_error(d: Draw, V: np.ndarray, V_ref: np.ndarray) -> float:
    L, c = d.scales()
    return float(np.max(np.abs(V - V_ref) / np.array([c, c, c / L])))


def _sweep(rng, count: int, **kw) -> dict[str, float]:
    """Solve ``count`` random instants with both methods and check each answer against the
    reference; the counts of what was covered, and each method's worst twist error."""
    stats = dict.fromkeys(
        ("instants", "compared", "not_unique", "no_friction", "not_held", "hard", "frictionless",
         "sticking"), 0,
    )  # fmt: skip
    worst = dict.fromkeys(METHODS, 0.0)
    for _ in range(count):
        d = draw(rng, **kw)
        ref = reference(d)
        stats["instants"] += 1
        stats["hard"] += int(np.sum((d.lam == 0) & (d.mu > 0)))
        stats["frictionless"] += int(np.sum(d.mu == 0))
        if ref.status == "no friction":
            stats["no_friction"] += 1
            error = LoadNotHeldError if np.any(d.wext[[j not in d.prescribed for j in range(3)]])\
                else InputError  # fmt: skip
            for method in METHODS if len(d.prescribed) < 3 else ():
                with pytest.raises(error, match="no contact transmits friction"):
                    solve_instant(d.instant(), method)
            continue
        if ref.status == "DualInfeasible":  # unbounded below: the load cannot be held
            stats["not_held"] += 1
            for method in METHODS:
                with pytest.raises(LoadNotHeldError):
                    solve_instant(d.instant(), method)
            continue
        assert ref.status == "Solved", ref.status
        stats["sticking"] += len(ref.sticking)
        stats["not_unique"] += int(not ref.unique)
        stats["compared"] += int(ref.unique)
        p = _Normalised(d)
        for method in METHODS:
            sol = solve_instant(d.instant(), method)
            check_physics(d, sol)
            value = p.objective(sol.object_twist / p.ts)
            assert value <= ref.value + 1e-12 * (1 + abs(ref.value))  # a minimiser, always
            if ref.unique:
                error = twist_error(d, sol.object_twist, ref.V)
                assert error <= TWIST_RTOL, (method, error, d)
                worst[method] = max(worst[method], error)
    stats.update({f"worst {method}": value for method, value in worst.items()})
    return stats


def test_unloaded_planar_instants_match_the_socp_reference(rng):
    stats = _sweep(rng, 300)
    # The sweep must have covered what it claims: hard, frictionless and sticking fingers.
    assert stats["compared"] > 250
    assert min(stats["hard"], stats["frictionless"], stats["sticking"], stats["no_friction"]) > 0


def test_loaded_and_prescribed_planar_instants_match_the_socp_reference(rng):
    stats = _sweep(rng, 150, load=True)
    assert stats["compared"] > 80
    assert stats["not_held"] > 0  # some loads are beyond the contacts: LoadNotHeldError


def _hard_and_soft() -> Draw:
    """Two fingers, a hard one that sticks and a soft one that slides: the complementarity
    NLP written on (twist, wrenches, κ) failed on it (Maximum_Iterations_Exceeded): the
    stuck hard finger's spin row ``−κ m = 0`` has no gradient there."""
    return Draw(
        np.array([[0.0204, 0.0252], [0.0166, -0.0138]]),
        np.array([1.55, 1.06]),
        np.array([0.82, 0.23]),
        np.array([1.7, 2.5]),
        np.array([0.0, 0.0165]),
        np.array([0.0021, 0.0051, 0.08, 0.0047, -0.0054, -0.065]),
        np.zeros(3),
        {},
    )


def test_complementarity_solves_a_sticking_hard_finger_beside_a_sliding_soft_one():
    d = _hard_and_soft()
    ref = reference(d)
    assert ref.status == "Solved"
    assert ref.unique
    assert ref.sticking == (0,)
    sol = solve_instant(d.instant(), "complementarity")
    check_physics(d, sol)
    assert sol.states.tolist() == [ContactState.STICK, ContactState.SLIDE]
    assert twist_error(d, sol.object_twist, ref.V) <= TWIST_RTOL


def _all_stick(rng) -> Draw:
    """3–6 fingers whose fingertips move with one rigid twist (hard ones spinning as they
    like: their spin is free), with or without a load the weakest finger could hold alone."""
    n = int(rng.integers(3, 7))
    points, angles = rng.uniform(-0.03, 0.03, (n, 2)), rng.uniform(-np.pi, np.pi, n)
    mu, fn = rng.uniform(0.2, 1.0, n), rng.uniform(0.5, 5.0, n)
    lam = np.where(rng.random(n) < 0.3, 0.0, rng.uniform(0.0, 0.02, n))
    u = planar_grasp_jacobian(points, angles) @ np.r_[rng.normal(0, 3e-3, 2), rng.normal(0, 0.1)]
    u[2::3] += np.where(lam == 0, rng.normal(0, 0.1, n), 0.0)
    F = float((mu * fn).min())
    wext = np.r_[rng.normal(0, 0.1 * F, 2), rng.normal(0, 0.1 * F * 0.01)] * rng.integers(0, 2)
    return Draw(points, angles, mu, fn, lam, u, wext, {})


def test_fingers_moving_rigidly_stick_under_both_methods(rng):
    # The rigid twist is the answer (every contact sticks, dissipating nothing); the old
    # complementarity NLP failed on 72% of these: the stuck contacts' slip rows s_i = 0
    # overdetermine the twist, and its constraints lose their qualification.
    for _ in range(30):
        d = _all_stick(rng)
        ref = reference(d)
        assert ref.status == "Solved"
        assert ref.unique
        assert ref.sticking == tuple(range(d.mu.size))
        for method in METHODS:
            sol = solve_instant(d.instant(), method)
            check_physics(d, sol)
            assert np.all(sol.states == ContactState.STICK)
            assert twist_error(d, sol.object_twist, ref.V) <= TWIST_RTOL


def test_min_dissipation_solves_the_hard_and_soft_reproducer():
    d = _hard_and_soft()
    ref = reference(d)
    sol = solve_instant(d.instant())
    check_physics(d, sol)
    assert sol.states.tolist() == [ContactState.STICK, ContactState.SLIDE]
    assert twist_error(d, sol.object_twist, ref.V) <= TWIST_RTOL


# --- slow slip: the near-stick band -------------------------------------------------------------


@pytest.mark.parametrize("slow", [1e-7, 1e-6, 3e-6, 1e-5, 3e-5, 1e-4])
def test_a_finger_slipping_slowly_is_solved_exactly(slow, rng):
    # An exact answer by construction: from a solved instant where every finger slides,
    # move finger 0's fingertip so that it slips `slow` times the speed along its own slip.
    # Its wrench (the flow rule's, homogeneous of degree 0 in the slip) is unchanged, so
    # the same object twist still satisfies every condition: it is the answer.
    done = 0
    while done < 8:
        d = draw(rng, frictionless=False)
        if d.mu.size < 2:
            continue
        sol = solve_instant(d.instant())
        if not np.all(sol.states == ContactState.SLIDE):
            continue
        _, c = d.scales()
        s = sol.slips[0]
        size = np.sqrt(s[0] ** 2 + s[1] ** 2 + (d.lam[0] * s[2]) ** 2)
        d.u[:3] = d.J[:3] @ sol.object_twist + slow * c * s / size
        for guess in (None, sol.object_twist * (1 + 1e-3)):
            slowly = solve_instant(d.instant(), initial_twist=guess)
            assert twist_error(d, slowly.object_twist, sol.object_twist) <= TWIST_RTOL
            residuals = slowly.residuals()
            # planner calls a slip below 1e-7 of its speed scale sticking and reports it as
            # zero: compatibility is then off by that slip, the rest exact.
            assert residuals.pop("compatibility") <= 2e-7
            # Slipping at 1e-7 stiffens the objective by 1e7: rounding leaves 1e-9 there.
            assert max(residuals.values()) < 1e-8
        V, _ = solve_instant_twist(d.instant(), sol.object_twist * (1 + 1e-3))
        assert twist_error(d, V, sol.object_twist) <= TWIST_RTOL
        # IPOPT's barrier leaves a slow slider μ/ρ inside its surface: the complementarity
        # solver must hold it on the surface to be as exact.
        slowly = solve_instant(d.instant(), "complementarity")
        assert twist_error(d, slowly.object_twist, sol.object_twist) <= TWIST_RTOL
        residuals = slowly.residuals()
        assert residuals.pop("compatibility") <= 2e-7
        assert max(residuals.values()) < 1e-8
        done += 1


# --- frictionless contacts ----------------------------------------------------------------------


def _with_frictionless(d: Draw, rng, count: int) -> Draw:
    """``d`` with ``count`` more fingers that transmit nothing (μ = 0 or f_n = 0)."""
    points = np.vstack([d.points, rng.uniform(-0.03, 0.03, (count, 2))])
    mu = np.r_[d.mu, np.where(rng.random(count) < 0.5, 0.0, 0.5)]
    fn = np.r_[d.fn, np.where(mu[-count:] == 0, 2.0, 0.0)]
    lam = np.r_[d.lam, rng.uniform(0.0, 0.02, count)]
    u = np.r_[d.u, np.column_stack([rng.normal(0, 3e-3, (count, 2)), rng.normal(0, 0.1, count)])
              .reshape(-1)]  # fmt: skip
    return Draw(points, np.r_[d.angles, rng.uniform(-np.pi, np.pi, count)], mu, fn, lam, u,
                d.wext, d.prescribed)  # fmt: skip


@pytest.mark.parametrize("method", ["min-dissipation", "complementarity"])
def test_a_frictionless_finger_changes_nothing_and_slides_freely(method, rng):
    done = 0
    while done < 6:
        d = draw(rng, frictionless=False)
        ref = reference(d)
        if not ref.unique or ref.status != "Solved":
            continue
        more = _with_frictionless(d, rng, int(rng.integers(1, 3)))
        sol = solve_instant(more.instant(), method)
        n = d.mu.size
        assert twist_error(d, sol.object_twist, ref.V) <= TWIST_RTOL
        rigid = (more.u - more.J @ sol.object_twist).reshape(-1, 3)
        np.testing.assert_array_equal(sol.wrenches[n:], 0.0)
        np.testing.assert_array_equal(sol.kappa[n:], 0.0)
        assert np.all(sol.states[n:] == ContactState.SLIDE)
        np.testing.assert_allclose(sol.slips[n:], rigid[n:], rtol=0, atol=1e-15)
        residuals = sol.residuals()
        assert all(np.isfinite(v) for v in residuals.values())
        assert max(residuals.values()) < 1e-9
        check_physics(more, sol)
        if method == "min-dissipation":
            for guess in (None, sol.object_twist * (1 + 1e-3)):
                V, slips = solve_instant_twist(more.instant(), guess)
                assert twist_error(d, V, ref.V) <= TWIST_RTOL
                np.testing.assert_allclose(slips[n:], rigid[n:], rtol=0, atol=1e-12)
        done += 1


def test_a_frictionless_fingers_residuals_are_its_wrench_and_compatibility():
    J = planar_grasp_jacobian([[0.0, 0.015], [0.0, -0.015]], [0.0, 0.0])
    u = np.array([0.002, 0.0, 0.0, -0.001, 0.001, 0.05])
    inst = MotionInstant(J, u, EllipticLimitSurface([0.5, 0.0], [2.0, 1.0], [0.005, 0.004]))
    V = np.array([0.001, 0.0, 0.01])
    slips = (u - J @ V).reshape(-1, 3)
    w = np.zeros((2, 3))
    w[0] = EllipticLimitSurface(0.5, 2.0, 0.005).wrench_from_slip(slips[0])
    # Only finger 0 transmits: its wrench alone must balance, so V is no solution; but the
    # frictionless finger's own conditions hold, and none of the residuals is NaN.
    r = instant_residuals(inst, V, slips, w, np.array([0.1, 0.0]))
    assert all(np.isfinite(v) for v in r.values())
    assert r["limit_surface"] == 0.0
    w[1] = [0.01, 0.0, 0.0]  # 0.01 N where none can be: 1% of the force scale (1 N)
    r = instant_residuals(inst, V, slips, w, np.array([0.1, 0.0]))
    assert r["limit_surface"] == pytest.approx(0.01, rel=1e-12)


def test_no_contact_that_transmits_friction_is_refused_or_evaluated():
    J = planar_grasp_jacobian([[0.0, 0.015], [0.01, -0.015]], [0.0, 0.4])
    u = np.array([0.002, 0.0, 0.0, -0.001, 0.001, 0.05])
    frictionless = EllipticLimitSurface([0.0, 0.5], [1.0, 0.0], [0.005, 0.0])
    for method in ("min-dissipation", "complementarity"):
        with pytest.raises(InputError, match="no contact transmits friction"):
            solve_instant(MotionInstant(J, u, frictionless, prescribed={0: 0.0}), method)
        with pytest.raises(LoadNotHeldError, match="no contact transmits friction"):
            solve_instant(MotionInstant(J, u, frictionless, external_wrench=[0, 0.1, 0]), method)
    with pytest.raises(InputError, match="no contact transmits friction"):
        solve_instant_twist(MotionInstant(J, u, frictionless), np.zeros(3))
    # Every component prescribed: nothing to decide, the fingertips slide past.
    V = {0: 0.001, 1: -0.002, 2: 0.03}
    inst = MotionInstant(J, u, frictionless, external_wrench=[0.1, 0, 0.001], prescribed=V)
    sol = solve_instant(inst)
    np.testing.assert_array_equal(sol.object_twist, [0.001, -0.002, 0.03])
    np.testing.assert_allclose(sol.slips.reshape(-1), u - J @ sol.object_twist, atol=1e-18)
    np.testing.assert_array_equal(sol.wrenches, 0.0)
    np.testing.assert_allclose(sol.reaction, [-0.1, 0, -0.001])
    assert sol.max_residual() == 0.0


# --- near a stick ↔ slide switch -----------------------------------------------------------------
#
# A contact that has just stuck holds a wrench a margin δ inside its limit surface; the
# switch's indicator (slip over speed plus gauge minus one) is continuous across it, so a
# margin δ on the stick side mirrors a slip of δ times the speed on the slide side. The
# smoothed optimum cannot tell the two apart: a contact stuck at a margin δ slips there by
# about ε/√(2δ), as one sliding at that slip would.

NEAR_SWITCH = [1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4]


def _pivot_draw(gauge: float) -> Draw:
    """The pivot of tests/test_switch_events.py at rest: finger 0 (μ f_n = 1 N) at rest at
    (0, 10 mm), finger 1 (0.5 N) at (0, −10 mm) pushing at 2 mm/s in the direction φ that
    puts finger 0's holding wrench at ``gauge`` of its limit surface. Finger 1 slides with
    0.5 N along φ, moment 0; finger 0 holds it and its moment 0.02 m · 0.5 N · cos φ about
    itself, so its gauge is √(1/4 + 25/4 cos²φ) (λ = 4 mm)."""
    phi = float(np.arccos(np.sqrt((4.0 * gauge**2 - 1.0) / 25.0)))
    u = np.array([0.0, 0.0, 0.0, 2e-3 * np.cos(phi), 2e-3 * np.sin(phi), 0.0])
    return Draw(np.array([[0.0, 0.01], [0.0, -0.01]]), np.zeros(2), np.full(2, 0.5),
                np.array([2.0, 1.0]), np.full(2, 4e-3), u, np.zeros(3), {})  # fmt: skip


def _just_stuck(rng, margin: float) -> Draw:
    """A random instant (2–6 fingers) whose finger 0 has just stuck: from one where every
    finger slides, finger 0's fingertip moved with the object (its slip zero at the same
    twist) and a load ``margin · J_0ᵀ w_0`` added, ``w_0`` its sliding wrench. The same
    twist, with finger 0 holding ``(1 − margin) w_0`` and the rest sliding as before, then
    meets every condition: it is the answer, finger 0 a margin inside its surface."""
    while True:
        d = draw(rng, frictionless=False)
        if d.mu.size < 2 or d.lam[0] == 0.0:
            continue
        sol = solve_instant(d.instant())
        if np.all(sol.states == ContactState.SLIDE):
            break
    d.u[:3] = d.J[:3] @ sol.object_twist
    d.wext = margin * d.J[:3].T @ sol.wrenches[0]
    return d


@pytest.mark.parametrize("margin", NEAR_SWITCH)
def test_a_contact_just_stuck_is_solved_exactly(margin, rng):
    cases = [_pivot_draw(1.0 - margin)] + [_just_stuck(rng, margin) for _ in range(6)]
    for d in cases:
        ref = reference(d)
        assert ref.status == "Solved"
        assert ref.unique
        assert 0 in ref.sticking
        for method in METHODS:
            for guess in (None, ref.V) if method == "min-dissipation" else (None,):
                sol = solve_instant(d.instant(), method, initial_twist=guess)
                check_physics(d, sol)
                assert sol.states[0] == ContactState.STICK
                assert twist_error(d, sol.object_twist, ref.V) <= TWIST_RTOL, (method, guess)


def _pivot_just_stuck() -> list[tuple[float, Draw]]:
    """The pivot of tests/test_switch_events.py within 3e-5 s after its finger 0 sticks
    (about t = 1.2934659 s), from that file's fixed-step RK4 reference: ``(time since the
    switch [s], the instant)``. While finger 0 sticks the object rests and finger 1's
    contact moves over it at its fingertip's velocity, turned into the object's frame:
    ``∫ v (cos τ, sin τ) dτ = v (sin τ, −cos τ)``, back from the reference's last state."""
    from .test_switch_events import FN, LAM, MU, SPEED, TURN, _pivot_reference, turning

    end = 1.2935
    times, y = _pivot_reference(end, 1e-2)
    assert len(times) == 1  # one switch: into sticking
    assert times[0] < end
    R = np.array([[np.cos(y[2]), -np.sin(y[2])], [np.sin(y[2]), np.cos(y[2])]])
    out = []
    for since in (1e-7, 1e-6, 4e-6, 1e-5, 2e-5, 3e-5):
        t = times[0] + since
        back = SPEED / TURN * np.array([np.sin(TURN * end) - np.sin(TURN * t),
                                        np.cos(TURN * t) - np.cos(TURN * end)])  # fmt: skip
        points = y[3:].reshape(2, 2).copy()
        points[1] -= R.T @ back
        u = np.zeros((2, 3))
        u[:, :2] = turning(t) @ R  # world → object frame
        out.append((since, Draw(points, np.zeros(2), MU, FN, LAM, u.reshape(-1), np.zeros(3), {})))
    return out


def test_the_pivot_just_after_it_sticks_is_solved_exactly():
    # solve_instant failed here with both methods, warm or cold, 2e-5 s after the switch:
    # min-dissipation on equilibrium (8e-6), complementarity on complementarity (6e-6).
    for since, d in _pivot_just_stuck():
        ref = reference(d)
        assert ref.status == "Solved"
        assert ref.unique
        assert ref.sticking == (0,)
        np.testing.assert_allclose(ref.V, 0.0, atol=1e-15)  # finger 0 is at rest
        for method in METHODS:
            for guess in (
                (None, ref.V, np.r_[1e-6, -1e-6, 1e-4]) if method == "min-dissipation" else (None,)
            ):
                sol = solve_instant(d.instant(), method, initial_twist=guess)
                check_physics(d, sol)
                assert sol.states.tolist() == [ContactState.STICK, ContactState.SLIDE]
                error = twist_error(d, sol.object_twist, ref.V)
                assert error <= TWIST_RTOL, (since, method, guess, error)
