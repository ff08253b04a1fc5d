"""Planar grasps as data: outlines, fingers, supports, validation, units and grasp files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from planner.exceptions import InputError
from planner.friction import PowerLawPressure
from planner.grasp import GRAVITY, Finger, FingertipMotion, PlanarGrasp, Support
from planner.grasp_file import grasp_from_dict, grasp_to_dict, load_grasp, save_grasp
from planner.shapes import ConvexPolygon, Disc, Ellipse, Rectangle
from planner.units import quantity

STILL = FingertipMotion.constant((0.0, 0.0))


def finger(x=0.0, y=0.0, **kw):
    args = {"mu": 0.5, "fn": 1.0, "motion": STILL, "lam": 0.004, **kw}
    return Finger(np.array([x, y]), **args)


# --- outlines -------------------------------------------------------------------------------


def test_rectangle_disc_and_ellipse_margins_are_their_closed_forms(rng):
    p = rng.uniform(-0.05, 0.05, (200, 2))
    np.testing.assert_allclose(
        Rectangle(0.06, 0.04).margin(p),
        np.minimum(0.03 - np.abs(p[:, 0]), 0.02 - np.abs(p[:, 1])),
        rtol=0,
        atol=1e-15,
    )
    np.testing.assert_allclose(Disc(0.03).margin(p), 0.03 - np.hypot(*p.T), rtol=0, atol=1e-15)
    # The ellipse's margin vanishes on its outline and has the sign of "inside".
    e = Ellipse(0.04, 0.015)
    np.testing.assert_allclose(e.margin(e.outline(64)), 0.0, atol=1e-15)
    inside = (p[:, 0] / 0.04) ** 2 + (p[:, 1] / 0.015) ** 2 < 1
    np.testing.assert_array_equal(e.margin(p) > 0, inside)


def test_a_polygon_margin_is_the_distance_to_its_nearest_edge(rng):
    # A square as a polygon is the rectangle (a second construction of the same outline),
    # whichever way its vertices wind.
    square = [[0.02, -0.01], [0.02, 0.01], [-0.02, 0.01], [-0.02, -0.01]]
    p = rng.uniform(-0.03, 0.03, (200, 2))
    for vertices in (square, square[::-1]):
        np.testing.assert_allclose(
            ConvexPolygon(np.array(vertices)).margin(p),
            Rectangle(0.04, 0.02).margin(p),
            rtol=0,
            atol=1e-15,
        )
    # A triangle's inner points: the margin is the distance to the closest edge line.
    tri = ConvexPolygon(np.array([[0.0, 0.0], [0.03, 0.0], [0.0, 0.03]]))
    q = np.array([[0.005, 0.01], [0.01, 0.005]])
    expected = [min(0.005, 0.01, (0.03 - 0.015) / math.sqrt(2))] * 2
    np.testing.assert_allclose(tri.margin(q), expected, rtol=1e-14)


@pytest.mark.parametrize(
    "vertices",
    [
        [[0, 0], [1, 0]],  # too few
        [[0, 0], [1, 0], [1, 0], [0, 1]],  # repeated
        [[0, 0], [2, 0], [1, 0.2], [2, 2], [0, 2]],  # a reflex angle
        [[0, 0], [1, 0], [2, 0], [1, 1]],  # a straight angle
        # a pentagram: every turn the same way, but its edges cross
        [[np.cos(a), np.sin(a)] for a in np.pi / 2 + 4 * np.pi / 5 * np.arange(5)],
    ],
)
def test_a_polygon_that_is_not_strictly_convex_is_refused(vertices):
    with pytest.raises(InputError, match="vertices"):
        ConvexPolygon(np.array(vertices, dtype=float) * 0.01)


@pytest.mark.parametrize("shape", [Rectangle(0.06, 0.04), Disc(0.02), Ellipse(0.03, 0.01)])
def test_outlines_lie_on_the_edge(shape):
    np.testing.assert_allclose(shape.margin(shape.outline()), 0.0, atol=1e-15)


# --- fingers, support, grasp ------------------------------------------------------------


def test_a_pressure_model_gives_lambda_from_the_normal_force():
    hertz = PowerLawPressure(0.5, 0.004, 1 / 3, k=2)
    f = finger(fn=2.0, lam=None, pressure=hertz)
    # Hertz: c_k = 3π/16, λ = c_k δ f_n^(1/3) (Xydas & Kao 1999).
    assert f.lam_at() == pytest.approx(3 * math.pi / 16 * 0.004 * 2.0 ** (1 / 3), rel=1e-14)
    assert f.lam_at(4.0) / f.lam_at() == pytest.approx(2 ** (1 / 3), rel=1e-14)


def test_a_support_gets_its_lambda_from_its_pressure_and_its_load_from_equilibrium():
    assert Support(0.3, 0.015).lam == pytest.approx(2 * 0.015 / 3, rel=1e-15)  # eq. B.4
    assert Support(0.3, 0.015, k=2).lam == pytest.approx(3 * math.pi / 16 * 0.015, rel=1e-14)
    grasp = PlanarGrasp(
        Disc(0.03), (finger(fn=1.5), finger(0.01, fn=2.5)), support=Support(0.3, 0.01), mass=0.2
    )
    assert grasp.support_load == pytest.approx(0.2 * GRAVITY + 4.0, rel=1e-15)


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: PlanarGrasp(Rectangle(0.06, 0.04), (finger(0.0, 0.025),)), "fingers[0].contact"),
        (lambda: PlanarGrasp(Disc(0.02), ()), "fingers"),
        (lambda: PlanarGrasp(Disc(0.02), (finger(mu=0.0),)), "fingers"),
        (
            lambda: PlanarGrasp(Disc(0.02), (finger(),), support=Support(0.3, 0.01, (0.03, 0.0))),
            "support.center",
        ),
        (lambda: finger(mu=-0.1), "mu"),
        (lambda: finger(fn=0.0), "fn"),
        (lambda: finger(lam=-1e-3), "lam"),
        (lambda: finger(lam=None), "lam"),
        (lambda: finger(lam=0.004, pressure=PowerLawPressure(0.5, 0.004, 1 / 3)), "lam"),
        (lambda: finger(lam=None, pressure=PowerLawPressure(0.9, 0.004, 1 / 3)), "pressure"),
        (lambda: Support(0.0, 0.01), "support.mu"),
        (lambda: Support(0.3, 0.01, k=0.1), "support.k"),
        (lambda: FingertipMotion.piecewise([0.0, 0.0], [[0, 0, 0], [0, 0, 0]]), "starts"),
        (lambda: FingertipMotion.piecewise([0.5], [[0, 0, 0]]), "starts"),
        (lambda: FingertipMotion.constant((0.0, 0.0, 0.0)), "velocity"),
    ],
)
def test_bad_grasps_name_the_field(make, field):
    with pytest.raises(InputError) as info:
        make()
    assert info.value.argument == field


def test_a_frictionless_finger_is_allowed_where_something_else_holds_the_object():
    grasp = PlanarGrasp(Disc(0.02), (finger(mu=0.0), finger(0.01)))
    assert grasp.mu.tolist() == [0.0, 0.5]
    held = PlanarGrasp(Disc(0.02), (finger(mu=0.0),), support=Support(0.3, 0.01))
    assert held.n_fingers == 1


def test_piecewise_motion_switches_at_its_start_times():
    m = FingertipMotion.piecewise([0.0, 1.0], [[1e-3, 0, 0], [0, 2e-3, 0.1]])
    np.testing.assert_array_equal(m(0.999), [1e-3, 0, 0])
    np.testing.assert_array_equal(m(1.0), [0, 2e-3, 0.1])
    np.testing.assert_array_equal(m(50.0), [0, 2e-3, 0.1])


# --- units ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("value", "kind", "si"),
    [
        ("60 mm", "length", 0.06),
        ("6cm", "length", 0.06),
        (0.06, "length", 0.06),
        ("0.06", "length", 0.06),
        ("30 deg", "angle", math.pi / 6),
        ("-1.5rad", "angle", -1.5),
        ("3 mm/s", "speed", 3e-3),
        ("90 deg/s", "angular speed", math.pi / 2),
        ("20 g", "mass", 0.02),
        ("500 ms", "time", 0.5),
        ("2 N*mm", "moment", 2e-3),
    ],
)
def test_quantities_are_read_in_si(value, kind, si):
    assert quantity("x", value, kind) == pytest.approx(si, rel=1e-15)


@pytest.mark.parametrize(
    ("value", "kind"),
    [
        (0.5, "angle"),
        ("0.5", "angle"),
        (1.0, "angular speed"),
        ("3 mm", "angle"),
        ("3 furlongs", "length"),
        ("nan m", "length"),
        (True, "length"),
        ([1], "length"),
    ],
)
def test_a_bare_angle_or_a_wrong_unit_is_refused(value, kind):
    with pytest.raises(InputError, match="x="):
        quantity("x", value, kind)


# --- files ----------------------------------------------------------------------------------

TOML = """
format = "planner.grasp/1"
name = "demo"

