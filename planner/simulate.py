r"""Finite quasistatic motion: integrate the instantaneous physics over time.

Two modes: ``"converged"`` integrates with an adaptive, error-controlled Runge–Kutta method
(DOP853 at tight tolerances), ``"thesis"`` with the thesis' fixed-step explicit Euler. The
state is the object's pose in the world and the contact points in the object's frame; the
contacts move over the object at the slip velocity. Events end a motion: a contact reaches
the object's edge, the fingers align (the object stops turning), or the time limit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from ._validation import positive_scalar
from .exceptions import PlannerError, SolverError, UnknownNameError
from .force_control import ForceDirectionInstant, directions_in_body, solve_force_direction
from .friction import ContactState
from .kinematics import rotation_2d
from .trajectory import PlanarTrajectory

__all__ = ["MODES", "simulate_card", "simulate_force_direction", "simulate_planar_motion"]

MODES = ("converged", "thesis")
_ALIGNED = 1e-9  # |ω|·r0/v below this: the fingers have aligned, the object no longer turns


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
        directions_world: ``(n, 2)`` unit world directions of the fingers' tangential forces.
        mu, fn, lam: ``(n,)`` friction coefficient [-], normal force [N], λ [m].
        speed: Fingertip speed of finger 1 [m/s].
        half_extent: Half the object's size along its own x and y axes [m].
        pose: Initial world pose ``(x [m], y [m], θ [rad])``.
        mode: ``"converged"`` or ``"thesis"`` (explicit Euler with step ``dt``).
        dt: Euler step [s] (thesis mode only).
        t_max: Time limit [s].
        stop_edge: End when a contact reaches the edge (else only alignment or ``t_max``).
        rtol: Relative tolerance of the adaptive integrator.
        problem: Name and parameters recorded in the trajectory.
    """
    if mode not in MODES:
        raise UnknownNameError("mode", mode, MODES)
    speed = positive_scalar("speed", speed)
    dt = positive_scalar("dt", dt)
    t_max = positive_scalar("t_max", t_max)
    c0 = np.asarray(contacts_body, dtype=float)
    e_world = np.asarray(directions_world, dtype=float)
    e_world = e_world / np.linalg.norm(e_world, axis=1, keepdims=True)
    n = c0.shape[0]
    force = np.asarray(mu, dtype=float) * np.asarray(fn, dtype=float)
    lam_a = np.asarray(lam, dtype=float)
    hx, hy = (positive_scalar("half_extent", h) for h in half_extent)
    r0 = float(np.linalg.norm(c0, axis=1).max())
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

    def edge(_t: float, y: NDArray[np.float64]) -> float:
        c = y[3:].reshape(n, 2)
        return float(min(np.min(hx - np.abs(c[:, 0])), np.min(hy - np.abs(c[:, 1]))))

    sense: list[float] = []

    def aligned(_t: float, y: NDArray[np.float64]) -> float:
        # Signed, so that a step across the alignment (ω changing sign) is caught too.
        omega = float(instant(y).object_twist[2])
        if not sense:
            sense.append(1.0 if omega >= 0 else -1.0)
        return sense[0] * omega * r0 / speed - _ALIGNED

    events: list[Callable[[float, NDArray[np.float64]], float]] = [aligned]
    if stop_edge:
        events.insert(0, edge)
    for ev in events:
        ev.terminal = True  # type: ignore[attr-defined]
        ev.direction = -1  # type: ignore[attr-defined]

    y0 = np.concatenate([np.asarray(pose, dtype=float), c0.reshape(-1)])
    if mode == "converged":
        ts, ys, why = _integrate_adaptive(rhs, y0, t_max, rtol, events, r0)
    else:
        ts, ys, why = _integrate_euler(rhs, y0, t_max, dt, events)
    guess[0] = None
    return _assemble(
        ts,
        ys,
        instant,
        n,
        np.asarray(mu, float),
        np.asarray(fn, float),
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


def _integrate_adaptive(
    rhs: Callable[..., NDArray[np.float64]],
    y0: NDArray[np.float64],
    t_max: float,
    rtol: float,
    events: list[Any],
    length: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], str]:
    atol = np.r_[rtol * length, rtol * length, rtol, np.full(y0.size - 3, rtol * length)]
    try:
        res = solve_ivp(rhs, (0.0, t_max), y0, method="DOP853", rtol=rtol, atol=atol, events=events)
    except PlannerError:
        raise
    if res.status < 0:
        raise SolverError("scipy.solve_ivp/DOP853", res.status, res.message)
    ts, ys = res.t, res.y.T
    why = "time limit"
    for ev, t_ev, y_ev in zip(events, res.t_events, res.y_events, strict=True):
        if len(t_ev):
            ts = np.r_[ts[ts < t_ev[0]], t_ev[0]]
            ys = np.vstack([ys[: len(ts) - 1], y_ev[0]])
            why = "contact reached the edge" if ev.__name__ == "edge" else "fingers aligned"
    return ts, ys, why


