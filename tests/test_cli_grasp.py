"""``planner simulate GRASP_FILE``: a grasp file simulated from the command line."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from planner.cli import main
from planner.grasp_file import load_grasp
from planner.simulate_grasp import simulate_grasp

GRASP = """
format = "planner.grasp/1"
name = "two fingers"

[object]
shape = "ellipse"
a = "40 mm"
b = "25 mm"

[[fingers]]
contact = ["10 mm", "0 mm"]
mu = 0.5
fn = "2 N"
lam = "4 mm"
velocity = ["0 mm/s", "3 mm/s"]

[[fingers]]
contact = ["-10 mm", "0 mm"]
mu = 0.5
fn = "2 N"
lam = "4 mm"
velocity = ["0 mm/s", "-3 mm/s"]

[simulation]
duration = "2 s"
"""


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_a_grasp_file_is_simulated_and_its_files_written(tmp_path, capsys):
    path = tmp_path / "g.toml"
    path.write_text(GRASP)
    out_csv, plot = tmp_path / "g.csv", tmp_path / "g.png"
    code, out, err = run(capsys, "simulate", str(path), "-o", str(out_csv), "--plot", str(plot))
    assert code == 0
    # The printed rotation is the library's own simulation of the same file.
    traj = simulate_grasp(*load_grasp(path)[:1], 2.0)
    assert f"rotation {np.degrees(traj.rotation[-1]):+.4f} deg" in out
    assert "counter-clockwise positive" in out
    assert f"wrote {out_csv}" in err
    assert f"wrote {plot}" in err
    assert plot.stat().st_size > 0
    with out_csv.open() as handle:
        rows = list(csv.reader(handle))
    assert len(rows) == len(traj.t) + 1


def test_the_duration_option_takes_a_unit_and_wins_over_the_file(tmp_path, capsys):
    path = tmp_path / "g.json"
    import json
    import tomllib

    path.write_text(json.dumps(tomllib.loads(GRASP)))
    code, out, _ = run(capsys, "simulate", "grasp", str(path), "--duration", "500ms")
    assert code == 0
    assert "in 0.5000 s" in out


def test_built_in_grasps_run_by_name(capsys):
    code, out, _ = run(capsys, "simulate", "three-finger-rectangle")
    assert code == 0
    assert out.startswith("three-finger rectangle (converged)")


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (
            ["simulate", "no-such-grasp"],
            "built-in grasp: ellipsoid-on-table, hemi-ellipsoid-on-lifter, pentagon-on-table",
        ),
        (["simulate", "missing.toml"], "readable file"),
        (["simulate", "three-finger-rectangle", "--duration", "3deg"], "--duration"),
        (["simulate", "hemi-ellipsoid-on-lifter", "-o", "h.txt"], "-o"),
        (["simulate", "hemi-ellipsoid-on-lifter", "--animate", "h.gif"], "--animate"),
    ],
)
def test_bad_grasp_commands_fail_with_one_line(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert needle in err


def test_a_grasp_file_without_a_duration_needs_the_option(tmp_path, capsys):
    path = tmp_path / "g.toml"
    path.write_text(GRASP.replace('[simulation]\nduration = "2 s"\n', ""))
    code, _, err = run(capsys, "simulate", str(path))
    assert code == 2
    assert "--duration" in err


def test_an_implausible_bare_number_is_warned_about(tmp_path, capsys):
    # 40 without a unit is 40 m: used as written, and said on stderr.
    path = tmp_path / "g.toml"
    path.write_text(GRASP.replace('a = "40 mm"', "a = 40").replace('b = "25 mm"', "b = 25"))
    code, _, err = run(capsys, "simulate", str(path))
    assert code == 0
    assert "planner: warning:" in err
    assert "the object's size is 40 m" in err


def test_a_spatial_grasp_writes_its_trajectory_as_json_and_csv(tmp_path, capsys, monkeypatch):
    from planner.simulate_spatial import SpatialGraspTrajectory

    monkeypatch.chdir(tmp_path)
    code, out, _ = run(
        capsys, "simulate", "hemi-ellipsoid-on-lifter", "-o", "h.json", "-o", "h.csv"
    )
    assert code == 0
    traj = SpatialGraspTrajectory.from_json(tmp_path / "h.json")
    # What it printed is what it wrote: the final yaw, in degrees, to its 4 decimals.
    assert f"yaw {np.degrees(traj.yaw[-1]):+.4f}".replace("+", "") in out.replace("°", " deg")
    rows = np.loadtxt(tmp_path / "h.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows[:, 0], traj.t, rtol=1e-12)


def test_a_grasp_file_is_planned_and_its_plan_verified_from_the_command_line(tmp_path, capsys):
    path = tmp_path / "g.toml"
    path.write_text(GRASP)
    plan_file = tmp_path / "p.json"
    code, out, err = run(
        capsys, "plan", str(path), "--goal", "theta=4deg", "--goal", "x=1mm", "-o", str(plan_file)
    )
    assert code == 0, err
    assert out.startswith("Plan for two fingers: theta +4.000 deg, origin at (1.000, ")
    assert f"wrote {plan_file}" in err
    from planner import load_plan

    plan = load_plan(plan_file)
    assert plan.goal["theta"] == pytest.approx(np.radians(4.0))
    np.testing.assert_allclose(plan.goal["position"], [1e-3, 0.0])
    code, out, _ = run(capsys, "verify", str(plan_file))
    assert code == 0
    assert ": holds:" in out


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["plan", "three-finger-rectangle", "--goal", "contact9=1mm,2mm"], "'contact3'"),
        (["plan", "three-finger-rectangle", "--goal", "theta=5"], "angle with its unit"),
        (["plan", "three-finger-rectangle"], "--goal"),
        (["plan", "three-finger-rectangle", "--goal", "contact1=1mm"], "X,Y"),
        (["plan", "ellipsoid-on-table", "--goal", "contact1=1mm,2mm"], "X,Y,Z"),
        (["plan", "three-finger-rectangle", "--goal", "height1=6mm"], "height1"),
        (["plan", "three-finger-rectangle", "--goal", "x=1mm", "--max-speed", "3mm"], "speed"),
        (["plan", "three-finger-rectangle", "--goal", "x=1mm", "--margin", "3deg"], "--margin"),
        (
            ["-q", "plan", "three-finger-rectangle", "--goal", "contact1=40mm,0mm"],
            "finger1 (index 0)'s contact goal (40.000, 0.000) mm is 10 mm outside",
        ),
    ],
)
def test_bad_grasp_plan_commands_fail_with_one_line(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1, err
    assert needle in err
