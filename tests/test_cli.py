"""The command line: tables, CSV files, overrides and clean errors (exit 2, one line)."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planner.cli import main
from planner.thesis import TABLE_4_1


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def read_csv(path: Path) -> tuple[list[str], list[list[float]]]:
    with path.open() as handle:
        rows = list(csv.reader(handle))
    return rows[0], [[float(x) for x in row] for row in rows[1:]]


def test_card_table_and_csv(tmp_path, capsys):
    target = tmp_path / "card.csv"
    code, out, err = run(capsys, "thesis", "card", "-o", str(target))
    assert code == 0
    assert err == f"wrote {target}\n"
    assert "39 steps" in out
    header, rows = read_csv(target)
    assert header == [
        "tau_s",
        "w_cw_rad_s",
        "q_deg",
        "rotation_cw_deg",
        "x_m",
        "y_m",
        "r_m",
        "ft_N",
        "mn_N_m",
    ]
    assert len(rows) == 40
    # App. C.1: the first rate (docs/physics.md §4) and the program's final rotation (§5).
    assert rows[0][1] == pytest.approx(0.16838, abs=5e-6)
    assert rows[-1][3] == pytest.approx(78.52, abs=0.005)


def test_hemi_ellipsoid_csv_and_printed_table_beside(tmp_path, capsys):
    target = tmp_path / "hemi.csv"
    code, out, _ = run(capsys, "thesis", "hemi-ellipsoid", "--output", str(target))
    assert code == 0
    assert "X_4.1" in out
    header, rows = read_csv(target)
    assert header == [
        "t_s",
        "x_cm",
        "y_cm",
        "z_cm",
        "alpha_deg",
        "beta_deg",
        "ft_fn",
        "mn_fn_cm",
        "vs_cm_s",
        "wn_rad_s",
    ]
    assert len(rows) == len(TABLE_4_1)
    for row, printed in zip(rows, TABLE_4_1, strict=True):
        assert row[0] == printed[0]
        assert row[1:4] == pytest.approx(printed[1:], abs=0.005)


def test_overrides_are_applied(tmp_path, capsys):
    target = tmp_path / "hemi.csv"
    code, _, _ = run(
        capsys,
        "thesis",
        "hemi-ellipsoid",
        "--set",
        "lam=0.30",
        "--set",
        "dt=0.25",
        "-o",
        str(target),
    )
    assert code == 0
    _, rows = read_csv(target)
    assert rows[1][0] == 0.25


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["thesis", "card", "--set", "nope=1"], "dtau"),
        (["thesis", "hemi-ellipsoid", "--set", "bogus=2"], "t_end"),
        (["thesis", "hemi-ellipsoid", "--set", "lam=0"], "lam"),
        (["thesis", "hemi-ellipsoid", "--set", "dt=-1"], "dt"),
        (["thesis", "hemi-ellipsoid", "--set", "z0=6"], "z0"),
        (["thesis", "hemi-ellipsoid", "--set", "lam"], "NAME=VALUE"),
        (["thesis", "card", "--set", "v=fast"], "a number"),
        (["thesis", "card", "--set", "max_steps=2.5"], "an integer"),
    ],
)
def test_errors_exit_2_with_one_line(argv, message, capsys):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert err.startswith("planner: error:")
    assert message in err


def test_unknown_set_name_lists_the_valid_ones(capsys):
    _, _, err = run(capsys, "thesis", "card", "--set", "nope=1")
    for name in ("y0", "mu", "fn", "mn_max", "v", "dtau", "stop_y"):
        assert f"'{name}'" in err


def test_csv_into_a_missing_folder_is_an_error_and_writes_nothing(tmp_path, capsys):
    code, _, err = run(capsys, "thesis", "card", "-o", str(tmp_path / "no" / "card.csv"))
    assert code == 2
    assert "-o=" in err
    assert not (tmp_path / "no").exists()


def test_python_dash_m_and_version():
    done = subprocess.run(
        [sys.executable, "-m", "planner", "--version"], capture_output=True, text=True, check=False
    )
    assert done.returncode == 0
    assert done.stdout.startswith("planner ")


def test_integral_float_for_an_integer_parameter(capsys):
    code, out, _ = run(capsys, "thesis", "card", "--set", "max_steps=1e5")
    assert code == 0
    assert "39 steps" in out


def test_a_closed_pipe_is_not_a_traceback():
    done = subprocess.run(
        f"{sys.executable} -m planner thesis card | head -n 2",
        shell=True,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.stdout.count("\n") == 2
    assert "Traceback" not in done.stderr


PNG = b"\x89PNG\r\n\x1a\n"


def test_simulate_card_writes_every_output(tmp_path, capsys):
    out = {k: tmp_path / f"card.{k}" for k in ("csv", "json", "png", "gif")}
    code, text, err = run(
        capsys,
        "simulate",
        "card",
        "-o",
        str(out["csv"]),
        "-o",
        str(out["json"]),
        "--plot",
        str(out["png"]),
        "--animate",
        str(out["gif"]),
    )
    assert code == 0
    for path in out.values():
        assert f"wrote {path}" in err
    assert "warning" not in err
    assert "77.2772 deg" in text  # docs/physics.md §4: the edge is reached after 77.277°
    assert out["png"].read_bytes().startswith(PNG)
    assert out["gif"].read_bytes().startswith(b"GIF8")
    header = out["csv"].read_text().splitlines()[0].split(",")
    assert header[:6] == ["t_s", "theta_deg", "x1_m", "y1_m", "x2_m", "y2_m"]


def test_simulate_card_overrides_and_thesis_mode(capsys):
    code, text, _ = run(capsys, "simulate", "card", "--set", "width=1", "--set", "height=1")
    assert code == 0
    assert "77.6506 deg" in text  # the large card turns until the fingers align
    code, text, _ = run(capsys, "simulate", "card", "--mode", "thesis", "--dt", "0.5")
    assert code == 0
    assert "thesis" in text


def test_simulate_hemi_ellipsoid(tmp_path, capsys):
    target = tmp_path / "hemi.csv"
    code, text, _ = run(capsys, "simulate", "hemi-ellipsoid", "-o", str(target))
    assert code == 0
    assert "contact reached z_stop" in text
    header = target.read_text().splitlines()[0].split(",")
    assert header[:4] == ["t_s", "x1_m", "y1_m", "z1_m"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "card", "--set", "mass=1"], "height"),
        (["simulate", "card", "--plot", "x.jpg"], "--plot"),
        (["simulate", "card", "--animate", "x.png"], "--animate"),
        (["simulate", "card", "--dt", "0", "--mode", "thesis"], "--dt"),
        (["simulate", "card", "--set", "y0=0.03"], "y0"),
        (["simulate", "hemi-ellipsoid", "--set", "z0=0.06"], "z0"),
        (["simulate", "hemi-ellipsoid", "--set", "support_mu=-1"], "support_mu"),
        (["figure", "9.9", "-o", "x.png"], "2.5"),
        (["figure", "4.1"], "-o/--output"),
    ],
)
def test_simulate_and_figure_errors(argv, message, capsys):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert message in err


def test_figure_by_name(tmp_path, capsys):
    code, text, _ = run(capsys, "figure", "--list")
    assert code == 0
    assert "4.4" in text
    target = tmp_path / "fig.png"
    code, _, _ = run(capsys, "figure", "2.5", "-o", str(target))
    assert code == 0
    assert target.read_bytes().startswith(PNG)


def test_plan_and_verify_a_card_goal(tmp_path, capsys):
    target = tmp_path / "plan.json"
    code, text, err = run(capsys, "plan", "card", "--goal", "theta=-60deg", "-o", str(target))
    assert code == 0
    assert f"wrote {target}" in err
    assert "warning" not in err
    assert "re-simulated" in text
    code, text, _ = run(capsys, "verify", str(target))
    assert code == 0
    assert "holds" in text
    # The objective as planned and re-simulated: the same to the knot sum's first-order error.
    line = next(li for li in text.splitlines() if "objective nrb" in li)
    planned, replayed = (
        float(line.split(": ")[1].split()[0]),
        float(line.split(", ")[1].split()[0]),
    )
    assert replayed == pytest.approx(planned, rel=0.01)
    # A plan file whose controls were tampered with no longer holds: exit status 1.
    import json

    doc = json.loads(target.read_text())
    doc["fingers"][0]["velocity"] = [[0.0, 0.0]] * len(doc["fingers"][0]["velocity"])
    tampered = tmp_path / "tampered.json"
    tampered.write_text(json.dumps(doc))
    code, text, _ = run(capsys, "verify", str(tampered))
    assert code == 1
    assert "FAILS" in text


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["plan", "card", "--goal", "theta=abc", "-o", "p.json"], "theta"),
        # an angle without its unit is never read as radians
        (["plan", "card", "--goal", "theta=-60", "-o", "p.json"], "'1.5deg'"),
        (
            [
                "plan",
                "hemi-ellipsoid",
                "--goal",
                "yaw=-30",
                "--goal",
                "heights=2cm",
                "-o",
                "p.json",
            ],
            "'1.5deg'",
        ),
        (
            ["plan", "card", "--goal", "theta=-60deg", "--goal", "contact1=5mm", "-o", "p.json"],
            "contact1",
        ),
        (
            [
                "plan",
                "card",
                "--goal",
                "contact1=0.1,0.2",
                "--goal",
                "theta=-1deg",
                "-o",
                "p.json",
            ],
            "contact2",
        ),
        (["plan", "card", "--goal", "speed=2", "-o", "p.json"], "contact1"),
        (["plan", "card", "--goal", "theta=-10deg", "--out", "p.txt"], "--out"),
        (["plan", "card", "--goal", "theta=-10deg", "-o", "p.txt"], "-o="),
        (["plan", "card", "--goal", "theta=-10deg", "--goal", "x=abc", "-o", "p.json"], "x"),
        (["plan", "card", "--goal", "theta=0deg", "--goal", "y=nanmm", "-o", "p.json"], "y"),
        (["plan", "card", "--goal", "theta=0deg", "--plot", "p.jpg", "-o", "p.json"], "--plot"),
        (
            ["plan", "card", "--goal", "theta=0deg", "--animate", "no/p.gif", "-o", "p.json"],
            "--animate",
        ),
        (["verify", "missing.json"], "readable"),
    ],
)
def test_plan_errors(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    assert message in err


def test_plan_a_card_translation_with_pictures(tmp_path, capsys):
    out = {k: tmp_path / f"plan.{k}" for k in ("json", "png", "gif")}
    code, text, err = run(
        capsys,
        *("plan", "card", "--goal", "theta=-30deg", "--goal", "x=2mm", "--goal", "y=-0.001"),
        *("--intervals", "10", "-o", str(out["json"])),
        *("--plot", str(out["png"]), "--animate", str(out["gif"])),
    )
    assert code == 0
    for path in out.values():
        assert f"wrote {path}" in err
    assert "11 knots" in text
    assert "final position" in text
    import json

    goal = json.loads(out["json"].read_text())["goal"]
    assert goal["position"] == pytest.approx([0.002, -0.001])
    assert out["png"].read_bytes().startswith(PNG)
    assert out["gif"].read_bytes().startswith(b"GIF8")


def test_goal_positions_in_metres_or_millimetres():
    from planner.cli import parse_goal

    theta, contacts, position = parse_goal(["theta=-90deg", "x=2mm", "y=-0.001"])
    assert theta == pytest.approx(-np.pi / 2)
    assert contacts is None
    assert position == pytest.approx([0.002, -0.001])
    assert parse_goal(["theta=0deg", "y=0.5mm"])[2] == pytest.approx([0.0, 0.0005])
    assert parse_goal(["theta=0deg"])[2] is None


def test_goals_take_units_on_every_quantity():
    from planner.cli import parse_goal, parse_hemi_goal

    theta, contacts, _ = parse_goal(
        ["theta=-0.5rad", "contact1=5mm,12mm", "contact2=-0.004, -1.2cm"]
    )
    assert theta == -0.5
    np.testing.assert_allclose(contacts, [[0.005, 0.012], [-0.004, -0.012]], rtol=1e-15)
    yaw, heights = parse_hemi_goal(["yaw=30deg", "heights=3cm,20mm,0.025"])
    assert yaw == pytest.approx(np.pi / 6)
    assert heights == pytest.approx([0.03, 0.02, 0.025])


def test_plan_and_verify_a_hemi_ellipsoid_goal(tmp_path, capsys):
    out = {k: tmp_path / f"hemi.{k}" for k in ("json", "png", "gif")}
    code, text, err = run(
        capsys,
        *("plan", "hemi-ellipsoid", "--goal", "yaw=-20deg", "--goal", "heights=2.5cm"),
        *("--intervals", "10", "-o", str(out["json"]), "--plot", str(out["png"])),
        *("--animate", str(out["gif"])),
    )
    assert code == 0
    assert "warning" not in err
    assert "re-simulated" in text
    assert out["png"].read_bytes().startswith(PNG)
    assert out["gif"].read_bytes().startswith(b"GIF8")
    import json

    doc = json.loads(out["json"].read_text())
    assert doc["goal"]["heights"] == pytest.approx([0.025] * 3)
    assert doc["goal"]["yaw"] == pytest.approx(np.radians(-20.0))
    code, text, _ = run(capsys, "verify", str(out["json"]))
    assert code == 0
    assert "holds" in text
    # Slower fingertips than planned do not reach the goal: the replay says so.
    for finger in doc["fingers"]:
        finger["velocity"] = (0.5 * np.asarray(finger["velocity"])).tolist()
    tampered = tmp_path / "tampered.json"
    tampered.write_text(json.dumps(doc))
    code, text, _ = run(capsys, "verify", str(tampered))
    assert code == 1
    assert "FAILS" in text


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--goal", "yaw=-20deg"], "heights"),
        (["--goal", "heights=0.02"], "yaw"),
        (["--goal", "yaw=-20deg", "--goal", "heights=0.02,abc"], "heights"),
        (["--goal", "yaw=-20deg", "--goal", "heights=0.049"], "heights_goal"),
        (["--goal", "tilt=3deg", "--goal", "heights=0.02"], "yaw"),
        (["--goal", "yaw=-2deg", "--goal", "heights=0.02", "--set", "mu=-1"], "mu"),
        (["--goal", "yaw=-2deg", "--goal", "heights=0.02", "--animate", "a.png"], "--animate"),
    ],
)
def test_hemi_plan_errors(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "plan", "hemi-ellipsoid", *argv, "-o", "p.json")
    assert code == 2
    assert out == ""
    assert message in err
    assert not (tmp_path / "p.json").exists()


def test_hemi_goal_heights_in_metres_or_centimetres():
    from planner.cli import parse_hemi_goal

    yaw, heights = parse_hemi_goal(["yaw=-0.5rad", "heights=3cm,0.02,2.5cm"])
    assert yaw == pytest.approx(-0.5)
    assert heights == pytest.approx([0.03, 0.02, 0.025])