[object]
shape = "polygon"
vertices = [["30 mm", "-20 mm"], ["35 mm", "10 mm"], ["0 mm", "30 mm"], ["-30 mm", "10 mm"]]
pose = ["1 mm", "-2 mm", "15 deg"]
mass = "20 g"

[[fingers]]
contact = ["10 mm", "5 mm"]
mu = 0.8
fn = "3 N"
lam = "3 mm"
velocity = ["0 mm/s", "4 mm/s"]
spin = "2 deg/s"

[[fingers]]
contact = ["-10 mm", "5 mm"]
mu = 0.4
fn = "1 N"
pressure = { delta = 0.004, gamma = 0.3333333333333333, k = 2 }
motion = [
  { start = "0 s", velocity = ["0 mm/s", "0 mm/s"] },
  { start = "1 s", velocity = ["1 mm/s", "0 mm/s"], spin = "5 deg/s" },
]

[support]
mu = 0.3
radius = "15 mm"
center = ["2 mm", "0 mm"]
k = "inf"

[load]
wrench = ["0.1 N", "0 N", "0 N*m"]

[simulation]
duration = "4 s"
"""


def test_a_grasp_file_is_read_in_si(tmp_path):
    path = tmp_path / "g.toml"
    path.write_text(TOML)
    grasp, sim = load_grasp(path)
    assert sim == {"duration": 4.0}
    np.testing.assert_allclose(grasp.pose, [1e-3, -2e-3, math.pi / 12], rtol=1e-15)
    assert isinstance(grasp.shape, ConvexPolygon)
    np.testing.assert_allclose(grasp.contacts, [[0.01, 0.005], [-0.01, 0.005]], rtol=1e-15)
    np.testing.assert_allclose(grasp.fn, [3.0, 1.0])
    assert grasp.fingers[0].motion(0.0)[2] == pytest.approx(math.radians(2), rel=1e-15)
    assert grasp.fingers[1].motion(2.0)[2] == pytest.approx(math.radians(5), rel=1e-15)
    assert grasp.lam[1] == pytest.approx(3 * math.pi / 16 * 0.004, rel=1e-12)
    assert grasp.support is not None
    assert math.isinf(grasp.support.k)
    assert grasp.mass == pytest.approx(0.02)
    np.testing.assert_allclose(grasp.external_wrench, [0.1, 0.0, 0.0])


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_a_grasp_survives_its_file(tmp_path, suffix):
    source = tmp_path / "g.toml"
    source.write_text(TOML)
    grasp, _ = load_grasp(source)
    back, sim = load_grasp(save_grasp(grasp, tmp_path / f"copy{suffix}", duration=4.0))
    assert sim == {"duration": 4.0}
    assert grasp_to_dict(back) == grasp_to_dict(grasp)
    np.testing.assert_array_equal(back.pose, grasp.pose)
    np.testing.assert_array_equal(back.lam, grasp.lam)


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d.update(format="planner.grasp/9"), "format"),
        (lambda d: d["object"].update(shape="star"), "object.shape"),
        (lambda d: d["object"].update(colour="red"), "object.colour"),
        (lambda d: d["object"].pop("vertices"), "object.vertices"),
        (lambda d: d["object"].update(pose=[0, 0, 0.2]), "object.pose[2]"),
        (lambda d: d["fingers"][1].update(fn="-1 N"), "fingers[1].fn"),
        (lambda d: d["fingers"][0].update(contact=["90 mm", "0 mm"]), "fingers[0].contact"),
        (lambda d: d["fingers"][0].update(spin=0.1), "fingers[0].spin"),
        (lambda d: d["fingers"][0].update(velocity=["4 mm", "0 mm/s"]), "fingers[0].velocity[0]"),
        (lambda d: d["fingers"][1]["motion"][1].update(start="0 s"), "fingers[1].motion.starts"),
        (lambda d: d["fingers"][1]["pressure"].update(gamma=0.9), "fingers[1].pressure.gamma"),
        (lambda d: d["support"].update(mu=0), "support.mu"),
        (lambda d: d["simulation"].update(duration="4 deg"), "simulation.duration"),
        (lambda d: d.update(fingers=[]), "fingers"),
        # a misspelt required field is named as written, not reported missing
        (lambda d: d["fingers"][0].update(muu=d["fingers"][0].pop("mu")), "fingers[0].muu"),
        (lambda d: d["simulation"].update(duraton="1 s"), "simulation.duraton"),
        (lambda d: d.update(suport=d.pop("support")), "suport"),
        (lambda d: d["fingers"][1].update(lam="3 mm"), "fingers[1].lam"),  # with pressure
        (lambda d: d["object"].update(radius="3 mm"), "object.radius"),  # not a polygon's
        (lambda d: d["simulation"].update(duration="-4 s"), "simulation.duration"),
    ],
)
def test_a_bad_grasp_file_names_the_file_and_the_field(tmp_path, edit, field):
    import tomllib

    doc = tomllib.loads(TOML)
    edit(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError) as info:
        load_grasp(path)
    assert info.value.argument == f"{path}: {field}"
    if "unknown" in str(info.value.value) and field.split(".")[-1] in ("muu", "duraton", "suport"):
        assert "?" in info.value.allowed  # the field it resembles


def test_unreadable_grasp_files_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="readable"):
        load_grasp(tmp_path / "none.toml")
    (tmp_path / "g.yaml").write_text("")
    with pytest.raises(InputError, match=r"\.toml or \.json"):
        load_grasp(tmp_path / "g.yaml")
    (tmp_path / "g.toml").write_text("format = ")
    with pytest.raises(InputError, match="valid TOML"):
        load_grasp(tmp_path / "g.toml")


def test_a_function_of_time_cannot_be_saved(tmp_path):
    moving = finger(motion=FingertipMotion.of_time(lambda t: (1e-3 * t, 0.0, 0.0)))
    with pytest.raises(InputError, match="motion"):
        save_grasp(PlanarGrasp(Disc(0.02), (moving,)), tmp_path / "g.json")
    assert not (tmp_path / "g.json").exists()


def test_the_built_in_grasp_files_load():
    from pathlib import Path

    import planner.problems

    files = sorted(Path(planner.problems.__file__).parent.glob("*.toml"))
    assert len(files) >= 2
    for path in files:
        grasp, sim = load_grasp(path)
        assert grasp.name
        assert sim["duration"] > 0
        assert grasp_from_dict(grasp_to_dict(grasp)).n_fingers == grasp.n_fingers
