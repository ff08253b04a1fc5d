"""The thesis' card in MuJoCo: its path against the exact one, its contacts on the surface."""

from __future__ import annotations

import numpy as np
import pytest

from planner.exceptions import InputError
from planner.mujoco_render import choose_gl
from planner.mujoco_replay import MujocoSettings, card_force_direction_mjcf, run_card_in_mujoco

choose_gl()  # MUJOCO_GL for offscreen rendering, before MuJoCo picks its OpenGL context

# Its outcome depends on optional extras; CI runs it again with ".[dev]" (-m extras).
pytestmark = pytest.mark.extras
mujoco = pytest.importorskip("mujoco", reason='MuJoCo is an optional extra: "planner[mujoco]"')


@pytest.fixture(scope="module")
def run():
    # 6.5 s: the fingers come within half a millimetre of aligning (θ ≈ 76°).
    return run_card_in_mujoco(duration=6.5, samples=200)


def test_the_force_direction_path_is_the_exact_one(run):
    assert np.degrees(run.rotation[-1]) > 75.0
    deviation = np.degrees(np.abs(run.rotation - run.exact_rotation()))
    assert deviation.max() < 0.05  # the bound; measured about 0.0015°
    # Symmetric fingers: the card turns about its centre, which stays put.
    assert np.abs(run.card_position).max() < 1e-6


def test_sliding_contacts_sit_on_the_limit_surface(run):
    # Past the start-up transient both fingertips slide all the time: MuJoCo's elliptic cone
    # must then hold each contact's wrench on the surface |f|² + (m/λ)² = (μ f_n)².
    moving = run.t > 0.2
    gauge = run.limit_surface_gauge()[moving]
    np.testing.assert_allclose(gauge, 1.0, atol=1e-3)
    fn = run.contact[moving, :, 0]
    np.testing.assert_allclose(fn, 1.0, rtol=1e-3)  # the pressing force, all of it
    assert run.penetration.max() < 1e-4  # the fingertips do not sink through the card


def test_the_model_is_valid_mjcf_with_elliptic_torsional_contacts():
    xml = card_force_direction_mjcf()
    model = mujoco.MjModel.from_xml_string(xml)
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert list(model.pair_dim) == [4, 4]
    # The torsional coefficient is m_max / f_n = μλ [m].
    np.testing.assert_allclose(model.pair_friction[:, 2], 0.00247)


def test_bad_settings_are_refused():
    with pytest.raises(InputError, match="timestep"):
        MujocoSettings(timestep=0.0)
    with pytest.raises(InputError, match="push"):
        card_force_direction_mjcf(settings=MujocoSettings(push=0.2))  # below μ f_n: no slip
    with pytest.raises(InputError, match="duration"):
        run_card_in_mujoco(duration=-1.0)


@pytest.fixture(scope="module")
def card_plan():
    from planner.planning import CardPlanner

    return CardPlanner(knots=25).plan(np.radians(-60.0))


def test_a_card_plan_replays_in_mujoco(card_plan):
    from planner.mujoco_replay import replay_plan_in_mujoco

    replay = replay_plan_in_mujoco(card_plan)
    # The issue's bound on the final rotation; measured 0.005° (the fingertip servos' lag),
    # contacts within 0.01 mm of the plan.
    assert np.degrees(replay.rotation_error) < 0.5
    assert np.degrees(replay.worst_rotation_deviation) < 0.5
    assert replay.worst_contact_deviation < 0.2e-3
    # Both fingertips slide throughout the plan: MuJoCo holds their wrenches on the surface.
    np.testing.assert_allclose(replay.gauge[1:], 1.0, atol=1e-6)
    assert replay.penetration < 1e-4


def test_the_plan_model_is_valid_mjcf(card_plan):
    from planner.mujoco_replay import plan_mjcf

    model = mujoco.MjModel.from_xml_string(plan_mjcf(card_plan))
    assert model.nu == 6  # x, y and spin servos for each finger
    np.testing.assert_allclose(model.pair_friction[:, 2], card_plan.mu * card_plan.lam)


def test_replay_and_export_on_the_command_line(card_plan, tmp_path, capsys):
    from planner.cli import main

    plan_file = card_plan.save(tmp_path / "plan.json")
    csv, png = tmp_path / "replay.csv", tmp_path / "replay.png"
    assert main(["replay", str(plan_file), "-o", str(csv), "--plot", str(png)]) == 0
    assert png.read_bytes().startswith(b"\x89PNG")
    out = capsys.readouterr().out
    assert "MuJoCo agrees" in out
    rows = csv.read_text().splitlines()
    assert len(rows) == card_plan.knots + 2  # header + N+1 knots
    header = rows[0].split(",")
    assert header[:5] == ["t_s", "theta_plan_rad", "theta_replay_rad", "x_replay_m", "y_replay_m"]
    assert all(name.endswith("_m") for name in header[5:-2])  # contacts [m], then gauges [-]
    assert main(["export-mjcf", str(plan_file), str(tmp_path / "model.xml")]) == 0
    mujoco.MjModel.from_xml_path(str(tmp_path / "model.xml"))
    assert main(["export-mjcf", str(plan_file), str(tmp_path / "model.txt")]) == 2
    assert "model" in capsys.readouterr().err


def test_the_card_model_renders_offscreen(card_plan):
    from planner.mujoco_render import RenderingUnavailableError, render_frames
    from planner.mujoco_replay import plan_mjcf

    xml = plan_mjcf(card_plan)
    model = mujoco.MjModel.from_xml_string(xml)
    turned = np.zeros((2, model.nq))
    turned[1, 2] = np.radians(-60.0)  # the card's hinge
    try:
        first, last = render_frames(xml, turned, width=160, height=120)
    except RenderingUnavailableError as exc:
        pytest.skip(f"no offscreen OpenGL context here: {exc}")
    assert first.shape == (120, 160, 3)
    assert first.std() > 1.0  # not a blank frame
    assert np.abs(first.astype(float) - last).max() > 50  # the card turned in view


def test_without_an_opengl_context_rendering_says_what_it_needs(card_plan, monkeypatch):
    from planner.mujoco_render import RenderingUnavailableError, render_frames
    from planner.mujoco_replay import plan_mjcf

    def no_context(*args, **kwargs):
        raise RuntimeError("no display")

    monkeypatch.setattr(mujoco, "Renderer", no_context)
    with pytest.raises(RenderingUnavailableError, match="MUJOCO_GL=egl") as info:
        render_frames(plan_mjcf(card_plan), np.zeros((1, 11)))  # card 3, fingertips 2 × 4
    assert "\n" not in str(info.value)  # one line, as the command line prints it
