"""Hemi-ellipsoid plans in MuJoCo: the object turns as planned, the contacts sit on their limit
surfaces, the lifter sticks and slides where the plan says; the command line and rendering."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner.exceptions import InputError, UnknownNameError
from planner.mujoco_render import choose_gl
from planner.mujoco_replay import MujocoSettings

choose_gl()  # MUJOCO_GL for offscreen rendering, before MuJoCo picks its OpenGL context

# Its outcome depends on optional extras; CI runs it again with ".[dev]" (-m extras).
pytestmark = pytest.mark.extras
mujoco = pytest.importorskip("mujoco", reason='MuJoCo is an optional extra: "planner[mujoco]"')


@pytest.fixture(scope="module")
def plan():
    from planner.spatial_planning import HemiEllipsoidPlanner

    # A plan of the test suite (test_spatial_planning): it turns the object 20° with the
    # lifter sliding, then holds it still (the lifter sticking) while the contacts move.
    return HemiEllipsoidPlanner(knots=25).plan(np.radians(-20.0), 0.025, verify=False)


@pytest.fixture(scope="module")
def replay(plan):
    from planner.mujoco_replay import replay_plan_in_mujoco

    return replay_plan_in_mujoco(plan)  # dispatches to planner.mujoco_hemi


def _lifter_gauge(plan):
    problem, setup = plan.problem_and_setup()
    lam_b = 2.0 * problem.a / 3.0  # eq. B.4's disc of radius a, as an ellipse
    w = plan.support_wrench
    load = np.sqrt(w[:, 0] ** 2 + w[:, 1] ** 2 + (w[:, 2] / lam_b) ** 2)
    return load / (setup.support_mu * plan.support_force)


def test_the_object_turns_as_planned(plan, replay):
    problem, _ = plan.problem_and_setup()
    # The model's fingertip is a point, MuJoCo's a sphere of radius r: its slip differs by
    # r ṅ, a relative error of at most r/ρ with ρ >= a²/c (1.8 cm) the smallest radius of
    # curvature of the surface. The yaw may be off by that fraction of the turn (bound 0.11°
    # at r = 0.1 mm for this 20° turn; measured 0.003°, 0.03° at worst along the way).
    turn = abs(plan.pose[-1, 2] - plan.pose[0, 2])
    bound = replay.fingertip_radius / (problem.a**2 / problem.c) * turn
    assert replay.yaw_error < bound
    assert replay.worst_yaw_deviation < bound
    # The lifter follows v_b within its servo's lag (F_b/kp = 4 N / 1e6 N/m) and its
    # contact's sink.
    base_lag = np.max(np.abs(replay.base_height - plan.base_height))
    assert base_lag < 20e-6
    # Contacts within the plans' own 0.2 mm; the heights, which the servos hold in the world,
    # within the fingertip's sink into the surface (the contact point is mid-way through it),
    # the servo's lag (f/kp = 1 N / 1e5 N/m = 10 µm) and the lifter's.
    assert replay.worst_contact_deviation < 0.2e-3
    assert replay.height_error < replay.penetration + 10e-6 + base_lag
    assert replay.penetration < 20e-6
    # MuJoCo's convex collision of sphere and ellipsoid finds the surface's normal.
    assert replay.normal_error < np.radians(0.1)


def test_contacts_sit_on_their_limit_surfaces(plan, replay):
    # The plan's fingertips slide throughout: MuJoCo holds their wrenches on the surface.
    problem, setup = plan.problem_and_setup()
    load = np.sqrt(np.sum(plan.force**2, -1) + (plan.moment / problem.lam) ** 2)
    planned = load / (setup.mu * plan.normal_force)
    assert np.all(planned > 0.999)
    np.testing.assert_allclose(replay.gauge, 1.0, atol=1e-6)
    # The fingertips press with the planned normal force (measured within 1%).
    np.testing.assert_allclose(replay.normal_force, plan.normal_force, rtol=0.02)


def test_the_lifter_sticks_and_slides_where_the_plan_says(plan, replay):
    planned = _lifter_gauge(plan)
    sliding, sticking = planned > 0.999, planned < 0.1
    assert sliding.sum() >= 5  # the plan has both
    assert sticking.sum() >= 5
    np.testing.assert_allclose(replay.support_gauge[sliding], 1.0, atol=1e-3)
    assert np.all(replay.support_gauge[sticking] < 0.1)
    # While it sticks the object holds its yaw (soft friction creeps a little).
    held = np.flatnonzero(sticking)
    held = held[held >= held.max() - 5]
    creep = np.abs(replay.pose[held[-1] + 1, 2] - replay.pose[held[0], 2])
    assert np.degrees(creep) < 0.01
    # Its normal force is what vertical equilibrium needs, as planned (measured within 0.5%).
    np.testing.assert_allclose(replay.support_force, plan.support_force, rtol=0.01)


def test_the_model_translates_the_contacts(plan):
    from planner.mujoco_replay import plan_mjcf

    model = mujoco.MjModel.from_xml_string(plan_mjcf(plan))
    problem, setup = plan.problem_and_setup()
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert list(model.pair_dim) == [4, 4, 4, 4]
    for i in range(3):  # μ, μ and the torsional μλ [m] of the soft fingertips
        friction = model.pair(f"tip{i}-surface").friction[:3]
        np.testing.assert_allclose(friction, [setup.mu, setup.mu, setup.mu * problem.lam])
    # The lifter: μ_b and μ_b λ_b with λ_b = 2R/3 (eq. B.4, R = a by default).
    lam_b = 2.0 * problem.a / 3.0
    friction = model.pair("base-lifter").friction[:3]
    np.testing.assert_allclose(
        friction, [setup.support_mu, setup.support_mu, setup.support_mu * lam_b]
    )
    assert model.nu == 3 * 3 + 1  # per fingertip l, m servos and the n force; the lifter


def _short(plan, knots=3):
    """The plan's first ``knots`` intervals, a plan of its own."""
    k = knots
    cut = {
        name: getattr(plan, name)[: k + 1]
        for name in ("t", "pose", "base_height", "heights", "azimuths")
    }
    cut |= {
        name: getattr(plan, name)[:k]
        for name in (
            "velocity",
            "spin",
            "normal_force",
            "force",
            "moment",
            "support_force",
            "support_wrench",
            "object_twist",
        )
    }
    goal = {"yaw": float(plan.pose[k, 2]), "heights": plan.heights[k].copy()}
    return dataclasses.replace(plan, **cut, goal=goal)


