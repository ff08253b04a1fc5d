r"""Plan-to-goal for a user's spatial grasp on a support: the motion as one CasADi NLP.

The grasp is a :class:`~planner.spatial_grasp.SpatialGrasp` standing on a table or a lifter
(its :class:`~planner.spatial_grasp.SpatialSupport`), which keeps it upright: the object's
vertical speed is the support's and it does not tilt, so its free motion is the horizontal
translation and the turn about the vertical. Any solid, any number of fingers, each of its
own μ, f_n and λ, anywhere on the surface.

**State** (mm, rad): the object's horizontal position ``(x, y)`` (world) and yaw, and each
contact point ``(x, y, z)`` on the surface in the object frame. A contact moves at its slip's
tangential part ``l s_l + m s_m``, tangent to the level set through it, so the exact motion
stays on the surface; the transcription leaves it by the RK4 step's error only.
**Controls** on each interval: each fingertip's velocity ``(u_l, u_m)`` in its contact frame
[mm/s] (and its spin, if allowed). **Physics**: the transcription of :mod:`planner.nlp`:
one RK4 step per interval whose stage twists ``(v_x, v_y, ω_z)`` (object frame) and, where
the support's force is found from equilibrium, its normal force ``F_b`` are variables, tied
to their stage by the free rows of ``Σ Jᵢᵀ ∇D_ε(uᵢ − Jᵢ V) + w_ext = 0`` (forces ``x, y``,
moment ``z`` and, with ``F_b``, force ``z``; the tilt moments are the support's reaction).
The contact frames, the Jacobian and the load are the simulator's own expressions
(:func:`planner.spatial_geometry.geometry_expressions`), the contact law
:mod:`planner.physics`'.

**Goals** (parameters of the built NLP): the final yaw, the final ``(x, y)``, final contact
heights and final contact points (each a choice of fingers; a point on the surface is two
conditions: its offset along the surface's two tangents there).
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
from ._validation import finite_scalar, nonnegative_scalar, positive_scalar
from .exceptions import InputError, SolverError, UnknownNameError
from .interval_derivatives import compiled_values, interval_columns, interval_derivatives
from .kinematics import contact_frame
from .nlp import MM, OBJECTIVES
from .plan_solver_options import (
    IPOPT_CARD_OPTIONS,
    IPOPT_COLD_OPTIONS,
    IPOPT_LOOSE_OPTIONS,
    IPOPT_WARM_OPTIONS,
)
from .spatial_geometry import geometry_expressions
from .spatial_grasp import SpatialGrasp
from .transcription import Constraints, Variables, nlp_solver_options, run_nlp_solver
from .transcription import worst_violation as _worst

__all__ = ["SpatialGraspNLP", "SpatialPlanProblem", "build_spatial_grasp_nlp"]

#: Largest fingertip speed [m/s] or spin rate [rad/s] a plan may allow (as the planar one).
_MAX_RATE = 1e6


@dataclass(frozen=True)
class SpatialPlanProblem:
    """A spatial grasp on a support and its limits, for planning (SI).

    Attributes:
        grasp: The solid, fingers, support and loads at the motion's start (the fingers'
            prescribed motions are not used).
        max_speed: Largest fingertip speed [m/s].
        allow_spin: Whether fingertips may spin about their normals (then a control).
        max_spin: Largest spin rate [rad/s] when they may.
        height_bounds: ``(lowest, highest)`` contact heights in the object frame [m]: the
            contacts stay away from the support and from the solid's top, where the contact
            frame (``l`` horizontal) turns about the vertical normal.
        min_support_force: The support carries at least this load [N] (where its force is
            found from equilibrium): a plan whose fingers nearly lift the object would not
            survive the smallest error.
    """

    grasp: SpatialGrasp
    max_speed: float
    height_bounds: tuple[float, float]
    allow_spin: bool = False
    max_spin: float = 1.0
    min_support_force: float = 0.0

    def __post_init__(self) -> None:
        g = self.grasp
        if not isinstance(g, SpatialGrasp):
            raise InputError("grasp", type(g).__name__, "a SpatialGrasp")
        if g.support is None:
            raise InputError(
                "grasp.support",
                None,
                "a table or lifter under the object (spatial plans keep the object upright "
                "on a support; a free object held by the fingers alone is not planned yet)",
            )
        for name in ("max_speed", "max_spin"):
            value = positive_scalar(name, getattr(self, name))
            if value > _MAX_RATE:
                raise InputError(name, value, f"a rate <= {_MAX_RATE:g} (SI)")
        if not isinstance(self.allow_spin, (bool, np.bool_)):
            raise InputError("allow_spin", self.allow_spin, "True or False")
        nonnegative_scalar("min_support_force", self.min_support_force)
        lo, hi = (finite_scalar(f"height_bounds[{i}]", b) for i, b in enumerate(self.height_bounds))
        if not lo < hi:
            raise InputError("height_bounds", (lo, hi), "(lowest, highest) with lowest < highest")
        for i, z in enumerate(g.contacts[:, 2]):
            if not lo <= z <= hi:
                raise InputError(
                    f"fingers[{i}].contact",
                    f"height {z * 1e3:.4g} mm",
                    f"a height in [{lo * 1e3:.4g}, {hi * 1e3:.4g}] mm (the plan's bounds: "
                    "away from the support and the solid's top)",
                )

    @classmethod
    def from_grasp(
        cls,
        grasp: SpatialGrasp,
        *,
        max_speed: float,
        allow_spin: bool = False,
        max_spin: float = 1.0,
        margin: float = 0.5e-3,
    ) -> SpatialPlanProblem:
        """The planning problem of a grasp at its start, its contacts kept between the
        support and the solid's top by a tenth of the height between them, at least
        ``margin`` [m]; the support carrying at least 5% of the weight and the fingers'
        normal forces."""
        if not isinstance(grasp, SpatialGrasp):
            raise InputError("grasp", type(grasp).__name__, "a SpatialGrasp")
        top = float(grasp.solid.surface_point(np.array([0.0, 0.0, 1.0]))[2])
        bottom = float(grasp.solid.surface_point(np.array([0.0, 0.0, -1.0]))[2])
        if grasp.support is not None and grasp.support.point is not None:
            bottom = max(bottom, float(grasp.support.point[2]))
        keep = max(nonnegative_scalar("margin", margin), 0.1 * (top - bottom))
        load = grasp.weight + float(np.sum(grasp.fn))
        return cls(
            grasp=grasp,
            max_speed=max_speed,
            height_bounds=(bottom + keep, top - keep),
            allow_spin=allow_spin,
            max_spin=max_spin,
            min_support_force=0.05 * load,
        )

    @property
    def n_contacts(self) -> int:
        """Number of fingers."""
        return self.grasp.n_fingers

    @property
    def n_spin(self) -> int:
        """Spin controls per interval (``n`` if fingertips may spin, else 0)."""
        return self.n_contacts if self.allow_spin else 0

    @property
    def free_support_force(self) -> bool:
        """Whether the support's normal force is found from vertical equilibrium."""
        assert self.grasp.support is not None
        return self.grasp.support.force is None

    @property
    def yaw(self) -> float:
        """The object's initial yaw [rad] (a support allows a turn about the vertical only)."""
        q = self.grasp.quaternion
        return float(2.0 * np.arctan2(q[3], q[0]))


