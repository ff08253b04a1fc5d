"""``planner replay PLAN`` (in MuJoCo) and ``planner export-mjcf PLAN``."""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from .cli_common import (
    GIF,
    add_animation,
    add_outputs,
    add_plot,
    add_verbosity,
    check_file,
    deg,
    log,
    outputs,
    spelling,
    wrote,
)
from .io import write_csv

__all__ = ["REPLAY_CONTACT_TOL", "REPLAY_ROTATION_TOL_DEG", "add_replay_parsers"]

#: Agreement the replay command asks of MuJoCo: the issue's 0.5° on the final rotation and the
#: plans' own 0.2 mm on the contacts (hemi-ellipsoid: of the contact's place on the object).
REPLAY_ROTATION_TOL_DEG = 0.5
REPLAY_CONTACT_TOL = 0.2e-3  # [m]


def add_replay_parsers(commands: Any) -> None:
    replay = commands.add_parser(
        "replay",
        help="replay a plan (card or hemi-ellipsoid) in MuJoCo (extra planner[mujoco]); "
        "exit 0 if it holds",
    )
    add_verbosity(replay)
    replay.add_argument("file", help="a planner.plan/1 JSON file")
    add_outputs(replay, "write the replay at the plan's knots (.csv)", old={"--out": None})
    add_plot(replay, "the plan against the replay")
    add_animation(replay, "an offscreen rendering, a frame per knot", old="--video")
    replay.set_defaults(run=_run_replay)
    export = commands.add_parser("export-mjcf", help="write a plan's MuJoCo model (MJCF)")
    add_verbosity(export)
    export.add_argument("file", help="a planner.plan/1 JSON file (card or hemi-ellipsoid)")
    add_outputs(export, "the model file to write (.xml); without it, the model goes to stdout")
    export.add_argument("model", nargs="?", help=argparse.SUPPRESS)  # the old spelling
    export.set_defaults(run=_run_export_mjcf)


def _run_replay(args: argparse.Namespace) -> int:
    from .exceptions import InputError
    from .plan import load_plan
    from .spatial_grasp_plan import SpatialGraspPlan
    from .spatial_plan import SpatialPlan

    files = outputs(args, {".csv": "csv"})
    check_file(args.plot, "--plot", {".png": "png", ".pdf": "pdf", ".svg": "svg"})
    check_file(args.animate, spelling(args, "animate", "--animate"), GIF)
    if args.animate:
        from .mujoco_render import choose_gl

        choose_gl()  # before MuJoCo is imported: it picks its OpenGL context then
    from .mujoco_replay import replay_plan_in_mujoco

    plan = load_plan(args.file)
    if isinstance(plan, SpatialGraspPlan):
        raise InputError(
            "file",
            args.file,
            "a planar or hemi-ellipsoid plan (a spatial grasp's plan is checked by planner "
            "verify; its MuJoCo replay is not built yet)",
        )
    log.info("replaying %s in MuJoCo ...", args.file)
    replay = replay_plan_in_mujoco(plan)
    hemi = isinstance(plan, SpatialPlan)
    if hemi:
        holds = (
            np.degrees(replay.yaw_error) < REPLAY_ROTATION_TOL_DEG
            and replay.worst_contact_deviation < REPLAY_CONTACT_TOL
        )
        print(
            f"{args.file}: MuJoCo {'agrees' if holds else 'DISAGREES'}: final yaw "
            f"{deg(replay.pose[-1, 2])} (plan {deg(plan.pose[-1, 2])}, off by "
            f"{deg(replay.yaw_error, signed=False)}; worst along the way "
            f"{deg(replay.worst_yaw_deviation, signed=False)}), contacts off the plan by up "
            f"to {replay.worst_contact_deviation * 1e3:.3f} mm (final heights off the goal by "
            f"{replay.height_error * 1e3:.3f} mm), limit-surface gauges of the fingertips "
            f"{np.nanmin(replay.gauge):.3f}..{np.nanmax(replay.gauge):.3f}, fingertips sank "
            f"{replay.penetration * 1e3:.3f} mm (fingertip radius "
            f"{replay.fingertip_radius * 1e3:.2f} mm)"
        )
    else:
        holds = (
            np.degrees(replay.rotation_error) < REPLAY_ROTATION_TOL_DEG
            and replay.worst_contact_deviation < REPLAY_CONTACT_TOL
        )
        print(
            f"{args.file}: MuJoCo {'agrees' if holds else 'DISAGREES'}: final rotation "
            f"{deg(replay.pose[-1, 2])} (plan {deg(plan.pose[-1, 2])}, off by "
            f"{deg(replay.rotation_error, signed=False)}; worst along the way "
            f"{deg(replay.worst_rotation_deviation, signed=False)}), contacts off the plan by "
            f"up to {replay.worst_contact_deviation * 1e3:.3f} mm, fingertips sank "
            f"{replay.penetration * 1e3:.3f} mm"
        )
    for path, _ in files:
        columns = _hemi_replay_columns if hemi else _card_replay_columns
        header, cols = columns(plan, replay)
        wrote(write_csv(path, header, np.nan_to_num(np.stack(cols, 1), nan=-1.0)))
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")  # files only: never open a window
        from .plotting import plot_hemi_replay, plot_replay, save_figure

        if isinstance(plan, SpatialPlan):
            wrote(save_figure(plot_hemi_replay(plan, replay), args.plot))
        else:
            wrote(save_figure(plot_replay(plan, replay), args.plot))
    if args.animate:
        from .mujoco_render import render_replay

        wrote(render_replay(plan, replay, args.animate))
    return 0 if holds else 1


