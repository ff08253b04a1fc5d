r"""Plan-to-goal for the hemi-ellipsoid on its lifter: the spatial motion as one CasADi NLP.

The problem is :mod:`planner.spatial`'s (the thesis' ch. 3 made well posed): the lifter
raises the object at ``v_b`` with its base flat (``v_z = v_b``, ``ω_x = ω_y = 0``, in the
object frame), each finger presses with ``f_n``, and the fingertips' tangential motion is
the control. The object's other motions — its horizontal translation and its turn about the
vertical — follow from the physics, as does the lifter's normal force (vertical
equilibrium) and its friction.

**State** (object frame, mm): the object's yaw ``φ`` [rad] and horizontal position
``(x, y)`` [mm] (world), and each contact's height ``z_i`` [mm] and azimuth ``ψ_i`` [rad]
on the surface. **Controls** on each interval: each fingertip's velocity ``(u_l, u_m)`` in
its contact frame [mm/s] (and its spin, if allowed), as in :class:`planner.spatial.
FingertipSchedule`. **Physics**: the same transcription as :mod:`planner.nlp` — one RK4 step
per interval whose stage twists ``(v_x, v_y, ω_z)`` and lifter force ``F_b`` are variables,
tied to their stage by the free rows of the equilibrium ``Σ Jᵢᵀ ∇D_ε(uᵢ − Jᵢ V) + w_ext = 0``
(forces ``x, y, z`` and moment ``z``; the tilt moments are the lifter's reaction), with the
dissipation of :mod:`planner.physics`. As there, one interval is one SX function mapped over
the ``N`` intervals, and IPOPT's derivatives are the interval's own, scattered into place.

**Goals** (parameters of the built NLP): the final yaw and the final contact heights.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from . import physics
from ._validation import finite_array, finite_scalar, positive_scalar
from .exceptions import InputError, SolverError, UnknownNameError
from .interval_derivatives import compiled_values, interval_columns, interval_derivatives
from .kinematics import contact_frame
from .nlp import MM, OBJECTIVES
from .plan_solver_options import IPOPT_WARM_OPTIONS
from .spatial import _check_setup
from .transcription import (
    WARM_START_OPTIONS,
    Constraints,
    Variables,
    nlp_solver_options,
    run_nlp_solver,
)

__all__ = [
    "HemiPlanNLP",
    "HemiPlanProblem",
    "build_hemi_plan_nlp",
    "hemi_geometry",
    "objective_weights",
]

#: IPOPT's options for a homotopy stage started from the previous stage's solution (the warm
#: solver): at most 100 iterations. Converging stages take far fewer, and one that wanders
#: would run to IPOPT's 1000; the planner then uses the previous stage's plan, as it does
#: after any stage that fails.
IPOPT_STAGE_OPTIONS: dict[str, Any] = {"ipopt.max_iter": 100}


@dataclass(frozen=True)
class HemiPlanProblem:
    """The hemi-ellipsoid problem and its limits, for planning (SI).

    Attributes:
        problem: A :class:`planner.problems.hemi_ellipsoid.HemiEllipsoid`.
        setup: A :class:`planner.spatial.HemiEllipsoidSetup` (friction, lifter, mass).
        height_bounds: Contacts stay between these heights on the surface [m] (default: 5 mm
            above the base to 5 mm below the pole, where the contact frame is undefined).
        max_speed: Largest fingertip speed [m/s] (default 3× the problem's ``v``).
        allow_spin: Whether fingertips may spin about their contact normals.
        max_spin: Largest fingertip spin rate [rad/s] when allowed.
        min_support_force: The lifter carries at least this load [N] (when its force is
            found from equilibrium): a plan whose fingers nearly lift the object off the
            lifter, to shed the lifter's friction, would not survive the smallest error.
    """

    problem: Any
    setup: Any
    height_bounds: tuple[float, float] | None = None
    max_speed: float | None = None
    allow_spin: bool = False
    max_spin: float = 1.0
    min_support_force: float = 0.5

    @property
    def n_contacts(self) -> int:
        """Number of fingers."""
        return int(self.problem.n_fingers)

    @property
    def heights(self) -> tuple[float, float]:
        """``(lowest, highest)`` contact height allowed [m]."""
        if self.height_bounds is not None:
            return self.height_bounds
        return (0.005, self.problem.c - 0.005)

    def initial_state(self) -> NDArray[np.float64]:
        """The NLP's initial state (scaled): yaw 0, at the origin, the problem's contacts."""
        n = self.n_contacts
        psi0 = 2 * np.pi * np.arange(n) / n  # as planner.spatial.simulate_hemi_ellipsoid
        return np.concatenate([np.zeros(3), np.full(n, self.problem.z0 * MM), psi0])

    @property
    def speed_limit(self) -> float:
        """Largest fingertip speed [m/s]."""
        return 3 * self.problem.v if self.max_speed is None else self.max_speed


def hemi_geometry(semi_axes: Any, z: Any, psi: Any) -> tuple[Any, Any, Any, Any]:
    """Point, frame and surface-coordinate tangents of an ellipsoid, as CasADi expressions.

    The same point and frame as :meth:`planner.surfaces.Ellipsoid.point_at` and
    :func:`planner.kinematics.contact_frame` (``l = ẑ × n/|ẑ × n|``, ``m = n × l``), written
    symbolically so the NLP can differentiate them (off the pole, where ``l`` is defined).

    Args:
        semi_axes: ``(a, b, c)`` [any length unit].
        z, psi: Height [same unit] and azimuth [rad] (from ``+y`` towards ``+x``).

    Returns:
        ``(p, R, t_z, t_ψ)``: the point, the frame ``[l m n]`` (3×3, columns), and the
        tangents ``∂p/∂z``, ``∂p/∂ψ``.
    """
    a, b, c = semi_axes
    s = ca.sqrt(1 - (z / c) ** 2)
    p = ca.vertcat(a * s * ca.sin(psi), b * s * ca.cos(psi), z)
    g = ca.vertcat(p[0] / a**2, p[1] / b**2, p[2] / c**2)
    n = g / ca.norm_2(g)
    l = ca.vertcat(-n[1], n[0], 0) / ca.sqrt(n[0] ** 2 + n[1] ** 2)
    m = ca.cross(n, l)
    ds = -z / (c**2 * s)
    t_z = ca.vertcat(a * ca.sin(psi) * ds, b * ca.cos(psi) * ds, 1)
    t_psi = ca.vertcat(a * s * ca.cos(psi), -b * s * ca.sin(psi), 0)
    return p, ca.horzcat(l, m, n), t_z, t_psi


def surface_rates(w: Any, t_z: Any, t_psi: Any) -> tuple[Any, Any]:
    """``(ż, ψ̇)`` of a point moving over the surface at tangent velocity ``w``.

    ``w = t_z ż + t_ψ ψ̇`` with ``t_z`` the only tangent with a vertical part (``t_ψ`` is
    horizontal), so ``ż = w_z`` and ``ψ̇`` follows from the horizontal remainder.
    """
    dz = w[2]
    rest = w[:2] - t_z[:2] * dz
    return dz, ca.dot(t_psi[:2], rest) / ca.sumsqr(t_psi[:2])


@dataclass
class HemiPlanNLP:
    """A built hemi-ellipsoid plan NLP (see :func:`build_hemi_plan_nlp`); call :meth:`solve`."""

    problem: HemiPlanProblem
    knots: int
    objective: str
    weights: dict[str, float]
    solver_name: str
    free_support_force: bool
    variables: Variables
    constraints: Constraints
    build_time_s: float
    _solver: Any
    _warm_solver: Any
    _neighbour_solver: Any
    _stage: Any
    solves: int = 0
    #: The solver options it was built with (beyond the defaults), for a rebuild.
    solver_options: dict[str, Any] = field(default_factory=dict)

    def stage(
        self, state: NDArray[np.float64], control: NDArray[np.float64], twist: Any, eps: float
    ) -> dict[str, NDArray[np.float64]]:
        """The NLP's physics at one stage (scaled units: mm, N, s, rad).

        Returns ``rate`` (state derivative), ``residual`` (equilibrium's free rows),
        ``slip_cost``, ``wrenches`` ``(n, 3)`` and ``slips`` ``(n, 3)`` (contact frames) and
        ``support`` (the lifter's friction wrench, its frame).
        """
        out = self._stage(state, control, twist, eps)
        names = ("rate", "residual", "slip_cost", "wrenches", "slips", "support")
        return {k: np.asarray(v, dtype=float) for k, v in zip(names, out, strict=True)}

    def solve(
        self,
        yaw_goal: float,
        heights_goal: NDArray[np.float64],
        duration: float,
        *,
        initial: dict[str, NDArray[np.float64]] | None = None,
        multipliers: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
        smoothing: float = 3e-6,
        early_stop: bool = False,
    ) -> dict[str, Any]:
        """Solve for a goal; returns the raw solution (scaled arrays, stats).

        Args:
            yaw_goal: Final turn of the object about the vertical [rad], counter-clockwise
                seen from above.
            heights_goal: ``(n,)`` final contact heights on the surface [m].
            duration: Motion duration [s] (the initial guess for the minimum-time objective).
            initial: Initial guess (scaled arrays, as from ``variables.unpack``).
            multipliers: ``(lam_x, lam_g)`` of a previous solve, for a warm start.
            smoothing: ``ε`` of the contacts' smoothed dissipation [m/s].
            early_stop: With ``multipliers``: a start from a neighbouring goal's plan, given
                up (with IPOPT) after
                :data:`planner.plan_solver_options.IPOPT_WARM_OPTIONS`' iteration limit
                rather than 1000, the caller then starting another way; other solvers keep
                their own limit.

        Raises:
            InputError: A goal outside the bounds, or a bad duration or smoothing, or
                ``early_stop`` without ``multipliers``.
            SolverError: The solver crashed (not converging is reported in ``success``).
        """
        p = self.problem
        n = p.n_contacts
        hg = finite_array("heights_goal", heights_goal, ndim=1)
        lo, hi = p.heights
        if hg.shape != (n,) or np.any(hg < lo) or np.any(hg > hi):
            raise InputError(
                "heights_goal", hg.tolist(), f"{n} heights in [{lo:g}, {hi:g}] m (the bounds)"
            )
        params = np.concatenate(
            [
                [finite_scalar("yaw_goal", yaw_goal), positive_scalar("duration", duration)],
                p.initial_state(),
                hg * MM,
                [positive_scalar("smoothing", smoothing) * MM],
            ]
        )
        x0 = self.variables.pack(initial) if initial is not None else self.variables.midpoint()
        args: dict[str, Any] = {"x0": x0, "p": params}
        if multipliers is not None:
            args["lam_x0"], args["lam_g0"] = multipliers
        if early_stop and multipliers is None:
            raise InputError("early_stop", early_stop, "False unless multipliers are given")
        if multipliers is None:
            solver = self._solver
        else:
            solver = self._neighbour_solver if early_stop else self._warm_solver
        raw = run_nlp_solver(solver, self.solver_name, args, self.variables, self.constraints)
        self.solves += 1
        return raw


def _stage_function(p: HemiPlanProblem, free_fb: bool) -> ca.Function:
    """The physics at one stage, in mm, N, s: (state, control, twist, ε) → outputs."""
    prob, setup = p.problem, p.setup
    n = p.n_contacts
    nx, nu = 3 + 2 * n, 2 * n + (n if p.allow_spin else 0)
    axes = (prob.a * MM, prob.b * MM, prob.c * MM)
    F = setup.mu * prob.fn
    lam = prob.lam * MM
    radius = (setup.support_radius if setup.support_radius is not None else prob.a) * MM
    lam_b = 2.0 * radius / 3.0
    base = contact_frame(np.array([0.0, 0.0, -1.0]))  # the lifter's frame (normal −z)
    weight = setup.mass * setup.gravity  # [N], along −z through the axis: no moment about z

    xs, us = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
    vs = ca.SX.sym("v", 4 if free_fb else 3)
    eps = ca.SX.sym("eps")
    fb = vs[3] if free_fb else float(setup.support_force)
    omega = ca.vertcat(0, 0, vs[2])
    velocity = ca.vertcat(vs[0], vs[1], prob.vb * MM)
    force, moment_z = ca.vertcat(0, 0, fb - weight), 0
    slip_cost: Any = 0
    dz, dpsi, wrenches, slips = [], [], [], []
    for i in range(n):
        pt, R, t_z, t_psi = hemi_geometry(axes, xs[3 + i], xs[3 + n + i])
        l, m, nrm = R[:, 0], R[:, 1], R[:, 2]
        material = velocity + ca.cross(omega, pt)
        spin = us[2 * n + i] if p.allow_spin else 0
        s = ca.vertcat(us[2 * i], us[2 * i + 1], spin) - ca.vertcat(
            ca.dot(l, material), ca.dot(m, material), ca.dot(nrm, omega)
        )
        w = physics.flow_wrench(s, F, lam, eps)
        f_i = l * w[0] + m * w[1] - prob.fn * nrm
        force = force + f_i
        moment_z = moment_z + ca.cross(pt, f_i)[2] + nrm[2] * w[2]
        slip_cost = slip_cost + physics.dissipation(s, 1.0, lam, eps)
        rz, rpsi = surface_rates(l * s[0] + m * s[1], t_z, t_psi)
        dz.append(rz)
        dpsi.append(rpsi)
        wrenches.append(w)
        slips.append(s)
    # The lifter: no tangential motion, so its slip relative to the object is −J_b V.
    L, M, Nb = (ca.DM(base[:, j]) for j in range(3))
    s_b = -ca.vertcat(ca.dot(L, velocity), ca.dot(M, velocity), ca.dot(Nb, omega))
    w_b = physics.flow_wrench(s_b, setup.support_mu * fb, lam_b, eps)
    force = force + L * w_b[0] + M * w_b[1]
    moment_z = moment_z + Nb[2] * w_b[2]
    residual = ca.vertcat(force[0], force[1], force[2], moment_z)
    if not free_fb:
        residual = ca.vertcat(force[0], force[1], moment_z)  # F_b given: f_z is the lift's
    c, s_ = ca.cos(xs[0]), ca.sin(xs[0])
    rate = ca.vertcat(vs[2], c * vs[0] - s_ * vs[1], s_ * vs[0] + c * vs[1], *dz, *dpsi)
    return ca.Function(
        "hemi_stage",
        [xs, us, vs, eps],
        [rate, residual, slip_cost, ca.horzcat(*wrenches).T, ca.horzcat(*slips).T, w_b],
    )


def _nrb_function(p: HemiPlanProblem) -> ca.Function:
    """½ Σ |uᵢ − Jᵢ h|²_W at a state for a rigid twist ``h`` (minimised over ``h``)."""
    prob = p.problem
    n = p.n_contacts
    nx, nu = 3 + 2 * n, 2 * n + (n if p.allow_spin else 0)
    axes = (prob.a * MM, prob.b * MM, prob.c * MM)
    xs, us, hs = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("h", 6)
    r_char = max(np.hypot(prob.a, prob.z0), prob.lam) * MM
    total: Any = 0
    for i in range(n):
        pt, R, _, _ = hemi_geometry(axes, xs[3 + i], xs[3 + n + i])
        material = hs[:3] + ca.cross(hs[3:], pt)
        spin = us[2 * n + i] if p.allow_spin else 0
        d = ca.vertcat(us[2 * i], us[2 * i + 1], spin) - ca.vertcat(
            ca.dot(R[:, 0], material), ca.dot(R[:, 1], material), ca.dot(R[:, 2], hs[3:])
        )
        total = total + d[0] ** 2 + d[1] ** 2 + r_char**2 * d[2] ** 2
    return ca.Function("hemi_nrb", [xs, us, hs], [0.5 * total])


def objective_weights(objective: str | dict[str, float]) -> dict[str, float]:
    """An objective name or a ``{name: weight}`` sum as validated weights.

    The terms are summed over the motion in the NLP's units: ``nrb`` [mm²/s], ``slip``
    [mm], ``effort`` [mm²/s]; ``time`` [s] stands alone (free final time).

    Raises:
        UnknownNameError: An unknown term.
        InputError: A weight that is not positive and finite, or ``time`` combined.
    """
    if not isinstance(objective, (str, dict)):
        raise InputError("objective", objective, f"a name or weights of {OBJECTIVES}")
    weights = {objective: 1.0} if isinstance(objective, str) else dict(objective)
    if not weights:
        raise InputError("objective", objective, f"a name or weights of {OBJECTIVES}")
    for name, weight in weights.items():
        if name not in OBJECTIVES:
            raise UnknownNameError("objective", name, OBJECTIVES)
        positive_scalar(f"objective[{name!r}]", weight)
    if "time" in weights and len(weights) > 1:
        raise InputError("objective", objective, "'time' alone (minimum time has no weights)")
    return weights


def build_hemi_plan_nlp(
    problem: HemiPlanProblem,
    knots: int = 25,
    *,
    objective: str | dict[str, float] = "nrb",
    solver: str = "ipopt",
    solver_options: dict[str, Any] | None = None,
) -> HemiPlanNLP:
    """Build the hemi-ellipsoid plan NLP once (see the module docstring).

    Args:
        problem: The object, its lifter, the fingers and their limits.
        knots: Number of intervals ``N``.
        objective: ``"nrb"`` (default), ``"slip"``, ``"effort"`` or ``"time"``, as in
            :func:`planner.nlp.build_plan_nlp`, or a weighted sum such as
            ``{"nrb": 1.0, "effort": 1e-3}`` (see :func:`objective_weights`).
        solver: A CasADi NLP solver name (``"ipopt"`` by default).
        solver_options: Options passed to the solver.
    """
    weights = objective_weights(objective)
    if isinstance(knots, bool) or not isinstance(knots, int) or knots < 2:
        raise InputError("knots", knots, "an integer >= 2")
    nlp_solver_options(solver)  # refuses an unknown solver before any work
    if not isinstance(problem, HemiPlanProblem):
        raise InputError("problem", type(problem).__name__, "a HemiPlanProblem")
    _check_setup(problem.problem, problem.setup)
    if problem.height_bounds is not None:
        bounds = problem.height_bounds
        if not isinstance(bounds, (tuple, list)) or len(bounds) != 2:
            raise InputError("height_bounds", bounds, "(lowest, highest) heights [m]")
        for i, bound in enumerate(bounds):
            finite_scalar(f"height_bounds[{i}]", bound)
    if problem.max_speed is not None and positive_scalar("max_speed", problem.max_speed) > 1e6:
        raise InputError("max_speed", problem.max_speed, "a fingertip speed in (0, 1e6] m/s")
    if solver_options is not None and not isinstance(solver_options, dict):
        raise InputError("solver_options", solver_options, "a dict of solver options, or None")
    positive_scalar("max_spin", problem.max_spin)
    lo, hi = problem.heights
    if not 0 < lo < hi < problem.problem.c:
        raise InputError(
            "height_bounds", (lo, hi), f"0 < lowest < highest < c = {problem.problem.c}"
        )
    if not lo <= problem.problem.z0 <= hi:
        raise InputError("height_bounds", (lo, hi), f"bounds containing z0 = {problem.problem.z0}")
    positive_scalar("max_speed", problem.speed_limit)
    positive_scalar("min_support_force", problem.min_support_force)
    t_build = time.perf_counter()
    p = problem
    n, N = p.n_contacts, knots
    free_fb = p.setup.support_force is None
    nx, nu, nv = 3 + 2 * n, 2 * n + (n if p.allow_spin else 0), 4 if free_fb else 3
    stage = _stage_function(p, free_fb)
    nrb_fn = _nrb_function(p)

    var = Variables()
    X, U = var.add("X", nx, N + 1), var.add("U", nu, N)
    V, Hh, T = var.add("V", nv, 4 * N), var.add("H", 6, N), var.add("T", 1, 1)
    P = ca.MX.sym("P", 2 + nx + n + 1)
    yaw_goal, T_param = P[0], P[1]
    x0, hg, eps = P[2 : 2 + nx], P[2 + nx : 2 + nx + n], P[2 + nx + n]
    timed = "time" in weights

    # One RK4 interval as one SX function of its local variables w = (x_k, u_k, its four
    # stage twists, its NRB helper, x_{k+1}), mapped over the N intervals, with IPOPT's
    # derivatives from the interval's own (as for the card, planner.nlp): CasADi's MX
    # derivatives of the interval-by-interval graph made every iteration several times slower.
    nw = nx + nu + 4 * nv + 6 + nx
    w = ca.SX.sym("w", nw)
    xk, uk = w[:nx], w[nx : nx + nu]
    v4 = ca.reshape(w[nx + nu : nx + nu + 4 * nv], nv, 4)
    hk, x_next = w[nx + nu + 4 * nv : nx + nu + 4 * nv + 6], w[nx + nu + 4 * nv + 6 :]
    # The step h = T / N [s] is the interval's input, as for the card (planner.nlp).
    h, eps_s = ca.SX.sym("h"), ca.SX.sym("eps")
    k1, e1, s1, *_ = stage(xk, uk, v4[:, 0], eps_s)
    k2, e2, *_ = stage(xk + h / 2 * k1, uk, v4[:, 1], eps_s)
    k3, e3, *_ = stage(xk + h / 2 * k2, uk, v4[:, 2], eps_s)
    k4, e4, *_ = stage(xk + h * k3, uk, v4[:, 3], eps_s)
    step = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    speed2 = uk[0 : 2 * n : 2] ** 2 + uk[1 : 2 * n : 2] ** 2
    # Per interval, in order: its equilibria, its continuity, its fingertips' speeds.
    local_g = ca.vertcat(e1, e2, e3, e4, x_next - step, speed2)
    local_f: Any = ca.SX(0)
    if not timed:
        terms = {"slip": s1, "effort": ca.sumsqr(uk[: 2 * n])}
        if "nrb" in weights:
            terms["nrb"] = nrb_fn(xk, uk, hk)
        for name, weight in weights.items():
            local_f = local_f + weight * h * terms[name]
    wt = ca.vertcat(w, h) if timed else w  # the interval's variables (h when T is one)
    interval = ca.Function("hemi_interval", [w, h, eps_s], [local_g, local_f])
    duration = T if timed else T_param
    W = ca.vertcat(X[:, :N], U, ca.reshape(V, 4 * nv, N), Hh, X[:, 1:])
    G, F = interval.map(N)(W, duration / N, eps)
    con = Constraints()
    con.add("initial_state", X[:, 0] - x0, 0, 0)
    ne = int(e1.numel())
    con.add_columns(
        G,
        [
            ("equilibrium[{k}]", 4 * ne, 0.0, 0.0),
            ("continuity[{k}]", nx, 0.0, 0.0),
            ("speed[{k}]", n, -np.inf, (p.speed_limit * MM) ** 2),
        ],
    )
    cost: Any = T if timed else ca.sum2(F)
    con.add("goal_yaw", X[0, N] - yaw_goal, 0, 0)
    con.add("goal_heights", X[3 : 3 + n, N] - hg, 0, 0)

    var.bound("X", slice(3, 3 + n), lo * MM, hi * MM)  # contacts stay on the surface
    if p.allow_spin:
        var.bound("U", slice(2 * n, 3 * n), -p.max_spin, p.max_spin)
    if free_fb:
        var.bound("V", slice(3, 4), p.min_support_force, np.inf)  # the lifter pushes
    # Variables an objective does not use are fixed (IPOPT then drops them): left free they
    # would make the KKT matrix singular and force IPOPT into tiny regularised steps.
    var.bound("T", slice(0, 1), *((1e-2, 1e4) if timed else (0.0, 0.0)))
    if "nrb" not in weights:
        var.bound("H", slice(0, 6), 0.0, 0.0)
    x_all, g_all = var.vector(), con.vector()
    nlp = {"x": x_all, "p": P, "f": cost, "g": g_all}
    derivatives: dict[str, Any] = {}
    if solver == "ipopt":
        cols = interval_columns(var, N, nx, nu, timed)
        (cost_c, g_c), value_options = compiled_values(
            interval,
            [W, duration / N, eps],
            [G, F],
            [cost, g_all],
            expand=bool((solver_options or {}).get("expand")),
        )
        nlp = {"x": x_all, "p": P, "f": cost_c, "g": g_c}
        derivatives = interval_derivatives(
            interval,
            wt,
            w,
            h,
            eps_s,
            cols,
            x_all,
            P,
            cost,
            g_all,
            duration / N,
            eps,
            W,
            first_row=nx,
            rows=int(local_g.numel()),
            values=(cost_c, g_c),
        )
        derivatives = {**derivatives, **value_options}  # the solvers' options
    try:
        cold_options = {**derivatives, **(solver_options or {})}
        built = ca.nlpsol("hemi_plan", solver, nlp, nlp_solver_options(solver, cold_options))
        # A homotopy stage starts next to the previous stage's solution: an interior point
        # restarted at its default barrier would first push every active bound away.
        warm_options = {**derivatives, **WARM_START_OPTIONS.get(solver, {})}
        if solver == "ipopt":
            warm_options.update(IPOPT_STAGE_OPTIONS)
        warm_options.update(solver_options or {})
        warm = ca.nlpsol("hemi_plan_warm", solver, nlp, nlp_solver_options(solver, warm_options))
        # A start from another goal's plan may head into a long restoration phase: it stops
        # early, and the planner starts again.
        # (IPOPT only: other solvers use the warm solver, with its own iteration limit.)
        neighbour = warm
        if solver == "ipopt":
            neighbour = ca.nlpsol(
                "hemi_plan_neighbour",
                solver,
                nlp,
                nlp_solver_options(
                    solver, {**warm_options, **IPOPT_WARM_OPTIONS, **(solver_options or {})}
                ),
            )
    except RuntimeError as exc:
        raise SolverError(solver, "build failed", str(exc)) from exc
    return HemiPlanNLP(
        problem=p,
        knots=N,
        objective=objective if isinstance(objective, str) else "+".join(weights),
        weights=weights,
        solver_name=solver,
        free_support_force=free_fb,
        variables=var,
        constraints=con,
        build_time_s=time.perf_counter() - t_build,
        _solver=built,
        _warm_solver=warm,
        _neighbour_solver=neighbour,
        _stage=stage,
        solver_options=dict(solver_options or {}),
    )