@dataclass
class SpatialGraspNLP:
    """A built spatial-grasp plan NLP (see :func:`build_spatial_grasp_nlp`): the interface
    of :class:`planner.nlp.PlanNLP` (solve, parameters, evaluate, rollout physics)."""

    problem: SpatialPlanProblem
    knots: int
    objective: str
    solver_name: str
    variables: Variables
    constraints: Constraints
    build_time_s: float
    rotation_goal: bool
    translation_goal: bool
    goal_fingers: tuple[int, ...]
    height_fingers: tuple[int, ...]
    #: ``(x, u, z, eps) → (rate, Φ, G, ∂G/∂z)``: a stage's state rate; the convex potential
    #: of the twist at the stage's support force; the equilibrium's rows ``G`` (the
    #: potential's gradient, then the vertical force's row where ``F_b`` is a variable) and
    #: their Jacobian in ``z = (v_x, v_y, ω_z[, F_b])`` (scaled units).
    stage_physics: Any = None
    #: ``(x, u, z, eps) → (∂G/∂x, ∂G/∂u, ∂rate/∂x, ∂rate/∂u, ∂rate/∂z)``.
    stage_jacobians: Any = None
    #: ``(x, u, z, eps) → ((n + 1) × 3 wrenches in the contact frames [N, N, N·mm],
    #: (n + 1) × 3 slips [mm/s, mm/s, rad/s])``, fingers then the support.
    contact_wrenches: Any = None
    solves: int = 0
    _variants: dict[tuple[bool, bool], Any] = field(default_factory=dict)

    @property
    def twist_size(self) -> int:
        """Unknowns per stage: the free twist, and the support force where it is one."""
        return 4 if self.problem.free_support_force else 3

    def initial_state(self) -> NDArray[np.float64]:
        """The start (scaled): ``(x, y)`` [mm], yaw [rad], contact points [mm]."""
        g = self.problem.grasp
        return np.concatenate(
            [g.position[:2] * MM, [self.problem.yaw], g.contacts.reshape(-1) * MM]
        )

    def twist_start(self) -> NDArray[np.float64]:
        """Where a rollout's first stage starts: at rest, the support carrying the load."""
        g = self.problem.grasp
        z = np.zeros(self.twist_size)
        if self.twist_size == 4:
            z[3] = g.weight + float(np.sum(g.fn))
        return z

    def helper_from_twists(self, V: NDArray[np.float64]) -> NDArray[np.float64]:
        """The NRB helpers ``(6, N)`` (the rigid twists) of stage twists ``V``: each
        interval's first."""
        first = V[:, ::4]
        H = np.zeros((6, first.shape[1]))
        H[[0, 1, 5]] = first[:3]
        assert self.problem.grasp.support is not None
        H[2] = self.problem.grasp.support.lift_speed * MM
        return H

    def split_controls(self, U: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        """``(nu, N)`` controls as ``velocity`` ``(2n, N)`` [mm/s, contact frames] and
        ``spin`` ``(n_spin, N)`` [rad/s]."""
        n = self.problem.n_contacts
        return {"velocity": U[: 2 * n], "spin": U[2 * n :]}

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
        heights_goal: NDArray[np.float64] | None = None,
        smoothing: float = 3e-6,
    ) -> NDArray[np.float64]:
        """The parameter vector (scaled) for a goal: ``theta_goal`` the final yaw [rad];
        ``contacts_goal`` ``(n, 3)`` [m, object frame] (rows of the fingers without a goal
        unused), ``position_goal`` ``(2,)`` [m, world], ``heights_goal`` ``(n,)`` [m]."""
        g = self.problem.grasp
        n = self.problem.n_contacts
        points = np.zeros((n, 3)) if contacts_goal is None else np.asarray(contacts_goal, float)
        tangents = np.zeros((n, 6))
        for i in self.goal_fingers:
            if points.shape != (n, 3) or not np.all(np.isfinite(points[i])):
                raise InputError("contacts_goal", points.tolist(), f"({n}, 3) points [m]")
            normal = g.solid.normal(points[i][None])[0]
            frame = contact_frame(normal)
            tangents[i] = np.r_[frame[:, 0], frame[:, 1]]
        heights = np.zeros(n) if heights_goal is None else np.asarray(heights_goal, float)
        position = np.zeros(2) if position_goal is None else np.asarray(position_goal, float)
        return np.concatenate(
            [
                [positive_scalar("duration", duration), positive_scalar("smoothing", smoothing)],
                self.initial_state(),
                [finite_scalar("theta_goal", theta_goal)],
                position * MM,
                heights * MM,
                points.reshape(-1) * MM,
                tangents.reshape(-1),
            ]
        )

    def solve(
        self,
        theta_goal: float,
        duration: float,
        *,
        contacts_goal: NDArray[np.float64] | None = None,
        position_goal: NDArray[np.float64] | None = None,
        heights_goal: NDArray[np.float64] | None = None,
        initial: dict[str, NDArray[np.float64]] | None = None,
        multipliers: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
        smoothing: float = 3e-6,
        warm_start: bool = False,
        loose: bool = True,
    ) -> dict[str, Any]:
        """Solve for a goal (arguments as :meth:`parameters`); returns the raw solution
        (scaled arrays, stats), as :meth:`planner.nlp.PlanNLP.solve`."""
        params = self.parameters(
            theta_goal,
            duration,
            contacts_goal=contacts_goal,
            position_goal=position_goal,
            heights_goal=heights_goal,
            smoothing=smoothing,
        )
        x0 = self.pack(initial) if initial is not None else self.variables.midpoint()
        args: dict[str, Any] = {"x0": x0, "p": params}
        if multipliers is not None:
            args["lam_x0"], args["lam_g0"] = multipliers
        solver = self._variants[(warm_start and multipliers is not None, bool(loose))]
        raw = run_nlp_solver(solver, self.solver_name, args, self.variables, self.constraints)
        self.solves += 1
        return raw

    def evaluate(
        self, arrays: dict[str, NDArray[np.float64]], parameters: NDArray[np.float64]
    ) -> tuple[float, float, str]:
        """The objective, the worst violation and its name at a point (scaled arrays)."""
        solver = self._variants[(False, True)]
        x = self.pack(arrays)
        f = float(np.asarray(solver.get_function("nlp_f")(x, parameters)).item())
        g = np.asarray(solver.get_function("nlp_g")(x, parameters), dtype=float).reshape(-1)
        return (f, *_worst(x, g, self.variables, self.constraints))