def test_replay_export_and_video_on_the_command_line(plan, tmp_path, capsys):
    from planner.cli import main

    short = _short(plan)
    path = short.save(tmp_path / "hemi.json")
    csv, png, gif = tmp_path / "r.csv", tmp_path / "r.png", tmp_path / "r.gif"
    code = main(["replay", str(path), "-o", str(csv), "--plot", str(png), "--animate", str(gif)])
    out, err = capsys.readouterr()
    if code == 2 and "rendering needs" in err:
        pytest.skip(f"no offscreen OpenGL context here: {err.strip()}")
    assert code == 0, err
    assert "MuJoCo agrees" in out
    assert "final yaw" in out
    assert png.read_bytes().startswith(b"\x89PNG")
    rows = csv.read_text().splitlines()
    assert len(rows) == short.knots + 2
    assert rows[0].startswith("t_s,yaw_plan_rad,yaw_replay_rad,x_replay_m,y_replay_m,base_plan_m")
    assert rows[0].endswith("support_gauge,support_force_plan_N,support_force_replay_N")
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames == short.knots + 1
        first = np.asarray(im.convert("RGB"), dtype=float)
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"), dtype=float)
    assert first.std() > 1.0  # not a blank frame
    assert np.abs(first - last).max() > 0  # the object turned, the fingertips moved
    assert main(["export-mjcf", str(path), str(tmp_path / "hemi.xml")]) == 0
    mujoco.MjModel.from_xml_path(str(tmp_path / "hemi.xml"))
    assert main(["replay", str(path), "--video", str(tmp_path / "r.mp4")]) == 2
    assert "--video" in capsys.readouterr().err


def test_plans_the_model_cannot_replay_are_refused(plan):
    from planner.mujoco_hemi import hemi_plan_mjcf

    spinning = dataclasses.replace(plan, spin=np.full_like(plan.spin, 0.01))
    with pytest.raises(InputError, match=r"plan\.spin"):
        hemi_plan_mjcf(spinning)
    params = plan.problem["parameters"]
    fixed = dataclasses.replace(
        plan,
        problem={
            **plan.problem,
            "parameters": {**params, "setup": {**params["setup"], "support_force": 3.0}},
        },
    )
    with pytest.raises(InputError, match="support_force"):
        hemi_plan_mjcf(fixed)
    with pytest.raises(InputError, match="fingertip_radius"):
        hemi_plan_mjcf(plan, fingertip_radius=0.0)
    with pytest.raises(UnknownNameError, match="cone"):
        MujocoSettings(cone="round")
    from planner import plotting

    with pytest.raises(InputError, match="replay"):
        plotting.plot_hemi_replay(plan, None)
