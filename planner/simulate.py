r"""Finite quasistatic motion: integrate the instantaneous physics over time.

Two modes: ``"converged"`` integrates with an adaptive, error-controlled Runge–Kutta method
(DOP853 at tight tolerances), ``"thesis"`` with the thesis' fixed-step explicit Euler. The
state is the object's pose in the world and the contact points in the object's frame; the
contacts move over the object at the slip velocity. Events end a motion: a contact reaches
the object's edge, the fingers align (the object stops turning), or the time limit.

Under motion control a contact may switch between sticking and sliding. The converged
simulator locates each switch as a (non-terminal) event of the integrator, the root of a
per-contact indicator that is continuous across it (:func:`_switch_indicator`), and reports
them in :attr:`planner.trajectory.PlanarTrajectory.switches`; thesis mode reports the steps
at which a contact's state changes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import DOP853
from scipy.optimize import brentq

from ._validation import finite_array, nonnegative_scalar, positive_scalar
from .exceptions import InputError, LoadNotHeldError, SolverError, UnknownNameError
from .force_control import (
    ForceDirectionInstant,
    _unit_directions,
    directions_in_body,
    solve_force_direction,
)
from .friction import ContactState
from .kinematics import rotation_2d
from .shapes import PlanarShape, Rectangle
from .trajectory import ContactSwitch, PlanarTrajectory

__all__ = ["MODES", "simulate_card", "simulate_force_direction", "simulate_planar_motion"]

MODES = ("converged", "thesis")
_MAX_EULER_STEPS = 1e7  # a motion-controlled motion runs its whole duration: more is a typo
_ALIGNED = 1e-9  # |ω|·r0/v below this: the fingers have aligned, the object no longer turns
_EPS4 = 4 * np.finfo(float).eps  # solve_ivp's root tolerance for the terminal events


def simulate_force_direction(
    *,
    contacts_body: NDArray[np.float64],
    directions_world: NDArray[np.float64],
    mu: NDArray[np.float64],
    fn: NDArray[np.float64],
    lam: NDArray[np.float64],
    speed: float,
    half_extent: tuple[float, float],
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
    mode: str = "converged",
    dt: float = 1.0,
    t_max: float = 1e4,
    stop_edge: bool = True,
    rtol: float = 1e-12,
    problem: dict[str, Any] | None = None,
) -> PlanarTrajectory:
    """Simulate a rectangular planar object under force-direction control.

    Args:
        contacts_body: ``(n, 2)`` initial contact points in the object frame [m].
        directions_world: ``(n, 2)`` world directions of the fingers' tangential forces
            (normalised here; non-zero).
        mu, fn, lam: ``(n,)`` friction coefficient [-], normal force [N], λ [m], all > 0.
        speed: Fingertip speed of finger 1 [m/s].
        half_extent: Half the object's size along its own x and y axes [m]; with
            ``stop_edge`` the contacts must start inside.
        pose: Initial world pose ``(x [m], y [m], θ [rad])``.
        mode: ``"converged"`` or ``"thesis"`` (explicit Euler with step ``dt``; the last step
            is shortened to end on ``t_max``).
        dt: Euler step [s] (thesis mode only).
        t_max: Time limit [s].
        stop_edge: End when a contact reaches the edge (else only alignment or ``t_max``).
        rtol: Relative tolerance of the adaptive integrator, in (0, 1).
        problem: Name and parameters recorded in the trajectory.

    Raises:
        InputError: A bad argument (named).
        PlannerError: No sliding equilibrium at some instant (see
            :func:`planner.force_control.solve_force_direction`).
    """
    if mode not in MODES:
        raise UnknownNameError("mode", mode, MODES)
    speed = positive_scalar("speed", speed)
    dt = positive_scalar("dt", dt)
    t_max = positive_scalar("t_max", t_max)
    rtol = _tolerance(rtol)
    c0 = _contacts(contacts_body)
    n = c0.shape[0]
    e_world = _unit_directions("directions_world", directions_world, n)
    mu_a, fn_a, lam_a = (_per_contact(k, v, n) for k, v in (("mu", mu), ("fn", fn), ("lam", lam)))
    force = mu_a * fn_a
    y0 = np.concatenate([_pose(pose), c0.reshape(-1)])
    h = _half_extent(half_extent)
    r0 = float(max(np.linalg.norm(c0, axis=1).max(), lam_a.max()))
    guess: list[NDArray[np.float64] | None] = [None]

    def instant(y: NDArray[np.float64]) -> ForceDirectionInstant:
        c = y[3:].reshape(n, 2)
        sol = solve_force_direction(
            c, directions_in_body(e_world, y[2]), force, lam_a, speed, angles_guess=guess[0]
        )
        guess[0] = sol.angles
        return sol

    def rhs(_t: float, y: NDArray[np.float64]) -> NDArray[np.float64]:
        sol = instant(y)
        V = sol.object_twist
        dp = rotation_2d(y[2]) @ V[:2]
        return np.concatenate([dp, [V[2]], sol.slips[:, :2].reshape(-1)])

    sense: list[float] = []

    def aligned(_t: float, y: NDArray[np.float64]) -> float:
        # Signed, so that a step across the alignment (ω changing sign) is caught too.
        omega = float(instant(y).object_twist[2])
        if not sense:
            sense.append(1.0 if omega >= 0 else -1.0)
        return sense[0] * omega * r0 / speed - _ALIGNED

    aligned.terminal = True  # type: ignore[attr-defined]
    aligned.direction = -1  # type: ignore[attr-defined]
    events: list[Callable[[float, NDArray[np.float64]], float]] = [aligned]
    if stop_edge:
        events.insert(0, _edge_event(c0, Rectangle(2 * h[0], 2 * h[1])))

    if mode == "converged":
        ts, ys, why, _ = _integrate_adaptive(rhs, y0, t_max, rtol, events, r0)
    else:
        ts, ys, why = _integrate_euler(rhs, y0, t_max, dt, events)
    guess[0] = None
    return _assemble(
        ts,
        ys,
        instant,
        n,
        mu_a,
        fn_a,
        lam_a,
        problem or {},
        mode,
        why,
    )


def simulate_card(
    card: Any = None,
    *,
    mode: str = "converged",
    dt: float = 1.0,
    t_max: float = 1e4,
    stop_edge: bool = True,
    rtol: float = 1e-12,
) -> PlanarTrajectory:
    """The thesis' card (ch. 2) under force-direction control: forces along ±X.

    Args:
        card: A :class:`planner.problems.card.Card` (default: the thesis' values).
        mode, dt, t_max, stop_edge, rtol: As in :func:`simulate_force_direction`.
    """
    from .problems import card as card_module

    card = card_module.make() if card is None else card
    if not isinstance(card, card_module.Card):
        raise InputError("card", type(card).__name__, "a planner.problems.card.Card or None")
    return simulate_force_direction(
        contacts_body=np.array([[0.0, card.y0], [0.0, -card.y0]]),
        directions_world=np.array([[1.0, 0.0], [-1.0, 0.0]]),
        mu=np.full(2, card.mu),
        fn=np.full(2, card.fn),
        lam=np.full(2, card.lam),
        speed=card.v,
        half_extent=(card.width / 2, card.height / 2),
        mode=mode,
        dt=dt,
        t_max=t_max,
        stop_edge=stop_edge,
        rtol=rtol,
        problem={"name": "card", "parameters": asdict(card)},
    )


def _contacts(value: Any) -> NDArray[np.float64]:
    c = finite_array("contacts_body", value, ndim=2, last_dim=2)
    if c.shape[0] == 0:
        raise InputError("contacts_body", "no contacts", "shape (n, 2) with n >= 1")
    return c


def _per_contact(name: str, value: Any, n: int, *, allow_zero: bool = False) -> NDArray[np.float64]:
    arr = finite_array(name, value)
    if arr.shape != (n,):
        raise InputError(name, f"array of shape {arr.shape}", f"shape ({n},): one per contact")
    if np.any(arr < 0) or (not allow_zero and np.any(arr == 0)):
        raise InputError(name, arr.tolist(), "entries >= 0" if allow_zero else "entries > 0")
    return arr


def _pose(value: Any) -> NDArray[np.float64]:
    p = finite_array("pose", value)
    if p.shape != (3,):
        raise InputError("pose", f"array of shape {p.shape}", "shape (3,): (x [m], y [m], θ [rad])")
    return p


def _tolerance(rtol: Any) -> float:
    out = positive_scalar("rtol", rtol)
    if out >= 1.0:
        raise InputError("rtol", rtol, "a relative tolerance in (0, 1)")
    return out


def _half_extent(value: Any) -> NDArray[np.float64]:
    h = finite_array("half_extent", value)
    if h.shape != (2,) or np.any(h <= 0):
        raise InputError("half_extent", value, "two numbers > 0 (half the size along x, y)")
    return h


def _edge_event(
    c0: NDArray[np.float64], shape: PlanarShape
) -> Callable[[float, NDArray[np.float64]], float]:
    """The terminal event "a contact reaches the edge" of ``shape`` (its smallest margin
    over the contacts, :meth:`~planner.shapes.PlanarShape.margin`), shared by both control
    schemes.

    Raises:
        InputError: A contact starts outside the shape (``contacts_body``).
    """
    outside = np.flatnonzero(shape.margin(c0) < 0.0)
    if outside.size:
        raise InputError(
            "contacts_body",
            f"contact(s) {outside.tolist()} outside the object",
            f"contacts inside the {shape.kind} {shape.to_dict()} at the start",
        )
    n = c0.shape[0]
    margin = shape.margin_map(n)

    def edge(_t: float, y: NDArray[np.float64]) -> float:
        return float(margin(y[3:].reshape(n, 2).T).full().min())

    edge.terminal = True  # type: ignore[attr-defined]
    edge.direction = -1  # type: ignore[attr-defined]
    return edge


def _spin_schedule(value: Any, n: int) -> Callable[[float], NDArray[np.float64]]:
    """The fingertip spins ``(n,)`` [rad/s] as a checked function of time."""
    if value is None:
        zero = np.zeros(n)
        return lambda _t: zero
    if not callable(value):
        spin = finite_array("fingertip_spin", value)
        if spin.shape != (n,):
            raise InputError("fingertip_spin", f"array of shape {spin.shape}", f"shape ({n},)")
        return lambda _t: spin

    def checked(t: float) -> NDArray[np.float64]:
        try:
            w = np.asarray(value(t), dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError("fingertip_spin", f"non-numeric at t = {t:.6g} s", "reals") from exc
        if w.shape != (n,) or not np.all(np.isfinite(w)):
            raise InputError(
                "fingertip_spin", f"shape {w.shape} or NaN at t = {t:.6g} s", f"({n},) finite"
            )
        return w

    checked(0.0)
    return checked


def _integrate_adaptive(
    rhs: Callable[..., NDArray[np.float64]],
    y0: NDArray[np.float64],
    t_max: float,
    rtol: float,
    events: list[Any],
    length: float,
    first_step: float | None = None,
    indicator: Callable[[float, NDArray[np.float64]], NDArray[np.float64]] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], str, list[tuple[float, int, bool]]]:
    """DOP853 from 0 to ``t_max`` [s], stopped by the first root of a terminal ``events``
    (falling through zero, as ``solve_ivp`` would: the same steps, roots and samples).

    With ``indicator`` (a vector of per-contact values, > 0 sliding), every step also
    compares its signs at the step's ends and locates each change on the dense output
    (:func:`_switch_roots`); these change no step. ``solve_ivp``'s own events would find
    them too, but to 4 ulp, one contact at a time: twice the instant solves at the
    converging fingertips' switch, for a precision far below the instant solver's own.

    Returns:
        The sample times [s] and states, why it ended, and the switches ``(time [s],
        contact, to sliding)`` in time order.
    """
    atol = np.r_[rtol * length, rtol * length, rtol, np.full(y0.size - 3, rtol * length)]
    solver = DOP853(rhs, 0.0, y0, t_max, rtol=rtol, atol=atol, first_step=first_step)
    ts, ys = [0.0], [np.asarray(y0, dtype=float)]
    g = [float(ev(0.0, y0)) for ev in events]
    s_old = None if indicator is None else indicator(0.0, y0)
    switches: list[tuple[float, int, bool]] = []
    why = "time limit"
    while solver.status == "running":
        message = solver.step()
        if solver.status == "failed":
            raise SolverError("scipy DOP853", -1, str(message))
        t_old, t, y = solver.t_old, solver.t, solver.y
        dense = None
        g_new = [float(ev(t, y)) for ev in events]
        # Terminal events fall through zero (direction -1), solve_ivp's test: g >= 0 >= g_new.
        active = [k for k in range(len(events)) if g[k] >= 0 >= g_new[k]]
        if active:
            dense = solver.dense_output()
            roots = [
                brentq(
                    lambda tau, k=k, y_of=dense: events[k](tau, y_of(tau)),
                    t_old,
                    t,
                    xtol=_EPS4,
                    rtol=_EPS4,
                )
                for k in active
            ]
            first = int(np.argmin(roots))
            t, y = roots[first], dense(roots[first])
            ev = events[active[first]]
            why = "contact reached the edge" if ev.__name__ == "edge" else "fingers aligned"
        g = g_new
        if indicator is not None and s_old is not None:
            s_new = indicator(t, y)
            changed = np.flatnonzero((s_old > 0) != (s_new > 0))
            if changed.size:
                dense = solver.dense_output() if dense is None else dense
                switches += _switch_roots(indicator, dense, t_old, s_old, t, s_new, changed)
            s_old = s_new
        ts.append(t)
        ys.append(y)
        if why != "time limit":
            break
    return np.asarray(ts), np.asarray(ys), why, switches


def _switch_roots(
    indicator: Callable[[float, NDArray[np.float64]], NDArray[np.float64]],
    dense: Callable[[float], NDArray[np.float64]],
    t0: float,
    g0: NDArray[np.float64],
    t1: float,
    g1: NDArray[np.float64],
    changed: NDArray[np.intp],
) -> list[tuple[float, int, bool]]:
    """Where in the step ``[t0, t1]`` [s] each ``changed`` contact's indicator changes sign:
    ``(time [s], contact, to sliding)``, in time order.

    Brent's method on the dense output to a millionth of a microstep (1e-10 of the step;
    the instant solver resolves a switch to about 1e-7 of the slip's time scale), every
    evaluation kept: one solve gives every contact's value, so a contact whose change is
    already bracketed that closely by another's iterates (fingers that stick together)
    costs no solve.
    """
    xtol = max(1e-10 * (t1 - t0), _EPS4 * abs(t1))
    known: dict[float, NDArray[np.float64]] = {t0: g0, t1: g1}

    def value(tau: float) -> NDArray[np.float64]:
        if tau not in known:
            known[tau] = indicator(tau, dense(tau))
        return known[tau]

    out = []
    for i in changed:
        # The tightest bracket of contact i's first change among the points known so far.
        times = sorted(known)
        sliding = [bool(known[tau][i] > 0) for tau in times]
        k = next(j for j in range(1, len(times)) if sliding[j] != sliding[0])
        a, b = times[k - 1], times[k]
        if b - a > xtol:
            b = brentq(lambda tau, i=i: float(value(tau)[i]), a, b, xtol=xtol, rtol=_EPS4)
        out.append((float(b), int(i), not sliding[0]))
    return sorted(out)


def _integrate_euler(
    rhs: Callable[..., NDArray[np.float64]],
    y0: NDArray[np.float64],
    t_max: float,
    dt: float,
    events: list[Any],
) -> tuple[NDArray[np.float64], NDArray[np.float64], str]:
    ts, ys = [0.0], [y0]
    t, y = 0.0, y0
    # Steps of dt, the last one shortened (or stretched by a rounding error) to end on t_max.
    steps = max(1, int(np.ceil(t_max / dt - 1e-9)))
    for k in range(steps):
        last = k == steps - 1
        h = t_max - t if last else dt
        y = y + h * rhs(t, y)
        t = t_max if last else t + dt
        ts.append(t)
        ys.append(y)
        for ev in events:
            if ev(t, y) <= 0:
                why = "contact reached the edge" if ev.__name__ == "edge" else "fingers aligned"
                return np.asarray(ts), np.asarray(ys), why
    return np.asarray(ts), np.asarray(ys), "time limit"


def _assemble(
    ts: NDArray[np.float64],
    ys: NDArray[np.float64],
    instant: Callable[[NDArray[np.float64]], ForceDirectionInstant],
    n: int,
    mu: NDArray[np.float64],
    fn: NDArray[np.float64],
    lam: NDArray[np.float64],
    problem: dict[str, Any],
    mode: str,
    why: str,
) -> PlanarTrajectory:
    sols = [instant(y) for y in ys]
    return PlanarTrajectory(
        t=np.asarray(ts, dtype=float),
        pose=ys[:, :3].copy(),
        contacts_body=ys[:, 3:].reshape(-1, n, 2).copy(),
        object_twist=np.stack([s.object_twist for s in sols]),
        fingertip_twists=np.stack([s.fingertip_twists for s in sols]),
        slips=np.stack([s.slips for s in sols]),
        wrenches=np.stack([s.wrenches for s in sols]),
        states=np.full((len(ts), n), int(ContactState.SLIDE)),
        mu=mu,
        fn=fn,
        lam=lam,
        problem=problem,
        mode=mode,
        termination=why,
    )


def simulate_planar_motion(
    *,
    contacts_body: NDArray[np.float64],
    fingertip_velocity: Callable[[float], NDArray[np.float64]] | NDArray[np.float64],
    mu: NDArray[np.float64],
    fn: NDArray[np.float64],
    lam: NDArray[np.float64],
    duration: float,
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
    fingertip_spin: NDArray[np.float64] | None = None,
    external_wrench_world: NDArray[np.float64] | None = None,
    support: tuple[float, float, float] | None = None,
    half_extent: tuple[float, float] | None = None,
    mode: str = "converged",
    shape: PlanarShape | None = None,
    support_center: tuple[float, float] = (0.0, 0.0),
    support_lam: float | None = None,
    dt: float = 0.01,
    rtol: float = 1e-10,
    problem: dict[str, Any] | None = None,
    twist_guess: NDArray[np.float64] | None = None,
    first_step: float | None = None,
    switch_events: bool = True,
) -> PlanarTrajectory:
    """Simulate a planar object under motion control: fingertip velocities are given.

    At every instant the object twist follows from the motion-controlled physics
    (:func:`planner.quasistatic.solve_instant`, minimum dissipation), sticking and sliding
    both allowed. The trajectory's ``switches`` list each contact's changes between the two
    (the table's too, numbered ``n``): in converged mode located as events of the
    integrator (roots of :func:`_switch_indicator` on its dense output, to 1e-10 of the
    step there, and within the instant solver's own resolution, about 1e-7 of the time a
    slip takes to reach the fingertips' speed); in thesis mode at the first Euler sample in
    the new state, to within ``dt`` plus Euler's own error. A contact that switches and
    switches back within one step is not seen.

    Args:
        contacts_body: ``(n, 2)`` initial contact points in the object frame [m].
        fingertip_velocity: ``(n, 2)`` world fingertip velocities [m/s], constant, or a
            function of time returning them (e.g. piecewise constant over a plan's intervals).
        mu, fn, lam: ``(n,)`` friction coefficient [-] (>= 0), normal force [N] (> 0), λ [m]
            (>= 0). A frictionless contact (``μ = 0``) transmits nothing: its fingertip slides
            freely over the object.
        duration: Length of the motion [s].
        pose: Initial world pose ``(x [m], y [m], θ [rad])``.
        fingertip_spin: ``(n,)`` fingertip spin rates [rad/s] (default 0: no rotation),
            constant or a function of time returning them.
        external_wrench_world: ``(3,)`` constant load on the object's origin, world frame
            [N, N, N·m].
        support: ``(μ_s [-], F_s [N], R [m])``: the object rests on a table through a
            uniform-pressure disc of radius ``R`` centred at its origin, pressed with ``F_s``;
            its friction is one more soft contact, with ``λ = 2R/3`` (the uniform disc's
            ``m_max = (2/3) μ_s R F_s``, thesis eq. B.4, on the elliptic limit surface).
            ``None``: a frictionless table (the thesis' card).
        half_extent: Half the object's size along its axes [m]; the motion ends when a
            contact reaches the edge, and the contacts must start inside. ``None``: no edge.
            Shorthand for ``shape=Rectangle(2 h_x, 2 h_y)``.
        shape: The object's outline (:mod:`planner.shapes`); the motion ends when a contact
            reaches its edge, and the contacts must start inside. Not with ``half_extent``.
        support_center: Where the support's patch is centred, object frame [m].
        support_lam: The support's λ [m] (default ``2R/3``, the uniform disc; a power-law
            pressure gives ``c_k R``, :func:`planner.friction.moment_ratio`).
        mode: ``"converged"`` or ``"thesis"`` (explicit Euler with step ``dt``; the last step
            is shortened to end on ``duration``).
        dt: Euler step [s] (thesis mode only).
        rtol: Relative tolerance of the adaptive integrator, in (0, 1).
        problem: Name and parameters recorded in the trajectory.
        twist_guess: ``(3,)`` a guess of the object's twist at the start, object frame
            [m/s, m/s, rad/s] (the end of a motion this one continues): the first instant's
            solve starts from it instead of from scratch. The motion does not depend on it.
        first_step: The adaptive integrator's first trial step [s] (converged mode; default:
            its own estimate, which starts small); at most ``duration`` is taken. Error control
            still decides: a step too long is shortened. A plan's interval (constant
            controls, a smooth motion) is integrated in one step of its whole length, where
            the estimate took two and two more evaluations (:meth:`planner.plan.Plan.verify`
            passes the interval's length).
        switch_events: Locate the stick↔slide switches (converged mode). The events are
            non-terminal and change no step: ``False`` gives the same motion and no
            ``switches``. Thesis mode reports its steps' switches either way.

    Returns:
        The trajectory; its ``external_wrench`` is the load in the object frame at each sample.

    Raises:
        InputError: A bad argument (named), including a ``fingertip_velocity`` function that
            returns the wrong shape or NaN at some time.
        LoadNotHeldError: If at some instant the contacts cannot hold the load (with the time).
    """
    from .friction import EllipticLimitSurface
    from .kinematics import _planar_jacobian
    from .quasistatic import MotionInstant, solve_instant_twist

    if mode not in MODES:
        raise UnknownNameError("mode", mode, MODES)
    duration = positive_scalar("duration", duration)
    dt = positive_scalar("dt", dt)
    if first_step is not None:
        first_step = min(positive_scalar("first_step", first_step), duration)
    if mode == "thesis" and duration / dt > _MAX_EULER_STEPS:
        raise InputError(
            "dt",
            dt,
            f"a step covering duration = {duration:g} s in at most {_MAX_EULER_STEPS:.0e} "
            "Euler steps",
        )
    rtol = _tolerance(rtol)
    c0 = _contacts(contacts_body)
    n = c0.shape[0]
    mu_a, fn_a = _per_contact("mu", mu, n, allow_zero=True), _per_contact("fn", fn, n)
    lam_a = _per_contact("lam", lam, n, allow_zero=True)
    if support is None:
        support_params: dict[str, float] = {}
        surfaces = EllipticLimitSurface(mu_a, fn_a, lam_a)
    else:
        if len(support) != 3:
            raise InputError("support", support, "(mu [-], normal force [N], radius [m])")
        support_params = {
            "mu": positive_scalar("support[0] (mu)", support[0]),
            "fn": positive_scalar("support[1] (normal force)", support[1]),
            "radius": positive_scalar("support[2] (radius)", support[2]),
        }
        centre = finite_array("support_center", support_center)
        if centre.shape != (2,):
            raise InputError("support_center", support_center, "(x [m], y [m]), object frame")
        support_params["lam"] = (
            2.0 * support_params["radius"] / 3.0
            if support_lam is None
            else nonnegative_scalar("support_lam", support_lam)
        )
        support_params["x"], support_params["y"] = float(centre[0]), float(centre[1])
        surfaces = EllipticLimitSurface(
            np.r_[mu_a, support_params["mu"]],
            np.r_[fn_a, support_params["fn"]],
            np.r_[lam_a, support_params["lam"]],
        )
    extra = 1 if support is not None else 0
    spin_at = _spin_schedule(fingertip_spin, n)
    if external_wrench_world is None:
        wext = np.zeros(3)
    else:
        wext = finite_array("external_wrench_world", external_wrench_world)
        if wext.shape != (3,):
            raise InputError(
                "external_wrench_world", f"array of shape {wext.shape}", "shape (3,): (f_x, f_y, m)"
            )
    y0 = np.concatenate([_pose(pose), c0.reshape(-1)])
    if half_extent is not None:
        if shape is not None:
            raise InputError("half_extent", half_extent, "None when shape is given")
        h = _half_extent(half_extent)
        shape = Rectangle(2 * h[0], 2 * h[1])
    events: list[Any] = [] if shape is None else [_edge_event(c0, shape)]
    if callable(fingertip_velocity):
        given = fingertip_velocity
    else:
        constant = finite_array("fingertip_velocity", fingertip_velocity)

        def given(_t: float) -> NDArray[np.float64]:
            return constant

    def checked_velocity(t: float) -> NDArray[np.float64]:
        try:
            u = np.asarray(given(t), dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(
                "fingertip_velocity", f"non-numeric at t = {t:.6g} s", "real numbers"
            ) from exc
        if u.shape != (n, 2):
            raise InputError(
                "fingertip_velocity",
                f"shape {u.shape} at t = {t:.6g} s",
                f"shape ({n}, 2): one world velocity per fingertip",
            )
        if not np.all(np.isfinite(u)):
            raise InputError("fingertip_velocity", f"NaN or inf at t = {t:.6g} s", "finite entries")
        return u

    # A constant velocity is checked once here: every stage's solve need not check it again.
    fixed = None if callable(fingertip_velocity) else checked_velocity(0.0)

    def velocity(t: float) -> NDArray[np.float64]:
        return checked_velocity(t) if fixed is None else fixed

    velocity(0.0)
    if twist_guess is not None:
        twist_guess = finite_array("twist_guess", twist_guess)
        if twist_guess.shape != (3,):
            raise InputError(
                "twist_guess", f"array of shape {twist_guess.shape}", "shape (3,): (v_x, v_y, ω)"
            )
    # Each instant's solve starts from the last one's answer (a few Newton steps).
    last: list[NDArray[np.float64] | None] = [twist_guess]
    first: list[NDArray[np.float64] | None] = [None]  # the answer at the start

    no_load = np.zeros(3)
    no_load.flags.writeable = False

    def load_body(R: NDArray[np.float64]) -> NDArray[np.float64]:
        """The external load in the object frame at orientation ``R``."""
        return np.r_[R.T @ wext[:2], wext[2]] if wext.any() else no_load

    # Every instant's arrays are made here with the right shapes (their inputs checked
    # above or by velocity()): MotionInstant's own checks cost as much as a solve.
    force = np.broadcast_to(surfaces.max_force, (n + extra,)).astype(float)
    lam_all = np.broadcast_to(surfaces.lam, (n + extra,)).astype(float)

    def problem_at(t: float, y: NDArray[np.float64]) -> Any:
        cos, sin = np.cos(y[2]), np.sin(y[2])
        R = np.array([[cos, -sin], [sin, cos]])
        u = np.zeros((n + extra, 3))  # the table under the origin (if any) does not move
        u[:n, :2] = velocity(t) @ R  # world → object frame: Rᵀ u
        u[:n, 2] = spin_at(t)
        c = np.zeros((n + extra, 2))
        c[:n] = y[3:].reshape(n, 2)
        if extra:
            c[n] = support_params["x"], support_params["y"]
        return MotionInstant._unchecked(
            _planar_jacobian(c, 1.0, 0.0), u.reshape(-1), surfaces, load_body(R), force, lam_all
        )

    def instant(t: float, y: NDArray[np.float64]) -> Any:
        """The checked solution at a sample."""
        try:
            sol = _solve_near_switch(problem_at(t, y), last[0])
        except LoadNotHeldError as exc:
            raise exc.at(t) from exc
        last[0] = sol.object_twist
        return sol

    reached = [0.0]  # the end of the last step taken [s] (switch events on)
    # The last stages' answers (t, y, V, slips): a step's last stage is its end (DOP853
    # evaluates there, first same as last), where the switch events are evaluated next.
    stages: list[tuple[float, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]]
    stages = []

    def rhs(t: float, y: NDArray[np.float64]) -> NDArray[np.float64]:
        # The integrator's stages need the rates alone; the samples are solved (and checked)
        # in full below.
        problem = problem_at(t, y)
        try:
            V, slips = solve_instant_twist(problem, last[0])
        except LoadNotHeldError as exc:
            raise exc.at(t) from exc
        except SolverError:
            # At the brink of a switch the solver can miss a contact that sticks.
            held = _one_contact_held(problem)
            if held is None:
                raise
            V, slips = held.object_twist, held.slips
        if t >= reached[0]:
            # Not a dense-output stage inside a step already taken (at a switch): those
            # would change the next step's warm start, and with it the steps, by rounding.
            last[0] = V
        if first[0] is None:
            first[0] = V
        if watching:
            stages.append((t, y.copy(), V, slips))
            del stages[:-2]
        cos, sin = np.cos(y[2]), np.sin(y[2])
        velocity_world = (cos * V[0] - sin * V[1], sin * V[0] + cos * V[1], V[2])
        return np.concatenate([velocity_world, slips[:n, :2].reshape(-1)])

    length = float(max(np.linalg.norm(c0, axis=1).max(), 1e-3))
    watching = mode == "converged" and bool(switch_events)

    def indicator(t: float, y: NDArray[np.float64]) -> NDArray[np.float64]:
        """:func:`_switch_indicator` at ``(t, y)``: from the stage there where every contact
        clearly slides, else from a solve started at its answer."""
        reached[0] = max(reached[0], t)  # called at each step's end first, then inside it
        g = None
        guess = last[0]
        for ts_, ys_, V, slips in reversed(stages):
            if abs(ts_ - t) <= 1e-14 * max(1.0, abs(t)) and np.array_equal(ys_, y):
                # Every contact clearly sliding: each is on its limit surface (gauge 1), and
                # its indicator is its slip. Else the instant is solved in full below.
                g = _sliding_indicator(problem_at(t, y), slips, length)
                guess = V
                break
        if g is None:
            try:
                # The warm start only: the integrator's own chain of guesses is left alone.
                sol = _solve_near_switch(problem_at(t, y), guess)
            except LoadNotHeldError as exc:
                raise exc.at(t) from exc
            g = _switch_indicator(sol, length)
        return g

    if mode == "converged":
        ts, ys, why, roots = _integrate_adaptive(
            rhs, y0, duration, rtol, events, length, first_step, indicator if watching else None
        )
        if why == "time limit":
            why = "end of the motion"
    else:
        ts, ys, why = _integrate_euler(rhs, y0, duration, dt, events)
        if why == "time limit":
            why = "end of the motion"
    stages.clear()
    last[0] = first[0]  # the samples solved again in order, from the start's answer
    sols = [instant(float(t), y) for t, y in zip(ts, ys, strict=True)]
    states = np.stack([s.states for s in sols])
    if watching:
        switches = _located_switches(roots, n)
    elif mode == "thesis":
        switches = _sampled_switches(ts, states, n)
    else:
        switches = ()
    return PlanarTrajectory(
        t=np.asarray(ts, dtype=float),
        pose=ys[:, :3].copy(),
        contacts_body=ys[:, 3:].reshape(-1, n, 2).copy(),
        object_twist=np.stack([s.object_twist for s in sols]),
        fingertip_twists=np.stack([s.instant.fingertip_twists.reshape(-1, 3)[:n] for s in sols]),
        slips=np.stack([s.slips[:n] for s in sols]),
        wrenches=np.stack([s.wrenches[:n] for s in sols]),
        states=states[:, :n].copy(),
        mu=mu_a,
        fn=fn_a,
        lam=lam_a,
        problem=problem or {},
        mode=mode,
        termination=why,
        external_wrench=np.stack([s.instant.external_wrench for s in sols]),
        support=support_params,
        support_wrench=np.stack([s.wrenches[n] for s in sols]) if extra else np.zeros((0, 3)),
        support_slip=np.stack([s.slips[n] for s in sols]) if extra else np.zeros((0, 3)),
        switches=switches,
    )


_CLEAR_SLIP = 1e-5  # slip (of the speed scale) above which a contact surely slides
_ACCEPT = 1e-6  # the largest residual solve_instant accepts in an answer (its own check)


def _solve_near_switch(instant: Any, guess: NDArray[np.float64] | None) -> Any:
    """:func:`planner.quasistatic.solve_instant`, or where it fails (a contact at the brink
    of a switch) the answer with one contact held (:func:`_one_contact_held`).

    Raises:
        SolverError: As :func:`~planner.quasistatic.solve_instant`, where no contact held
            gives an answer either.
    """
    from .quasistatic import solve_instant

    try:
        return solve_instant(instant, initial_twist=guess)
    except SolverError:
        held = _one_contact_held(instant)
        if held is None:
            raise
        return held


def _one_contact_held(instant: Any) -> Any:
    """The answer of a planar instant with exactly one soft contact sticking, if there is one
    (else None): the answer solve_instant misses at the brink of a switch.

    The minimum-dissipation problem is convex, so any twist that meets its optimality
    conditions, the contact conditions, is its answer. A sticking soft contact (``λ > 0``)
    fixes the planar twist by itself, ``J_i V = u_i`` (``J_i`` is invertible): the others
    then slide with the flow-rule wrench of their slip, the held one transmits what
    equilibrium leaves, and the candidate is the answer where that lies on or inside its
    limit surface. Each candidate is checked as solve_instant checks its own answers
    (:func:`planner.quasistatic.instant_residuals` within 1e-6). Near a switch on the sliding
    side the held contact's gauge exceeds 1 by about its slip: the same tolerance takes it
    there, where the twist differs from the sliding one by less than that slip.

    What it catches (a fingertip at rest held, another pushing, up to ~2e-5 s past the
    switch into sticking, gauge > 1 − 3e-5): the smoothing's last stage (ε = 1e-8) leaves
    the sticking contact a slip of 1.7e-6, above the polish's threshold of ``100 ε``, so it
    is polished as sliding, and equilibrium then fails by 8e-6.
    """
    from .quasistatic import InstantSolution, instant_residuals

    J, u = instant.jacobian, instant.fingertip_twists
    m = instant.n_contacts
    if J.shape[1] != 3 or instant.prescribed:
        return None
    force, lam = instant.force, instant.lam
    weights = np.column_stack([np.ones(m), np.ones(m), lam**2])
    for i in np.flatnonzero((force > 0) & (lam > 0)):
        rows = slice(3 * i, 3 * i + 3)
        V = np.linalg.solve(J[rows], u[rows])
        slips = (u - J @ V).reshape(m, 3)
        slips[i] = 0.0
        size = np.sqrt((slips**2 * weights).sum(axis=1))
        others = np.arange(m) != i
        if np.any(others & (force > 0) & (size <= _CLEAR_SLIP * max(size.max(), 1e-300))):
            continue  # a second contact (nearly) sticking too: its load is not this one's
        wrenches = np.zeros((m, 3))
        sliding = others & (force > 0)
        wrenches[sliding] = (force / np.where(size > 0, size, 1.0))[sliding, None] * (
            slips * weights
        )[sliding]
        rest = J.T @ wrenches.reshape(-1) + instant.external_wrench
        wrenches[i] = -np.linalg.solve(J[rows].T, rest)
        kappa = np.where(sliding, size / np.where(force > 0, force, 1.0), 0.0)
        if max(instant_residuals(instant, V, slips, wrenches, kappa).values()) > _ACCEPT:
            continue
        states = np.where(others, int(ContactState.SLIDE), int(ContactState.STICK))
        return InstantSolution(
            instant, V, slips, wrenches, kappa, states, np.zeros(3), "min-dissipation"
        )
    return None


def _speed_scale(instant: Any, length: float) -> float:
    """The instant's speed [m/s]: its largest fingertip speed, a spin counted at ``length``
    [m] (1 where every fingertip is at rest: only the indicator's sign matters then)."""
    u = instant.fingertip_twists.reshape(-1, 3)
    speed = float(max(np.abs(u[:, :2]).max(), length * np.abs(u[:, 2]).max()))
    return speed if speed > 0 else 1.0


def _slip_sizes(instant: Any, slips: NDArray[np.float64], length: float) -> NDArray[np.float64]:
    """``(m,)`` each contact's ``‖(s_x, s_y, λ s_ω)‖`` over the speed scale [-]."""
    lam = instant.lam
    size = np.sqrt(slips[:, 0] ** 2 + slips[:, 1] ** 2 + (lam * slips[:, 2]) ** 2)
    return np.asarray(size / _speed_scale(instant, length))


def _switch_indicator(sol: Any, length: float) -> NDArray[np.float64]:
    """``(m,)`` the signed stick/slip indicator of each contact of a solved instant [-].

    ``‖(s_x, s_y, λ s_ω)‖ / speed + gauge − 1`` with ``s = u − J V`` (the slip the twist
    leaves, not zeroed where the solver reports sticking) and ``gauge`` the wrench's on its
    limit surface: a sliding contact's wrench is on the surface (gauge 1), so its value is
    its slip (> 0); a sticking one has no slip, so its value is ``−(1 − gauge)`` (< 0). Both
    vanish at a switch, where slip and gauge change continuously: a root is a switch, and its
    sign says which way. Using both terms throughout keeps it continuous through the band
    of slips below the solver's stick tolerance (1e-7 of the speed), reported as sticking
    though on the surface, wherever equilibrium alone fixes a sticking contact's wrench.
    Where it does not (fingers that stick together squeeze the object by an internal load
    the solver takes least), the reported wrench lies inside: the value jumps where the
    solver's verdict flips, and the root is there, within that band of the exact switch
    (the converging fingertips: 7.5e-8 s early), as is the simulated motion's own switch.
    A frictionless contact (``μ f_n = 0``) slides freely at every instant: +1.
    """
    inst = sol.instant
    m = inst.n_contacts
    slips = inst.fingertip_twists.reshape(m, 3) - (inst.jacobian @ sol.object_twist).reshape(m, 3)
    gauge = np.broadcast_to(inst.surfaces.gauge(sol.wrenches), (m,))
    g = _slip_sizes(inst, slips, length) + gauge - 1.0
    return np.asarray(np.where(inst.force > 0, g, 1.0))


def _sliding_indicator(
    instant: Any, slips: NDArray[np.float64], length: float
) -> NDArray[np.float64] | None:
    """:func:`_switch_indicator` from an integrator stage's slips ``(m, 3)`` where every
    contact clearly slides (its gauge is then 1), else None: the instant must be solved."""
    size = _slip_sizes(instant, slips, length)
    friction = instant.force > 0
    if not np.all(size[friction] > _CLEAR_SLIP):
        return None
    return np.asarray(np.where(friction, size, 1.0))


def _located_switches(roots: list[tuple[float, int, bool]], n: int) -> tuple[ContactSwitch, ...]:
    """The switch records of :func:`_switch_roots`' ``(time [s], contact, to sliding)``
    (contact ``n`` is the table)."""
    slide, stick = ContactState.SLIDE.name, ContactState.STICK.name
    return tuple(
        ContactSwitch(
            t,
            i,
            stick if rising else slide,
            slide if rising else stick,
            support=i == n,
        )
        for t, i, rising in roots
    )


def _sampled_switches(
    ts: NDArray[np.float64], states: NDArray[np.int_], n: int
) -> tuple[ContactSwitch, ...]:
    """The switches between samples: at the time [s] of the first sample whose state differs
    from the one before (contact ``n``, if there is one, the table)."""
    out = []
    for k in np.flatnonzero(np.any(states[1:] != states[:-1], axis=1)) + 1:
        for i in np.flatnonzero(states[k] != states[k - 1]):
            out.append(
                ContactSwitch(
                    float(ts[k]),
                    int(i),
                    ContactState(int(states[k - 1, i])).name,
                    ContactState(int(states[k, i])).name,
                    support=int(i) == n,
                )
            )
    return tuple(out)
