r"""Plan-to-goal for planar objects: the whole sliding motion as one CasADi NLP.

**Transcription.** ``N`` intervals of length ``h = T/N``; on each, the fingertips' world
velocities (and, optionally, spins) are constant controls. The state — the object's pose and
the contact points in its frame — is carried from knot to knot by one RK4 step whose four
stage twists are NLP variables, each tied to its stage state by the quasistatic equilibrium
of :mod:`planner.physics`:

.. math::  \sum_i J_i^T \nabla D_{ε,i}(u_i - J_i V) + w_{ext} = 0,

the optimality condition of the minimum-dissipation problem with the contacts' dissipation
smoothed by ``ε`` (a relaxation of the stick/slide complementarity; the returned plan's
exact residuals are checked on re-simulation). This is "shooting with the physics solved
inside the integrator": the plan's motion is the physics' own, not a fit to it.

**Units.** The NLP works in mm, s, N and rad (in metres it is badly scaled: IPOPT takes more
iterations and stops in worse optima); the API is SI.

**Derivatives.** One interval's RK4 step, equilibria, speed limits and cost are one SX
function of its ~30 local variables, mapped over the ``N`` intervals; IPOPT gets the
objective's gradient, the constraints' Jacobian and the Lagrangian's Hessian from that
function's own (symbolic, once) derivatives, evaluated per interval and scattered into the
NLP's sparse matrices by constant index maps (:mod:`planner.interval_derivatives`, which
the hemi-ellipsoid's NLP shares). Building is then linear in ``N`` and quick, and
evaluating as fast as a fully expanded SX NLP (whose symbolic Hessian is slow to build);
CasADi's own MX derivatives of the same graph are several times slower to evaluate. fatrop
takes no derivative functions of ours: it gets the NLP in stage order
(:mod:`planner.stage_order`), expanded to SX, and differentiates it itself.

**Built once, solved many times.** The goal (final rotation, final contact points, final
position), the initial state and the duration are parameters of the built NLP; a new goal is
a re-solve, warm-started from any previous plan.

**Normal forces.** Fixed by the problem, or (with ``fn_bounds``) one more control per finger
and interval, held over the interval within the bounds; the limit surface's ``F = μ f_n``
follows it, with ``λ`` kept fixed (so the largest moment ``m_max = λ μ f_n`` scales with
``f_n``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from . import physics
from ._validation import finite_scalar, positive_scalar
from .exceptions import InputError, SolverError, UnknownNameError
from .interval_derivatives import compiled_values, interval_columns, interval_derivatives
from .kinematics import nrb_characteristic_length
from .plan_problem import PlanarPlanProblem
from .plan_solver_options import (
    AMD_FROM_KNOTS,
    FATROP_LOOSE_OPTIONS,
    FATROP_WARM_OPTIONS,
    IPOPT_CARD_OPTIONS,
    IPOPT_COLD_OPTIONS,
    IPOPT_LARGE_OPTIONS,
    IPOPT_LOOSE_OPTIONS,
    IPOPT_WARM_OPTIONS,
)
from .stage_order import StageOrder, StageOrderedSolver, stage_order, stage_ordered_nlp
from .transcription import (
    Constraints,
    Variables,
    nlp_solver_options,
    run_nlp_solver,
    worst_violation,
)

# PlanarPlanProblem (planner.plan_problem) is still importable from here.
__all__ = ["OBJECTIVES", "PlanNLP", "build_plan_nlp"]

OBJECTIVES = ("effort", "nrb", "slip", "time")
MM = 1e3


@dataclass
class PlanNLP:
    """A built plan-to-goal NLP (see :func:`build_plan_nlp`); call :meth:`solve`."""

    problem: PlanarPlanProblem
    knots: int
    objective: str
    solver_name: str
    variables: Variables
    constraints: Constraints
    build_time_s: float
    contact_goal: bool
    translation_goal: bool = False
    #: Whether the final rotation is a goal (constraint ``goal_rotation``).
    rotation_goal: bool = True
    #: The fingers whose final contact points are goals (all of them with ``contact_goal``).
    goal_fingers: tuple[int, ...] = ()
    #: ``(x, u, v, eps) → (n + s, 3)`` each contact's wrench on the object, object frame,
    #: ``(f_x [N], f_y [N], m [N·mm])``, fingers then the support (``s`` = 0 or 1), at a
    #: state, control, twist and smoothing (scaled units): the NLP's own physics.
    contact_wrenches: Any = None
    #: ``(x, u, v, eps) → (rate, Φ, ∇Φ, ∇²Φ)`` a stage's state rate and the convex potential
    #: of the twist ``v`` whose stationary point is the stage's equilibrium (scaled units).
    stage_physics: Any = None
    #: ``(x, u, v, eps) → (∂∇Φ/∂x, ∂∇Φ/∂u, ∂rate/∂x, ∂rate/∂u, ∂rate/∂v)`` at a stage: the
    #: rollout's sensitivities by the implicit function theorem.
    stage_jacobians: Any = None
    solves: int = 0
    #: IPOPT's derivative functions (``grad_f``, ``jac_g``, ``hess_lag``; see
    #: :func:`planner.interval_derivatives.interval_derivatives`), for the Newton re-solve.
    derivatives: dict[str, Any] | None = None
    #: The built solvers by (warm start, loose), and those still to build on first use.
    _variants: dict[tuple[bool, bool], Any] = field(default_factory=dict)
    _pending: dict[tuple[bool, bool], Callable[[], Any]] = field(default_factory=dict)

    def prepare(self, loose: tuple[bool, ...] = (False, True)) -> None:
        """Build the solver variants of these ``loose`` settings (warm and cold) now rather
        than on first use (IPOPT's are built with the NLP; fatrop's take seconds each, more
        with ``N``)."""
        for key in [k for k in self._pending if k[1] in loose]:
            self._variant(key)

    def _variant(self, key: tuple[bool, bool]) -> Any:
        """The solver for (warm start, loose), built now if it is still pending; the first
        built one where the solver has no such variant."""
        if key not in self._variants and key in self._pending:
            # Built first, then taken off the list: a build that fails stays pending.
            self._variants[key] = self._pending[key]()
            del self._pending[key]
        return self._variants.get(key, next(iter(self._variants.values())))

    #: Unknowns per RK4 stage: the object's twist.
    twist_size = 3

    def initial_state(self) -> NDArray[np.float64]:
        """The problem's start (scaled): ``(x, y)`` [mm], θ [rad], contact points [mm]."""
        p = self.problem
        return np.concatenate(
            [np.asarray(p.pose[:2]) * MM, [p.pose[2]], np.asarray(p.contacts_body).reshape(-1) * MM]
        )

    def twist_start(self) -> NDArray[np.float64]:
        """Where a rollout's first stage starts: at rest."""
        return np.zeros(3)

    def helper_from_twists(self, V: NDArray[np.float64]) -> NDArray[np.float64]:
        """The NRB helpers ``(3, N)`` of stage twists ``V``: each interval's first twist."""
        return np.array(V[:, ::4], dtype=float)

    def split_controls(self, U: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        """The ``(nu, N)`` control array (scaled) as ``velocity`` ``(2n, N)`` [mm/s, world],
        ``spin`` ``(n_spin, N)`` [rad/s] and ``fn`` ``(n_fn, N)`` [N] (empty rows when those
        are not controls)."""
        n, n_spin = self.problem.n_contacts, self.problem.n_spin
        return {
            "velocity": U[: 2 * n],
            "spin": U[2 * n : 2 * n + n_spin],
            "fn": U[2 * n + n_spin :],
        }

    def unpack(self, x: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        """Split a decision vector into named arrays (scaled units)."""
        return self.variables.unpack(x)

    def pack(self, arrays: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
        """The inverse of :meth:`unpack`."""
        return self.variables.pack(arrays)

    def parameters(
        self,
        theta_goal: float,
        duration: float,
        *,
        contacts_goal: NDArray[np.float64] | None = None,
        position_goal: NDArray[np.float64] | None = None,
        smoothing: float = 3e-6,
    ) -> NDArray[np.float64]:
        """The NLP's parameter vector (scaled units) for a goal; arguments as :meth:`solve`'s."""
        p = self.problem
        n = p.n_contacts
        cg = _goal_parameter(
            "contacts_goal", contacts_goal, self.contact_goal, (n, 2), "final contact points [m]"
        )
        pg = _goal_parameter(
            "position_goal", position_goal, self.translation_goal, (2,), "final (x, y) [m]"
        )
        return np.concatenate(
            [
                [finite_scalar("theta_goal", theta_goal), positive_scalar("duration", duration)],
                np.r_[np.asarray(p.pose[:2]) * MM, p.pose[2]],
                np.asarray(p.contacts_body, dtype=float).reshape(-1) * MM,
                cg.reshape(-1) * MM,
                [positive_scalar("smoothing", smoothing) * MM],
                pg * MM,
            ]
        )

    def solve(
        self,
        theta_goal: float,
        duration: float,
        *,
        contacts_goal: NDArray[np.float64] | None = None,
        position_goal: NDArray[np.float64] | None = None,
        initial: dict[str, NDArray[np.float64]] | None = None,
        multipliers: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
        smoothing: float = 3e-6,
        warm_start: bool = False,
        loose: bool = False,
    ) -> dict[str, Any]:
        """Solve for a goal; returns the raw solution (scaled arrays, stats).

        Args:
            theta_goal: Final object rotation θ_N [rad] (world, counter-clockwise).
            duration: Motion duration [s] (the initial guess for the minimum-time objective).
            contacts_goal: ``(n, 2)`` final contact points in the object frame [m], required
                if the NLP was built with contact goals.
            position_goal: ``(2,)`` final object position ``(x, y)`` [m], world frame,
                required if the NLP was built with a translation goal.
            initial: Initial guess (scaled arrays, as from :meth:`unpack`).
            multipliers: ``(lam_x, lam_g)`` of a previous solve, for a warm start.
            smoothing: ``ε`` of the contacts' smoothed dissipation [m/s]: a relaxation of the
                stick/slide complementarity, driven down by the caller's homotopy.
            warm_start: With ``multipliers``: the solver's warm-start options (IPOPT: starts
                at the given point with a small barrier, stops after 60 iterations), for a
                start at or next to a solution.
        """
        params = self.parameters(
            theta_goal,
            duration,
            contacts_goal=contacts_goal,
            position_goal=position_goal,
            smoothing=smoothing,
        )
        x0 = self.pack(initial) if initial is not None else self.variables.midpoint()
        args: dict[str, Any] = {"x0": x0, "p": params}
        if multipliers is not None:
            args["lam_x0"], args["lam_g0"] = multipliers
        solver = self._variant((warm_start and multipliers is not None, loose))
        raw = run_nlp_solver(solver, self.solver_name, args, self.variables, self.constraints)
        self.solves += 1
        return raw

    def evaluate(
        self, arrays: dict[str, NDArray[np.float64]], parameters: NDArray[np.float64]
    ) -> tuple[float, float, str]:
        """The objective, the worst constraint violation and its name at a point (scaled
        arrays) for a parameter vector (:meth:`parameters`)."""
        solver = self._variant((False, True))
        if not hasattr(solver, "get_function"):  # fatrop's runs in stage order
            raise SolverError(self.solver_name, "not available", "evaluate() needs IPOPT")
        x = self.pack(arrays)
        f = float(np.asarray(solver.get_function("nlp_f")(x, parameters)).item())
        g = np.asarray(solver.get_function("nlp_g")(x, parameters), dtype=float).reshape(-1)
        return (f, *worst_violation(x, g, self.variables, self.constraints))


def _goal_parameter(
    name: str, value: Any, required: bool, shape: tuple[int, ...], what: str
) -> NDArray[np.float64]:
    """A goal parameter as a finite array of ``shape`` (zeros when the NLP has no such goal)."""
    if not required:
        return np.zeros(shape)
    if value is None:
        raise InputError(name, None, f"{shape} {what}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, value, f"finite values of shape {shape}: {what}") from None
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise InputError(name, arr.tolist(), f"finite values of shape {shape}: {what}")
    return arr


def build_plan_nlp(
    problem: PlanarPlanProblem,
    knots: int = 25,
    *,
    objective: str = "nrb",
    contact_goal: bool | tuple[int, ...] = False,
    translation_goal: bool = False,
    rotation_goal: bool = True,
    solver: str = "ipopt",
    solver_options: dict[str, Any] | None = None,
) -> PlanNLP:
    """Build the plan-to-goal NLP once (see the module docstring).

    Args:
        problem: The object, fingers and limits.
        knots: Number of intervals ``N``.
        objective: ``"nrb"`` (the weighted NRB norm of the fingertip motion, summed over the
            motion: the least wasted sliding; default), ``"slip"`` (total slip distance),
            ``"effort"`` (squared fingertip speeds), ``"time"`` (minimum duration).
        contact_goal: Whether the final contact points are constrained (a goal parameter),
            or the indices of the fingers whose are (the others end where they may).
        translation_goal: Whether the final object position ``(x, y)`` [m, world] is
            constrained (a goal parameter; constraint ``goal_translation``).
        rotation_goal: Whether the final rotation is constrained (``goal_rotation``).
        solver: A CasADi NLP solver (``"ipopt"`` by default; ``"sqpmethod"`` etc.).
        solver_options: Options passed to the solver.
    """
    if not isinstance(problem, PlanarPlanProblem):
        raise InputError("problem", type(problem).__name__, "a PlanarPlanProblem")
    if not isinstance(objective, str) or objective not in OBJECTIVES:
        raise UnknownNameError("objective", str(objective), OBJECTIVES)
    if isinstance(knots, bool) or not isinstance(knots, int) or knots < 2:
        raise InputError("knots", knots, "an integer >= 2")
    nlp_solver_options(solver, solver_options)  # refuses a bad solver or options before work
    t_build = time.perf_counter()
    p = problem
    n = p.n_contacts
    goal_fingers = _goal_fingers(contact_goal, n)
    if not isinstance(rotation_goal, (bool, np.bool_)):
        raise InputError("rotation_goal", rotation_goal, "True or False")
    N = knots
    nx = 3 + 2 * n
    nu = 2 * n + p.n_spin + p.n_fn
    mu = np.asarray(p.mu, float)
    lam = np.asarray(p.lam, float) * MM  # mm
    hx, hy = (h * MM - p.margin * MM for h in p.half_extent)
    r_char = nrb_characteristic_length(p.contacts_body, p.lam) * MM

    var = Variables()
    X, U = var.add("X", nx, N + 1), var.add("U", nu, N)
    V, Hh, T = var.add("V", 3, 4 * N), var.add("H", 3, N), var.add("T", 1, 1)
    P = ca.MX.sym("P", 2 + 3 + 4 * n + 1 + 2)
    theta_goal, T_param = P[0], P[1]
    pose0, c0, cg = P[2:5], P[5 : 5 + 2 * n], P[5 + 2 * n : 5 + 4 * n]
    eps_param = P[5 + 4 * n]  # the dissipation's smoothing [mm/s], a homotopy parameter
    position_goal = P[6 + 4 * n : 8 + 4 * n]  # [mm]

    # One physics function, mapped over all stages: state, control, twist → (rate, residual).
    xs = ca.SX.sym("x", nx)
    us = ca.SX.sym("u", nu)
    vs = ca.SX.sym("v", 3)
    eps = ca.SX.sym("eps")
    th = xs[2]
    c, s_ = ca.cos(th), ca.sin(th)
    slip_cost = 0
    # The constant load, world → object frame, its moment in N·mm.
    fe = np.asarray(p.external_wrench, dtype=float)
    resid = ca.vertcat(c * fe[0] + s_ * fe[1], -s_ * fe[0] + c * fe[1], fe[2] * MM)
    resid_load = resid
    trans = ca.vertcat(c * vs[0] - s_ * vs[1], s_ * vs[0] + c * vs[1])
    slips, wrenches = [], []
    fn_all: list[Any] = []
    for i in range(n):
        cx, cy = xs[3 + 2 * i], xs[4 + 2 * i]
        uw = us[2 * i : 2 * i + 2]
        ub = ca.vertcat(c * uw[0] + s_ * uw[1], -s_ * uw[0] + c * uw[1])  # world → body
        spin = us[2 * n + i] if p.allow_spin else 0
        fn_i = us[2 * n + p.n_spin + i] if p.fn_bounds is not None else float(p.fn[i])
        Ji = ca.vertcat(ca.horzcat(1, 0, -cy), ca.horzcat(0, 1, cx), ca.horzcat(0, 0, 1))
        si = ca.vertcat(ub, spin) - ca.mtimes(Ji, vs)
        wi = physics.flow_wrench(si, mu[i] * fn_i, lam[i], eps)
        resid = resid + ca.mtimes(Ji.T, wi)
        slips.append(si)
        wrenches.append(wi)
        fn_all.append(fn_i)
        slip_cost = slip_cost + physics.dissipation(si, 1.0, lam[i], eps)  # [mm/s]
    if p.support is not None:
        # The table does not move; its patch is fixed on the object and carries the weight
        # and the fingers' normal forces.
        sx, sy = (float(v) * MM for v in p.support.center)
        Js = ca.DM([[1, 0, -sy], [0, 1, sx], [0, 0, 1]])
        load = p.support.mu * (p.weight + sum(fn_all))
        ws = physics.flow_wrench(-ca.mtimes(Js, vs), load, p.support.lam * MM, eps)
        resid = resid + ca.mtimes(Js.T, ws)
        wrenches.append(ws)
    rate = ca.vertcat(trans, vs[2], *[sl[:2] for sl in slips])
    physics_fn = ca.Function("physics", [xs, us, vs, eps], [rate, resid, slip_cost])
    # The equilibrium is the stationarity of a convex potential of the twist (the smoothed
    # dissipation less the load's power): its Newton steps give the stage twists of a rollout.
    potential = -ca.dot(resid_load, vs) + sum(
        physics.dissipation(sl, mu[i] * fn_all[i], lam[i], eps) for i, sl in enumerate(slips)
    )
    if p.support is not None:
        table = physics.dissipation(-ca.mtimes(Js, vs), load, p.support.lam * MM, eps)
        potential = potential + table
    grad_v, hess_v = ca.gradient(potential, vs), ca.hessian(potential, vs)[0]
    stage_fn = ca.Function("stage", [xs, us, vs, eps], [rate, potential, grad_v, hess_v])
    stage_jac_fn = ca.Function(
        "stage_jacobians",
        [xs, us, vs, eps],
        [ca.jacobian(grad_v, v) for v in (xs, us)] + [ca.jacobian(rate, v) for v in (xs, us, vs)],
    )
    wrench_fn = ca.Function("contact_wrenches", [xs, us, vs, eps], [ca.horzcat(*wrenches).T])

    # NRB norm of the fingertip twists at a state for a helper twist h: minimised over h it is
    # the W-weighted distance of the fingertip motion from a rigid one.
    hs = ca.SX.sym("h", 3)
    nrb: Any = 0
    for i in range(n):
        cx, cy = xs[3 + 2 * i], xs[4 + 2 * i]
        uw = us[2 * i : 2 * i + 2]
        ub = ca.vertcat(c * uw[0] + s_ * uw[1], -s_ * uw[0] + c * uw[1])
        spin = us[2 * n + i] if p.allow_spin else 0
        Ji = ca.vertcat(ca.horzcat(1, 0, -cy), ca.horzcat(0, 1, cx), ca.horzcat(0, 0, 1))
        d = ca.vertcat(ub, spin) - ca.mtimes(Ji, hs)
        nrb = nrb + d[0] ** 2 + d[1] ** 2 + r_char[i] ** 2 * d[2] ** 2
    nrb_fn = ca.Function("nrb", [xs, us, hs], [0.5 * nrb])

    # One RK4 interval as one SX function of its local variables w = (x_k, u_k, its four stage
    # twists, its NRB helper, x_{k+1}), mapped over the N intervals: the NLP's graph stays
    # small (quick to build) and its derivatives are those of the interval, evaluated by the
    # SX virtual machine and scattered into the NLP's sparse Jacobian and Hessian.
    nw = nx + nu + 12 + 3 + nx
    w = ca.SX.sym("w", nw)
    xk, uk = w[:nx], w[nx : nx + nu]
    v4 = ca.reshape(w[nx + nu : nx + nu + 12], 3, 4)
    hk, x_next = w[nx + nu + 12 : nx + nu + 15], w[nx + nu + 15 :]
    # The interval's step h = T / N [s] is its input (not T): the interval and its compiled
    # derivatives are then the same functions for every N (planner.interval_derivatives).
    hsym = ca.SX.sym("h")
    k1, e1, s1 = physics_fn(xk, uk, v4[:, 0], eps)
    k2, e2, _ = physics_fn(xk + hsym / 2 * k1, uk, v4[:, 1], eps)
    k3, e3, _ = physics_fn(xk + hsym / 2 * k2, uk, v4[:, 2], eps)
    k4, e4, _ = physics_fn(xk + hsym * k3, uk, v4[:, 3], eps)
    step = xk + hsym / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    speed2 = ca.vertcat(*[uk[2 * i] ** 2 + uk[2 * i + 1] ** 2 for i in range(n)])
    # The outline's rows at the interval's end (a rectangle is the contacts' box bounds).
    inside = [
        p.shape.inside_expr(x_next[3 + 2 * i : 5 + 2 * i] / MM, p.margin) * MM
        for i in range(n)
        if p.shape is not None
    ]
    n_inside = int(inside[0].numel()) if inside else 0
    # Per interval, in order: its equilibrium, its continuity, its fingertips' speeds, the
    # contacts inside the outline.
    local_g = ca.vertcat(e1, e2, e3, e4, x_next - step, speed2, *inside)
    m = int(local_g.numel())
    if objective == "nrb":
        local_f = hsym * nrb_fn(xk, uk, hk)
    elif objective == "slip":
        local_f = hsym * s1
    elif objective == "effort":
        local_f = hsym * ca.sumsqr(uk[: 2 * n])
    else:
        local_f = ca.SX(0)
    timed = objective == "time"
    wt = ca.vertcat(w, hsym) if timed else w  # the interval's variables (h when T is one)
    interval = ca.Function("interval", [w, hsym, eps], [local_g, local_f])

    duration = T if timed else T_param
    W = ca.vertcat(X[:, :N], U, ca.reshape(V, 12, N), Hh, X[:, 1:])
    G, F = interval.map(N)(W, duration / N, eps_param)
    con = Constraints()
    add = con.add
    add("initial_state", X[:, 0] - ca.vertcat(pose0, c0), 0, 0)
    con.add_columns(
        G,
        [
            ("equilibrium[{k}]", 12, 0.0, 0.0),
            ("continuity[{k}]", nx, 0.0, 0.0),
            *[(f"speed[{{k}},{i}]", 1, -np.inf, (p.max_speed * MM) ** 2) for i in range(n)],
            *[(f"inside[{{k}},{i}]", n_inside, 0.0, np.inf) for i in range(n) if n_inside],
        ],
    )
    cost: Any = T if timed else ca.sum2(F)
    if rotation_goal:
        add("goal_rotation", X[2, N] - theta_goal, 0, 0)
    if goal_fingers:
        rows = [r for i in goal_fingers for r in (2 * i, 2 * i + 1)]
        add("goal_contacts", X[[3 + r for r in rows], N] - cg[rows], 0, 0)
    if translation_goal:
        add("goal_translation", X[:2, N] - position_goal, 0, 0)

    # Contacts stay on the object, with the margin (bounds on the state's contact rows).
    var.bound("X", slice(3, nx, 2), -hx, hx)
    var.bound("X", slice(4, nx, 2), -hy, hy)
    var.bound("U", slice(2 * n, 2 * n + p.n_spin), -p.max_spin, p.max_spin)
    if p.fn_bounds is not None:
        var.bound("U", slice(2 * n + p.n_spin, nu), *p.fn_bounds)
    var.bound("T", slice(0, 1), *((1e-2, 1e4) if objective == "time" else (0.0, 0.0)))
    x_all, g_all = var.vector(), con.vector()
    nlp = {"x": x_all, "p": P, "f": cost, "g": g_all}
    variants: dict[tuple[bool, bool], dict[str, Any]] = {}
    # fatrop solves the NLP as the optimal-control problem it is (a Riccati recursion over the
    # intervals), which needs the variables and constraints stage by stage; a global
    # variable (the minimum-time objective's T) has no stage, and fatrop then runs unstructured.
    structured = solver == "fatrop" and not timed
    stages: StageOrder | None = None
    derivatives: dict[str, Any] | None = None
    if solver == "ipopt":
        # The Jacobian and Hessian from the interval's own derivatives (see above).
        cols = interval_columns(var, N, nx, nu, timed)
        (cost_c, g_c), value_options = compiled_values(
            interval,
            [W, duration / N, eps_param],
            [G, F],
            [cost, g_all],
            expand=bool((solver_options or {}).get("expand")),
        )
        nlp = {"x": x_all, "p": P, "f": cost_c, "g": g_c}
        derivatives = interval_derivatives(
            interval,
            wt,
            w,
            hsym,
            eps,
            cols,
            x_all,
            P,
            cost,
            g_all,
            duration / N,
            eps_param,
            W,
            first_row=nx,
            rows=m,
            values=(cost_c, g_c),
        )
        # (warm start, loose): the solver's options (all share the derivative functions).
        for warm_start in (False, True):
            for loose in (False, True):
                variants[warm_start, loose] = {
                    **derivatives,
                    **value_options,
                    **IPOPT_CARD_OPTIONS,
                    **({} if warm_start else IPOPT_COLD_OPTIONS),
                    **(IPOPT_LARGE_OPTIONS if N >= AMD_FROM_KNOTS and not warm_start else {}),
                    **(IPOPT_LOOSE_OPTIONS if loose else {}),
                    **(IPOPT_WARM_OPTIONS if warm_start else {}),
                    **(solver_options or {}),
                }
    elif structured:
        stages = stage_order(var, con, N)
        nlp = stage_ordered_nlp(x_all, P, cost, g_all, stages)
        for warm_start in (False, True):
            for loose in (False, True):
                variants[warm_start, loose] = {
                    **stages.fatrop_options(),
                    **(FATROP_LOOSE_OPTIONS if loose else {}),
                    **(FATROP_WARM_OPTIONS if warm_start else {}),
                    **(solver_options or {}),
                }
    else:
        variants[False, False] = {"expand": True, **(solver_options or {})}

    def builder(i: int, options: dict[str, Any]) -> Callable[[], Any]:
        def build() -> Any:
            try:
                built = ca.nlpsol(f"plan_{i}", solver, nlp, nlp_solver_options(solver, options))
            except RuntimeError as exc:
                raise SolverError(solver, "build failed", str(exc)) from exc
            return built if stages is None else StageOrderedSolver(built, stages)

        return build

    pending = {key: builder(i, options) for i, (key, options) in enumerate(variants.items())}
    # IPOPT's variants share their derivative functions and build in milliseconds: all now.
    # fatrop differentiates each variant's NLP itself (seconds each): the loose cold solve
    # (every plan's first) now, the others when first used. (fatrop checks
    # its own options only when it first solves.)
    first = [(False, True)] if structured else list(pending)
    built = {key: pending.pop(key)() for key in first}
    return PlanNLP(
        problem=p,
        knots=N,
        objective=objective,
        solver_name=solver,
        variables=var,
        constraints=con,
        build_time_s=time.perf_counter() - t_build,
        contact_goal=bool(goal_fingers),
        translation_goal=translation_goal,
        rotation_goal=bool(rotation_goal),
        goal_fingers=goal_fingers,
        contact_wrenches=wrench_fn,
        stage_physics=stage_fn,
        stage_jacobians=stage_jac_fn,
        derivatives=derivatives,
        _variants=built,
        _pending=pending,
    )


def _goal_fingers(contact_goal: Any, n: int) -> tuple[int, ...]:
    """The fingers whose final contacts are goals: all (``True``), none, or those listed."""
    if isinstance(contact_goal, (bool, np.bool_)):
        return tuple(range(n)) if contact_goal else ()
    try:
        fingers = tuple(int(i) for i in contact_goal)
    except (TypeError, ValueError):
        raise InputError("contact_goal", contact_goal, "True, False or finger indices") from None
    if len(set(fingers)) != len(fingers) or not all(0 <= i < n for i in fingers):
        raise InputError("contact_goal", list(fingers), f"distinct finger indices in 0..{n - 1}")
    return tuple(sorted(fingers))
