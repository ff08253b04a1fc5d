"""``planner thesis PROBLEM`` and ``planner simulate card|hemi-ellipsoid``.

Printed angles are signed, counter-clockwise positive, in degrees; printed lengths in mm.
The thesis' tables stay in the thesis' own units (the card's rotation clockwise, the
hemi-ellipsoid in cm), as printed there.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

import numpy as np

from .cli_common import (
    FIGURE,
    GIF,
    add_animation,
    add_outputs,
    add_plot,
    add_verbosity,
    check_file,
    deg,
    log,
    outputs,
    wrote,
)
from .cli_params import (
    card_parameters,
    epilog,
    hemi_parameters,
    parse_settings,
    thesis_card_parameters,
    thesis_hemi_parameters,
)
from .exceptions import InputError
from .io import write_csv

__all__ = ["add_simulate_parsers", "add_thesis_parsers", "hemi_problem_and_setup"]

TRAJECTORY = {".csv": "csv", ".json": "json"}


def add_set(sub: argparse.ArgumentParser, what: str) -> None:
    """``--set NAME=VALUE``, repeatable; the names, units and defaults in the epilog."""
    sub.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help=f"override {what}, with its unit (e.g. fn=500mN); repeatable; the names, "
        "units and defaults are listed below",
    )


def add_thesis_parsers(commands: Any) -> None:
    thesis = commands.add_parser("thesis", help="run the thesis' closed forms (App. C), as printed")
    add_verbosity(thesis)
    which = thesis.add_subparsers(title="problems", metavar="PROBLEM", required=True)
    for name, runner, units, params in (
        ("card", _run_card, "SI", thesis_card_parameters),
        ("hemi-ellipsoid", _run_hemi_ellipsoid, "the thesis' cm", thesis_hemi_parameters),
    ):
        sub = which.add_parser(
            name,
            help=f"the {name} program ({units})",
            epilog_factory=lambda params=params: epilog(params()),
        )
        add_verbosity(sub)
        add_set(sub, f"a parameter ({units})")
        add_outputs(sub, "write the stepped results (.csv)", old={"--csv": "csv"})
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


def add_simulate_parsers(commands: Any) -> Any:
    """``simulate card`` and ``simulate hemi-ellipsoid``; returns the PROBLEM subparsers."""
    simulate = commands.add_parser(
        "simulate",
        help="simulate a finite quasistatic motion of a built-in problem or a grasp file",
    )
    add_verbosity(simulate)
    which = simulate.add_subparsers(title="problems", metavar="PROBLEM", required=True)
    sub = which.add_parser(
        "card",
        help="the thesis' card under force-direction control (SI)",
        epilog_factory=lambda: epilog(card_parameters()),
    )
    simulation_options(sub, dt=1.0, what="a card parameter")
    add_animation(sub)
    sub.set_defaults(run=_run_simulate_card)
    sub = which.add_parser(
        "hemi-ellipsoid",
        help="the thesis' hemi-ellipsoid: lifted, turned by three motion-controlled fingers (SI)",
        epilog_factory=lambda: epilog(hemi_parameters()),
    )
    simulation_options(sub, dt=0.5, what="a problem or setup parameter")
    sub.set_defaults(run=_run_simulate_hemi, animate=None)
    return which


def simulation_options(sub: argparse.ArgumentParser, *, dt: float, what: str | None) -> None:
    """The options every ``planner simulate PROBLEM`` takes (``what``: of ``--set``, or
    ``None``: no ``--set``)."""
    add_verbosity(sub)
    sub.add_argument(
        "--mode",
        choices=["converged", "thesis"],
        default="converged",
        help="adaptive error-controlled integration, or the thesis' explicit Euler",
    )
    sub.add_argument(
        "--dt",
        default=f"{dt:g}s",
        metavar="STEP",
        help=f"Euler step, e.g. 0.5s or 100ms (thesis mode; default {dt:g} s)",
    )
    if what:
        add_set(sub, what)
    add_outputs(
        sub,
        "write the trajectory: .csv or .json, from the suffix; repeatable",
        old={"--csv": "csv", "--json": "json"},
    )
    add_plot(sub)


def euler_step(args: argparse.Namespace) -> float:
    """``--dt`` [s], checked."""
    from .units import quantity

    dt = quantity("--dt", str(args.dt), "time")
    if not np.isfinite(dt) or dt <= 0:
        raise InputError("--dt", args.dt, "a step > 0 in s")
    return dt


def check_pictures(args: argparse.Namespace) -> None:
    """Refuse, before any work, ``--plot`` and ``--animate`` files in a missing folder or
    of the wrong kind."""
    from .cli_common import spelling

    check_file(getattr(args, "plot", None), "--plot", FIGURE)
    check_file(getattr(args, "animate", None), spelling(args, "animate", "--animate"), GIF)


def write_trajectory(traj: Any, files: Sequence[tuple[str, str]]) -> None:
    for path, fmt in files:
        wrote(traj.to_csv(path) if fmt == "csv" else traj.to_json(path))


def _run_card(args: argparse.Namespace) -> int:
    from .thesis import card_program

    files = outputs(args, {".csv": "csv"})
    params = parse_settings(args.set, thesis_card_parameters())
    result = card_program(**params, rate=args.rate, slip=args.slip)
    header, rows = list(result.CSV_HEADER), result.as_table()
    turned = -np.radians(result.rotation_deg[-1])
    print(
        f"Card, App. C.1 ({args.rate} rate): {result.n_steps} steps, rotation {deg(turned, 4)} "
        "(counter-clockwise positive; the table's rotation_cw_deg is the thesis' clockwise angle)"
    )
    print(format_table(header, rows))
    for path, _ in files:
        wrote(write_csv(path, header, rows))
    return 0


def _run_hemi_ellipsoid(args: argparse.Namespace) -> int:
    from .thesis import TABLE_4_1, hemi_ellipsoid_program

    files = outputs(args, {".csv": "csv"})
    params = parse_settings(args.set, thesis_hemi_parameters())
    result = hemi_ellipsoid_program(**params, d_sign=args.d_sign)
    header, rows = list(result.CSV_HEADER), result.as_table()
    print(
        f"Hemi-ellipsoid, App. C.2 (the thesis' cm and s; D as in {args.d_sign}): "
        f"{result.n_steps} steps"
    )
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
    print(format_table(side_header, np.asarray(side_rows, dtype=float)))
    for path, _ in files:
        wrote(write_csv(path, header, rows))
    return 0


def format_table(header: Sequence[str], rows: np.ndarray) -> str:
    width = max(12, *(len(h) + 2 for h in header))
    lines = ["".join(h.rjust(width) for h in header)]
    for row in rows:
        cells = ("" if not np.isfinite(x) else f"{x:.6g}" for x in row)
        lines.append("".join(c.rjust(width) for c in cells))
    return "\n".join(lines)


def _run_simulate_card(args: argparse.Namespace) -> int:
    from .problems import card as card_problem
    from .simulate import simulate_card

    files = outputs(args, TRAJECTORY)
    check_pictures(args)
    card = card_problem.make(**parse_settings(args.set, card_parameters()))
    dt = euler_step(args)
    log.debug("simulating the card (%s)", args.mode)
    traj = simulate_card(card, mode=args.mode, dt=dt)
    xw = traj.contacts_world()[-1] * 1e3
    print(
        f"Card ({args.mode}): rotation {deg(traj.rotation[-1], 4)} (counter-clockwise "
        f"positive) in {traj.t[-1]:.4f} s, {len(traj.t)} samples; ended: {traj.termination}"
    )
    print(
        f"  fingertips at ({xw[0, 0]:.4f}, {xw[0, 1]:.4f}) mm and ({xw[1, 0]:.4f}, "
        f"{xw[1, 1]:.4f}) mm; largest residual {traj.max_residual():.2e}"
    )
    write_planar_outputs(args, traj, files)
    return 0


def write_planar_outputs(
    args: argparse.Namespace, traj: Any, files: Sequence[tuple[str, str]]
) -> None:
    """A planar trajectory's ``-o`` files, ``--plot`` figure and ``--animate`` GIF."""
    write_trajectory(traj, files)
    if args.plot or args.animate:
        import matplotlib

        matplotlib.use("Agg")  # files only: never open a window
    if args.plot:
        from .plotting import plot_summary, save_figure

        wrote(save_figure(plot_summary(traj), args.plot))
    if args.animate:
        from .plotting import animate_planar

        log.info("rendering the animation ...")
        wrote(animate_planar(traj, args.animate))