def _stage_functions(p: SpatialPlanProblem) -> dict[str, ca.Function]:
    """The physics at one stage (mm, N, s, rad): ``physics`` (x, u, z, ε) → (rate,
    equilibrium rows, slip cost), and the rollout's ``stage``, ``jacobians`` and
    ``wrenches`` (see :class:`SpatialGraspNLP`)."""
    g = p.grasp
    s = g.support
    assert s is not None
    assert s.point is not None
    n = p.n_contacts
    nx, nu = 3 + 3 * n, 2 * n + p.n_spin
    free_fb = p.free_support_force
    xs, us = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
    zs = ca.SX.sym("z", 4 if free_fb else 3)
    eps = ca.SX.sym("eps")
    yaw = xs[2]
    q = ca.vertcat(ca.cos(yaw / 2), 0, 0, ca.sin(yaw / 2))
    points = ca.reshape(xs[3:], 3, n)
    frames, J, load = geometry_expressions(g, points, q, MM)
    fb = zs[3] if free_fb else float(s.force)  # type: ignore[arg-type]
    # The support's vertical speed and no tilt: the object's twist, object frame.
    V = ca.vertcat(zs[0], zs[1], s.lift_speed * MM, 0, 0, zs[2])
    up = np.array([0.0, 0.0, 1.0])
    lift = np.r_[up, np.cross(s.point * MM, up)]  # the load of a unit support force
    total = load + fb * ca.DM(lift)
    mu, fn, lam = g.mu, g.fn, g.lam * MM
    potential: Any = -ca.dot(load, V)
    wrenches, slips, rates = [], [], []
    slip_cost: Any = 0
    for i in range(n):
        Ji = J[3 * i : 3 * i + 3, :]
        spin = us[2 * n + i] if p.allow_spin else 0
        si = ca.vertcat(us[2 * i], us[2 * i + 1], spin) - ca.mtimes(Ji, V)
        wi = physics.flow_wrench(si, mu[i] * fn[i], lam[i], eps)
        total = total + ca.mtimes(Ji.T, wi)
        potential = potential + physics.dissipation(si, mu[i] * fn[i], lam[i], eps)
        slip_cost = slip_cost + physics.dissipation(si, 1.0, lam[i], eps)
        rates.append(frames[i][:, 0] * si[0] + frames[i][:, 1] * si[1])
        wrenches.append(wi)
        slips.append(si)
    Jb = J[3 * n :, :]
    sb = -ca.mtimes(Jb, V)
    wb = physics.flow_wrench(sb, s.mu * fb, s.lam * MM, eps)
    total = total + ca.mtimes(Jb.T, wb)
    potential = potential + physics.dissipation(sb, s.mu * fb, s.lam * MM, eps)
    wrenches.append(wb)
    slips.append(sb)
    rows = [0, 1, 5, 2] if free_fb else [0, 1, 5]
    resid = total[rows]
    c, sn = ca.cos(yaw), ca.sin(yaw)
    rate = ca.vertcat(c * zs[0] - sn * zs[1], sn * zs[0] + c * zs[1], zs[2], *rates)
    # The potential's gradient is minus the free rows; the vertical row (F_b's) follows.
    G = ca.vertcat(ca.gradient(potential, zs[:3]), resid[3:])
    dG = ca.jacobian(G, zs)
    return {
        "physics": ca.Function("spatial_physics", [xs, us, zs, eps], [rate, resid, slip_cost]),
        "stage": ca.Function("spatial_stage", [xs, us, zs, eps], [rate, potential, G, dG]),
        "jacobians": ca.Function(
            "spatial_stage_jacobians",
            [xs, us, zs, eps],
            [ca.jacobian(G, xs), ca.jacobian(G, us)] + [ca.jacobian(rate, v) for v in (xs, us, zs)],
        ),
        "wrenches": ca.Function(
            "spatial_wrenches",
            [xs, us, zs, eps],
            [ca.horzcat(*wrenches).T, ca.horzcat(*slips).T],
        ),
    }


