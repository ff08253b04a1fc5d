"""``planner plan card|hemi-ellipsoid`` and ``planner verify PLAN`` (grasp files:
:mod:`planner.cli_plan_grasp`).

Without ``-o/--output`` a plan is made, verified and reported, and nothing is written (a
dry run). ``--intervals N`` is the number of intervals (``N + 1`` knots).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

import numpy as np

from .cli_common import (
    add_animation,
    add_outputs,
    add_plot,
    add_verbosity,
    deg,
    deprecated,
    intervals_text,
    log,
    outputs,
    solver_line,
    wrote,
)
from .cli_params import card_parameters, epilog, hemi_parameters, parse_settings
from .exceptions import InputError, UnknownNameError

__all__ = [
    "add_plan_parsers",
    "add_verify_parser",
    "parse_goal",
    "parse_hemi_goal",
    "quiet_verify",
    "save_plan",
    "verification_text",
]

PLAN = {".json": "json"}


def add_plan_parsers(commands: Any) -> None:
    from .cli_simulate import add_set

    plan = commands.add_parser("plan", help="plan fingertip motions that reach a goal")
    add_verbosity(plan)
    which = plan.add_subparsers(title="problems", metavar="PROBLEM", required=True)
    sub = which.add_parser(
        "card", help="the thesis' card (SI)", epilog_factory=lambda: epilog(card_parameters())
    )
    sub.add_argument(
        "--goal",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="theta=-60deg (counter-clockwise positive; an angle needs its unit: deg or rad), "
        "contact1=X,Y, contact2=X,Y (card frame: 5mm,12mm, or 0.005,0.012 in m), x=2mm and "
        "y=-1mm (the card's final centre, world frame; a length without a unit is in m)",
    )
    _plan_options(sub, "nrb", ["nrb", "slip", "time", "effort"], "the weighted NRB norm")
    add_set(sub, "a card parameter")
    sub.set_defaults(run=_run_plan_card)
    sub = which.add_parser(
        "hemi-ellipsoid",
        help="the thesis' hemi-ellipsoid on its lifter (SI)",
        epilog_factory=lambda: epilog(hemi_parameters()),
    )
    sub.add_argument(
        "--goal",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="yaw=-30deg (the object's final turn about the vertical, counter-clockwise seen "
        "from above; an angle needs its unit: deg or rad), heights=2cm or "
        "heights=3cm,2cm,2.5cm (the contacts' final heights on the surface; without a unit, m)",
    )
    _plan_options(sub, "effort", ["effort", "nrb", "slip", "time"], "effort")
    add_set(sub, "a problem or setup parameter")
    sub.set_defaults(run=_run_plan_hemi)
    from .cli_plan_grasp import add_plan_grasp_parser

    add_plan_grasp_parser(which)


def _plan_options(
    sub: argparse.ArgumentParser, default: str, objectives: list[str], what: str
) -> None:
    add_verbosity(sub)
    sub.add_argument(
        "--intervals",
        type=int,
        default=25,
        metavar="N",
        help="number of intervals of the motion (N + 1 knots; default 25)",
    )
    deprecated(sub, "--knots", "intervals", "--intervals N (it counted intervals)", type=int)
    sub.add_argument(
        "--objective",
        choices=objectives,
        default=default,
        help=f"what the plan minimises (default: {what})",
    )
    sub.add_argument("--duration", metavar="TIME", help="length of the motion, e.g. 6s")
    sub.add_argument("--spin", action="store_true", help="let the fingertips spin")
    add_outputs(sub, "write the plan (.json); without it nothing is written", old={"--out": None})
    add_plot(sub, "a figure of the plan")
    add_animation(sub, "an animation of the plan")


def add_verify_parser(commands: Any) -> None:
    verify = commands.add_parser("verify", help="re-simulate a plan file; exit 0 if it holds")
    add_verbosity(verify)
    verify.add_argument("file", help="a planner.plan/1 JSON file")
    verify.set_defaults(run=_run_verify)


def _duration(args: argparse.Namespace) -> float | None:
    from .units import quantity

    return None if args.duration is None else quantity("--duration", args.duration, "time")


def parse_goal(pairs: Sequence[str]) -> tuple[float, Any, Any]:
    """``["theta=-60deg", "contact1=0.004,0.012", "x=2mm", ...]`` → (θ [rad], contacts or
    None, position or None).

    ``x`` and ``y`` are the card centre's final position in the world [m] (``mm`` suffix:
    millimetres); given one, the other stays where it starts (0).
    """
    theta: float | None = None
    contacts: dict[int, list[float]] = {}
    position: dict[int, float] = {}
    for pair in pairs:
        name, sep, text = pair.partition("=")
        name, text = name.strip(), text.strip()
        if not sep:
            raise InputError("--goal", pair, "NAME=VALUE")
        if name == "theta":
            theta = _number(name, text, "angle")
        elif name in ("x", "y"):
            position["xy".index(name)] = _number(name, text, "length")
        elif name in ("contact1", "contact2"):
            parts = text.split(",")
            if len(parts) != 2:
                raise InputError(f"--goal {name}", text, "X,Y in the card's frame (m, or 5mm,10mm)")
            xy = [_number(name, v.strip(), "length") for v in parts]
            contacts[int(name[-1]) - 1] = xy
        else:
            raise UnknownNameError("--goal", name, ["contact1", "contact2", "theta", "x", "y"])
    if theta is None:
        raise InputError("--goal", "no theta", "theta=ANGLE (e.g. theta=-60deg)")
    if contacts and len(contacts) != 2:
        raise InputError(
            "--goal",
            f"contact{next(iter(contacts)) + 1} only",
            "both contact1 and contact2, or neither",
        )
    return (
        theta,
        None if not contacts else [contacts[0], contacts[1]],
        None if not position else [position.get(0, 0.0), position.get(1, 0.0)],
    )


def _number(name: str, text: str, kind: str) -> float:
    """``"2mm"`` → 0.002: a ``--goal NAME`` quantity of ``kind`` in SI (:func:`planner.units.
    quantity`: a length may carry m, cm, mm; an angle must carry deg or rad)."""
    from .units import quantity

    return quantity(f"--goal {name}", text, kind)


def parse_hemi_goal(pairs: Sequence[str]) -> tuple[float, list[float]]:
    """``["yaw=-30deg", "heights=2cm"]`` → (yaw [rad], heights [m], one or one per finger)."""
    yaw: float | None = None
    heights: list[float] | None = None
    for pair in pairs:
        name, sep, text = pair.partition("=")
        name, text = name.strip(), text.strip()
        if not sep:
            raise InputError("--goal", pair, "NAME=VALUE")
        if name == "yaw":
            yaw = _number(name, text, "angle")
        elif name == "heights":
            heights = [_number(name, v.strip(), "length") for v in text.split(",")]
        else:
            raise UnknownNameError("--goal", name, ["heights", "yaw"])
    if yaw is None:
        raise InputError("--goal", "no yaw", "yaw=ANGLE (e.g. yaw=-30deg)")
    if heights is None:
        raise InputError("--goal", "no heights", "heights=Z (e.g. heights=0.02)")
    return yaw, heights


def _check(args: argparse.Namespace) -> list[tuple[str, str]]:
    """The plan's output files and pictures, checked before any work."""
    from .cli_simulate import check_pictures

    files = outputs(args, PLAN)
    check_pictures(args)
    return files


