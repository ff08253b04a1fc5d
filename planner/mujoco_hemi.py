r"""The hemi-ellipsoid's plans in MuJoCo: three soft fingertips and the lifter, run by a physics
engine.

Needs the optional extra (``pip install "planner[mujoco]"``), as :mod:`planner.mujoco_replay`
whose settings, contact translation and gauges this module shares.

**The model** (:func:`hemi_plan_mjcf`), one piece per piece of :mod:`planner.spatial`:

- *The object*: an ``ellipsoid`` geom ``a × b × c`` whose upper half the fingertips touch (the
  fingertip pairs are the only collisions it has, so its lower half is never felt), on slides
  ``x``, ``y``, ``z`` and a hinge about the vertical. It cannot tilt: the flat base on the lifter
  fixes the tilt in the model (``prescribed`` roll and pitch rates 0), so roll and pitch are not
  degrees of freedom. A convex mesh of the hemi-ellipsoid is drawn for the eye only.
- *The lifter*: a body on a vertical slide, position-servoed (stiffly) along the plan's base
  height, rising at ``v_b``. It touches the object through **one** soft contact at the base's
  centre (a small sphere under the object on the lifter's top face): ``condim=4``, friction
  ``μ_b``, torsional coefficient ``μ_b λ_b`` with ``λ_b = (2/3) R`` — exactly the elliptic
  limit surface the model gives the lifter (thesis eq. B.4, the elliptic fit of a uniform
  disc of radius ``R``). Its normal force ``F_b`` is whatever the object's vertical
  equilibrium needs, as in the model (``support_force=None``); a plan made for a fixed ``F_b``
  is refused. MuJoCo's own multi-point flat-on-flat contact would be a different limit surface
  (a sum of point cones), so it is not used.
- *The fingertips*: spheres of radius ``r`` on three world slides (they never rotate: the
  plans these replay do not spin their fingertips, and a spinning plan is refused). Each is
  position-servoed in the plan's tangent plane of its contact (two position actuators on a
  site, measured in a moving reference frame ``(l, m, n)`` carried by a mocap body) and pushed
  along ``−n`` with the plan's normal force (a motor along the frame's ``n``): motion control
  with normal-force control, as in the thesis' ch. 3. The servo target is the plan's contact
  point, moved out along the normal by ``r`` so the sphere touches the surface there; between
  knots the contact's place on the surface ``(z, ψ)`` and the object's pose are interpolated
  linearly (the controls are held constant over each interval).
- *Contacts*: elliptic cone, ``condim=4``, ``μ`` and ``μ λ`` per fingertip pair, the stiff
  contact and small step of :class:`~planner.mujoco_replay.MujocoSettings`, with ``impratio``
  1000 (:func:`hemi_settings`; at the card's 100 a fingertip whose slip is mostly spin sat at
  0.95 of its limit surface, at 1000 every sliding contact sits on it).
- *Driving it*: the targets are refreshed at every step (refreshed every 0.1 ms, their small
  jumps made the fingertips chatter and press 1% short); 5 g fingertips (MuJoCo's contact
  sinks by an amount that scales with force over mass: 6 µm here, 57 µm at 0.5 g); 20 ms of
  settling at the first targets before the plan starts.

**What MuJoCo cannot reproduce exactly: the fingertip's size.** The model's fingertip is a
point (a soft contact with a limit surface but no radius). A sphere of radius ``r`` whose
centre follows the contact point offset by ``r n`` slides over the object with the velocity of
its centre, which differs from the contact point's by ``r ṅ`` (the normal turns as the object
turns and as the contact moves over the curved surface): a relative error of order ``r/ρ`` in
the slip (ρ the surface's radius of curvature, 1.8–8.3 cm here), which the flow rule turns
into an error of the same order in the object's rate. It vanishes as ``r → 0``: on the −20°
plan the yaw error is linear in ``r`` (−0.83°/mm) plus +0.08° that does not depend on it (the
linear interpolation of the targets between knots, the servos' lags); the default
``r = 0.1 mm`` replays the plan within 0.004° of its final yaw (0.03° at worst along the way), the
contacts within 0.03 mm, every sliding contact on its limit surface (to 1e-15) and the
lifter's normal force within 0.5% of the plan's. The replay table
(``benchmarks/results/mujoco_replay.md``) has every plan and the radius series.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validation import positive_scalar
from .exceptions import InputError, PlannerError
from .mujoco_replay import (
    SERVO_STIFFNESS,
    MujocoSettings,
    _mujoco,
    contact_wrenches,
    limit_surface_gauge,
    option_xml,
    soft_pair_xml,
)
from .progress import step

__all__ = [
    "HEMI_FINGERTIP_RADIUS",
    "MujocoHemiReplay",
    "hemi_plan_mjcf",
    "hemi_settings",
    "replay_hemi_plan_in_mujoco",
]

#: Default fingertip radius for the hemi-ellipsoid [m]: small against the surface's radii of
#: curvature (1.8–8.3 cm), the model's point fingertip being the limit ``r → 0``. Measured on
#: the −20° plan: final yaw off the plan by −0.75° at r = 1 mm, −0.34° at 0.5 mm, −0.13° at
#: 0.25 mm, −0.004° at 0.1 mm: linear in r (−0.83°/mm, 4.2% of the turn per mm: r/ρ with
#: ρ ≈ 2.4 cm), plus +0.08° that does not depend on r.
HEMI_FINGERTIP_RADIUS = 0.1e-3
#: The object's mass when the problem gives none (``setup.mass = 0``, no gravity) [kg]: only
#: its inertia matters then, and slow motion keeps inertial forces negligible.
NOMINAL_OBJECT_MASS = 0.02
#: Fingertip mass [kg]. The contact's steady sink under f_n scales with f_n/mass (MuJoCo's
#: impedance is relative to the effective mass): 57 µm at the card's 0.5 g, 6 µm at 5 g.
#: The sink shifts where the sphere touches, so it matters once r is small.
FINGERTIP_MASS = 5e-3
LIFTER_MASS = 0.1  # [kg]
#: The lifter's servo [N/m]: it lags its reference by F_b/kp (a few µm under ~4 N).
LIFTER_STIFFNESS = 1e6
#: Radius of the sphere under the base that makes the lifter's single contact [m].
BASE_SPHERE_RADIUS = 0.002
#: Settling time before the plan starts, the fingertips pressing at their first targets [s].
SETTLE_TIME = 0.02
#: Radius of the sphere drawn at each fingertip, for the eye only [m] (no mass, no contact).
MARKER_RADIUS = 0.002
#: ``impratio`` of the hemi-ellipsoid's contacts: at the card's 100, a fingertip whose slip is
#: mostly spin (translational slip ~0.3 mm/s) sits at 0.95 of its limit surface; at 1000 every
#: sliding contact sits on it (measured to 1e-15).
HEMI_IMPRATIO = 1000.0
#: Control updates: the targets are refreshed every this many steps. Every step: refreshed
#: every 10 steps (0.1 ms) the targets' jumps (0.5 µm at 5 mm/s, 0.05 N through the servo)
#: made the fingertips chatter, their normal force 1% low and the lifter's 1.7% low;
#: refreshed every step, both within 0.1%.
CONTROL_STEPS = 1


def hemi_settings() -> MujocoSettings:
    """The default settings of the hemi-ellipsoid's replay: :class:`MujocoSettings` with
    ``impratio`` :data:`HEMI_IMPRATIO`."""
    return MujocoSettings(impratio=HEMI_IMPRATIO)


def _check_plan(plan: Any) -> tuple[Any, Any]:
    problem, setup = plan.problem_and_setup()
    if np.any(plan.spin != 0.0):
        raise InputError(
            "plan.spin",
            f"up to {np.abs(plan.spin).max():.3g} rad/s",
            "zeros: the MuJoCo replay's fingertips do not rotate",
        )
    if setup.support_force is not None:
        raise InputError(
            "setup.support_force",
            setup.support_force,
            "None (the lifter carries whatever vertical equilibrium needs)",
        )
    return problem, setup


def _support_lambda(problem: Any, setup: Any) -> float:
    radius = setup.support_radius if setup.support_radius is not None else problem.a
    return 2.0 * float(radius) / 3.0


def _hemi_mesh(a: float, b: float, c: float, rings: int = 8, sectors: int = 24) -> str:
    """Vertices of the hemi-ellipsoid (its convex hull is the solid) [m]."""
    pts = [(0.0, 0.0, c)]
    for k in range(rings + 1):
        phi = 0.5 * np.pi * (k + 1) / (rings + 1)  # from near the pole down to the equator
        for j in range(sectors):
            psi = 2 * np.pi * j / sectors
            pts.append(
                (a * np.sin(phi) * np.sin(psi), b * np.sin(phi) * np.cos(psi), c * np.cos(phi))
            )
    return " ".join(f"{x:.6g} {y:.6g} {z:.6g}" for x, y, z in pts)


def _targets(
    plan: Any, problem: Any, t: NDArray[np.float64], radius: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """At times ``t`` ``(K,)`` [s]: the fingertip centre targets ``(K, n, 3)`` [m], the contact
    frames ``(K, n, 3, 3)`` (columns ``l, m, n``, world) and the base height ``(K,)`` [m], the
    plan's surface coordinates and pose interpolated linearly between knots."""
    from .kinematics import contact_frame

    tk = plan.t
    k = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(tk) - 2)
    w = np.clip((t - tk[k]) / (tk[k + 1] - tk[k]), 0.0, 1.0)

    def lerp(x: NDArray[np.float64]) -> NDArray[np.float64]:
        ww = w.reshape(w.shape + (1,) * (x.ndim - 1))
        return np.asarray((1 - ww) * x[k] + ww * x[k + 1])

    z, psi, pose, zb = (lerp(x) for x in (plan.heights, plan.azimuths, plan.pose, plan.base_height))
    surface = problem.surface
    body = surface.point_at(z, psi)
    frames = contact_frame(surface.normal(body))
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    rot = np.zeros((len(t), 3, 3))
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1.0
    world_frames = np.einsum("tij,tkjl->tkil", rot, frames)
    offset = np.column_stack([pose[:, 0], pose[:, 1], zb])
    points = np.einsum("tij,tkj->tki", rot, body) + offset[:, None, :]
    return points + radius * world_frames[..., 2], world_frames, zb


