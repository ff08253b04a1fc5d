"""``planner simulate GRASP_FILE``: simulate a grasp described in a TOML or JSON file."""

from __future__ import annotations

import argparse
import re
from pathlib import Path
from typing import Any

from .cli_common import add_animation, deg, log, outputs, wrote

__all__ = [
    "add_grasp_parser",
    "grasp_file_index",
    "is_grasp_file_argument",
    "resolve_grasp_file",
]


def grasp_file_index(argv: list[str], problems: tuple[str, ...]) -> int | None:
    """Where ``planner [-q|-v] simulate|plan [-q|-v] X ...`` names a file rather than a built-in
    problem: the index of ``X``, else ``None``."""
    loudness = re.compile(r"^(-q+|-v+|--quiet|--verbose)$")
    words = [i for i, word in enumerate(argv) if not loudness.match(word)]
    if len(words) < 2 or argv[words[0]] not in ("simulate", "plan"):
        return None
    index = words[1]
    word = argv[index]
    return None if word in (*problems, "grasp") or word.startswith("-") else index


def is_grasp_file_argument(argv: list[str], problems: tuple[str, ...]) -> bool:
    """Whether ``planner simulate X ...`` names a file rather than a built-in problem."""
    return grasp_file_index(argv, problems) is not None


def add_grasp_parser(which: Any) -> None:
    """Add ``simulate grasp FILE`` (also reached as ``simulate FILE``) to ``which``."""
    from .cli_simulate import simulation_options

    sub = which.add_parser(
        "grasp",
        help="a grasp file (.toml or .json, docs/grasp-files.md); also: planner simulate FILE",
    )
    sub.add_argument(
        "file",
        help="the grasp file, or a built-in grasp: three-finger-rectangle, pentagon-on-table, "
        "hemi-ellipsoid-on-lifter, ellipsoid-on-table",
    )
    sub.add_argument(
        "--duration",
        help="length of the motion, e.g. 3s or 500ms (default: the file's [simulation] duration)",
    )
    simulation_options(sub, dt=0.01, what=None)
    add_animation(sub, "an animation (planar grasps)")
    sub.set_defaults(run=_run, set=[])


def _run(args: argparse.Namespace) -> int:
    from .cli_simulate import TRAJECTORY, check_pictures, euler_step
    from .exceptions import InputError
    from .grasp import PlanarGrasp
    from .grasp_file import load_grasp
    from .simulate_grasp import simulate_grasp
    from .units import quantity

    files = outputs(args, TRAJECTORY)
    check_pictures(args)
    grasp, settings = load_grasp(
        resolve_grasp_file(args.file)
    )  # its UnitWarnings: on stderr (cli.main)
    if not isinstance(grasp, PlanarGrasp) and args.animate:
        raise InputError("--animate", args.animate, "--plot for a spatial grasp (so far)")
    if args.duration is not None:
        duration = quantity("--duration", args.duration, "time")
    elif "duration" in settings:
        duration = settings["duration"]
    else:
        raise InputError(
            "duration", "missing", "--duration 3s, or duration in the file's [simulation] table"
        )
    dt = euler_step(args)
    log.info("simulating %s for %g s ...", grasp.name or args.file, duration)
    if not isinstance(grasp, PlanarGrasp):
        return _run_spatial(args, grasp, duration, dt, settings.get("stop_height"), files)
    traj = simulate_grasp(grasp, duration, mode=args.mode, dt=dt, on_grasp_loss="stop")
    x, y, _ = traj.pose[-1] * 1e3
    print(
        f"{grasp.name or args.file} ({args.mode}): rotation {deg(traj.rotation[-1], 4)} "
        f"(counter-clockwise positive) in {traj.t[-1]:.4f} s, {len(traj.t)} samples; "
        f"ended: {traj.termination}"
    )
    print(f"  object origin at ({x:.4f}, {y:.4f}) mm; largest residual {traj.max_residual():.2e}")
    for i, (cx, cy) in enumerate(traj.contacts_body[-1] * 1e3):
        print(f"  contact {i + 1} at ({cx:.4f}, {cy:.4f}) mm on the object")
    from .cli_simulate import write_planar_outputs

    write_planar_outputs(args, traj, files)
    return 0


def _run_spatial(
    args: argparse.Namespace, grasp: Any, duration: float, dt: float, stop: Any, files: Any
) -> int:
    from .simulate_spatial import simulate_spatial_grasp

    traj = simulate_spatial_grasp(
        grasp, duration, mode=args.mode, dt=dt, stop_height=stop, on_grasp_loss="stop"
    )
    x, y, z = traj.position[-1] * 1e3
    print(
        f"{grasp.name or args.file} ({args.mode}): yaw {deg(traj.yaw[-1], 4)} "
        f"(counter-clockwise seen from above) in {traj.t[-1]:.4f} s, {len(traj.t)} samples; "
        f"ended: {traj.termination}"
    )
    print(
        f"  object origin at ({x:.4f}, {y:.4f}, {z:.4f}) mm; largest residual "
        f"{traj.max_residual():.2e}; contacts within {traj.surface_gap.max() * 1e3:.1e} mm of "
        "the surface"
    )
    if traj.support_force.size:
        print(f"  support force {traj.support_force[-1]:.6g} N")
    for i, (cx, cy, cz) in enumerate(traj.contacts_body[-1] * 1e3):
        print(f"  contact {i + 1} at ({cx:.4f}, {cy:.4f}, {cz:.4f}) mm on the object")
    from .cli_simulate import write_trajectory

    write_trajectory(traj, files)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")  # files only: never open a window
        from .plotting import save_figure
        from .plotting_spatial import plot_spatial_summary

        wrote(save_figure(plot_spatial_summary(traj, grasp.solid), args.plot))
    return 0


def resolve_grasp_file(name: str) -> Path:
    """A grasp file's path: as given if it exists, else a built-in grasp of that name."""
    given = Path(name)
    if given.exists() or given.suffix:
        return given
    from . import problems

    builtin = Path(problems.__file__).parent / f"{name.replace('-', '_')}.toml"
    if builtin.is_file():
        return builtin
    from .exceptions import InputError

    names = sorted(p.stem.replace("_", "-") for p in builtin.parent.glob("*.toml"))
    raise InputError(
        "grasp file", name, "an existing file, or a built-in grasp: " + ", ".join(names)
    )
