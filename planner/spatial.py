r"""Finite quasistatic motion of a spatial object held by motion-controlled soft fingers:
the hemi-ellipsoid of the thesis' ch. 3, posed as a well-defined problem.

**The problem** (the thesis' ch. 3 leaves the fingertip motion, the support and μ open, and
its eq. 3.9–3.15 mix dimensions; this is the closest well-posed version):

- The object is the upper half of an ellipsoid (:class:`planner.surfaces.Ellipsoid`), its
  base on a lifter that raises it at the prescribed speed ``v_b`` (the thesis: "moving up
  with a small linear constant velocity"). The lifter's face is a uniform-pressure disc of
  radius ``R`` pressing with ``F_b``; its friction resists the object's turning about the
  vertical (eq. B.4: ``m_max = (2/3) μ_b R F_b``), modelled as a soft contact with
  ``λ_b = (2/3) R`` (the elliptic fit of a uniform disc).
- Each finger presses with the normal force ``f_n`` (normal-force control) and moves its tip
  at speed ``v`` along the contact's horizontal tangent ``−l`` (motion control; the sense in
  which Table 4.1's contact advances), without spinning. The fingertips' tangential twists
  are given; the object's twist, every slip and every wrench follow from the physics of
  :mod:`planner.quasistatic`.
- All other object motions are free (symmetry keeps them zero for three equal fingers).

The contacts are tracked on the surface by height and azimuth in the object frame; they
move over it at the slip velocity. Object twist and contact frames are in the object frame.
"""

from __future__ import annotations

import functools
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from ._validation import finite_array, nonnegative_scalar, positive_scalar
from .exceptions import InputError, LoadNotHeldError, SolverError, UnknownNameError
from .friction import EllipticLimitSurface
from .io import atomic_write_text, write_csv
from .kinematics import contact_frame, cross, spatial_grasp_jacobian
from .quasistatic import InstantSolution, MotionInstant, instant_residuals, solve_instant
from .surfaces import Ellipsoid

__all__ = [
    "FingertipSchedule",
    "HemiEllipsoidSetup",
    "SpatialTrajectory",
    "load_spatial_trajectory",
    "simulate_hemi_ellipsoid",
]

MODES = ("converged", "thesis")


@dataclass(frozen=True)
class HemiEllipsoidSetup:
    """Everything the spatial simulation needs beyond the problem's geometry (SI).

    Attributes:
        mu: Fingertip friction coefficient [-]. The thesis gives none; 1.0 is the value its
            eq. 3.15 implies once the factor 2 of eq. 3.13 is removed (``μ f_n = 1 N``).
        support_mu: Lifter friction coefficient μ_b [-].
        support_force: Lifter normal force ``F_b`` [N]; ``None`` (default): whatever the
            object's vertical equilibrium needs, found at every instant (as the thesis' eq. 3.9
            sets ``F_b``), so the lifter's friction moment grows with the load it carries.
        support_radius: Lifter disc radius ``R`` [m] (default: the base radius ``a``).
        z_stop: End the motion when a contact comes down to this height [m] (the thesis'
            program stops at z <= 1 cm).
        t_end: Time limit [s] (the thesis' Table 4.1 ends at 7.5 s).
        mass: The object's mass [kg]; its weight acts at the centroid of the solid
            hemi-ellipsoid, ``3c/8`` above the base (the thesis neglects it: default 0).
        gravity: Gravitational acceleration along the world's −z [m/s²].
    """

    mu: float = 1.0
    support_mu: float = 0.5
    support_force: float | None = None
    support_radius: float | None = None
    z_stop: float = 0.01
    t_end: float = 7.5
    mass: float = 0.0
    gravity: float = 9.81