def hemi_problem_and_setup(pairs: Sequence[str]) -> tuple[Any, Any]:
    """The hemi-ellipsoid problem and setup with ``--set`` overrides (SI)."""
    import dataclasses

    from .problems import hemi_ellipsoid as hemi_problem
    from .spatial import HemiEllipsoidSetup

    overrides = parse_settings(pairs, hemi_parameters())
    problem_names = {f.name for f in dataclasses.fields(hemi_problem.HemiEllipsoid)}
    setup_names = {f.name for f in dataclasses.fields(HemiEllipsoidSetup)}
    problem = hemi_problem.make(**{k: v for k, v in overrides.items() if k in problem_names})
    setup = HemiEllipsoidSetup(**{k: v for k, v in overrides.items() if k in setup_names})
    return problem, setup


def _run_simulate_hemi(args: argparse.Namespace) -> int:
    from .spatial import simulate_hemi_ellipsoid

    files = outputs(args, TRAJECTORY)
    check_pictures(args)
    problem, setup = hemi_problem_and_setup(args.set)
    dt = euler_step(args)
    log.debug("simulating the hemi-ellipsoid (%s)", args.mode)
    traj = simulate_hemi_ellipsoid(problem, setup, mode=args.mode, dt=dt)
    p = traj.contact_points()[-1, 0] * 1e3
    q = traj.quaternion[-1]  # the object turns about z only (checked in the tests)
    print(
        f"Hemi-ellipsoid ({args.mode}): yaw {deg(2 * np.arctan2(q[3], q[0]))} "
        f"(counter-clockwise seen from above) in {traj.t[-1]:.4f} s, {len(traj.t)} samples; "
        f"ended: {traj.termination}"
    )
    print(
        f"  contact 1 on the object at ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) mm; largest "
        f"residual {traj.max_residual():.2e}"
    )
    write_trajectory(traj, files)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        from .plotting import plot_hemi_ellipsoid, save_figure
        from .thesis import hemi_ellipsoid_program

        wrote(save_figure(plot_hemi_ellipsoid(traj, hemi_ellipsoid_program()), args.plot))
    return 0
