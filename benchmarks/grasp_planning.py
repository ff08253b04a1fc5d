"""Time to a verified plan for user grasps, with the card's own planner as the baseline.

    python benchmarks/grasp_planning.py [--goals 6] [--knots 20] [--spatial-goals 4]

writes ``benchmarks/results/grasp_planning.{csv,md}``.

1. **Reachable goals.** Three grasps (a 60 × 40 mm rectangle under three unequal fingers,
   a hexagon under four on a table with a constant load, a disc under two), each simulated
   under seeded random constant fingertip velocities for 1 s; the final state is the goal,
   so it is reachable. Four goal kinds per motion: rotation, rotation + position, rotation
   + finger 0's contact, and contacts only (rotation free). ``Planner(grasp).plan`` must
   return a plan whose re-simulation (``plan.verification``) reaches every goal; the time
   is the wall time of ``plan()`` (guess, solves, verification), one process, after a first
   plan that builds and compiles the NLP.
2. **Baseline, same run.** The thesis' card turned by −20°, −40°, −60°, −78.52°: by
   ``CardPlanner`` (its own tuned routes) and by ``Planner`` on the card written as a grasp.
3. **Spatial.** The built-in ``ellipsoid_on_table.toml`` (four unequal fingers at two
   heights, on a table) under seeded random constant fingertip velocities in the contact
   frames; goal kinds yaw, yaw + position, yaw + finger 1's height, all heights. Baseline in
   the same run: the thesis' hemi-ellipsoid turned by −30° to contact heights of 2 cm, by
   ``HemiEllipsoidPlanner`` and by ``Planner`` on ``hemi_ellipsoid_on_lifter.toml``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import stamp, write

from planner import (
    CardPlanner,
    ConvexPolygon,
    Disc,
    Finger,
    FingertipMotion,
    Goal,
    PlanarGrasp,
    Planner,
    PlannerError,
    Rectangle,
    Support,
    simulate_grasp,
)

KINDS = ("rotation", "rotation+position", "rotation+contact", "contacts")
SPATIAL_KINDS = ("yaw", "yaw+position", "yaw+height", "heights")


def _grasps() -> dict[str, PlanarGrasp]:
    still = FingertipMotion.constant([0.0, 0.0])
    a = np.arange(6) * np.pi / 3

    def finger(c: Any, mu: float, fn: float, lam: float) -> Finger:
        return Finger(contact=c, mu=mu, fn=fn, lam=lam, motion=still)

    return {
        "rectangle, 3 fingers": PlanarGrasp(
            shape=Rectangle(0.06, 0.04),
            fingers=(
                finger([0.0, 0.015], 0.8, 1.0, 3e-3),
                finger([-0.02, -0.012], 0.6, 1.5, 2e-3),
                finger([0.022, -0.01], 0.7, 0.8, 4e-3),
            ),
        ),
        "hexagon on a table, 4 fingers": PlanarGrasp(
            shape=ConvexPolygon(0.03 * np.stack([np.cos(a), np.sin(a)], -1)),
            fingers=(
                finger([0.015, 0.0], 0.9, 2.0, 3e-3),
                finger([-0.012, 0.004], 0.7, 1.2, 2e-3),
                finger([0.0, 0.015], 0.5, 1.0, 4e-3),
                finger([0.002, -0.016], 0.8, 0.7, 2.5e-3),
            ),
            support=Support(mu=0.3, radius=0.01),
            mass=0.05,
            external_wrench=[0.05, 0.0, 0.0],
        ),
        "disc, 2 fingers": PlanarGrasp(
            shape=Disc(0.025),
            fingers=(finger([0.01, 0.0], 0.9, 2.0, 3e-3), finger([-0.012, 0.002], 0.6, 1.0, 2e-3)),
        ),
    }


def _goal(kind: str, tr: Any) -> Goal:
    theta, position, contacts = float(tr.pose[-1, 2]), tr.pose[-1, :2], tr.contacts_body[-1]
    if kind == "rotation":
        return Goal(rotation=theta)
    if kind == "rotation+position":
        return Goal(rotation=theta, position=position)
    if kind == "rotation+contact":
        return Goal(rotation=theta, contacts={0: contacts[0]})
    return Goal(contacts=dict(enumerate(contacts)))


def _spatial_goal(kind: str, tr: Any) -> Goal:
    q = tr.quaternion[-1]
    yaw, heights = float(2.0 * np.arctan2(q[3], q[0])), tr.contacts_body[-1, :, 2]
    if kind == "yaw":
        return Goal(rotation=yaw)
    if kind == "yaw+position":
        return Goal(rotation=yaw, position=tr.position[-1, :2])
    if kind == "yaw+height":
        return Goal(rotation=yaw, heights={0: float(heights[0])})
    return Goal(heights={i: float(z) for i, z in enumerate(heights)})


def _spatial(goals: int, knots: int, rng: Any) -> tuple[list[list[float]], list[str]]:
    """Part 3 (see the module docstring): the CSV rows and the report's lines."""
    from planner import HemiEllipsoidPlanner, load_grasp, problems, simulate_spatial_grasp

    folder = Path(problems.__file__).parent
    base = load_grasp(folder / "ellipsoid_on_table.toml")[0]
    planner = Planner(base, knots=knots, max_speed=0.012)
    planner.plan(Goal(rotation=0.05))  # builds and compiles
    rows: list[list[float]] = []
    found: dict[str, list[tuple[float, bool, bool]]] = {k: [] for k in SPATIAL_KINDS}
    done = 0
    while done < goals:
        speeds = rng.uniform(-4e-3, 4e-3, (base.n_fingers, 2))
        fingers = tuple(
            dataclasses.replace(f, motion=FingertipMotion.constant(v))
            for f, v in zip(base.fingers, speeds, strict=True)
        )
        try:
            tr = simulate_spatial_grasp(dataclasses.replace(base, fingers=fingers), 1.0)
        except PlannerError:
            continue
        lo, hi = planner.problem.height_bounds
        if not np.all((tr.contacts_body[-1, :, 2] > lo) & (tr.contacts_body[-1, :, 2] < hi)):
            continue
        done += 1
        for k_index, kind in enumerate(SPATIAL_KINDS):
            print(f"ellipsoid on a table, motion {done}, {kind} ...", file=sys.stderr)
            seconds, ok, _, optimal = _timed(planner, _spatial_goal(kind, tr), duration=1.0)
            rows.append([2, 0, done, k_index, seconds, float(ok), float(optimal)])
            found[kind].append((seconds, ok, optimal))
    lines = [
        "",
        "## Spatial: the ellipsoid on a table (four unequal fingers at two heights)",
        "",
        f"`Planner(ellipsoid_on_table, knots={knots}).plan(goal, duration=1 s)`, {goals} seeded "
        "random motions (fingertip velocities up to 4 mm/s in the contact frames), after one "
        "plan that built the NLP; re-simulated by `simulate_spatial_grasp`.",
        "",
        "| goal | verified | optimal | median s (verified) | max s |",
        "|---|---|---|---|---|",
    ]
    for kind, got in found.items():
        good = [s for s, ok, _ in got if ok]
        optimal = sum(1 for _, ok, opt in got if ok and opt)
        median = f"{np.median(good):.2f}" if good else "–"
        lines.append(
            f"| {kind} | {len(good)}/{len(got)} | {optimal} | {median} | "
            f"{max(s for s, _, _ in got):.2f} |"
        )
    hemi_file = load_grasp(folder / "hemi_ellipsoid_on_lifter.toml")[0]
    general = Planner(hemi_file, knots=knots, max_speed=0.015)
    own = HemiEllipsoidPlanner(knots=knots)
    print("the hemi-ellipsoid, both planners ...", file=sys.stderr)
    a = _timed(own, np.radians(-30.0), heights=0.02)
    b = _timed(general, Goal(rotation=np.radians(-30.0), heights={i: 0.02 for i in range(3)}))
    rows.append([3, 0, 0, -30.0, a[0], float(a[1]), float(a[3])])
    rows.append([3, 1, 0, -30.0, b[0], float(b[1]), float(b[3])])
    lines += [
        "",
        "Baseline, same run: the hemi-ellipsoid on its lifter turned by −30° to contact heights "
        "of 2 cm (first plan of each planner, its NLP built inside the time).",
        "",
        "| planner | seconds | verified | optimal |",
        "|---|---|---|---|",
        f"| HemiEllipsoidPlanner (its objective: effort, its duration rule) | {a[0]:.2f} | "
        f"{a[1]} | {a[3]} |",
        f"| Planner on hemi_ellipsoid_on_lifter.toml (nrb) | {b[0]:.2f} | {b[1]} | {b[3]} |",
    ]
    return rows, lines


