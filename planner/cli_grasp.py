"""``planner simulate GRASP_FILE``: simulate a grasp described in a TOML or JSON file."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["add_grasp_parser", "is_grasp_file_argument"]


def is_grasp_file_argument(argv: list[str], problems: tuple[str, ...]) -> bool:
    """Whether ``planner simulate X ...`` names a file rather than a built-in problem."""
    return (
        len(argv) >= 2
        and argv[0] == "simulate"
        and argv[1] not in (*problems, "grasp")
        and not argv[1].startswith("-")
    )


def add_grasp_parser(which: Any) -> None:
    """Add ``simulate grasp FILE`` (also reached as ``simulate FILE``) to ``which``."""
    sub = which.add_parser(
        "grasp",
        help="a grasp file (.toml or .json, docs/grasp-files.md); also: planner simulate FILE",
    )
    sub.add_argument(
        "file",
        help="the grasp file, or a built-in grasp: three-finger-rectangle, pentagon-on-table, "
        "hemi-ellipsoid-on-lifter",
    )
    sub.add_argument(
        "--duration",
        help="length of the motion, e.g. 3s or 500ms (default: the file's [simulation] duration)",
    )
    sub.add_argument(
        "--mode",
        choices=["converged", "thesis"],
        default="converged",
        help="adaptive error-controlled integration, or the thesis' explicit Euler",
    )
    sub.add_argument("--dt", type=float, default=0.01, help="Euler step in s (thesis mode)")
    sub.add_argument("--csv", metavar="FILE", help="write the trajectory as CSV")
    sub.add_argument("--json", metavar="FILE", help="write the trajectory as JSON (planar)")
    sub.add_argument(
        "--plot", metavar="FILE", help="write a summary figure (planar; .png/.pdf/.svg)"
    )
    sub.add_argument("--animate", metavar="FILE", help="write an animation (planar; .gif)")
    sub.set_defaults(run=_run, set=[])


def _run(args: argparse.Namespace) -> int:
    from .cli import _check_outputs
    from .exceptions import InputError, UnitWarning
    from .grasp import PlanarGrasp
    from .grasp_file import load_grasp
    from .simulate_grasp import simulate_grasp
    from .units import quantity

    _check_outputs(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UnitWarning)
        grasp, settings = load_grasp(_resolve(args.file))
    for warning in caught:
        print(f"planner: warning: {warning.message}", file=sys.stderr)
    if not isinstance(grasp, PlanarGrasp):
        for option in ("json", "animate"):
            if getattr(args, option):
                raise InputError(
                    f"--{option}",
                    getattr(args, option),
                    "--csv or --plot for a spatial grasp (so far)",
                )
    if args.duration is not None:
        duration = quantity("--duration", args.duration, "time")
    elif "duration" in settings:
        duration = settings["duration"]
    else:
        raise InputError(
            "duration", "missing", "--duration 3s, or duration in the file's [simulation] table"
        )
    if not np.isfinite(args.dt) or args.dt <= 0:
        raise InputError("--dt", args.dt, "a step > 0 in s")
    print(f"simulating {grasp.name or args.file} for {duration:g} s ...", file=sys.stderr)
    if not isinstance(grasp, PlanarGrasp):
        return _run_spatial(args, grasp, duration, settings.get("stop_height"))
    traj = simulate_grasp(grasp, duration, mode=args.mode, dt=args.dt)
    x, y, _ = traj.pose[-1] * 1e3
    print(
        f"{grasp.name or args.file} ({args.mode}): rotation {np.degrees(traj.rotation[-1]):+.4f} "
        f"deg (counter-clockwise positive) in {traj.t[-1]:.4f} s, {len(traj.t)} samples; "
        f"ended: {traj.termination}"
    )
    print(f"  object origin at ({x:.4f}, {y:.4f}) mm; largest residual {traj.max_residual():.2e}")
    for i, (cx, cy) in enumerate(traj.contacts_body[-1] * 1e3):
        print(f"  contact {i + 1} at ({cx:.4f}, {cy:.4f}) mm on the object")
    _write(args, traj)
    return 0


def _run_spatial(args: argparse.Namespace, grasp: Any, duration: float, stop: Any) -> int:
    from .simulate_spatial import simulate_spatial_grasp

    traj = simulate_spatial_grasp(grasp, duration, mode=args.mode, dt=args.dt, stop_height=stop)
    x, y, z = traj.position[-1] * 1e3
    print(
        f"{grasp.name or args.file} ({args.mode}): yaw {np.degrees(traj.yaw[-1]):+.4f} deg "
        f"(counter-clockwise seen from above) in {traj.t[-1]:.4f} s, {len(traj.t)} samples; "
        f"ended: {traj.termination}"
    )
    print(
        f"  object origin at ({x:.4f}, {y:.4f}, {z:.4f}) mm; largest residual "
        f"{traj.max_residual():.2e}; contacts within {traj.surface_gap.max():.1e} m of the surface"
    )
    if traj.support_force.size:
        print(f"  support force {traj.support_force[-1]:.6g} N")
    for i, (cx, cy, cz) in enumerate(traj.contacts_body[-1] * 1e3):
        print(f"  contact {i + 1} at ({cx:.4f}, {cy:.4f}, {cz:.4f}) mm on the object")
    if args.csv:
        print(f"wrote {traj.to_csv(args.csv)}", file=sys.stderr)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")  # files only: never open a window
        from .plotting import save_figure
        from .plotting_spatial import plot_spatial_summary

        print(
            f"wrote {save_figure(plot_spatial_summary(traj, grasp.solid), args.plot)}",
            file=sys.stderr,
        )
    return 0


def _resolve(name: str) -> Path:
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


def _write(args: argparse.Namespace, traj: Any) -> None:
    written = []
    if args.csv:
        written.append(traj.to_csv(args.csv))
    if args.json:
        written.append(traj.to_json(args.json))
    if args.plot or args.animate:
        import matplotlib

        matplotlib.use("Agg")  # files only: never open a window
    if args.plot:
        from .plotting import plot_summary, save_figure

        written.append(save_figure(plot_summary(traj), args.plot))
    if args.animate:
        from .plotting import animate_planar

        print("rendering the animation ...", file=sys.stderr)
        written.append(animate_planar(traj, args.animate))
    for path in written:
        print(f"wrote {path}", file=sys.stderr)
