"""Command line: ``planner thesis|simulate|plan|verify|figure|bench ...``.

Errors the package raises on purpose end the program with status 2 and one line on
standard error, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .exceptions import InputError, PlannerError, UnknownNameError
from .io import write_csv

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    from .cli_grasp import is_grasp_file_argument

    parser = _parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if is_grasp_file_argument(argv, ("card", "hemi-ellipsoid")):
        argv.insert(1, "grasp")  # planner simulate FILE: a grasp file, not a built-in problem
    args = parser.parse_args(argv)
    if not hasattr(args, "run"):
        parser.print_usage(sys.stderr)
        print("planner: error: a COMMAND is required (planner --help lists them)", file=sys.stderr)
        return 2
    try:
        if getattr(args, "csv", None):
            check_writable(args.csv)
        return int(args.run(args))
    except PlannerError as exc:
        print(f"planner: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader went away (e.g. `| head`): stop quietly, as Unix tools do.
        sys.stderr.close()
        return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="planner",
        description="Dexterous sliding manipulation with soft fingertips.",
    )
    parser.add_argument("--version", action="version", version=f"planner {__version__}")
    commands = parser.add_subparsers(title="commands", metavar="COMMAND")
    thesis = commands.add_parser("thesis", help="run the thesis' closed forms (App. C), as printed")
    which = thesis.add_subparsers(title="problems", metavar="PROBLEM", required=True)
    for name, runner, units in (
        ("card", _run_card, "SI"),
        ("hemi-ellipsoid", _run_hemi_ellipsoid, "the thesis' cm"),
    ):
        sub = which.add_parser(name, help=f"the {name} program ({units})")
        _set_option(sub, f"override a parameter ({units}); repeatable")
        sub.add_argument("--csv", metavar="FILE", help="write the stepped results as CSV")
        if name == "card":
            sub.add_argument(
                "--rate",
                choices=["program", "eq2.9"],
                default="program",
                help="angular rate as coded in App. C.1 (v cos q) or as eq. 2.9 (v cos β)",
            )
            sub.add_argument(
                "--slip",
                choices=["+X", "eq2.11"],
                default="+X",
                help="slip sign as coded in App. C.1 (+X, physical) or as eq. 2.11 (-X)",
            )
        else:
            sub.add_argument(
                "--d-sign",
                dest="d_sign",
                choices=["B.2", "C.2"],
                default="B.2",
                help="D = -8(...) as eq. B.2 (reproduces Table 4.1) or +8(...) as App. C.2",
            )
        sub.set_defaults(run=runner)

    simulate = commands.add_parser(
        "simulate",
        help="simulate a finite quasistatic motion of a built-in problem or a grasp file",
    )
    which = simulate.add_subparsers(title="problems", metavar="PROBLEM", required=True)
    sub = which.add_parser("card", help="the thesis' card under force-direction control (SI)")
    _simulation_options(sub, dt=1.0, what="a problem parameter")
    sub.add_argument("--animate", metavar="FILE", help="write an animation (.gif)")
    sub.set_defaults(run=_run_simulate_card)
    sub = which.add_parser(
        "hemi-ellipsoid",
        help="the thesis' hemi-ellipsoid: lifted, turned by three motion-controlled fingers (SI)",
    )
    _simulation_options(sub, dt=0.5, what="a problem or setup parameter")
    sub.set_defaults(run=_run_simulate_hemi, animate=None)
    from .cli_grasp import add_grasp_parser

    add_grasp_parser(which)

    plan = commands.add_parser("plan", help="plan fingertip motions that reach a goal")
    which = plan.add_subparsers(title="problems", metavar="PROBLEM", required=True)
    sub = which.add_parser("card", help="the thesis' card (SI)")
    sub.add_argument(
        "--goal",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="theta=-60deg (an angle needs its unit: deg or rad), contact1=X,Y, contact2=X,Y "
        "(card frame: 0.005,0.012 in m, or 5mm,12mm), x=2mm and y=-1mm (the card's final "
        "centre, world frame; a length without a unit is in m)",
    )
    sub.add_argument("--knots", type=int, default=25, help="number of intervals (default 25)")
    sub.add_argument(
        "--objective",
        choices=["nrb", "slip", "time", "effort"],
        default="nrb",
        help="what the plan minimises (default: the weighted NRB norm)",
    )
    sub.add_argument("--duration", type=float, help="length of the motion in s")
    sub.add_argument("--spin", action="store_true", help="let the fingertips spin")
    _set_option(sub, "override a card parameter (SI); repeatable")
    sub.add_argument("--out", metavar="FILE", required=True, help="the plan file (.json)")
    sub.add_argument("--plot", metavar="FILE", help="write a figure of the plan (.png/.pdf/.svg)")
    sub.add_argument("--animate", metavar="FILE", help="write an animation of the plan (.gif)")
    sub.set_defaults(run=_run_plan_card, csv=None, json=None)
    sub = which.add_parser("hemi-ellipsoid", help="the thesis' hemi-ellipsoid on its lifter (SI)")
    sub.add_argument(
        "--goal",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="yaw=-30deg (the object's final turn about the vertical, counter-clockwise seen "
        "from above; an angle needs its unit: deg or rad), heights=2cm or "
        "heights=3cm,2cm,2.5cm (the contacts' final heights on the surface; without a unit, m)",
    )
    sub.add_argument("--knots", type=int, default=25, help="number of intervals (default 25)")
    sub.add_argument(
        "--objective",
        choices=["effort", "nrb", "slip", "time"],
        default="effort",
        help="what the plan minimises (default: effort; see HemiEllipsoidPlanner)",
    )
    sub.add_argument("--duration", type=float, help="length of the motion in s")
    sub.add_argument("--spin", action="store_true", help="let the fingertips spin")
    _set_option(sub, "override a problem or setup parameter (SI); repeatable")
    sub.add_argument("--out", metavar="FILE", required=True, help="the plan file (.json)")
    sub.add_argument("--plot", metavar="FILE", help="write a figure of the plan (.png/.pdf/.svg)")
    sub.add_argument("--animate", metavar="FILE", help="write an animation of the plan (.gif)")
    sub.set_defaults(run=_run_plan_hemi, csv=None, json=None)
    verify = commands.add_parser("verify", help="re-simulate a plan file; exit 0 if it holds")
    verify.add_argument("file", help="a planner.plan/1 JSON file")
    verify.set_defaults(run=_run_verify, csv=None)
    replay = commands.add_parser(
        "replay",
        help="replay a plan (card or hemi-ellipsoid) in MuJoCo (extra planner[mujoco]); "
        "exit 0 if it holds",
    )
    replay.add_argument("file", help="a planner.plan/1 JSON file")
    replay.add_argument("--out", metavar="FILE", help="the replay at the plan's knots (.csv)")
    replay.add_argument("--plot", metavar="FILE", help="plan against replay (.png/.pdf/.svg)")
    replay.add_argument(
        "--video", metavar="FILE", help="an offscreen rendering, a frame per knot (.gif)"
    )
    replay.set_defaults(run=_run_replay, csv=None)
    export = commands.add_parser("export-mjcf", help="write a plan's MuJoCo model (MJCF)")
    export.add_argument("file", help="a planner.plan/1 JSON file (card or hemi-ellipsoid)")
    export.add_argument("model", help="the model file to write (.xml)")
    export.set_defaults(run=_run_export_mjcf, csv=None)

    figure = commands.add_parser("figure", help="regenerate a figure of the thesis by name")
    figure.add_argument("name", nargs="?", help="figure name (see --list)")
    figure.add_argument("--out", metavar="FILE", help="where to write it (.png/.pdf/.svg)")
    figure.add_argument("--list", action="store_true", help="list the figures")
    figure.set_defaults(run=_run_figure, csv=None)

    bench = commands.add_parser("bench", help="run the solver benchmarks, write CSV + Markdown")
    bench.add_argument(
        "which",
        choices=["qp", "nlp", "all"],
        help="the per-step RB/NRB QP, the plan NLP, or both",
    )
    bench.add_argument(
        "--settings",
        choices=["default", "quick"],
        default="default",
        help="preset (quick: under a minute each)",
    )
    bench.add_argument("--out", metavar="DIR", default=".", help="folder for the results")
    bench.add_argument(
        "--jobs",
        type=int,
        default=None,
        metavar="N",
        help="worker processes for the plan-NLP sweep (default: one per core; the QP "
        "benchmark times microseconds and runs in one process)",
    )
    bench.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the plan-NLP sweep on this Dask scheduler (needs planner[dask])",
    )
    bench.set_defaults(run=_run_bench, csv=None)
    return parser


def _set_option(sub: argparse.ArgumentParser, help: str) -> None:
    """``--set NAME=VALUE``, repeatable (parsed by :func:`parse_overrides`)."""
    sub.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help=help)


def _simulation_options(sub: argparse.ArgumentParser, *, dt: float, what: str) -> None:
    """The options every ``planner simulate PROBLEM`` takes."""
    sub.add_argument(
        "--mode",
        choices=["converged", "thesis"],
        default="converged",
        help="adaptive error-controlled integration, or the thesis' explicit Euler",
    )
    sub.add_argument(
        "--dt",
        type=float,
        default=dt,
        help=f"Euler step in s (thesis mode; default {dt:g}, the program's)",
    )
    _set_option(sub, f"override {what} (SI); repeatable")
    sub.add_argument("--csv", metavar="FILE", help="write the trajectory as CSV")
    sub.add_argument("--json", metavar="FILE", help="write the trajectory as JSON")
    sub.add_argument("--plot", metavar="FILE", help="write a summary figure (.png/.pdf/.svg)")


def parse_overrides(pairs: Sequence[str], defaults: Mapping[str, Any]) -> dict[str, float | int]:
    """``["lam=0.3", ...]`` → ``{"lam": 0.3}``, checked against the numeric parameters.

    Integer parameters (step limits) take integers; the others any real number.
    """
    numeric = {k: v for k, v in defaults.items() if isinstance(v, (int, float))}
    out: dict[str, float | int] = {}
    for pair in pairs:
        name, sep, text = pair.partition("=")
        name = name.strip()
        if not sep:
            raise InputError("--set", pair, "NAME=VALUE")
        if name not in numeric:
            if name in defaults:
                option = "--" + name.replace("_", "-")
                raise InputError("--set", name, f"a numeric parameter (set {name} with {option})")
            raise UnknownNameError("--set", name, list(numeric))
        try:
            number = float(text)
        except ValueError:
            raise InputError(f"--set {name}", text, "a number") from None
        if isinstance(numeric[name], int) and not isinstance(numeric[name], bool):
            if not number.is_integer():
                raise InputError(f"--set {name}", text, "an integer")
            out[name] = int(number)
        else:
            out[name] = number
    return out


def check_writable(path: str, option: str = "--csv") -> None:
    """Refuse an output path (of ``option``) whose folder does not exist, before any work."""
    folder = Path(path).parent
    if not folder.is_dir():
        raise InputError(option, path, "a file in an existing folder")


def _run_card(args: argparse.Namespace) -> int:
    from .thesis import CARD_DEFAULTS, card_program

    params: dict[str, Any] = dict(parse_overrides(args.set, CARD_DEFAULTS))
    result = card_program(**params, rate=args.rate, slip=args.slip)
    header, rows = list(result.CSV_COLUMNS), result.as_table()
    print(
        f"Card, App. C.1 ({args.rate} rate): {result.n_steps} steps, "
        f"rotation {rows[-1, header.index('rotation_deg')]:.4f} deg (clockwise)"
    )
    print(_format_table(header, rows))
    if args.csv:
        write_csv(args.csv, header, rows)
    return 0


def _run_simulate_card(args: argparse.Namespace) -> int:
    import dataclasses

    from .problems import card as card_problem
    from .simulate import simulate_card

    _check_outputs(args)
    defaults = {f.name: f.default for f in dataclasses.fields(card_problem.Card)}
    card = card_problem.make(**parse_overrides(args.set, defaults))
    if not np.isfinite(args.dt) or args.dt <= 0:
        raise InputError("--dt", args.dt, "a step > 0 in s")
    traj = simulate_card(card, mode=args.mode, dt=args.dt)
    turned = np.degrees(-traj.rotation[-1])
    xw = traj.contacts_world()[-1]
    print(
        f"Card ({args.mode}): turned {turned:.4f} deg clockwise in {traj.t[-1]:.4f} s, "
        f"{len(traj.t)} samples; ended: {traj.termination}"
    )
    print(
        f"  fingertips at ({xw[0, 0] * 1e3:.4f}, {xw[0, 1] * 1e3:.4f}) mm and "
        f"({xw[1, 0] * 1e3:.4f}, {xw[1, 1] * 1e3:.4f}) mm; "
        f"largest residual {traj.max_residual():.2e}"
    )
    if args.csv:
        traj.to_csv(args.csv)
    if args.json:
        traj.to_json(args.json)
    if args.plot or args.animate:
        import matplotlib

        matplotlib.use("Agg")  # files only: never open a window
    if args.plot:
        from .plotting import plot_summary, save_figure

        save_figure(plot_summary(traj), args.plot)
    if args.animate:
        from .plotting import animate_planar

        animate_planar(traj, args.animate)
    return 0


def _check_outputs(
    args: argparse.Namespace, out: tuple[str, ...] = (".png", ".pdf", ".svg")
) -> None:
    """Refuse, before any work, output files in missing folders or of the wrong kind
    (``out``: the suffixes ``--out`` takes)."""
    for target, option, suffixes in (
        (getattr(args, "json", None), "--json", (".json",)),
        (getattr(args, "plot", None), "--plot", (".png", ".pdf", ".svg")),
        (getattr(args, "animate", None), "--animate", (".gif",)),
        (getattr(args, "out", None), "--out", out),
    ):
        if target:
            check_writable(target, option)
            if Path(target).suffix.lower() not in suffixes:
                raise InputError(option, target, "a file ending in " + " or ".join(suffixes))


def _hemi_problem_and_setup(pairs: Sequence[str]) -> tuple[Any, Any]:
    """The hemi-ellipsoid problem and setup with ``--set`` overrides (SI)."""
    import dataclasses

    from .problems import hemi_ellipsoid as hemi_problem
    from .spatial import HemiEllipsoidSetup

    problem_names = {f.name: f.default for f in dataclasses.fields(hemi_problem.HemiEllipsoid)}
    setup_names = {f.name: f.default for f in dataclasses.fields(HemiEllipsoidSetup)}
    setup_names["support_radius"] = problem_names["a"]
    overrides = parse_overrides(pairs, {**problem_names, **setup_names})
    problem = hemi_problem.make(**{k: v for k, v in overrides.items() if k in problem_names})
    setup = HemiEllipsoidSetup(**{k: v for k, v in overrides.items() if k in setup_names})
    return problem, setup


def _run_simulate_hemi(args: argparse.Namespace) -> int:
    from .spatial import simulate_hemi_ellipsoid

    _check_outputs(args)
    problem, setup = _hemi_problem_and_setup(args.set)
    if not np.isfinite(args.dt) or args.dt <= 0:
        raise InputError("--dt", args.dt, "a step > 0 in s")
    traj = simulate_hemi_ellipsoid(problem, setup, mode=args.mode, dt=args.dt)
    p = traj.contact_points()[-1, 0] * 100
    q = traj.quaternion[-1]  # the object turns about z only (checked in the tests)
    turned = np.degrees(2 * np.arctan2(q[3], q[0]))
    print(
        f"Hemi-ellipsoid ({args.mode}): {len(traj.t)} samples to t = {traj.t[-1]:.4f} s; "
        f"ended: {traj.termination}"
    )
    print(
        f"  contact 1 on the object at ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) cm; object turned "
        f"{turned:.3f} deg about z; largest residual {traj.max_residual():.2e}"
    )
    if args.csv:
        traj.to_csv(args.csv)
    if args.json:
        traj.to_json(args.json)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        from .plotting import plot_hemi_ellipsoid, save_figure
        from .thesis import hemi_ellipsoid_program

        save_figure(plot_hemi_ellipsoid(traj, hemi_ellipsoid_program()), args.plot)
    return 0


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


def _run_plan_card(args: argparse.Namespace) -> int:
    import dataclasses

    from .problems import card as card_problem

    _check_outputs(args, out=(".json",))
    theta, contacts, position = parse_goal(args.goal)
    defaults = {f.name: f.default for f in dataclasses.fields(card_problem.Card)}
    card = card_problem.make(**parse_overrides(args.set, defaults))
    from .planning import CardPlanner

    planner = CardPlanner(
        card,
        knots=args.knots,
        objective=args.objective,
        contact_goal=contacts is not None,
        translation_goal=position is not None,
        allow_spin=args.spin,
    )
    plan = planner.plan(theta, contacts, position=position, duration=args.duration)
    plan.save(args.out)
    check = plan.verify()
    print(
        f"Plan for the card: θ = {np.degrees(theta):.3f}° in {plan.t[-1]:.3f} s over "
        f"{plan.knots} knots; {plan.solver['status']}, {plan.solver['iterations']} "
        f"iterations, {plan.solver['solve_time_s']:.3f} s"
    )
    print(
        f"  re-simulated: rotation off by {np.degrees(check.rotation_error):.2e}°, contacts "
        f"by {check.contact_error * 1e3:.2e} mm, final position by "
        f"{check.position_error * 1e3:.2e} mm; wrote {args.out}"
    )
    _plan_pictures(plan, args)
    return 0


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


def _run_plan_hemi(args: argparse.Namespace) -> int:
    _check_outputs(args, out=(".json",))
    yaw, heights = parse_hemi_goal(args.goal)
    problem, setup = _hemi_problem_and_setup(args.set)
    from .spatial_planning import HemiEllipsoidPlanner

    planner = HemiEllipsoidPlanner(
        problem, setup, knots=args.knots, objective=args.objective, allow_spin=args.spin
    )
    plan = planner.plan(yaw, heights, duration=args.duration)
    plan.save(args.out)
    check = plan.verify()
    print(
        f"Plan for the hemi-ellipsoid: yaw = {np.degrees(yaw):.3f}° in {plan.t[-1]:.3f} s "
        f"over {plan.knots} knots; {plan.solver['status']}, {plan.solver['iterations']} "
        f"iterations, {plan.solver['solve_time_s']:.3f} s"
    )
    print(
        f"  replayed: yaw off by {np.degrees(check.yaw_error):.2e}°, contacts by "
        f"{check.contact_error * 1e3:.2e} mm; wrote {args.out}"
    )
    if args.plot or args.animate:
        import matplotlib

        matplotlib.use("Agg")  # files only: never open a window
        from .plotting import animate_spatial_plan, plot_spatial_plan, save_figure

        if args.plot:
            save_figure(plot_spatial_plan(plan), args.plot)
        if args.animate:
            animate_spatial_plan(plan, args.animate)
    return 0


def _plan_pictures(plan: Any, args: argparse.Namespace) -> None:
    """Write ``--plot`` and ``--animate`` of a plan, if asked for."""
    if not (args.plot or args.animate):
        return
    import matplotlib

    matplotlib.use("Agg")  # files only: never open a window
    from .plotting import animate_plan, plot_plan, save_figure

    if args.plot:
        save_figure(plot_plan(plan), args.plot)
    if args.animate:
        animate_plan(plan, args.animate)


def _run_verify(args: argparse.Namespace) -> int:
    from .plan import load_plan
    from .spatial_plan import SpatialPlan

    plan = load_plan(args.file)
    if isinstance(plan, SpatialPlan):
        spatial = plan.verify()
        print(
            f"{args.file}: {'holds' if spatial.ok else 'FAILS'}: final yaw off by "
            f"{np.degrees(spatial.yaw_error):.3e}°, contacts off the plan by up to "
            f"{spatial.contact_error * 1e3:.3e} mm, largest residual {spatial.max_residual:.2e}"
            f" ({spatial.termination})"
        )
        return 0 if spatial.ok else 1
    check = plan.verify()
    verdict = "holds" if check.ok else "FAILS"
    print(
        f"{args.file}: {verdict}: final rotation off by {np.degrees(check.rotation_error):.3e}°,"
        f" contacts off the plan by up to {check.contact_error * 1e3:.3e} mm, largest "
        f"residual {check.max_residual:.2e}"
    )
    if np.isfinite(check.objective):
        print(
            f"  objective {plan.objective.get('name')}: {plan.objective.get('value', np.nan):.6g}"
            f" as planned, {check.objective:.6g} re-simulated, "
            f"{check.goal_corrected_objective:.6g} referred to the goal"
        )
    return 0 if check.ok else 1


#: Agreement the replay command asks of MuJoCo: the issue's 0.5° on the final rotation and the
#: plans' own 0.2 mm on the contacts (hemi-ellipsoid: of the contact's place on the object).
REPLAY_ROTATION_TOL_DEG = 0.5
REPLAY_CONTACT_TOL = 0.2e-3  # [m]


def _run_replay(args: argparse.Namespace) -> int:
    from .plan import load_plan
    from .spatial_plan import SpatialPlan

    _check_outputs(args, out=(".csv",))
    if args.video:
        check_writable(args.video, "--video")
        if Path(args.video).suffix.lower() != ".gif":
            raise InputError("--video", args.video, "a file ending in .gif")
        from .mujoco_render import choose_gl

        choose_gl()  # before MuJoCo is imported: it picks its OpenGL context then
    from .mujoco_replay import replay_plan_in_mujoco

    plan = load_plan(args.file)
    replay = replay_plan_in_mujoco(plan)
    hemi = isinstance(plan, SpatialPlan)
    if hemi:
        holds = (
            np.degrees(replay.yaw_error) < REPLAY_ROTATION_TOL_DEG
            and replay.worst_contact_deviation < REPLAY_CONTACT_TOL
        )
        print(
            f"{args.file}: MuJoCo {'agrees' if holds else 'DISAGREES'}: final yaw "
            f"{np.degrees(replay.pose[-1, 2]):.3f}° (plan {np.degrees(plan.pose[-1, 2]):.3f}°, "
            f"off by {np.degrees(replay.yaw_error):.3f}°; worst along the way "
            f"{np.degrees(replay.worst_yaw_deviation):.3f}°), contacts off the plan by up to "
            f"{replay.worst_contact_deviation * 1e3:.3f} mm (final heights off the goal by "
            f"{replay.height_error * 1e3:.3f} mm), limit-surface gauges of the fingertips "
            f"{np.nanmin(replay.gauge):.3f}..{np.nanmax(replay.gauge):.3f}, fingertips sank "
            f"{replay.penetration * 1e6:.0f} µm (fingertip radius "
            f"{replay.fingertip_radius * 1e3:.2f} mm)"
        )
    else:
        holds = (
            np.degrees(replay.rotation_error) < REPLAY_ROTATION_TOL_DEG
            and replay.worst_contact_deviation < REPLAY_CONTACT_TOL
        )
        print(
            f"{args.file}: MuJoCo {'agrees' if holds else 'DISAGREES'}: final rotation "
            f"{np.degrees(replay.pose[-1, 2]):.3f}° (plan {np.degrees(plan.pose[-1, 2]):.3f}°, "
            f"off by {np.degrees(replay.rotation_error):.3f}°; worst along the way "
            f"{np.degrees(replay.worst_rotation_deviation):.3f}°), contacts off the plan by up "
            f"to {replay.worst_contact_deviation * 1e3:.3f} mm, fingertips sank "
            f"{replay.penetration * 1e6:.0f} µm"
        )
    if args.out:
        columns = _hemi_replay_columns if hemi else _card_replay_columns
        header, cols = columns(plan, replay)
        write_csv(args.out, header, np.nan_to_num(np.stack(cols, 1), nan=-1.0))
        print(f"wrote {args.out}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")  # files only: never open a window
        from .plotting import plot_hemi_replay, plot_replay, save_figure

        if isinstance(plan, SpatialPlan):
            save_figure(plot_hemi_replay(plan, replay), args.plot)
        else:
            save_figure(plot_replay(plan, replay), args.plot)
        print(f"wrote {args.plot}")
    if args.video:
        from .mujoco_render import render_replay

        render_replay(plan, replay, args.video)
        print(f"wrote {args.video}")
    return 0 if holds else 1


def _card_replay_columns(plan: Any, replay: Any) -> tuple[list[str], list[Any]]:
    n = plan.velocity.shape[1]
    header = ["t", "theta_plan", "theta_replay", "x_replay", "y_replay"]
    header += [f"{a}{i + 1}_{w}" for i in range(n) for w in ("plan", "replay") for a in "xy"]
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

    header = ["t", "yaw_plan", "yaw_replay", "x_replay", "y_replay", "base_plan", "base_replay"]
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
        header += [f"z{i + 1}_plan", f"z{i + 1}_replay", f"psi{i + 1}_plan", f"psi{i + 1}_replay"]
        cols += [plan.heights[:, i], replay.heights[:, i]]
        cols += [plan.azimuths[:, i], replay.azimuths[:, i]]
    for i in range(n):
        header += [f"gauge{i + 1}", f"fn{i + 1}"]
        cols += [padded(replay.gauge[:, i]), padded(replay.normal_force[:, i])]
    header += ["support_gauge", "support_force_plan", "support_force_replay"]
    cols += [
        padded(replay.support_gauge),
        padded(plan.support_force),
        padded(replay.support_force),
    ]
    return header, cols


def _run_export_mjcf(args: argparse.Namespace) -> int:
    from .io import atomic_write_text
    from .mujoco_replay import plan_mjcf
    from .plan import load_plan

    check_writable(args.model, "model")
    if Path(args.model).suffix.lower() != ".xml":
        raise InputError("model", args.model, "a file ending in .xml")
    atomic_write_text(args.model, plan_mjcf(load_plan(args.file)))
    print(f"wrote {args.model}")
    return 0


def _run_figure(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from .plotting import FIGURES, make_figure, save_figure

    if args.list or not args.name:
        for name, what in FIGURES.items():
            print(f"{name:>20}  {what}")
        return 0
    if not args.out:
        raise InputError("--out", None, "a file to write the figure to (.png/.pdf/.svg)")
    _check_outputs(args)
    save_figure(make_figure(args.name), args.out)
    print(f"wrote {args.out}")
    return 0


def _progress_bar(done: int, total: int, width: int = 40) -> None:
    """Draw ``[####....] done/total`` on standard error (a new line when done)."""
    filled = int(width * done / max(total, 1))
    end = "\n" if done >= total else ""
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total}{end}")
    sys.stderr.flush()