def hemi_plan_mjcf(
    plan: Any, settings: MujocoSettings | None = None, *, fingertip_radius: float | None = None
) -> str:
    """The MJCF model of a hemi-ellipsoid plan (:class:`planner.spatial_plan.SpatialPlan`); see
    the module docstring.

    Args:
        plan: The plan.
        settings: MuJoCo's settings (default :func:`hemi_settings`; the card's
            ``fingertip_radius``, ``push``, ``damping`` and card sizes are not used here).
        fingertip_radius: Fingertip sphere radius [m] (default :data:`HEMI_FINGERTIP_RADIUS`).

    Raises:
        InputError: The plan spins its fingertips, or was made for a fixed lifter force.
    """
    s = hemi_settings() if settings is None else settings
    r = HEMI_FINGERTIP_RADIUS
    if fingertip_radius is not None:
        r = positive_scalar("fingertip_radius", fingertip_radius)
    problem, setup = _check_plan(plan)
    a, b, c = problem.a, problem.b, problem.c
    n = plan.velocity.shape[1]
    tips, frames = (x[0] for x in _targets(plan, problem, np.zeros(1), r)[:2])
    damping = 2.0 * np.sqrt(SERVO_STIFFNESS * FINGERTIP_MASS)
    lifter_damping = 2.0 * np.sqrt(LIFTER_STIFFNESS * LIFTER_MASS)
    mass = setup.mass if setup.mass > 0 else NOMINAL_OBJECT_MASS
    # Solid hemi-ellipsoid about its centroid (3c/8 above the base).
    ixx = mass * (b**2 / 5 + c**2 * (1 / 5 - 9 / 64))
    iyy = mass * (a**2 / 5 + c**2 * (1 / 5 - 9 / 64))
    izz = mass * (a**2 + b**2) / 5
    gravity = setup.gravity if setup.mass > 0 else 0.0
    x0, y0, yaw0 = (float(v) for v in plan.pose[0])
    zb0 = float(plan.base_height[0])
    rs = BASE_SPHERE_RADIUS
    lam_b = _support_lambda(problem, setup)
    fingers, refs, pairs, actuators = [], [], [], []
    for i in range(n):
        quat = _quaternion(frames[i])
        fingers.append(
            f"""
    <body name="f{i}" pos="{_v(tips[i])}" gravcomp="1">
      <joint name="f{i}x" type="slide" axis="1 0 0"/>
      <joint name="f{i}y" type="slide" axis="0 1 0"/>
      <joint name="f{i}z" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{FINGERTIP_MASS}" diaginertia="1e-8 1e-8 1e-8"/>
      <geom name="tip{i}" type="sphere" size="{r}" contype="0" conaffinity="0"
            rgba="0.85 0.3 0.2 1"/>
      <site name="tip{i}" size="{r / 4}"/>
      <geom name="shown{i}" type="sphere" size="{MARKER_RADIUS}" contype="0" conaffinity="0"
            mass="0" group="1" rgba="0.85 0.3 0.2 0.8"/>
    </body>"""
        )
        refs.append(
            f"""
    <body name="goal{i}" mocap="true" pos="{_v(tips[i])}" quat="{_v(quat)}">
      <site name="ref{i}" size="{r / 4}" rgba="0 0 0 0"/>
    </body>"""
        )
        pairs.append(soft_pair_xml(f"tip{i}", "surface", setup.mu, setup.mu * problem.lam, s))
        actuators += [
            f"""
    <position name="f{i}{axis}" site="tip{i}" refsite="ref{i}" gear="{gear}" kp="{SERVO_STIFFNESS}"
              kv="{damping}"/>"""
            for axis, gear in (("l", "1 0 0 0 0 0"), ("m", "0 1 0 0 0 0"))
        ]
        actuators.append(
            f"""
    <motor name="f{i}n" site="tip{i}" refsite="ref{i}" gear="0 0 1 0 0 0"/>"""
        )
    pairs.append(soft_pair_xml("base", "lifter", setup.support_mu, setup.support_mu * lam_b, s))
    lift = 1.5 * max(a, b)
    return f"""<mujoco model="hemi-ellipsoid-plan-replay">
  {option_xml(s, gravity)}
  <visual><global offwidth="640" offheight="480"/></visual>
  <asset><mesh name="hemi" vertex="{_hemi_mesh(a, b, c)}"/></asset>
  <worldbody>
    <light pos="0 0 {4 * c}" dir="0 0 -1" directional="true"/>
    <camera name="view" pos="{3.2 * a} {-3.2 * a} {2.4 * c + zb0}" xyaxes="1 1 0 -0.5 0.5 1.2"/>
    <body name="lifter" pos="0 0 {zb0 - rs}">
      <joint name="lz" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 -0.005" mass="{LIFTER_MASS}" diaginertia="1e-4 1e-4 1e-4"/>
      <geom name="lifter" type="box" size="{lift} {lift} 0.005" pos="0 0 -0.005"
            contype="0" conaffinity="0" rgba="0.5 0.5 0.55 1"/>
    </body>
    <body name="object" pos="{x0} {y0} {zb0}" euler="0 0 {yaw0}">
      <joint name="ox" type="slide" axis="1 0 0"/>
      <joint name="oy" type="slide" axis="0 1 0"/>
      <joint name="oz" type="slide" axis="0 0 1"/>
      <joint name="oyaw" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 {3 * c / 8}" mass="{mass}" diaginertia="{ixx} {iyy} {izz}"/>
      <geom name="surface" type="ellipsoid" size="{a} {b} {c}" contype="0" conaffinity="0"
            rgba="0 0 0 0" mass="0"/>
      <geom name="shell" type="mesh" mesh="hemi" contype="0" conaffinity="0" mass="0"
            rgba="0.3 0.5 0.8 1"/>
      <geom name="mark" type="box" size="{a / 30} {0.3 * b} {a / 30}" pos="0 {0.3 * b} {c}"
            contype="0" conaffinity="0" mass="0" rgba="0.95 0.9 0.2 1"/>
      <geom name="base" type="sphere" size="{rs}" contype="0" conaffinity="0" mass="0"
            rgba="0 0 0 0"/>
    </body>{"".join(fingers)}{"".join(refs)}
  </worldbody>
  <contact>{"".join(pairs)}
  </contact>
  <actuator>{"".join(actuators)}
    <position name="lift" joint="lz" kp="{LIFTER_STIFFNESS}" kv="{lifter_damping}"/>
  </actuator>
</mujoco>
"""


