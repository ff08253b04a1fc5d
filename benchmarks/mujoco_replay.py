"""MuJoCo replay against plan for every plan the test suite makes, and the card's cone check.

    python benchmarks/mujoco_replay.py

writes ``benchmarks/results/mujoco_replay.{csv,md}``: for each plan (card rotation goals −10°
to −75°, card contact, translation, spin and force-bound goals, hemi-ellipsoid goals) the
replayed final rotation against the plan's and the goal, our own re-simulation's against the
goal, the worst deviation along the way, the contacts' deviation, the limit-surface gauges
and the run time; the hemi-ellipsoid's −20° plan again at larger fingertip radii (what the
fingertip's size does); and the thesis' card under force-direction control with MuJoCo's
elliptic and pyramidal cones against the exact path (MODEL.md §4).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import RESULTS, stamp

from planner.bench.report import markdown_table, write_table_csv
from planner.io import atomic_write_text
from planner.mujoco_hemi import HEMI_FINGERTIP_RADIUS, replay_hemi_plan_in_mujoco
from planner.mujoco_replay import MujocoSettings, replay_plan_in_mujoco, run_card_in_mujoco
from planner.planning import CardPlanner
from planner.spatial import simulate_hemi_ellipsoid
from planner.spatial_planning import HemiEllipsoidPlanner

HEADER = [
    "plan",
    "kind",
    "knots",
    "duration_s",
    "goal_deg",
    "plan_final_deg",
    "mujoco_final_deg",
    "mujoco_minus_plan_deg",
    "mujoco_minus_goal_deg",
    "resim_minus_goal_deg",
    "worst_deviation_deg",
    "worst_contact_deviation_mm",
    "final_height_error_mm",
    "fingertip_gauge_min",
    "fingertip_gauge_max",
    "lifter_gauge_sliding_min",
    "lifter_gauge_sticking_max",
    "support_force_rel_error_max",
    "penetration_um",
    "fingertip_radius_mm",
    "mujoco_s",
]


def card_plans() -> list[tuple[str, Callable[[], Any]]]:
    rotation = CardPlanner(knots=25)
    contact = CardPlanner(knots=25, contact_goal=True)
    out: list[tuple[str, Callable[[], Any]]] = [
        (f"card {d:g}°", lambda d=d: rotation.plan(np.radians(d)))
        for d in (-10.0, -40.0, -50.0, -60.0, -75.0)
    ]
    for d, goal in (
        (-10.0, [[0.002, 0.014], [-0.002, -0.014]]),
        (-30.0, [[0.003, 0.015], [-0.003, -0.015]]),
        (-45.0, [[0.004, 0.012], [-0.004, -0.012]]),
        (-60.0, [[0.006, 0.018], [-0.006, -0.018]]),
        (-75.0, [[0.006, 0.018], [-0.006, -0.018]]),
    ):
        out.append(
            (
                f"card {d:g}°, contacts {goal[0]}",
                lambda d=d, goal=goal: contact.plan(np.radians(d), goal, warm=False),
            )
        )
    out += [
        (
            "card 0°, contacts moved (effort)",
            lambda: CardPlanner(knots=25, contact_goal=True, objective="effort").plan(
                0.0, [[0.003, 0.018], [-0.003, -0.018]], duration=6.0
            ),
        ),
        (
            "card −40°, spinning fingertips",
            lambda: CardPlanner(knots=25, contact_goal=True, allow_spin=True).plan(
                np.radians(-40.0), [[0.0, 0.015], [0.0, -0.015]]
            ),
        ),
        (
            "card −30°, translation goal",
            lambda: CardPlanner(knots=25, translation_goal=True).plan(
                np.radians(-30.0), position=(0.002, -0.001)
            ),
        ),
        (
            "card −45°, f_n in [0.5, 2] N (slip)",
            lambda: CardPlanner(knots=25, objective="slip", fn_bounds=(0.5, 2.0)).plan(
                np.radians(-45.0)
            ),
        ),
    ]
    return out


def card_row(name: str, plan: Any) -> list[Any]:
    replay = replay_plan_in_mujoco(plan)
    check = plan.verify()
    goal = float(plan.goal.get("theta", plan.pose[-1, 2]))
    g = replay.gauge[1:]
    return [
        name,
        "card",
        plan.knots,
        float(plan.t[-1]),
        np.degrees(goal),
        np.degrees(plan.pose[-1, 2]),
        np.degrees(replay.pose[-1, 2]),
        np.degrees(replay.pose[-1, 2] - plan.pose[-1, 2]),
        np.degrees(replay.pose[-1, 2] - goal),
        np.degrees(check.rotation_error),
        np.degrees(replay.worst_rotation_deviation),
        replay.worst_contact_deviation * 1e3,
        float("nan"),
        float(np.nanmin(g)),
        float(np.nanmax(g)),
        float("nan"),
        float("nan"),
        float("nan"),
        replay.penetration * 1e6,
        MujocoSettings().fingertip_radius * 1e3,
        replay.seconds,
    ]


def hemi_row(name: str, plan: Any, radius: float | None = None, resim: bool = True) -> list[Any]:
    replay = replay_hemi_plan_in_mujoco(plan, fingertip_radius=radius)
    resim_error = float("nan")
    if resim:
        check = plan.verify()
        resim_error = check.yaw_error
    problem, setup = plan.problem_and_setup()
    lam_b = 2.0 * (setup.support_radius or problem.a) / 3.0
    w = plan.support_wrench
    planned = np.sqrt(w[:, 0] ** 2 + w[:, 1] ** 2 + (w[:, 2] / lam_b) ** 2) / (
        setup.support_mu * plan.support_force
    )
    sliding, sticking = planned > 0.999, planned < 0.5
    goal = float(plan.goal["yaw"])
    return [
        name,
        "hemi-ellipsoid",
        plan.knots,
        float(plan.t[-1]),
        np.degrees(goal),
        np.degrees(plan.pose[-1, 2]),
        np.degrees(replay.pose[-1, 2]),
        np.degrees(replay.pose[-1, 2] - plan.pose[-1, 2]),
        np.degrees(replay.pose[-1, 2] - goal),
        np.degrees(resim_error),
        np.degrees(replay.worst_yaw_deviation),
        replay.worst_contact_deviation * 1e3,
        replay.height_error * 1e3,
        float(np.nanmin(replay.gauge)),
        float(np.nanmax(replay.gauge)),
        float(np.min(replay.support_gauge[sliding])) if sliding.any() else float("nan"),
        float(np.max(replay.support_gauge[sticking])) if sticking.any() else float("nan"),
        float(np.max(np.abs(replay.support_force / plan.support_force - 1.0))),
        replay.penetration * 1e6,
        replay.fingertip_radius * 1e3,
        replay.seconds,
    ]


def hemi_plans() -> list[tuple[str, Callable[[], Any]]]:
    planner = HemiEllipsoidPlanner(knots=25)

    def thesis_end() -> Any:
        tr = simulate_hemi_ellipsoid()
        q = tr.quaternion[-1]
        yaw = 2.0 * np.arctan2(q[3], q[0])
        return planner.plan(yaw, tr.heights[-1], duration=float(tr.t[-1]), warm=False, verify=False)

    return [
        ("hemi: the thesis' end state", thesis_end),
        ("hemi −20°, z 25 mm", lambda: planner.plan(np.radians(-20.0), 0.025, verify=False)),
        ("hemi −22°, z 25 mm", lambda: planner.plan(np.radians(-22.0), 0.025, verify=False)),
        (
            "hemi −30°, z (30, 20, 25) mm",
            lambda: planner.plan(np.radians(-30.0), [0.03, 0.02, 0.025], verify=False),
        ),
    ]


def cone_rows() -> list[list[Any]]:
    rows = []
    for cone in ("elliptic", "pyramidal"):
        t0 = time.perf_counter()
        run = run_card_in_mujoco(None, MujocoSettings(cone=cone), duration=6.5, samples=200)
        seconds = time.perf_counter() - t0
        deviation = np.degrees(np.abs(run.rotation - run.exact_rotation()))
        moving = run.t > 0.2
        gauge = run.limit_surface_gauge()[moving]
        rows.append(
            [
                cone,
                np.degrees(run.rotation[-1]),
                float(deviation.max()),
                float(np.nanmin(gauge)),
                float(np.nanmax(gauge)),
                seconds,
            ]
        )
    return rows


def _f(x: Any, spec: str) -> str:
    if isinstance(x, float) and not np.isfinite(x):
        return "–"
    return format(x, spec)


def main() -> None:
    rows: list[list[Any]] = []
    for name, make in card_plans():
        print(name, flush=True)
        rows.append(card_row(name, make()))
    hemi = hemi_plans()
    minus20 = None
    for name, make in hemi:
        print(name, flush=True)
        plan = make()
        if "−20°" in name:
            minus20 = plan
        rows.append(hemi_row(name, plan))
    radius_rows = []
    assert minus20 is not None
    for radius in (0.25e-3, 0.5e-3, 1e-3):
        print("radius", radius, flush=True)
        radius_rows.append(hemi_row("hemi −20°, z 25 mm", minus20, radius, resim=False))
    cones = cone_rows()
    RESULTS.mkdir(parents=True, exist_ok=True)
    nan = float("nan")
    cone_csv = [
        [
            f"card force-direction, {c[0]} cone",
            "card-force-direction",
            0,
            6.5,
            nan,
            nan,
            c[1],
            nan,
            nan,
            nan,
            c[2],
            nan,
            nan,
            c[3],
            c[4],
            nan,
            nan,
            nan,
            nan,
            2.0,
            c[5],
        ]
        for c in cones
    ]
    write_table_csv(RESULTS / "mujoco_replay.csv", HEADER, rows + radius_rows + cone_csv)
    lines = [
        "# MuJoCo replay against plan",
        "",
        stamp(("mujoco",)),
        "",
        "Every plan the test suite makes, replayed in MuJoCo (`planner.mujoco_replay`,",
        "`planner.mujoco_hemi`): elliptic cone, `condim=4`, torsional coefficient `μλ`, step",
        "10 µs, contact time constant 0.5 ms, `impratio` 100 (card) or 1000 (hemi-ellipsoid),",
        "Newton tolerance 1e-12. Rotation:",
        "the card's θ or the hemi-ellipsoid's yaw [°], counter-clockwise. *MuJoCo − plan*: final",
        "rotation; *re-sim − goal*: our own converged re-simulation of the same controls",
        "(`verify`); *worst*: largest |MuJoCo − plan| rotation over the knots; *contacts*: largest",
        "distance of a replayed contact from the plan's on the object [mm]; *gauge*: each",
        "fingertip's `sqrt(|f|² + (m/λ)²)/(μ f_n)` (1: on the limit surface, sliding), at the",
        "knots (card) or mid-interval (hemi-ellipsoid); *lifter*: the lifter's gauge where the",
        "plan has it sliding (min) and sticking (max); *F_b*: largest relative error of the",
        "lifter's normal force against the plan's. Run time is MuJoCo's alone, on this machine.",
        "",
    ]
    table = []
    for r in rows + radius_rows:
        table.append(
            [
                r[0],
                str(r[2]),
                _f(r[3], ".2f"),
                _f(r[4], ".2f"),
                _f(r[7], "+.4f"),
                _f(r[9], ".1e"),
                _f(r[10], ".4f"),
                _f(r[11], ".4f"),
                f"{_f(r[13], '.4f')}..{_f(r[14], '.4f')}",
                f"{_f(r[15], '.4f')} / {_f(r[16], '.4f')}",
                _f(r[17], ".3f"),
                _f(r[18], ".0f"),
                _f(r[19], ".2f"),
                _f(r[20], ".1f"),
            ]
        )
    lines += markdown_table(
        [
            "plan",
            "N",
            "T [s]",
            "goal [°]",
            "MuJoCo − plan [°]",
            "re-sim − goal [°]",
            "worst [°]",
            "contacts [mm]",
            "fingertip gauge",
            "lifter gauge slide / stick",
            "F_b rel. err.",
            "sink [µm]",
            "tip r [mm]",
            "MuJoCo [s]",
        ],
        table,
    )
    lines += [
        "",
        "The spinning-fingertips plan turns the card rigidly with its fingertips (nothing",
        "slides, so its gauges sit inside the limit surface, as they must). The −30° contact-goal",
        "plan's contacts come out 0.26 mm off the plan's, beyond the plans' own 0.2 mm, with the",
        "rotation within 0.001°: `planner replay` reports it as a disagreement.",
        "",
        "The last three rows replay the hemi-ellipsoid's −20° plan with larger fingertips: the",
        "model's fingertip is a point, MuJoCo's a sphere (default r = "
        f"{HEMI_FINGERTIP_RADIUS * 1e3:g} mm), whose",
        "slip differs from the point's by `r ṅ`, a relative error of order r/ρ (ρ, the",
        "surface's radius of curvature, 1.8 to 8.3 cm): the replay's yaw error grows linearly",
        "with r (about −0.83°/mm on this 20° turn: 4.2% of the turn per mm, r/ρ with ρ ≈ 2.4",
        "cm), on top of about +0.08° that does not depend on r.",
        "The hemi-ellipsoid's contacts use `impratio` 1000 (at 100 a fingertip whose slip is",
        "mostly spin sat at 0.95 of its limit surface), 5 g fingertips (the sink under f_n",
        "scales with f_n/mass: 6 µm) and targets refreshed every step (refreshed every 0.1 ms",
        "the fingertips chattered and pressed 1% short).",
        "",
        "## The card under force-direction control: elliptic against pyramidal cone",
        "",
        "The thesis' card (MODEL.md §4) run 6.5 s in MuJoCo with each cone; deviation from the",
        "exact path θ(Y) over the run, and the fingertip gauges after the first 0.2 s.",
        "",
    ]
    lines += markdown_table(
        ["cone", "θ at 6.5 s [°]", "max |θ − exact| [°]", "gauge min", "gauge max", "run [s]"],
        [
            [c[0], f"{c[1]:.3f}", f"{c[2]:.4f}", f"{c[3]:.4f}", f"{c[4]:.4f}", f"{c[5]:.1f}"]
            for c in cones
        ],
    )
    lines.append("")
    atomic_write_text(RESULTS / "mujoco_replay.md", "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