def _timed(planner: Any, *args: Any, **kw: Any) -> tuple[float, bool, str, bool]:
    """Seconds, verified, why not, and whether the plan is an optimum of its NLP."""
    t0 = time.perf_counter()
    try:
        plan = planner.plan(*args, **kw)
    except PlannerError as exc:
        return time.perf_counter() - t0, False, str(exc).split(" (solver")[0][:80], False
    ok = plan.verification is not None and plan.verification.ok
    return time.perf_counter() - t0, ok, "", bool(plan.solver.get("optimal", True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--goals", type=int, default=6, help="random motions per grasp")
    parser.add_argument("--knots", type=int, default=20)
    parser.add_argument(
        "--spatial-goals", type=int, default=4, help="random motions of the spatial grasp"
    )
    args = parser.parse_args()
    rng = np.random.default_rng(7)
    rows, lines_by_kind = [], {k: [] for k in KINDS}
    for g_index, (name, base) in enumerate(_grasps().items()):
        planner = Planner(base, knots=args.knots, max_speed=0.012)
        planner.plan(Goal(rotation=float(base.pose[2]) + 0.05))  # builds and compiles
        done = 0
        while done < args.goals:
            speeds = rng.uniform(-4e-3, 4e-3, (base.n_fingers, 2))
            fingers = tuple(
                dataclasses.replace(f, motion=FingertipMotion.constant(v))
                for f, v in zip(base.fingers, speeds, strict=True)
            )
            try:
                tr = simulate_grasp(dataclasses.replace(base, fingers=fingers), 1.0)
            except PlannerError:
                continue
            if tr.termination != "end of the motion":
                continue
            done += 1
            for k_index, kind in enumerate(KINDS):
                print(f"{name}, motion {done}, {kind} ...", file=sys.stderr)
                seconds, ok, why, optimal = _timed(planner, _goal(kind, tr), duration=1.0)
                rows.append([0, g_index, done, k_index, seconds, float(ok), float(optimal)])
                lines_by_kind[kind].append((name, seconds, ok, why, optimal))
    from planner.problems import card as card_problem

    card = card_problem.make()
    as_grasp = PlanarGrasp(
        shape=Rectangle(card.width, card.height),
        fingers=tuple(
            Finger(
                contact=[0.0, y],
                mu=card.mu,
                fn=card.fn,
                lam=card.lam,
                motion=FingertipMotion.constant([0.0, 0.0]),
            )
            for y in (card.y0, -card.y0)
        ),
    )
    card_planner, grasp_planner = (
        CardPlanner(knots=args.knots),
        Planner(as_grasp, knots=args.knots, max_speed=3 * card.v),
    )
    card_planner.plan(np.radians(-10.0))
    grasp_planner.plan(Goal(rotation=np.radians(-10.0)))
    baseline = []
    for turn in (-20.0, -40.0, -60.0, -78.52):
        print(f"the card, {turn}° ...", file=sys.stderr)
        a = _timed(card_planner, np.radians(turn), warm=False)
        b = _timed(grasp_planner, Goal(rotation=np.radians(turn)))
        baseline.append((turn, a, b))
        rows.append([1, 0, 0, turn, a[0], float(a[1]), float(a[3])])
        rows.append([1, 1, 0, turn, b[0], float(b[1]), float(b[3])])
    lines = [
        "# Time to a verified plan: user grasps, and the card's own planner as the baseline",
        "",
        stamp(["numpy", "scipy", "casadi"]),
        "",
        f"`Planner(grasp, knots={args.knots}).plan(goal, duration=1 s)` for goals reachable by "
        f"construction ({args.goals} seeded random constant-velocity motions of 1 s per grasp, "
        "up to 4 mm/s; the final state is the goal); wall time of `plan()` including its "
        "verification by re-simulation, after one plan that built the NLP. 'Verified' counts "
        "plans returned with `verification.ok`; every other call raised `PlanningError`. "
        "'Optimal' counts the verified plans that are optima of their NLP; the others came "
        "from shooting (a feasible motion to the goal) where the NLP did not converge from "
        "it, and say so in `plan.solver['optimal']`.",
        "",
        "| goal | grasp | verified | optimal | median s (verified) | max s |",
        "|---|---|---|---|---|---|",
    ]
    for kind in KINDS:
        for name in _grasps():
            got = [(s, ok, opt) for n, s, ok, _, opt in lines_by_kind[kind] if n == name]
            good = [s for s, ok, _ in got if ok]
            optimal = sum(1 for _, ok, opt in got if ok and opt)
            median = f"{np.median(good):.2f}" if good else "–"
            lines.append(
                f"| {kind} | {name} | {len(good)}/{len(got)} | {optimal} | {median} | "
                f"{max(s for s, _, _ in got):.2f} |"
            )
    lines += [
        "",
        "## Baseline: the card turned, `CardPlanner` (cold) against `Planner` on the card "
        "as a grasp",
        "",
        "| turn | CardPlanner [s] | verified | Planner [s] | verified |",
        "|---|---|---|---|---|",
    ]
    for turn, a, b in baseline:
        lines.append(f"| {turn:g}° | {a[0]:.2f} | {a[1]} | {b[0]:.2f} | {b[1]} |")
    spatial_rows, spatial_lines = _spatial(args.spatial_goals, args.knots, rng)
    rows += spatial_rows
    lines += spatial_lines
    csv, md = write(
        "grasp_planning",
        [
            "part",
            "grasp_or_planner",
            "motion",
            "kind_or_turn_deg",
            "seconds",
            "verified",
            "optimal",
        ],
        rows,
        "\n".join(lines) + "\n",
    )
    print(f"wrote {csv} and {md}", file=sys.stderr)


if __name__ == "__main__":
    main()