@dataclass(frozen=True)
class FingertipSchedule:
    """Piecewise-constant fingertip motion for :func:`simulate_hemi_ellipsoid` (a plan's).

    On ``[t_k, t_{k+1})`` finger ``i`` moves its tip at ``velocity[k, i] = (u_l, u_m)`` in
    its contact's frame ``(l, m)`` [m/s] (``l`` horizontal, ``m`` up the meridian; see
    :func:`planner.kinematics.contact_frame`) and spins at ``spin[k, i]`` [rad/s] about the
    contact normal.

    Attributes:
        t: ``(N+1,)`` knot times, strictly increasing from 0 [s].
        velocity: ``(N, n, 2)`` [m/s].
        spin: ``(N, n)`` [rad/s] (default zeros: fingertips do not rotate).
    """

    t: NDArray[np.float64]
    velocity: NDArray[np.float64]
    spin: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        t = finite_array("schedule.t", self.t, ndim=1)
        if t.size < 2 or t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise InputError("schedule.t", t.tolist()[:4], "strictly increasing times from 0 [s]")
        v = finite_array("schedule.velocity", self.velocity, ndim=3)
        if v.shape[0] != t.size - 1 or v.shape[2] != 2:
            raise InputError(
                "schedule.velocity", f"shape {v.shape}", f"shape ({t.size - 1}, n, 2) [m/s]"
            )
        spin = np.zeros(v.shape[:2]) if self.spin is None else self.spin
        w = finite_array("schedule.spin", spin, ndim=2)
        if w.shape != v.shape[:2]:
            raise InputError("schedule.spin", f"shape {w.shape}", f"shape {v.shape[:2]} [rad/s]")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "velocity", v)
        object.__setattr__(self, "spin", w)


@dataclass(frozen=True)
class SpatialTrajectory:
    """A simulated spatial motion with ``N`` samples, ``n`` fingers and one support.

    Attributes:
        t: ``(N,)`` times [s].
        position: ``(N, 3)`` object origin in the world [m].
        quaternion: ``(N, 4)`` object orientation ``(w, x, y, z)``, object to world.
        heights, azimuths: ``(N, n)`` contact positions on the surface, object frame
            (height ``z`` [m], azimuth ``ψ`` [rad] from ``+y`` towards ``+x``).
        object_twist: ``(N, 6)`` ``(v, ω)`` of the object in its own frame [m/s, rad/s].
        fingertip_twists, slips, wrenches: ``(N, n, 3)`` per finger, contact frames
            ``(l, m, n)``: fingertip twist, slip (fingertip relative to object), wrench of the
            finger on the object [N, N, N·m].
        support_wrench: ``(N, 3)`` the lifter's friction wrench on the object, in its contact
            frame (normal ``−z``).
        support_force: ``(N,)`` the lifter's normal force ``F_b`` [N].
        support_slip: ``(N, 3)`` the lifter's slip relative to the object (0 while it sticks).
        states: ``(N, n + 1)`` contact states (fingers, then the support).
        reaction: ``(N, 6)`` what the prescribed lift needs from outside [N, N·m].
        parameters: The problem and setup simulated.
        mode, termination: As in :class:`planner.trajectory.PlanarTrajectory`.
    """

    t: NDArray[np.float64]
    position: NDArray[np.float64]
    quaternion: NDArray[np.float64]
    heights: NDArray[np.float64]
    azimuths: NDArray[np.float64]
    object_twist: NDArray[np.float64]
    fingertip_twists: NDArray[np.float64]
    slips: NDArray[np.float64]
    wrenches: NDArray[np.float64]
    support_wrench: NDArray[np.float64]
    support_force: NDArray[np.float64]
    support_slip: NDArray[np.float64]
    states: NDArray[np.int_]
    reaction: NDArray[np.float64]
    parameters: dict[str, Any] = field(default_factory=dict)
    mode: str = "converged"
    termination: str = ""

    @property
    def sliding_angle(self) -> NDArray[np.float64]:
        """``(N, n)`` angle β of each friction force from the contact's ``l`` axis [rad]."""
        return np.arctan2(self.wrenches[..., 1], self.wrenches[..., 0])

    def contact_points(self) -> NDArray[np.float64]:
        """``(N, n, 3)`` contact points in the object frame [m]."""
        return _body(self.parameters).point_at(self.heights, self.azimuths)

    def residuals(self) -> dict[str, NDArray[np.float64]]:
        """Per-sample residuals of the contact conditions, re-evaluated from the arrays."""
        out: dict[str, list[float]] = {}
        p = self.parameters
        for k in range(len(self.t)):
            inst, _ = _instant(
                p,
                self.heights[k],
                self.azimuths[k],
                self.quaternion[k],
                float(self.support_force[k]),
                self.fingertip_twists[k][:, :2],
                self.fingertip_twists[k][:, 2],
            )
            s = np.vstack([self.slips[k], self.support_slip[k]])
            w = np.vstack([self.wrenches[k], self.support_wrench[k]])
            lam = inst.lam
            norm = np.sqrt(s[:, 0] ** 2 + s[:, 1] ** 2 + (lam * s[:, 2]) ** 2)
            kappa = np.where(norm > 0, norm / np.where(inst.force > 0, inst.force, 1.0), 0.0)
            for name, value in instant_residuals(inst, self.object_twist[k], s, w, kappa).items():
                out.setdefault(name, []).append(value)
        return {name: np.asarray(v) for name, v in out.items()}

    def max_residual(self) -> float:
        """The largest residual over all samples and conditions."""
        return float(max(np.max(v) for v in self.residuals().values()))

    def csv_columns(self) -> tuple[list[str], NDArray[np.float64]]:
        """``t, x1, y1, z1`` (finger 1's contact on the object [m]), β, ω_z, f_t, m_n, ...

        The first columns are finger 1's, comparable with the thesis' Table 4.1 (in cm there)
        and Fig. 4.3–4.4.
        """
        pts = self.contact_points()
        f = self.wrenches[:, 0]
        header = [
            "t",
            "x1",
            "y1",
            "z1",
            "beta1_deg",
            "omega_z",
            "ft1",
            "mn1",
            "slip_speed1",
            "spin_slip1",
            "lift_reaction",
        ]
        cols = [
            self.t,
            pts[:, 0, 0],
            pts[:, 0, 1],
            pts[:, 0, 2],
            np.degrees(self.sliding_angle[:, 0]),
            self.object_twist[:, 5],
            np.hypot(f[:, 0], f[:, 1]),
            f[:, 2],
            np.hypot(self.slips[:, 0, 0], self.slips[:, 0, 1]),
            self.slips[:, 0, 2],
            self.reaction[:, 2],
        ]
        return header, np.stack(cols, 1)

    def to_csv(self, path: str | Path) -> Path:
        """Write :meth:`csv_columns` atomically."""
        header, rows = self.csv_columns()
        return write_csv(path, header, rows)

    def to_json(self, path: str | Path) -> Path:
        """Write every array and the metadata as JSON (``"planner.spatial-trajectory/1"``)."""
        doc: dict[str, Any] = {
            "format": "planner.spatial-trajectory/1",
            "parameters": self.parameters,
            "mode": self.mode,
            "termination": self.termination,
        }
        for name in _SPATIAL_ARRAYS:
            doc[name] = np.asarray(getattr(self, name)).tolist()
        return atomic_write_text(path, json.dumps(doc, allow_nan=False))


