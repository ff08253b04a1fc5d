"""``planner plan GRASP_FILE --goal ...``: plan a grasp described in a TOML or JSON file.

Reached as ``planner plan grasp FILE`` and as ``planner plan FILE``, planar and spatial.
The goal names the object's final orientation (a spatial grasp's yaw) and position and some
fingers' final contact points or (spatial) heights; the others are free. Without
``-o/--output`` nothing is written.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

import numpy as np

from .cli_common import add_outputs, add_verbosity, deg, intervals_text, log, outputs, solver_line
from .exceptions import InputError, UnknownNameError

__all__ = ["add_plan_grasp_parser", "parse_grasp_goal"]


def add_plan_grasp_parser(which: Any) -> None:
    """Add ``plan grasp FILE`` (also reached as ``plan FILE``) to ``which``."""
    sub = which.add_parser(
        "grasp",
        help="a grasp file, planar or spatial (.toml or .json, docs/grasp-files.md); also: "
        "planner plan FILE",
    )
    add_verbosity(sub)
    sub.add_argument(
        "file",
        help="the grasp file, or a built-in grasp: three-finger-rectangle, pentagon-on-table, "
        "ellipsoid-on-table",
    )
    sub.add_argument(
        "--goal",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="theta=30deg (the object's final orientation, world frame, counter-clockwise; an "
        "angle needs its unit: deg or rad), x=2mm and y=-1mm (its final origin, world frame), "
        "contactK=X,Y (finger K's final contact point in the object frame, K from 1, e.g. "
        "contact2=5mm,-3mm; a length without a unit is in m); on a spatial grasp theta (or "
        "yaw) is the turn about the vertical, contactK=X,Y,Z a point on the surface and "
        "heightK=Z finger K's final contact height (object frame); fingers not named are free",
    )
    sub.add_argument(
        "--intervals",
        type=int,
        default=20,
        metavar="N",
        help="intervals of the motion (default 20)",
    )
    sub.add_argument(
        "--objective",
        choices=["nrb", "slip", "effort", "time"],
        default="nrb",
        help="what the plan minimises (default: the weighted NRB norm)",
    )
    sub.add_argument("--duration", metavar="TIME", help="length of the motion, e.g. 2s")
    sub.add_argument(
        "--max-speed",
        metavar="SPEED",
        help="largest fingertip speed, e.g. 12mm/s (default: "
        "3 times the file's fastest fingertip, or 20 mm/s)",
    )
    sub.add_argument("--spin", action="store_true", help="let the fingertips spin")
    sub.add_argument(
        "--margin",
        metavar="LENGTH",
        default="0.5mm",
        help="how far inside the object's edge the contacts stay (default 0.5mm)",
    )
    sub.add_argument(
        "--time-limit", metavar="TIME", default="60s", help="the plan's time budget (default 60s)"
    )
    add_outputs(sub, "write the plan (.json); without it nothing is written")
    sub.set_defaults(run=_run)


def parse_grasp_goal(pairs: Sequence[str], n_fingers: int, dim: int = 2) -> Any:
    """``["theta=30deg", "x=2mm", "contact2=5mm,-3mm"]`` → a :class:`planner.Goal` of a
    ``dim``-D grasp (``heightK=`` and three-coordinate contacts in 3D); a position given in
    one coordinate keeps the other where the grasp starts (``None`` here: the caller fills
    it)."""
    from .grasp_planner import Goal
    from .units import quantity

    theta: float | None = None
    position: dict[int, float] = {}
    contacts: dict[int, list[float]] = {}
    heights: dict[int, float] = {}
    names = ["theta", "x", "y", *(f"contact{k + 1}" for k in range(n_fingers))]
    if dim == 3:
        names += ["yaw", *(f"height{k + 1}" for k in range(n_fingers))]
    point = "X,Y" if dim == 2 else "X,Y,Z"
    for pair in pairs:
        name, sep, text = (part.strip() for part in pair.partition("="))
        if not sep:
            raise InputError("--goal", pair, "NAME=VALUE")
        if name in ("theta", "yaw") and name in names:
            theta = quantity(f"--goal {name}", text, "angle")
        elif name in ("x", "y"):
            position["xy".index(name)] = quantity(f"--goal {name}", text, "length")
        elif name.startswith("height") and name in names:
            heights[int(name[6:]) - 1] = quantity(f"--goal {name}", text, "length")
        elif name in names:
            parts = text.split(",")
            if len(parts) != dim:
                raise InputError(
                    f"--goal {name}", text, f"{point} in the object frame (m, or 5mm,3mm)"
                )
            contacts[int(name[7:]) - 1] = [
                quantity(f"--goal {name}", v.strip(), "length") for v in parts
            ]
        else:
            raise UnknownNameError("--goal", name, names)
    if theta is None and not position and not contacts and not heights:
        more = ", contactK=X,Y,Z or heightK=Z" if dim == 3 else " or contactK=X,Y"
        raise InputError("--goal", "nothing", f"theta=ANGLE, x=, y={more}")
    goal = Goal(rotation=theta, position=None, contacts=contacts or None, heights=heights or None)
    return goal, position


def _run(args: argparse.Namespace) -> int:
    from .cli_grasp import resolve_grasp_file
    from .cli_plan import (
        quiet_verify,
        save_plan,
        spatial_verification_text,
        verification_text,
    )
    from .grasp import PlanarGrasp
    from .grasp_file import load_grasp
    from .grasp_planner import Goal, Planner
    from .spatial_grasp_plan import SpatialGraspPlan
    from .units import quantity

    files = outputs(args, {".json": "json"})
    grasp, _ = load_grasp(resolve_grasp_file(args.file))
    spatial = not isinstance(grasp, PlanarGrasp)
    goal, position = parse_grasp_goal(args.goal, grasp.n_fingers, 3 if spatial else 2)
    if position:
        start = np.asarray(grasp.position[:2] if spatial else grasp.pose[:2], dtype=float)
        goal = Goal(
            goal.rotation,
            [position.get(0, start[0]), position.get(1, start[1])],
            goal.contacts,
            goal.heights,
        )
    duration = None if args.duration is None else quantity("--duration", args.duration, "time")
    speed = None if args.max_speed is None else quantity("--max-speed", args.max_speed, "speed")
    budget = quantity("--time-limit", args.time_limit, "time")
    margin = quantity("--margin", args.margin, "length")
    name = grasp.name or args.file
    log.info("planning %s over %s ...", name, intervals_text(args.intervals))
    planner = Planner(
        grasp,
        knots=args.intervals,
        objective=args.objective,
        max_speed=speed,
        allow_spin=args.spin,
        margin=margin,
        time_limit=budget,
    )
    plan = planner.plan(goal, duration=duration)
    save_plan(plan, files)
    check = quiet_verify(plan)
    if isinstance(plan, SpatialGraspPlan):
        heights = ", ".join(f"{z * 1e3:.3f}" for z in plan.contacts_body[-1, :, 2])
        print(
            f"Plan for {name}: yaw {deg(float(plan.yaw[-1]))}, origin at "
            f"({plan.position[-1, 0] * 1e3:.3f}, {plan.position[-1, 1] * 1e3:.3f}) mm, contact "
            f"heights {heights} mm in {plan.t[-1]:.3f} s over {intervals_text(plan.knots)}; "
            f"{solver_line(plan.solver)}"
        )
        print("  re-simulated: " + spatial_verification_text(plan, check))
        return 0
    print(
        f"Plan for {name}: theta {deg(float(plan.pose[-1, 2]))}, origin at "
        f"({plan.pose[-1, 0] * 1e3:.3f}, {plan.pose[-1, 1] * 1e3:.3f}) mm in {plan.t[-1]:.3f} s "
        f"over {intervals_text(plan.knots)}; {solver_line(plan.solver)}"
    )
    print("  re-simulated: " + verification_text(plan, check))
    return 0