def save_plan(plan: Any, files: Sequence[tuple[str, str]]) -> None:
    for path, _ in files:
        wrote(plan.save(path))
    if not files:
        log.info("no -o/--output FILE.json given: the plan was not saved")


def quiet_verify(plan: Any) -> Any:
    """The plan's verification for the report: the planner's own, else a re-simulation
    without a progress bar."""
    import logging

    if plan.verification is not None:
        return plan.verification

    progress = logging.getLogger("planner.progress")
    saved = progress.level
    progress.setLevel(logging.WARNING)
    try:
        return plan.verify()
    finally:
        progress.setLevel(saved)


def _run_plan_card(args: argparse.Namespace) -> int:
    from .problems import card as card_problem

    files = _check(args)
    theta, contacts, position = parse_goal(args.goal)
    card = card_problem.make(**parse_settings(args.set, card_parameters()))
    duration = _duration(args)
    from .planning import CardPlanner

    log.info("planning the card's motion over %s ...", intervals_text(args.intervals))
    planner = CardPlanner(
        card,
        knots=args.intervals,
        objective=args.objective,
        contact_goal=contacts is not None,
        translation_goal=position is not None,
        allow_spin=args.spin,
    )
    plan = planner.plan(theta, contacts, position=position, duration=duration)
    save_plan(plan, files)
    check = quiet_verify(plan)
    print(
        f"Plan for the card: theta {deg(theta)} in {plan.t[-1]:.3f} s over "
        f"{intervals_text(plan.knots)}; {solver_line(plan.solver)}"
    )
    print(
        f"  re-simulated: rotation off by {np.degrees(check.rotation_error):.2e} deg, contacts "
        f"by {check.contact_error * 1e3:.2e} mm, final position by "
        f"{check.position_error * 1e3:.2e} mm"
    )
    _pictures(plan, args, spatial=False)
    return 0