_SPATIAL_ARRAYS = (
    "t",
    "position",
    "quaternion",
    "heights",
    "azimuths",
    "object_twist",
    "fingertip_twists",
    "slips",
    "wrenches",
    "support_wrench",
    "support_force",
    "support_slip",
    "states",
    "reaction",
)


def load_spatial_trajectory(path: str | Path) -> SpatialTrajectory:
    """Load a file written by :meth:`SpatialTrajectory.to_json`, validating it.

    Raises:
        InputError: With what is wrong and where (format, missing field, shape, NaN).
    """
    from .trajectory import check_shapes, read_arrays, read_json_document

    doc = read_json_document(path, "planner.spatial-trajectory/1")
    arrays = read_arrays(doc, path, _SPATIAL_ARRAYS)
    N = arrays["t"].shape[0] if arrays["t"].ndim == 1 else 0
    n = arrays["heights"].shape[1] if arrays["heights"].ndim == 2 else 0
    expected = {
        "t": (N,),
        "position": (N, 3),
        "quaternion": (N, 4),
        "heights": (N, n),
        "azimuths": (N, n),
        "object_twist": (N, 6),
        "fingertip_twists": (N, n, 3),
        "slips": (N, n, 3),
        "wrenches": (N, n, 3),
        "support_wrench": (N, 3),
        "support_force": (N,),
        "support_slip": (N, 3),
        "states": (N, n + 1),
        "reaction": (N, 6),
    }
    check_shapes(arrays, expected, path, N >= 1 and n >= 1)
    parameters = doc.get("parameters")
    if not isinstance(parameters, dict) or not {"problem", "setup"} <= set(parameters):
        raise InputError(
            f"{path}: parameters", type(parameters).__name__, "an object with 'problem' and 'setup'"
        )
    states = arrays.pop("states").astype(int)
    return SpatialTrajectory(
        **arrays,
        states=states,
        parameters=parameters,
        mode=str(doc.get("mode", "")),
        termination=str(doc.get("termination", "")),
    )


