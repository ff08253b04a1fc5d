"""The thesis' card in MuJoCo: the same soft-finger limit surface, run by a physics engine.

Needs the optional extra (``pip install "planner[mujoco]"``); the rest of the package never
imports MuJoCo.

**Why it is the same physics.** MuJoCo's elliptic friction cone with torsional friction
(``condim="4"``, ``cone="elliptic"``) bounds a contact's tangential force ``f`` and moment
``m`` about the normal by ``(|f|/μ)² + (m/μ_t)² <= f_n²``. With ``μ_t = μ λ = m_max/f_n``
[m] that is the elliptic limit surface ``|f|² + m²/λ² <= (μ f_n)²`` of
:class:`planner.friction.EllipticLimitSurface`, and MuJoCo's maximum-dissipation friction
(the cone's dual) is the flow rule.

**The card under force-direction control** (docs/physics.md §4, the thesis' ch. 2): the card
turns freely in the plane (slide x, slide y, hinge z: the frictionless table); each fingertip
is a small sphere on three slide joints (it never rotates), pressed onto the card with ``f_n``
and pushed along ±X with a constant force; its X joint is damped, its Y joint free, so its
friction force on the card stays along ±X. Pushing harder than ``μ f_n`` and damping the
excess gives slow sliding: a quasistatic motion whose path must be the exact one.

**Settings that matter** (defaults of :class:`MujocoSettings`): the elliptic cone (the
pyramidal one is a different surface), a stiff contact (time constant 0.5 ms, ``impratio``
100, so a light fingertip does not sink through the thin card), a 10 µs step and the Newton
solver with a tight tolerance, and slow sliding (a few mm/s: fast sliding lifts a fingertip).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validation import positive_scalar
from .exceptions import InputError, PlannerError, UnknownNameError
from .progress import step

__all__ = [
    "FINGERTIP_MASS",
    "SERVO_STIFFNESS",
    "MujocoCardRun",
    "MujocoPlanReplay",
    "MujocoSettings",
    "card_force_direction_mjcf",
    "contact_wrenches",
    "limit_surface_gauge",
    "option_xml",
    "plan_mjcf",
    "replay_plan_in_mujoco",
    "run_card_in_mujoco",
    "soft_pair_xml",
]


CONES = ("elliptic", "pyramidal")


def _mujoco() -> Any:
    try:
        import mujoco
    except ImportError as exc:
        raise PlannerError(
            'MuJoCo is not installed: pip install "planner[mujoco]" (or pip install mujoco)'
        ) from exc
    return mujoco


# --- shared by every model: the options, the soft contact, the wrenches it transmits ----------


def option_xml(settings: MujocoSettings, gravity: float = 0.0) -> str:
    """The ``<option>`` element: step, gravity along −z [m/s²], elliptic cone, ``impratio``
    and the Newton solver with its tolerance (see :class:`MujocoSettings`)."""
    s = settings
    return (
        f'<option timestep="{s.timestep}" gravity="0 0 {-gravity}" cone="{s.cone}" '
        f'impratio="{s.impratio}"\n          solver="Newton" tolerance="{s.tolerance}" '
        'iterations="100"/>'
    )


def soft_pair_xml(
    geom1: str, geom2: str, mu: float, torsion: float, settings: MujocoSettings
) -> str:
    """An explicit contact pair with the soft-finger limit surface: ``condim=4``, tangential
    coefficient ``mu`` [-], torsional coefficient ``torsion = m_max/f_n = μλ`` [m], the
    settings' contact time constant (critically damped). Named ``"geom1-geom2"``."""
    return f"""
    <pair name="{geom1}-{geom2}" geom1="{geom1}" geom2="{geom2}" condim="4"
          friction="{mu} {mu} {torsion} 0 0"
          solref="{settings.time_constant} 1"/>"""