def _run_bench(args: argparse.Namespace) -> int:
    from .bench.nlp import run_nlp_benchmark
    from .bench.qp import run_qp_benchmark

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError("--out", args.out, "a folder (or a path where one can be created)")
    runs: dict[str, Any] = {"qp": run_qp_benchmark, "nlp": run_nlp_benchmark}
    for name in ("qp", "nlp") if args.which == "all" else (args.which,):
        print(f"{name} benchmark ({args.settings}):", file=sys.stderr)
        sweep = {"jobs": args.jobs, "scheduler": args.scheduler} if name == "nlp" else {}
        result = runs[name](args.settings, out, progress=_progress_bar, **sweep)
        for set_name, why in getattr(result, "left_out", {}).items():
            print(f"{name} benchmark left out {set_name}: {why}", file=sys.stderr)
        for key, value in result.headline.items():
            print(
                f"{name} {key}: {value:.4g}"
                if isinstance(value, float)
                else f"{name} {key}: {value}"
            )
        print(f"wrote {result.csv_path} {result.markdown_path}")
    return 0


def _run_hemi_ellipsoid(args: argparse.Namespace) -> int:
    from .thesis import HEMI_ELLIPSOID_DEFAULTS, TABLE_4_1, hemi_ellipsoid_program

    params: dict[str, Any] = dict(parse_overrides(args.set, HEMI_ELLIPSOID_DEFAULTS))
    result = hemi_ellipsoid_program(**params, d_sign=args.d_sign)
    header, rows = list(result.CSV_COLUMNS), result.as_table()
    print(f"Hemi-ellipsoid, App. C.2 (cm, s; D as in {args.d_sign}): {result.n_steps} steps")
    # Beside each row, the printed Table 4.1 at the same time and the difference.
    printed = {round(row[0], 9): row[1:] for row in TABLE_4_1}
    side_header = [*header, "X_4.1", "Y_4.1", "Z_4.1", "max|diff|"]
    side_rows = []
    for row in rows:
        ref = printed.get(round(float(row[0]), 9))
        if ref is None:
            side_rows.append([*row, np.nan, np.nan, np.nan, np.nan])
        else:
            diff = np.max(np.abs(np.asarray(row[1:4]) - np.asarray(ref)))
            side_rows.append([*row, *ref, diff])
    print(_format_table(side_header, np.asarray(side_rows, dtype=float)))
    if args.csv:
        write_csv(args.csv, header, rows)
    return 0


def _format_table(header: Sequence[str], rows: np.ndarray) -> str:
    width = max(12, *(len(h) + 2 for h in header))
    lines = ["".join(h.rjust(width) for h in header)]
    for row in rows:
        cells = ("" if not np.isfinite(x) else f"{x:.6g}" for x in row)
        lines.append("".join(c.rjust(width) for c in cells))
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