def _check_setup(problem: Any, setup: Any) -> None:
    """Refuse a problem that is not a hemi-ellipsoid, or a setup with a bad field (named).

    Raises:
        InputError: The wrong kind of object, or a field out of its range.
    """
    from .problems.hemi_ellipsoid import HemiEllipsoid

    if not isinstance(problem, HemiEllipsoid):
        raise InputError("problem", type(problem).__name__, "a hemi_ellipsoid.HemiEllipsoid")
    if not isinstance(setup, HemiEllipsoidSetup):
        raise InputError("setup", type(setup).__name__, "a HemiEllipsoidSetup")
    for name in ("mu", "support_mu", "t_end"):
        positive_scalar(name, getattr(setup, name))
    for name in ("z_stop", "mass", "gravity"):
        nonnegative_scalar(name, getattr(setup, name))
    if setup.support_force is not None:
        positive_scalar("support_force", setup.support_force)
    if setup.support_radius is not None:
        radius, base = (
            positive_scalar("support_radius", setup.support_radius),
            max(problem.a, problem.b),
        )
        if radius > base:
            raise InputError(
                "support_radius", radius, f"a lifter disc within the base: (0, {base:g}] m"
            )


def simulate_hemi_ellipsoid(
    problem: Any = None,
    setup: HemiEllipsoidSetup | None = None,
    *,
    mode: str = "converged",
    dt: float = 0.5,
    rtol: float = 1e-9,
    schedule: FingertipSchedule | None = None,
) -> SpatialTrajectory:
    """Simulate the hemi-ellipsoid problem (see the module docstring).

    Args:
        problem: A :class:`planner.problems.hemi_ellipsoid.HemiEllipsoid` (default: the thesis').
        setup: Friction, support and stopping choices (default :class:`HemiEllipsoidSetup`).
        mode: ``"converged"`` (adaptive RK, error-controlled) or ``"thesis"`` (explicit Euler).
        dt: Euler step [s] (thesis mode; the thesis' 0.5 s).
        rtol: Relative tolerance of the adaptive integrator.
        schedule: Fingertip motion to replay instead of the thesis' (a plan's controls;
            converged mode only). The motion then runs over the schedule's times, interval by
            interval (the controls jump at the knots), and stops early only if a contact
            leaves the object (reaches its base, ``z = 0``); ``z_stop`` and ``t_end`` do not
            apply.

    Raises:
        LoadNotHeldError: If at some instant the fingers cannot hold the object.
    """
    from .problems import hemi_ellipsoid as hemi_module

    if mode not in MODES:
        raise UnknownNameError("mode", mode, MODES)
    problem = hemi_module.make() if problem is None else problem
    setup = HemiEllipsoidSetup() if setup is None else setup
    _check_setup(problem, setup)
    dt = positive_scalar("dt", dt)
    rtol = positive_scalar("rtol", rtol)
    if rtol >= 1.0:
        raise InputError("rtol", rtol, "a relative tolerance in (0, 1)")
    if schedule is not None and not isinstance(schedule, FingertipSchedule):
        raise InputError("schedule", type(schedule).__name__, "a FingertipSchedule or None")
    if not 0 <= setup.z_stop < problem.z0:
        raise InputError("z_stop", setup.z_stop, f"a height in [0, z0 = {problem.z0:g})")
    params = {"problem": asdict(problem), "setup": asdict(setup)}
    n = problem.n_fingers
    if schedule is not None:
        if mode != "converged":
            raise InputError("mode", mode, "'converged' when a schedule is given")
        if schedule.velocity.shape[1] != n:
            raise InputError(
                "schedule.velocity", f"{schedule.velocity.shape[1]} fingers", f"{n} fingers"
            )
    thesis_velocity = np.column_stack([np.full(n, -problem.v), np.zeros(n)])
    controls: list[NDArray[np.float64]] = [thesis_velocity, np.zeros(n)]
    last: list[NDArray[np.float64] | None] = [None]

    fb_last = [1.0 if setup.support_force is None else float(setup.support_force)]
    # The reaction's slope in F_b at the last stage: neighbouring stages' slopes are close,
    # so the first secant step from it lands nearer the root than one along the slope −1.
    slope_last = [-1.0]

    def solve(y: NDArray[np.float64], t: float) -> tuple[InstantSolution, float]:
        # The contacts stay put while the support force is sought: their geometry is made once.
        geometry = _contact_geometry(params, y[7 : 7 + n], y[7 + n :])

        start = [last[0]]  # each attempt from the last one's answer: the same instant but F_b

        def attempt(fb: float) -> InstantSolution:
            velocity, spin = controls
            inst, _ = _instant(
                params, y[7 : 7 + n], y[7 + n :], y[3:7], fb, velocity, spin, geometry
            )
            sol = solve_instant(inst, initial_twist=start[0])
            start[0] = sol.object_twist
            return sol

        try:
            fb = fb_last[0]
            sol = attempt(fb)
            if setup.support_force is None:
                # F_b is what vertical equilibrium needs: a root of the lift's reaction,
                # found by secant steps, the first along the last stage's slope.
                prev_fb, prev_r = fb, float(sol.reaction[2])
                fb = fb - prev_r / slope_last[0]
                for _ in range(40):
                    if fb <= 0:
                        raise LoadNotHeldError(
                            "the object lifts off the lifter: the fingers "
                            "carry more than its whole load"
                        )
                    sol = attempt(fb)
                    r = float(sol.reaction[2])
                    if abs(r) <= 1e-12 * max(1.0, fb):
                        break
                    slope = (r - prev_r) / (fb - prev_fb) if fb != prev_fb else -1.0
                    if slope < 0:  # as it must: −1 where nothing but F_b changes
                        slope_last[0] = slope
                    prev_fb, prev_r = fb, r
                    fb = fb - r / slope if slope != 0 else fb + r
                else:
                    raise SolverError(
                        "support force",
                        "not converged",
                        f"vertical equilibrium off by {sol.reaction[2]:.3g} N",
                    )
        except LoadNotHeldError as exc:
            raise exc.at(t) from exc
        last[0] = sol.object_twist
        fb_last[0] = fb
        return sol, fb

    body = problem.surface

    def rhs(t: float, y: NDArray[np.float64]) -> NDArray[np.float64]:
        sol, _ = solve(y, t)
        q = y[3:7]
        V = sol.object_twist
        dpos = _rotate(q, V[:3])
        dq = 0.5 * _quat_mul(q, np.r_[0.0, V[3:]])
        heights, azimuths = y[7 : 7 + n], y[7 + n :]
        dz, dpsi = _surface_rates(body, heights, azimuths, sol.slips[:n])
        return np.concatenate([dpos, dq, dz, dpsi])

    z_stop = setup.z_stop if schedule is None else 0.0

    def bottom(_t: float, y: NDArray[np.float64]) -> float:
        return float(np.min(y[7 : 7 + n]) - z_stop)

    bottom.terminal = True  # type: ignore[attr-defined]
    bottom.direction = -1  # type: ignore[attr-defined]
    azimuth0 = 2 * np.pi * np.arange(n) / n
    y0 = np.concatenate([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], np.full(n, problem.z0), azimuth0])
    knot_controls: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = []
    if schedule is not None:
        spins = np.zeros(schedule.velocity.shape[:2]) if schedule.spin is None else schedule.spin
        t_parts, y_parts, y, why = [np.zeros(1)], [y0[None]], y0, "end of schedule"
        knot_controls.append((schedule.velocity[0], spins[0]))
        for k in range(schedule.velocity.shape[0]):
            controls[:] = [schedule.velocity[k], spins[k]]
            span = (float(schedule.t[k]), float(schedule.t[k + 1]))
            # The first trial step the whole interval (constant controls, a smooth motion):
            # error control accepted it on the plans replayed here, where scipy's own
            # estimate started small and took two steps and two more evaluations.
            res = solve_ivp(
                rhs,
                span,
                y,
                method="DOP853",
                rtol=rtol,
                atol=rtol * problem.a,
                events=[bottom],
                first_step=span[1] - span[0],
            )
            if res.status < 0:
                raise SolverError("scipy.solve_ivp/DOP853", res.status, res.message)
            t_parts.append(res.t[1:])
            y_parts.append(res.y.T[1:])
            knot_controls.extend([(schedule.velocity[k], spins[k])] * (res.t.size - 1))
            y = res.y[:, -1]
            if res.status == 1:
                why = "a contact left the object"
                break
        ts, ys = np.concatenate(t_parts), np.concatenate(y_parts)
    elif mode == "converged":
        res = solve_ivp(
            rhs,
            (0.0, setup.t_end),
            y0,
            method="DOP853",
            rtol=rtol,
            atol=rtol * problem.a,
            events=[bottom],
        )
        if res.status < 0:
            raise SolverError("scipy.solve_ivp/DOP853", res.status, res.message)
        ts, ys = res.t, res.y.T
        why = "contact reached z_stop" if res.status == 1 else "time limit"
    else:
        ts_l, ys_l = [0.0], [y0]
        y, t, why = y0, 0.0, "time limit"
        while t < setup.t_end - 1e-12:
            h = min(dt, setup.t_end - t)  # the last step lands on t_end
            y = y + h * rhs(t, y)
            y[3:7] /= np.linalg.norm(y[3:7])
            t += h
            ts_l.append(t)
            ys_l.append(y)
            if bottom(t, y) <= 0:
                why = "contact reached z_stop"
                break
        ts, ys = np.asarray(ts_l), np.asarray(ys_l)
    last[0] = None
    solved = []
    for j, (t, y) in enumerate(zip(ts, ys, strict=True)):
        if knot_controls:  # each sample with the controls of the interval it ends
            controls[:] = list(knot_controls[j])
        solved.append(solve(y, float(t)))
    sols = [sol for sol, _ in solved]
    return SpatialTrajectory(
        t=np.asarray(ts, dtype=float),
        position=ys[:, :3].copy(),
        quaternion=ys[:, 3:7] / np.linalg.norm(ys[:, 3:7], axis=1, keepdims=True),
        heights=ys[:, 7 : 7 + n].copy(),
        azimuths=ys[:, 7 + n :].copy(),
        object_twist=np.stack([s.object_twist for s in sols]),
        fingertip_twists=np.stack([s.instant.fingertip_twists.reshape(-1, 3)[:n] for s in sols]),
        slips=np.stack([s.slips[:n] for s in sols]),
        wrenches=np.stack([s.wrenches[:n] for s in sols]),
        support_wrench=np.stack([s.wrenches[n] for s in sols]),
        support_force=np.array([fb for _, fb in solved]),
        support_slip=np.stack([s.slips[n] for s in sols]),
        states=np.stack([s.states for s in sols]),
        reaction=np.stack([s.reaction for s in sols]),
        parameters=params,
        mode=mode,
        termination=why,
    )