def _v(x: Any) -> str:
    return " ".join(f"{float(v):.12g}" for v in np.ravel(x))


def _quaternion(rot: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(..., 4)`` quaternions ``(w, x, y, z)`` of rotation matrices ``(..., 3, 3)``."""
    from scipy.spatial.transform import Rotation

    rot = np.asarray(rot)
    q = Rotation.from_matrix(rot.reshape(-1, 3, 3)).as_quat()
    return np.asarray(q[:, [3, 0, 1, 2]].reshape((*rot.shape[:-2], 4)))


@dataclass(frozen=True)
class MujocoHemiReplay:
    """A hemi-ellipsoid plan replayed in MuJoCo (SI), sampled at the plan's knots (N+1) and at
    each interval's middle (N): there at the first step from the middle onwards at which every
    fingertip touches the object (MuJoCo drops a contact on isolated steps).

    Attributes:
        t: ``(N+1,)`` knot times [s].
        pose: ``(N+1, 3)`` the object's ``(x [m], y [m], yaw [rad])``, world, counter-clockwise.
        base_height: ``(N+1,)`` height of the object's base [m].
        heights, azimuths: ``(N+1, n)`` the contacts' places on the surface, object frame
            [m, rad].
        normal_force: ``(N, n)`` each fingertip's contact normal force mid-interval [N].
        support_force: ``(N,)`` the lifter's normal force mid-interval [N].
        gauge: ``(N, n)`` each fingertip contact's ``sqrt(|f|² + (m/λ)²)/(μ f_n)`` mid-interval
            [-]: 1 while it slides on its limit surface.
        support_gauge: ``(N,)`` the lifter's, with ``λ_b = 2R/3`` and ``μ_b`` [-].
        yaw_error: ``|replayed − planned|`` final yaw [rad].
        goal_yaw_error: ``|replayed final yaw − the goal's|`` [rad].
        height_error: Largest ``|replayed − goal|`` final contact height [m].
        worst_yaw_deviation: Largest ``|replayed − planned|`` yaw over the knots [rad].
        worst_contact_deviation: Largest distance of a replayed contact from the plan's on the
            object over the knots [m].
        penetration: Deepest fingertip sink into the object [m] (at the knots).
        normal_error: Largest angle between MuJoCo's fingertip contact normal and the
            surface's normal at the contact point, at the knots [rad] (its convex collision
            of the sphere with the ellipsoid is iterative).
        qpos: ``(N+1, nq)`` MuJoCo's positions at the knots (for rendering).
        fingertip_radius: The fingertip spheres' radius [m].
        seconds: Wall time of the MuJoCo run [s].
    """

    t: NDArray[np.float64]
    pose: NDArray[np.float64]
    base_height: NDArray[np.float64]
    heights: NDArray[np.float64]
    azimuths: NDArray[np.float64]
    normal_force: NDArray[np.float64]
    support_force: NDArray[np.float64]
    gauge: NDArray[np.float64]
    support_gauge: NDArray[np.float64]
    yaw_error: float
    goal_yaw_error: float
    height_error: float
    worst_yaw_deviation: float
    worst_contact_deviation: float
    penetration: float
    normal_error: float
    qpos: NDArray[np.float64]
    fingertip_radius: float
    seconds: float


def replay_hemi_plan_in_mujoco(
    plan: Any, settings: MujocoSettings | None = None, *, fingertip_radius: float | None = None
) -> MujocoHemiReplay:
    """Drive MuJoCo's fingertips and lifter through a hemi-ellipsoid plan and record what the
    object does (see the module docstring).

    Args:
        plan: A :class:`planner.spatial_plan.SpatialPlan`.
        settings: MuJoCo's settings (default :func:`hemi_settings`).
        fingertip_radius: Fingertip sphere radius [m] (default :data:`HEMI_FINGERTIP_RADIUS`).

    Raises:
        PlannerError: MuJoCo is not installed, or its run went non-finite or lost a contact.
        InputError: A plan this model cannot replay (see :func:`hemi_plan_mjcf`).
    """
    import time

    mujoco = _mujoco()
    s = hemi_settings() if settings is None else settings
    r = HEMI_FINGERTIP_RADIUS if fingertip_radius is None else float(fingertip_radius)
    xml = hemi_plan_mjcf(plan, s, fingertip_radius=r)
    problem, setup = plan.problem_and_setup()
    start = time.perf_counter()
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    n = plan.velocity.shape[1]
    qadr = {model.joint(i).name: int(model.jnt_qposadr[i]) for i in range(model.njnt)}
    act = {model.actuator(i).name: i for i in range(model.nu)}
    tips = [model.geom(f"tip{i}").id for i in range(n)]
    base = model.geom("base").id
    mocap = [int(model.body_mocapid[model.body(f"goal{i}").id]) for i in range(n)]
    normal_act = [act[f"f{i}n"] for i in range(n)]
    lift_act = act["lift"]
    x0, y0, yaw0 = (float(v) for v in plan.pose[0])
    zb0 = float(plan.base_height[0])
    lam_b = _support_lambda(problem, setup)
    surface = problem.surface

    def pose() -> tuple[NDArray[np.float64], float]:
        yaw = yaw0 + data.qpos[qadr["oyaw"]]
        return (
            np.array([x0 + data.qpos[qadr["ox"]], y0 + data.qpos[qadr["oy"]], yaw]),
            zb0 + float(data.qpos[qadr["oz"]]),
        )

    def contacts() -> tuple[NDArray[np.float64], NDArray[np.float64], float, float]:
        """Contact heights and azimuths on the object, the deepest penetration [m] and the
        largest angle between MuJoCo's contact normal and the surface's there [rad]."""
        p, zb = pose()
        c, s_ = np.cos(p[2]), np.sin(p[2])
        rot = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
        z, psi = np.full(n, np.nan), np.full(n, np.nan)
        deepest = worst_normal = 0.0
        for i, (_, where, normal, dist) in enumerate(contact_wrenches(mujoco, model, data, tips)):
            if where is None:
                continue
            local = rot.T @ (where - np.array([p[0], p[1], zb]))
            # Onto the surface (the contact point lies mid-way through the penetration).
            local = local / np.sqrt(np.sum((local / [surface.a, surface.b, surface.c]) ** 2))
            z[i], psi[i] = local[2], np.arctan2(local[0] / surface.a, local[1] / surface.b)
            deepest = max(deepest, -dist)
            exact = rot @ surface.normal(local)
            cosine = min(1.0, abs(float(np.dot(exact, normal))))
            worst_normal = max(worst_normal, float(np.arccos(cosine)))
        return z, psi, deepest, worst_normal

    poses, bases, heights, azimuths = [], [], [], []
    normal, support, gauge, support_gauge, qpos = [], [], [], [], []
    deepest = worst_normal = 0.0

    def knot() -> None:
        p, zb = pose()
        z, psi, *_ = contacts()
        poses.append(p)
        bases.append(zb)
        heights.append(z)
        azimuths.append(psi)
        qpos.append(data.qpos.copy())

    def middle(last: bool) -> bool:
        """Sample the wrenches; ``False`` (nothing taken) if a fingertip touches nothing and
        this is not the interval's last step."""
        found = contact_wrenches(mujoco, model, data, [*tips, base])
        w = np.array([f for f, *_ in found])
        if not last and np.any(w[:n, 0] <= 0.0):
            return False
        normal.append(w[:n, 0])
        support.append(w[n, 0])
        gauge.append(limit_surface_gauge(w[:n], setup.mu, problem.lam))
        support_gauge.append(float(limit_surface_gauge(w[n:], setup.support_mu, lam_b)[0]))
        return True

    def run(
        steps: NDArray[np.int_],
        centres: Any,
        quats: Any,
        zb: Any,
        force: Any,
        *,
        middle_at: int = -1,
    ) -> None:
        # MuJoCo's convex collider drops a fingertip's contact on isolated steps (about 1 in
        # 1100-1400 of a plan's steps, in runs of at most 3, most near the end): a
        # mid-interval sample that falls on one is taken at the next step that has them all.
        waiting = False
        last = centres.shape[0] - 1
        for j in range(centres.shape[0]):
            data.mocap_pos[mocap] = centres[j]
            data.mocap_quat[mocap] = quats[j]
            data.ctrl[normal_act] = -force
            data.ctrl[lift_act] = zb[j] - zb0
            mujoco.mj_step(model, data, nstep=int(steps[j]))
            if j == middle_at or waiting:
                waiting = not middle(j == last)

    # Settle: press at the first targets, the lifter still, then run the plan.
    centres, frames, zb = _targets(plan, problem, np.zeros(1), r)
    settle = max(1, round(SETTLE_TIME / s.timestep))
    run(np.array([settle]), centres, _quaternion(frames), zb, plan.normal_force[0])
    data.time = 0.0
    knot()
    for k in range(plan.knots):
        h = float(plan.t[k + 1] - plan.t[k])
        total = max(1, round(h / s.timestep))
        model.opt.timestep = h / total
        steps = np.full(-(-total // CONTROL_STEPS), CONTROL_STEPS)
        steps[-1] = total - CONTROL_STEPS * (len(steps) - 1)
        ends = np.cumsum(steps)
        times = plan.t[k] + (ends - 0.5 * steps) * model.opt.timestep
        centres, frames, zb = _targets(plan, problem, times, r)
        half = int(np.searchsorted(ends, total // 2))
        run(steps, centres, _quaternion(frames), zb, plan.normal_force[k], middle_at=half)
        _, _, sink, angle = contacts()
        deepest, worst_normal = max(deepest, sink), max(worst_normal, angle)
        knot()
        step("replaying the plan's intervals in MuJoCo", k + 1, plan.knots)
    seconds = time.perf_counter() - start
    pose_a = np.asarray(poses)
    z_a, psi_a = np.asarray(heights), np.asarray(azimuths)
    if not (np.all(np.isfinite(pose_a)) and np.all(np.isfinite(z_a))):
        raise PlannerError(
            "MuJoCo's replay of the hemi-ellipsoid lost a contact or went non-finite"
        )
    replayed = surface.point_at(z_a, psi_a)
    planned = surface.point_at(plan.heights, plan.azimuths)
    goal_yaw = float(plan.goal.get("yaw", plan.pose[-1, 2]))
    goal_heights = np.asarray(plan.goal.get("heights", plan.heights[-1]), dtype=float)
    return MujocoHemiReplay(
        t=np.asarray(plan.t, dtype=float),
        pose=pose_a,
        base_height=np.asarray(bases),
        heights=z_a,
        azimuths=psi_a,
        normal_force=np.asarray(normal),
        support_force=np.asarray(support),
        gauge=np.asarray(gauge),
        support_gauge=np.asarray(support_gauge),
        yaw_error=abs(float(pose_a[-1, 2] - plan.pose[-1, 2])),
        goal_yaw_error=abs(float(pose_a[-1, 2]) - goal_yaw),
        height_error=float(np.max(np.abs(z_a[-1] - goal_heights))),
        worst_yaw_deviation=float(np.max(np.abs(pose_a[:, 2] - plan.pose[:, 2]))),
        worst_contact_deviation=float(np.max(np.linalg.norm(replayed - planned, axis=-1))),
        penetration=deepest,
        normal_error=worst_normal,
        qpos=np.asarray(qpos),
        fingertip_radius=r,
        seconds=seconds,
    )