def _integrate_euler(
    rhs: Callable[..., NDArray[np.float64]],
    y0: NDArray[np.float64],
    t_max: float,
    dt: float,
    events: list[Any],
) -> tuple[NDArray[np.float64], NDArray[np.float64], str]:
    ts, ys = [0.0], [y0]
    t, y = 0.0, y0
    steps = int(np.ceil(t_max / dt))
    for _ in range(steps):
        y = y + dt * rhs(t, y)
        t += dt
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
    half_extent: tuple[float, float] | None = None,
    mode: str = "converged",
    dt: float = 0.01,
    rtol: float = 1e-10,
    problem: dict[str, Any] | None = None,
) -> PlanarTrajectory:
    """Simulate a planar object under motion control: fingertip velocities are given.

    At every instant the object twist follows from the motion-controlled physics
    (:func:`planner.quasistatic.solve_instant`, minimum dissipation), sticking and sliding
    both allowed.

    Args:
        contacts_body: ``(n, 2)`` initial contact points in the object frame [m].
        fingertip_velocity: ``(n, 2)`` world fingertip velocities [m/s], constant, or a
            function of time returning them (e.g. piecewise constant over a plan's intervals).
        mu, fn, lam: ``(n,)`` friction coefficient [-], normal force [N], λ [m].
        duration: Length of the motion [s].
        pose: Initial world pose ``(x [m], y [m], θ [rad])``.
        fingertip_spin: ``(n,)`` fingertip spin rates [rad/s] (default 0: no rotation).
        external_wrench_world: ``(3,)`` constant load on the object's origin, world frame
            [N, N, N·m].
        half_extent: Half the object's size along its axes [m]; the motion ends when a
            contact reaches the edge. ``None``: no edge.
        mode: ``"converged"`` or ``"thesis"`` (explicit Euler with step ``dt``).
        dt: Euler step [s] (thesis mode only).
        rtol: Relative tolerance of the adaptive integrator.
        problem: Name and parameters recorded in the trajectory.

    Raises:
        LoadNotHeldError: If at some instant the contacts cannot hold the load (with the time).
    """
    from .exceptions import InputError, LoadNotHeldError
    from .friction import EllipticLimitSurface
    from .kinematics import planar_grasp_jacobian
    from .quasistatic import MotionInstant, solve_instant

    if mode not in MODES:
        raise UnknownNameError("mode", mode, MODES)
    duration = positive_scalar("duration", duration)
    dt = positive_scalar("dt", dt)
    c0 = np.asarray(contacts_body, dtype=float)
    n = c0.shape[0]
    surfaces = EllipticLimitSurface(
        np.asarray(mu, float), np.asarray(fn, float), np.asarray(lam, float)
    )
    spin = np.zeros(n) if fingertip_spin is None else np.asarray(fingertip_spin, dtype=float)
    wext = (
        np.zeros(3)
        if external_wrench_world is None
        else np.asarray(external_wrench_world, dtype=float)
    )
    if callable(fingertip_velocity):
        velocity = fingertip_velocity
    else:
        constant = np.asarray(fingertip_velocity, dtype=float)

        def velocity(_t: float) -> NDArray[np.float64]:
            return constant

    if np.shape(velocity(0.0)) != (n, 2):
        raise InputError(
            "fingertip_velocity",
            f"shape {np.shape(velocity(0.0))}",
            f"shape ({n}, 2): one world velocity per fingertip",
        )
    last: list[NDArray[np.float64] | None] = [None]

    def instant(t: float, y: NDArray[np.float64]) -> Any:
        c = y[3:].reshape(n, 2)
        R = rotation_2d(y[2])
        u_body = np.asarray(velocity(t), dtype=float) @ R  # world → object frame: Rᵀ u
        u = np.column_stack([u_body, spin]).reshape(-1)
        w_body = np.r_[R.T @ wext[:2], wext[2]]
        inst = MotionInstant(
            planar_grasp_jacobian(c, np.zeros(n)), u, surfaces, external_wrench=w_body
        )
        try:
            sol = solve_instant(inst, initial_twist=last[0])
        except LoadNotHeldError as exc:
            raise LoadNotHeldError(
                "the contacts cannot hold the load quasistatically",
                where=f"t = {t:.6g} s",
                contacts=exc.contacts,
                direction=exc.direction,
            ) from exc
        last[0] = sol.object_twist
        return sol

    def rhs(t: float, y: NDArray[np.float64]) -> NDArray[np.float64]:
        sol = instant(t, y)
        V = sol.object_twist
        return np.concatenate([rotation_2d(y[2]) @ V[:2], [V[2]], sol.slips[:, :2].reshape(-1)])

    events: list[Any] = []
    if half_extent is not None:
        hx, hy = (positive_scalar("half_extent", h) for h in half_extent)

        def edge(_t: float, y: NDArray[np.float64]) -> float:
            c = y[3:].reshape(n, 2)
            return float(min(np.min(hx - np.abs(c[:, 0])), np.min(hy - np.abs(c[:, 1]))))

        edge.terminal = True  # type: ignore[attr-defined]
        edge.direction = -1  # type: ignore[attr-defined]
        events.append(edge)
    y0 = np.concatenate([np.asarray(pose, dtype=float), c0.reshape(-1)])
    length = float(max(np.linalg.norm(c0, axis=1).max(), 1e-3))
    if mode == "converged":
        ts, ys, why = _integrate_adaptive(rhs, y0, duration, rtol, events, length)
        if why == "time limit":
            why = "end of the motion"
    else:
        ts, ys, why = _integrate_euler(rhs, y0, duration, dt, events)
        if why == "time limit":
            why = "end of the motion"
    last[0] = None
    sols = [instant(float(t), y) for t, y in zip(ts, ys, strict=True)]
    return PlanarTrajectory(
        t=np.asarray(ts, dtype=float),
        pose=ys[:, :3].copy(),
        contacts_body=ys[:, 3:].reshape(-1, n, 2).copy(),
        object_twist=np.stack([s.object_twist for s in sols]),
        fingertip_twists=np.stack([s.instant.fingertip_twists.reshape(n, 3) for s in sols]),
        slips=np.stack([s.slips for s in sols]),
        wrenches=np.stack([s.wrenches for s in sols]),
        states=np.stack([s.states for s in sols]),
        mu=np.asarray(mu, float),
        fn=np.asarray(fn, float),
        lam=np.asarray(lam, float),
        problem=problem or {},
        mode=mode,
        termination=why,
    )