def _run_plan_hemi(args: argparse.Namespace) -> int:
    from .cli_simulate import hemi_problem_and_setup

    files = _check(args)
    yaw, heights = parse_hemi_goal(args.goal)
    problem, setup = hemi_problem_and_setup(args.set)
    duration = _duration(args)
    from .spatial_planning import HemiEllipsoidPlanner

    log.info("planning the hemi-ellipsoid's motion over %s ...", intervals_text(args.intervals))
    planner = HemiEllipsoidPlanner(
        problem, setup, knots=args.intervals, objective=args.objective, allow_spin=args.spin
    )
    plan = planner.plan(yaw, heights, duration=duration)
    save_plan(plan, files)
    check = quiet_verify(plan)
    print(
        f"Plan for the hemi-ellipsoid: yaw {deg(yaw)} (counter-clockwise seen from above) in "
        f"{plan.t[-1]:.3f} s over {intervals_text(plan.knots)}; {solver_line(plan.solver)}"
    )
    print(
        f"  re-simulated: yaw off by {np.degrees(check.yaw_error):.2e} deg, contacts by "
        f"{check.contact_error * 1e3:.2e} mm"
    )
    _pictures(plan, args, spatial=True)
    return 0


def verification_text(plan: Any, check: Any, digits: int = 2) -> str:
    """``final rotation off by 2e-05 deg, contacts off the plan by up to 1e-05 mm, ...``:
    each error of a planar plan's verification that its goal makes a goal, with units."""
    parts = []
    if plan.goal.get("theta") is not None:
        parts.append(f"final rotation off by {np.degrees(check.rotation_error):.{digits}e} deg")
    parts.append(f"contacts off the plan by up to {check.contact_error * 1e3:.{digits}e} mm")
    if plan.goal.get("position") is not None:
        parts.append(f"final position off by {check.position_error * 1e3:.{digits}e} mm")
    return ", ".join(parts)


def spatial_verification_text(plan: Any, check: Any, digits: int = 2) -> str:
    """As :func:`verification_text`, for a spatial grasp's plan
    (:class:`~planner.spatial_grasp_plan.SpatialGraspVerification`)."""
    if not np.isfinite(check.contact_error):
        return f"the re-simulation did not finish ({check.termination})"
    parts = []
    if plan.goal.get("yaw") is not None:
        parts.append(f"final yaw off by {np.degrees(check.yaw_error):.{digits}e} deg")
    if plan.goal.get("position") is not None:
        parts.append(f"final position off by {check.position_error * 1e3:.{digits}e} mm")
    if plan.goal.get("heights") is not None or plan.goal.get("contacts") is not None:
        parts.append(f"contact goals off by {check.goal_contact_error * 1e3:.{digits}e} mm")
    parts.append(f"contacts off the plan by up to {check.contact_error * 1e3:.{digits}e} mm")
    return ", ".join(parts)


def _pictures(plan: Any, args: argparse.Namespace, *, spatial: bool) -> None:
    """Write ``--plot`` and ``--animate`` of a plan, if asked for."""
    if not (args.plot or args.animate):
        return
    import matplotlib

    matplotlib.use("Agg")  # files only: never open a window
    from . import plotting

    if args.plot:
        figure = plotting.plot_spatial_plan(plan) if spatial else plotting.plot_plan(plan)
        wrote(plotting.save_figure(figure, args.plot))
    if args.animate:
        log.info("rendering the animation ...")
        animate = plotting.animate_spatial_plan if spatial else plotting.animate_plan
        wrote(animate(plan, args.animate))


def _run_verify(args: argparse.Namespace) -> int:
    from .plan import load_plan
    from .spatial_grasp_plan import SpatialGraspPlan
    from .spatial_plan import SpatialPlan

    plan = load_plan(args.file)
    if isinstance(plan, SpatialGraspPlan):
        held = plan.verify()
        print(
            f"{args.file}: {'holds' if held.ok else 'FAILS'}: "
            f"{spatial_verification_text(plan, held, 3)}, largest residual "
            f"{held.max_residual:.2e}"
        )
        return 0 if held.ok else 1
    if isinstance(plan, SpatialPlan):
        spatial = plan.verify()
        print(
            f"{args.file}: {'holds' if spatial.ok else 'FAILS'}: final yaw off by "
            f"{np.degrees(spatial.yaw_error):.3e} deg, contacts off the plan by up to "
            f"{spatial.contact_error * 1e3:.3e} mm, largest residual {spatial.max_residual:.2e}"
            f" ({spatial.termination})"
        )
        return 0 if spatial.ok else 1
    check = plan.verify()
    verdict = "holds" if check.ok else "FAILS"
    print(
        f"{args.file}: {verdict}: {verification_text(plan, check, 3)}, largest residual "
        f"{check.max_residual:.2e}"
    )
    if np.isfinite(check.objective):
        print(
            f"  objective {plan.objective.get('name')}: {plan.objective.get('value', np.nan):.6g}"
            f" as planned, {check.objective:.6g} re-simulated"
            + (
                f", {check.goal_corrected_objective:.6g} referred to the goal"
                if np.isfinite(check.goal_corrected_objective)
                else ""  # the plan holds no goal sensitivity to refer it with
            )
        )
    return 0 if check.ok else 1