# --- the instant ---------------------------------------------------------------------------------


def _body(params: dict[str, Any]) -> Ellipsoid:
    p = params["problem"]
    return Ellipsoid(p["a"], p["b"], p["c"])


@functools.lru_cache(maxsize=1)
def _lifter_frame() -> NDArray[np.float64]:
    """``(1, 3, 3)`` the lifter's contact frame (its normal −z), made once (read-only)."""
    frame = contact_frame(np.array([[0.0, 0.0, -1.0]]))
    frame.flags.writeable = False
    return frame


def _contact_geometry(
    params: dict[str, Any], heights: NDArray[np.float64], azimuths: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The contact points and normals (object frame) and the grasp Jacobian, the lifter's
    contact under the origin last: what an instant's contacts alone decide."""
    body = _body(params)
    points = body.point_at(np.asarray(heights), np.asarray(azimuths))
    normals = body.normal(points)
    frames = contact_frame(normals)
    J = spatial_grasp_jacobian(
        np.vstack([points, np.zeros((1, 3))]), np.concatenate([frames, _lifter_frame()])
    )
    return points, normals, J


def _instant(
    params: dict[str, Any],
    heights: NDArray[np.float64],
    azimuths: NDArray[np.float64],
    quaternion: NDArray[np.float64] | None = None,
    support_force: float = 1.0,
    velocity: NDArray[np.float64] | None = None,
    spin: NDArray[np.float64] | None = None,
    geometry: tuple[NDArray[np.float64], ...] | None = None,
) -> tuple[MotionInstant, NDArray[np.float64]]:
    """The motion-controlled instant at given contact positions (object frame) and
    orientation (which sets the direction of the weight in the object frame).

    ``velocity`` ``(n, 2)`` [m/s] and ``spin`` ``(n,)`` [rad/s] are the fingertips' twists in
    their contact frames (default: the thesis' motion, ``−v`` along ``l``, no spin).
    ``geometry``: :func:`_contact_geometry` of these contacts, if already made."""
    p, s = params["problem"], params["setup"]
    n = len(heights)
    points, normals, J = geometry or _contact_geometry(params, heights, azimuths)
    u = np.zeros(3 * (n + 1))
    # By default fingertips move along −l at v (so the contacts advance towards +x, as in
    # Table 4.1), not along m, without spinning; the lifter has no tangential motion.
    if velocity is None:
        u[0 : 3 * n : 3] = -p["v"]
    else:
        u[0 : 3 * n : 3], u[1 : 3 * n : 3] = velocity[:, 0], velocity[:, 1]
    if spin is not None:
        u[2 : 3 * n : 3] = spin
    radius = s["support_radius"] if s["support_radius"] is not None else p["a"]
    # Per contact (the fingers, then the lifter); arrays written in place, not by np.r_,
    # which cost a third of an instant's making (thousands of instants a replay).
    mu, fn, lam = np.empty(n + 1), np.empty(n + 1), np.empty(n + 1)
    mu[:n], fn[:n], lam[:n] = s["mu"], p["fn"], p["lam"]
    mu[n], fn[n], lam[n] = s["support_mu"], support_force, 2.0 * radius / 3.0
    surfaces = EllipticLimitSurface(mu, fn, lam)
    # Normal forces: each finger pushes along −n_i; the lifter pushes up through the origin.
    external = np.zeros(6)
    for i in range(n):
        f = -p["fn"] * normals[i]
        external[:3] += f
        external[3:] += cross(points[i], f)
    external[2] += support_force
    if s.get("mass", 0.0):
        q = np.array([1.0, 0.0, 0.0, 0.0]) if quaternion is None else np.asarray(quaternion)
        q_inverse = q * np.array([1.0, -1.0, -1.0, -1.0]) / float(np.dot(q, q))
        weight = _rotate(q_inverse, np.array([0.0, 0.0, -s["mass"] * s["gravity"]]))
        centroid = np.array([0.0, 0.0, 3.0 * p["c"] / 8.0])
        external += np.r_[weight, cross(centroid, weight)]
    # The lift fixes the vertical motion, and the flat base on the lifter the tilt.
    inst = MotionInstant(
        J, u, surfaces, external_wrench=external, prescribed={2: p["vb"], 3: 0.0, 4: 0.0}
    )
    return inst, points


def _surface_rates(
    body: Ellipsoid,
    heights: NDArray[np.float64],
    azimuths: NDArray[np.float64],
    slips: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rates of (height, azimuth) of contacts moving over the surface at their slip velocity."""
    points = body.point_at(heights, azimuths)
    frames = contact_frame(body.normal(points))
    dz, dpsi = np.empty(len(heights)), np.empty(len(heights))
    for i, (z, psi) in enumerate(zip(heights, azimuths, strict=True)):
        s = np.sqrt(max(1.0 - (z / body.c) ** 2, 1e-300))
        ds = -z / (body.c**2 * s)
        tz = np.array([body.a * np.sin(psi) * ds, body.b * np.cos(psi) * ds, 1.0])
        tp = np.array([body.a * s * np.cos(psi), -body.b * s * np.sin(psi), 0.0])
        velocity = frames[i][:, 0] * slips[i, 0] + frames[i][:, 1] * slips[i, 1]
        rates = np.linalg.lstsq(np.stack([tz, tp], 1), velocity, rcond=None)[0]
        dz[i], dpsi[i] = rates
    return dz, dpsi


def _quat_mul(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def _rotate(q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    q = q / np.linalg.norm(q)
    return np.asarray(_quat_mul(_quat_mul(q, np.r_[0.0, v]), q * np.array([1, -1, -1, -1]))[1:])