def contact_wrenches(
    mujoco: Any, model: Any, data: Any, geoms: list[int]
) -> list[tuple[NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.float64], float]]:
    """For each geom id, the contact it is in: ``(f_n [N], f_1 [N], f_2 [N], m_n [N·m])`` in
    MuJoCo's contact frame, the contact point in the world [m], the contact normal (world,
    from the pair's first geom to its second) and the signed distance [m] (negative:
    penetrating); zeros, ``None``, zeros and 0 where it touches nothing."""
    out: list[tuple[NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.float64], float]]
    out = [(np.zeros(4), None, np.zeros(3), 0.0) for _ in geoms]
    force = np.zeros(6)
    for j in range(data.ncon):
        contact = data.contact[j]
        for i, geom in enumerate(geoms):
            if geom in (contact.geom1, contact.geom2):
                mujoco.mj_contactForce(model, data, j, force)
                normal = np.array(contact.frame[:3])
                out[i] = (force[:4].copy(), np.array(contact.pos), normal, float(contact.dist))
    return out


def limit_surface_gauge(wrench: Any, mu: Any, lam: Any) -> NDArray[np.float64]:
    """``sqrt(f_1² + f_2² + (m_n/λ)²) / (μ f_n)`` [-] of wrenches ``(..., 4)`` as
    :func:`contact_wrenches` gives them, with ``μ`` [-] and ``λ`` [m]: 1 on the elliptic limit
    surface (sliding), below 1 inside it (sticking); NaN where the contact carries no load."""
    w = np.asarray(wrench, dtype=float)
    fn, f1, f2, m = np.moveaxis(w, -1, 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        g = np.sqrt(f1**2 + f2**2 + (m / np.asarray(lam)) ** 2) / (np.asarray(mu) * fn)
    return np.asarray(np.where(fn > 0.0, g, np.nan))


@dataclass(frozen=True)
class MujocoSettings:
    """MuJoCo's numerical and modelling choices for a replay (SI).

    Attributes:
        timestep: Integration step [s].
        time_constant: Contact time constant (``solref``) [s]: stiffer contacts sink less.
        impratio: Ratio of frictional to normal impedance (elliptic cones).
        tolerance: Newton solver tolerance.
        fingertip_radius: Radius of the spherical fingertips [m].
        push: Constant pushing force on each fingertip along ±X [N] (> μ f_n, so it slides).
        damping: Damping of each fingertip's X joint [N·s/m]: sets the sliding speed,
            ``(push − f_t)/damping``.
        card_half_size: Half side of the (square, large) card [m], so the fingers align
            before reaching an edge; half thickness ``card_half_thickness`` [m].
        cone: ``"elliptic"`` (the soft-finger limit surface) or ``"pyramidal"`` (MuJoCo's
            default: a different surface, kept for comparison only).
    """

    timestep: float = 1e-5
    time_constant: float = 5e-4
    impratio: float = 100.0
    tolerance: float = 1e-12
    fingertip_radius: float = 0.002
    push: float = 0.5
    damping: float = 70.0
    card_half_size: float = 0.06
    card_half_thickness: float = 0.001
    cone: str = "elliptic"

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            if name != "cone":
                positive_scalar(name, getattr(self, name))
        if self.cone not in CONES:
            raise UnknownNameError("cone", self.cone, CONES)


def card_force_direction_mjcf(card: Any = None, settings: MujocoSettings | None = None) -> str:
    """The MJCF model of the thesis' card under force-direction control (see the module).

    Args:
        card: A :class:`planner.problems.card.Card` (default: the thesis').
        settings: MuJoCo's settings (default :class:`MujocoSettings`).
    """
    from .problems import card as card_module

    c = card_module.make() if card is None else card
    s = MujocoSettings() if settings is None else settings
    if s.push <= c.mu * c.fn:
        raise InputError("push", s.push, f"a force > μ f_n = {c.mu * c.fn:g} N (so it slides)")
    h, r, torsion = s.card_half_thickness, s.fingertip_radius, c.mn_max / c.fn
    fingers = "".join(
        f"""
    <body name="f{i}" pos="0 {sign * c.y0} {h + r}">
      <joint name="f{i}x" type="slide" axis="1 0 0" damping="{s.damping}"/>
      <joint name="f{i}y" type="slide" axis="0 1 0"/>
      <joint name="f{i}z" type="slide" axis="0 0 1"/>
      <geom name="tip{i}" type="sphere" size="{r}" mass="0.0005" contype="2" conaffinity="2"/>
    </body>"""
        for i, sign in ((1, 1), (2, -1))
    )
    pairs = "".join(soft_pair_xml(f"tip{i}", "card", c.mu, torsion, s) for i in (1, 2))
    return f"""<mujoco model="thesis-card">
  {option_xml(s)}
  <worldbody>
    <body name="card">
      <joint name="cx" type="slide" axis="1 0 0"/>
      <joint name="cy" type="slide" axis="0 1 0"/>
      <joint name="cr" type="hinge" axis="0 0 1"/>
      <geom name="card" type="box" size="{s.card_half_size} {s.card_half_size} {h}"
            mass="0.002" contype="1" conaffinity="1"/>
    </body>{fingers}
  </worldbody>
  <contact>
    <exclude body1="f1" body2="f2"/>{pairs}
  </contact>
</mujoco>
"""


@dataclass(frozen=True)
class MujocoCardRun:
    """A MuJoCo run of the card, sampled (SI).

    Attributes:
        t: ``(K,)`` times [s].
        finger: ``(K, 2)`` finger 1's position ``(X, Y)`` in the world [m] (the card's centre
            starts at the origin).
        rotation: ``(K,)`` the card's clockwise rotation θ [rad].
        card_position: ``(K, 2)`` the card centre [m].
        contact: ``(K, 2, 4)`` each finger's contact force in MuJoCo's contact frame:
            ``(f_n [N], f_1 [N], f_2 [N], m_n [N·m])``.
        penetration: ``(K,)`` finger 1's depth into the card [m].
        parameters: The card and settings run.
    """

    t: NDArray[np.float64]
    finger: NDArray[np.float64]
    rotation: NDArray[np.float64]
    card_position: NDArray[np.float64]
    contact: NDArray[np.float64]
    penetration: NDArray[np.float64]
    parameters: dict[str, Any] = field(default_factory=dict)

    def exact_rotation(self) -> NDArray[np.float64]:
        """The exact θ [rad] at each sample's finger height Y (docs/physics.md §4)."""
        from .thesis import card_exact_rotation

        p = self.parameters
        y = np.clip(self.finger[:, 1], 0.0, p["y0"])
        return np.asarray(card_exact_rotation(y, y0=p["y0"], lam=p["mn_max"] / (p["mu"] * p["fn"])))

    def limit_surface_gauge(self) -> NDArray[np.float64]:
        """``(K, 2)`` each contact's ``sqrt(f_1² + f_2² + (m/λ)²) / (μ f_n)`` [-]: 1 while
        it slides on the limit surface."""
        p = self.parameters
        return limit_surface_gauge(self.contact, p["mu"], p["mn_max"] / (p["mu"] * p["fn"]))


def run_card_in_mujoco(
    card: Any = None,
    settings: MujocoSettings | None = None,
    *,
    duration: float = 8.0,
    samples: int = 400,
) -> MujocoCardRun:
    """Run the card under force-direction control in MuJoCo (see the module docstring).

    Args:
        card: A :class:`planner.problems.card.Card` (default: the thesis').
        settings: MuJoCo's settings (default :class:`MujocoSettings`).
        duration: Simulated time [s] (the default card aligns after about 9 s).
        samples: Number of samples recorded, evenly spaced in time.

    Raises:
        PlannerError: MuJoCo is not installed.
        InputError: Bad settings or duration.
    """
    mujoco = _mujoco()
    from .problems import card as card_module

    c = card_module.make() if card is None else card
    s = MujocoSettings() if settings is None else settings
    duration = positive_scalar("duration", duration)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 2:
        raise InputError("samples", samples, "an integer >= 2")
    model = mujoco.MjModel.from_xml_string(card_force_direction_mjcf(c, s))
    data = mujoco.MjData(model)
    dof = {model.joint(i).name: int(model.jnt_dofadr[i]) for i in range(model.njnt)}
    qpos = {model.joint(i).name: int(model.jnt_qposadr[i]) for i in range(model.njnt)}
    tips = [model.geom(f"tip{i}").id for i in (1, 2)]
    steps = round(duration / s.timestep)
    record = set(np.linspace(0, steps, samples).astype(int).tolist())
    rows: list[list[float]] = []
    for k in range(steps + 1):
        if k in record:
            per_finger = np.array([w for w, *_ in contact_wrenches(mujoco, model, data, tips)])
            rows.append(
                [
                    data.time,
                    data.qpos[qpos["f1x"]],
                    c.y0 + data.qpos[qpos["f1y"]],
                    -data.qpos[qpos["cr"]],
                    data.qpos[qpos["cx"]],
                    data.qpos[qpos["cy"]],
                    -data.qpos[qpos["f1z"]],
                    *per_finger.reshape(-1),
                ]
            )
        if k == steps:
            break
        data.qfrc_applied[:] = 0.0
        data.qfrc_applied[dof["f1x"]], data.qfrc_applied[dof["f2x"]] = s.push, -s.push
        data.qfrc_applied[dof["f1z"]] = data.qfrc_applied[dof["f2z"]] = -c.fn
        mujoco.mj_step(model, data)
    a = np.asarray(rows)
    if not np.all(np.isfinite(a)):
        raise PlannerError("MuJoCo's run went non-finite: try a smaller timestep")
    return MujocoCardRun(
        t=a[:, 0],
        finger=a[:, 1:3],
        rotation=a[:, 3],
        card_position=a[:, 4:6],
        penetration=a[:, 6],
        contact=a[:, 7:].reshape(-1, 2, 4),
        parameters={
            "y0": c.y0,
            "mu": c.mu,
            "fn": c.fn,
            "mn_max": c.mn_max,
            "settings": dict(s.__dict__),
        },
    )


# --- replaying a planar plan ---------------------------------------------------------------------

#: Gains of the fingertips' position servos on x and y: stiff, critically damped. The servo
#: lags its reference by F/kp (4 µm under the card's 0.4 N of friction), which turns the card
#: late by about that over the contact radius (1e4 N/m gave 0.05°; 1e5 gives 0.005°).
SERVO_STIFFNESS = 1e5  # [N/m]
FINGERTIP_MASS = 5e-4  # [kg]
#: The spin servo holds up to μλf_n ≈ 2.5e-3 N·m within 1e-4 rad; the fingertip's inertia
#: about its axis is raised so that servo stays stable at a 10 µs step.
SPIN_STIFFNESS = 25.0  # [N·m/rad]
FINGERTIP_INERTIA = 1e-5  # [kg·m²]


def _thesis_only(plan: Any) -> None:
    """Refuse a plan made for a user's grasp: its MuJoCo model (outline, support, load) is
    not built yet, and the card's would replay another problem."""
    if isinstance(plan.problem, dict) and "grasp" in plan.problem:
        raise InputError(
            "plan",
            f"a plan for the grasp {plan.problem.get('name')!r}",
            "a plan of the thesis' card or hemi-ellipsoid: MuJoCo models of other grasps are "
            "not built yet (planner verify re-simulates this plan on its grasp)",
        )


def plan_mjcf(plan: Any, settings: MujocoSettings | None = None) -> str:
    """The MJCF model of a planar plan (:class:`planner.plan.Plan`): the card free in the
    plane (the frictionless table), one spherical fingertip per finger on x/y slides and a
    spin hinge driven by position servos, and a z slide pressed with the planned normal force.

    Contacts use the elliptic cone with torsional friction ``μ_t = μ λ`` per finger, as
    :func:`card_force_direction_mjcf`. The card's size comes from the plan's problem
    parameters (``width``, ``height`` [m]).

    A hemi-ellipsoid plan (:class:`planner.spatial_plan.SpatialPlan`) gets
    :func:`planner.mujoco_hemi.hemi_plan_mjcf`'s model.
    """
    from .spatial_plan import SpatialPlan

    if isinstance(plan, SpatialPlan):
        from .mujoco_hemi import hemi_plan_mjcf

        return hemi_plan_mjcf(plan, settings)
    _thesis_only(plan)
    s = MujocoSettings() if settings is None else settings
    params = plan.problem.get("parameters", {}) if isinstance(plan.problem, dict) else {}
    half = (float(params.get("width", 0.036)) / 2, float(params.get("height", 0.048)) / 2)
    h, r = s.card_half_thickness, s.fingertip_radius
    start = plan.contacts_world()[0]
    damping = 2.0 * np.sqrt(SERVO_STIFFNESS * FINGERTIP_MASS)
    spin_damping = 2.0 * np.sqrt(SPIN_STIFFNESS * FINGERTIP_INERTIA)
    bodies, pairs, servos = [], [], []
    for i in range(start.shape[0]):
        mu, lam = float(plan.mu[i]), float(plan.lam[i])
        bodies.append(
            f"""
    <body name="f{i}" pos="{start[i, 0]} {start[i, 1]} {h + r}">
      <joint name="f{i}x" type="slide" axis="1 0 0"/>
      <joint name="f{i}y" type="slide" axis="0 1 0"/>
      <joint name="f{i}z" type="slide" axis="0 0 1"/>
      <joint name="f{i}w" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{FINGERTIP_MASS}"
                diaginertia="{FINGERTIP_INERTIA} {FINGERTIP_INERTIA} {FINGERTIP_INERTIA}"/>
      <geom name="tip{i}" type="sphere" size="{r}" contype="2" conaffinity="2"/>
    </body>"""
        )
        pairs.append(soft_pair_xml(f"tip{i}", "card", mu, mu * lam, s))
        servos += [
            f"""
    <position joint="f{i}{axis}" kp="{SERVO_STIFFNESS}" kv="{damping}"/>"""
            for axis in "xy"
        ]
        servos.append(
            f"""
    <position joint="f{i}w" kp="{SPIN_STIFFNESS}" kv="{spin_damping}"/>"""
        )
    excludes = "".join(
        f'\n    <exclude body1="f{i}" body2="f{j}"/>'
        for i in range(len(bodies))
        for j in range(i + 1, len(bodies))
    )
    x0, y0, th0 = (float(v) for v in plan.pose[0])
    return f"""<mujoco model="plan-replay">
  {option_xml(s)}
  <visual><global offwidth="640" offheight="480"/></visual>
  <worldbody>
    <light pos="0 0 0.3" dir="0 0 -1" directional="true"/>
    <camera name="view" pos="0 {-2.5 * half[1]} {3 * half[1]}" xyaxes="1 0 0 0 0.77 0.64"/>
    <body name="card" pos="{x0} {y0} 0" euler="0 0 {th0}">
      <joint name="cx" type="slide" axis="1 0 0"/>
      <joint name="cy" type="slide" axis="0 1 0"/>
      <joint name="cr" type="hinge" axis="0 0 1"/>
      <geom name="card" type="box" size="{half[0]} {half[1]} {h}" mass="0.002"
            contype="1" conaffinity="1"/>
    </body>{"".join(bodies)}
  </worldbody>
  <contact>{excludes}{"".join(pairs)}
  </contact>
  <actuator>{"".join(servos)}
  </actuator>
</mujoco>
"""


@dataclass(frozen=True)
class MujocoPlanReplay:
    """A plan replayed in MuJoCo, at the plan's knots (SI).

    Attributes:
        pose: ``(N+1, 3)`` the card's pose ``(x, y, θ)`` [m, m, rad], world, counter-clockwise.
        contacts_body: ``(N+1, n, 2)`` fingertip positions in the card's frame [m].
        rotation_error: ``|replayed − planned|`` final θ [rad].
        goal_error: ``|replayed final θ − the goal's|`` [rad].
        worst_rotation_deviation: Largest ``|replayed − planned|`` θ over the knots [rad].
        worst_contact_deviation: Largest distance of a replayed contact from the plan's [m].
        gauge: ``(N+1, n)`` each contact's wrench against its limit surface (1: sliding on it).
        penetration: Deepest fingertip sink into the card [m].
        qpos: ``(N+1, nq)`` MuJoCo's positions at the knots (for rendering).
        seconds: Wall time of the MuJoCo run [s].
    """

    pose: NDArray[np.float64]
    contacts_body: NDArray[np.float64]
    rotation_error: float
    goal_error: float
    worst_rotation_deviation: float
    worst_contact_deviation: float
    gauge: NDArray[np.float64]
    penetration: float
    qpos: NDArray[np.float64]
    seconds: float


def replay_plan_in_mujoco(plan: Any, settings: MujocoSettings | None = None) -> Any:
    """Drive MuJoCo's fingertips through a plan and record what the object does.

    A planar (card) plan, :class:`planner.plan.Plan`, gives a :class:`MujocoPlanReplay`: each
    fingertip's servo follows the plan's positions (its velocities integrated, linear over each
    interval) and spin angle; it presses with the interval's normal force. A hemi-ellipsoid
    plan, :class:`planner.spatial_plan.SpatialPlan`, is replayed by
    :func:`planner.mujoco_hemi.replay_hemi_plan_in_mujoco` (a
    :class:`planner.mujoco_hemi.MujocoHemiReplay`).

    Raises:
        PlannerError: MuJoCo is not installed, or its run went non-finite.
        InputError: Not a plan.
    """
    import time

    from .plan import Plan
    from .spatial_plan import SpatialPlan

    if isinstance(plan, SpatialPlan):
        from .mujoco_hemi import replay_hemi_plan_in_mujoco

        return replay_hemi_plan_in_mujoco(plan, settings)
    if not isinstance(plan, Plan):
        raise InputError("plan", type(plan).__name__, "a Plan or a SpatialPlan")
    _thesis_only(plan)
    mujoco = _mujoco()
    s = MujocoSettings() if settings is None else settings
    start_time = time.perf_counter()
    model = mujoco.MjModel.from_xml_string(plan_mjcf(plan, s))
    data = mujoco.MjData(model)
    n = plan.velocity.shape[1]
    qpos = {model.joint(i).name: int(model.jnt_qposadr[i]) for i in range(model.njnt)}
    dof = {model.joint(i).name: int(model.jnt_dofadr[i]) for i in range(model.njnt)}
    tips = [model.geom(f"tip{i}").id for i in range(n)]
    start = plan.contacts_world()[0]
    angle = np.zeros(n)
    poses, contacts, gauges, knots_qpos = [], [], [], []
    deepest = 0.0

    def sample() -> None:
        x0, y0 = data.qpos[qpos["cx"]] + plan.pose[0, 0], data.qpos[qpos["cy"]] + plan.pose[0, 1]
        th = data.qpos[qpos["cr"]] + plan.pose[0, 2]
        c, s_ = np.cos(th), np.sin(th)
        tips_world = np.array(
            [
                [start[i, 0] + data.qpos[qpos[f"f{i}x"]], start[i, 1] + data.qpos[qpos[f"f{i}y"]]]
                for i in range(n)
            ]
        )
        rel = tips_world - [x0, y0]
        poses.append([x0, y0, th])
        contacts.append(
            np.column_stack([c * rel[:, 0] + s_ * rel[:, 1], -s_ * rel[:, 0] + c * rel[:, 1]])
        )
        wrenches = np.array([w for w, *_ in contact_wrenches(mujoco, model, data, tips)])
        gauges.append(limit_surface_gauge(wrenches, plan.mu, plan.lam))
        knots_qpos.append(data.qpos.copy())

    sample()
    position = np.zeros((n, 2))
    for k in range(plan.knots):
        h = float(plan.t[k + 1] - plan.t[k])
        steps = max(1, round(h / s.timestep))
        dt = h / steps
        for _ in range(steps):
            position += plan.velocity[k] * dt
            angle += plan.spin[k] * dt
            data.ctrl[:] = np.column_stack([position, angle]).reshape(-1)
            data.qfrc_applied[:] = 0.0
            for i in range(n):
                data.qfrc_applied[dof[f"f{i}z"]] = -plan.normal_force[k, i]
            mujoco.mj_step(model, data)
            deepest = max(deepest, -float(min(data.qpos[qpos[f"f{i}z"]] for i in range(n))))
        sample()
        step("replaying the plan's intervals in MuJoCo", k + 1, plan.knots)
    pose, cb = np.asarray(poses), np.asarray(contacts)
    if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(cb))):
        raise PlannerError("MuJoCo's replay went non-finite: try a smaller timestep")
    goal = float(plan.goal.get("theta", plan.pose[-1, 2]))
    return MujocoPlanReplay(
        pose=pose,
        contacts_body=cb,
        rotation_error=abs(float(pose[-1, 2] - plan.pose[-1, 2])),
        goal_error=abs(float(pose[-1, 2]) - goal),
        worst_rotation_deviation=float(np.max(np.abs(pose[:, 2] - plan.pose[:, 2]))),
        worst_contact_deviation=float(np.max(np.linalg.norm(cb - plan.contacts_body, axis=-1))),
        gauge=np.asarray(gauges),
        penetration=deepest,
        qpos=np.asarray(knots_qpos),
        seconds=time.perf_counter() - start_time,
    )