def _card_replay_columns(plan: Any, replay: Any) -> tuple[list[str], list[Any]]:
    n = plan.velocity.shape[1]
    header = ["t_s", "theta_plan_rad", "theta_replay_rad", "x_replay_m", "y_replay_m"]
    header += [f"{a}{i + 1}_{w}_m" for i in range(n) for w in ("plan", "replay") for a in "xy"]
    header += [f"gauge{i + 1}" for i in range(n)]
    cols = [plan.t, plan.pose[:, 2], replay.pose[:, 2], replay.pose[:, 0], replay.pose[:, 1]]
    for i in range(n):
        for source in (plan.contacts_body, replay.contacts_body):
            cols += [source[:, i, 0], source[:, i, 1]]
    cols += [replay.gauge[:, i] for i in range(n)]
    return header, cols


def _hemi_replay_columns(plan: Any, replay: Any) -> tuple[list[str], list[Any]]:
    """At the knots: yaw [rad], base height [m], contact heights [m] and azimuths [rad], plan
    and replay; then the mid-interval gauges and forces of the interval each knot starts
    (NaN, written -1, at the last knot)."""
    n = plan.velocity.shape[1]

    def padded(x: Any) -> Any:
        return np.concatenate([x, [np.nan]])

    header = ["t_s", "yaw_plan_rad", "yaw_replay_rad", "x_replay_m", "y_replay_m"]
    header += ["base_plan_m", "base_replay_m"]
    cols = [
        plan.t,
        plan.pose[:, 2],
        replay.pose[:, 2],
        replay.pose[:, 0],
        replay.pose[:, 1],
        plan.base_height,
        replay.base_height,
    ]
    for i in range(n):
        header += [f"z{i + 1}_plan_m", f"z{i + 1}_replay_m"]
        header += [f"psi{i + 1}_plan_rad", f"psi{i + 1}_replay_rad"]
        cols += [plan.heights[:, i], replay.heights[:, i]]
        cols += [plan.azimuths[:, i], replay.azimuths[:, i]]
    for i in range(n):
        header += [f"gauge{i + 1}", f"fn{i + 1}_N"]
        cols += [padded(replay.gauge[:, i]), padded(replay.normal_force[:, i])]
    header += ["support_gauge", "support_force_plan_N", "support_force_replay_N"]
    cols += [
        padded(replay.support_gauge),
        padded(plan.support_force),
        padded(replay.support_force),
    ]
    return header, cols


def _run_export_mjcf(args: argparse.Namespace) -> int:
    from .exceptions import InputError
    from .io import atomic_write_text
    from .mujoco_replay import plan_mjcf
    from .plan import load_plan
    from .spatial_grasp_plan import SpatialGraspPlan

    if args.model:  # the old spelling, planner export-mjcf PLAN MODEL
        args.outputs = [*args.outputs, (args.model, None, "MODEL")]
        args._deprecated = [
            *getattr(args, "_deprecated", []),
            "export-mjcf PLAN MODEL is deprecated and goes in the next release: use "
            "export-mjcf PLAN -o MODEL.xml",
        ]
    files = outputs(args, {".xml": "xml"})
    plan = load_plan(args.file)
    if isinstance(plan, SpatialGraspPlan):
        raise InputError(
            "file",
            args.file,
            "a planar or hemi-ellipsoid plan (a spatial grasp's MJCF export is not built yet)",
        )
    model = plan_mjcf(plan)
    for path, _ in files:
        wrote(atomic_write_text(path, model))
    if not files:
        sys.stdout.write(model if model.endswith("\n") else model + "\n")
    return 0