def _nrb_function(p: SpatialPlanProblem) -> ca.Function:
    """½ Σ |uᵢ − Jᵢ h|²_W at a state for a rigid twist ``h`` (6, object frame; minimised
    over ``h`` it is the fingertip motion's distance from a rigid one)."""
    g = p.grasp
    n = p.n_contacts
    nx, nu = 3 + 3 * n, 2 * n + p.n_spin
    xs, us, hs = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("h", 6)
    yaw = xs[2]
    q = ca.vertcat(ca.cos(yaw / 2), 0, 0, ca.sin(yaw / 2))
    _, J, _ = geometry_expressions(g, ca.reshape(xs[3:], 3, n), q, MM)
    r_char = np.maximum(np.linalg.norm(g.contacts, axis=1), g.lam) * MM
    total: Any = 0
    for i in range(n):
        spin = us[2 * n + i] if p.allow_spin else 0
        d = ca.vertcat(us[2 * i], us[2 * i + 1], spin) - ca.mtimes(J[3 * i : 3 * i + 3, :], hs)
        total = total + d[0] ** 2 + d[1] ** 2 + r_char[i] ** 2 * d[2] ** 2
    return ca.Function("spatial_nrb", [xs, us, hs], [0.5 * total])


def build_spatial_grasp_nlp(
    problem: SpatialPlanProblem,
    knots: int = 20,
    *,
    objective: str = "nrb",
    rotation_goal: bool = True,
    translation_goal: bool = False,
    contact_goal: tuple[int, ...] = (),
    height_goal: tuple[int, ...] = (),
    solver_options: dict[str, Any] | None = None,
) -> SpatialGraspNLP:
    """Build the spatial-grasp plan NLP once (see the module docstring); IPOPT solves it.

    Args:
        problem: The grasp and its limits.
        knots: Number of intervals ``N``.
        objective: ``"nrb"``, ``"slip"``, ``"effort"`` or ``"time"``, as
            :func:`planner.nlp.build_plan_nlp`.
        rotation_goal, translation_goal: Whether the final yaw, the final ``(x, y)`` are goals.
        contact_goal, height_goal: The fingers whose final contact points, whose final
            heights are goals.
        solver_options: IPOPT options over the planner's.
    """
    if not isinstance(problem, SpatialPlanProblem):
        raise InputError("problem", type(problem).__name__, "a SpatialPlanProblem")
    if not isinstance(objective, str) or objective not in OBJECTIVES:
        raise UnknownNameError("objective", str(objective), OBJECTIVES)
    if isinstance(knots, bool) or not isinstance(knots, int) or knots < 2:
        raise InputError("knots", knots, "an integer >= 2")
    nlp_solver_options("ipopt", solver_options)
    t_build = time.perf_counter()
    p = problem
    n, N = p.n_contacts, knots
    for name, fingers in (("contact_goal", contact_goal), ("height_goal", height_goal)):
        if len(set(fingers)) != len(fingers) or not all(0 <= i < n for i in fingers):
            raise InputError(name, list(fingers), f"distinct finger indices in 0..{n - 1}")
    nx, nu = 3 + 3 * n, 2 * n + p.n_spin
    nv = 4 if p.free_support_force else 3
    fns = _stage_functions(p)
    physics_fn, nrb_fn = fns["physics"], _nrb_function(p)

    var = Variables()
    X, U = var.add("X", nx, N + 1), var.add("U", nu, N)
    V, Hh, T = var.add("V", nv, 4 * N), var.add("H", 6, N), var.add("T", 1, 1)
    P = ca.MX.sym("P", 2 + nx + 1 + 2 + n + 3 * n + 6 * n)
    T_param, eps_param, x_start = P[0], P[1] * MM, P[2 : 2 + nx]
    goals = P[2 + nx :]
    yaw_goal, position_goal, heights_goal = goals[0], goals[1:3], goals[3 : 3 + n]
    points_goal = ca.reshape(goals[3 + n : 3 + 4 * n], 3, n)
    tangents_goal = ca.reshape(goals[3 + 4 * n :], 6, n)
    timed = objective == "time"

    # One RK4 interval as one SX function of its local variables, mapped over the N
    # intervals, IPOPT's derivatives its own (as planner.nlp's).
    nw = nx + nu + 4 * nv + 6 + nx
    w = ca.SX.sym("w", nw)
    xk, uk = w[:nx], w[nx : nx + nu]
    v4 = ca.reshape(w[nx + nu : nx + nu + 4 * nv], nv, 4)
    hk, x_next = w[nx + nu + 4 * nv : nx + nu + 4 * nv + 6], w[nx + nu + 4 * nv + 6 :]
    h, eps = ca.SX.sym("h"), ca.SX.sym("eps")
    k1, e1, s1 = physics_fn(xk, uk, v4[:, 0], eps)
    k2, e2, _ = physics_fn(xk + h / 2 * k1, uk, v4[:, 1], eps)
    k3, e3, _ = physics_fn(xk + h / 2 * k2, uk, v4[:, 2], eps)
    k4, e4, _ = physics_fn(xk + h * k3, uk, v4[:, 3], eps)
    step = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    speed2 = uk[0 : 2 * n : 2] ** 2 + uk[1 : 2 * n : 2] ** 2
    local_g = ca.vertcat(e1, e2, e3, e4, x_next - step, speed2)
    terms = {
        "nrb": nrb_fn(xk, uk, hk),
        "slip": s1,
        "effort": ca.sumsqr(uk[: 2 * n]),
        "time": ca.SX(0),
    }
    local_f = h * terms[objective]
    wt = ca.vertcat(w, h) if timed else w
    interval = ca.Function("spatial_interval", [w, h, eps], [local_g, local_f])
    duration = T if timed else T_param
    W = ca.vertcat(X[:, :N], U, ca.reshape(V, 4 * nv, N), Hh, X[:, 1:])
    G, F = interval.map(N)(W, duration / N, eps_param)
    con = Constraints()
    con.add("initial_state", X[:, 0] - x_start, 0, 0)
    con.add_columns(
        G,
        [
            ("equilibrium[{k}]", 4 * nv, 0.0, 0.0),
            ("continuity[{k}]", nx, 0.0, 0.0),
            ("speed[{k}]", n, -np.inf, (p.max_speed * MM) ** 2),
        ],
    )
    cost: Any = T if timed else ca.sum2(F)
    end = X[:, N]
    if rotation_goal:
        con.add("goal_rotation", end[2] - yaw_goal, 0, 0)
    if translation_goal:
        con.add("goal_translation", end[:2] - position_goal, 0, 0)
    for i in height_goal:
        con.add(f"goal_height[{i}]", end[5 + 3 * i] - heights_goal[i], 0, 0)
    for i in contact_goal:
        offset = end[3 + 3 * i : 6 + 3 * i] - points_goal[:, i]
        along = ca.vertcat(
            ca.dot(tangents_goal[:3, i], offset), ca.dot(tangents_goal[3:, i], offset)
        )
        con.add(f"goal_contact[{i}]", along, 0, 0)

    lo, hi = (b * MM for b in p.height_bounds)
    var.bound("X", slice(5, nx, 3), lo, hi)  # the contacts' heights
    if p.allow_spin:
        var.bound("U", slice(2 * n, nu), -p.max_spin, p.max_spin)
    if p.free_support_force:
        var.bound("V", slice(3, 4), p.min_support_force, np.inf)
    var.bound("T", slice(0, 1), *((1e-2, 1e4) if timed else (0.0, 0.0)))
    if objective != "nrb":
        var.bound("H", slice(0, 6), 0.0, 0.0)  # unused: fixed, so IPOPT drops them
    x_all, g_all = var.vector(), con.vector()
    cols = interval_columns(var, N, nx, nu, timed)
    (cost_c, g_c), value_options = compiled_values(
        interval, [W, duration / N, eps_param], [G, F], [cost, g_all]
    )
    derivatives = interval_derivatives(
        interval,
        wt,
        w,
        h,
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
        rows=int(local_g.numel()),
        values=(cost_c, g_c),
    )
    nlp = {"x": x_all, "p": P, "f": cost_c, "g": g_c}
    built: dict[tuple[bool, bool], Any] = {}

    def make(name: str, options: dict[str, Any]) -> Callable[[], Any]:
        return lambda: ca.nlpsol(name, "ipopt", nlp, nlp_solver_options("ipopt", options))

    try:
        for warm in (False, True):
            for loose in (False, True):
                options = {
                    **derivatives,
                    **value_options,
                    **IPOPT_CARD_OPTIONS,
                    **({} if warm else IPOPT_COLD_OPTIONS),
                    **(IPOPT_LOOSE_OPTIONS if loose else {}),
                    **(IPOPT_WARM_OPTIONS if warm else {}),
                    **(solver_options or {}),
                }
                built[warm, loose] = make(f"spatial_plan_{int(warm)}{int(loose)}", options)()
    except RuntimeError as exc:
        raise SolverError("ipopt", "build failed", str(exc)) from exc
    return SpatialGraspNLP(
        problem=p,
        knots=N,
        objective=objective,
        solver_name="ipopt",
        variables=var,
        constraints=con,
        build_time_s=time.perf_counter() - t_build,
        rotation_goal=bool(rotation_goal),
        translation_goal=bool(translation_goal),
        goal_fingers=tuple(sorted(contact_goal)),
        height_fingers=tuple(sorted(height_goal)),
        stage_physics=fns["stage"],
        stage_jacobians=fns["jacobians"],
        contact_wrenches=fns["wrenches"],
        _variants=built,
    )
