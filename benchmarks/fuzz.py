"""Fuzz the public surface: generated bad inputs at the API, the CLI and the file loaders.

    python benchmarks/fuzz.py [--inputs 10000] [--seed 20261213]

Every input ends in one of four outcomes:

- ``refused``: the package's own error (:class:`planner.exceptions.PlannerError`) — the
  right answer for a bad input;
- ``returned``: a result with only finite numbers (some generated inputs are valid);
- ``crash``: any other exception escaped (a traceback for the user) — a fault;
- ``nan``: a result holding NaN or inf — a fault.

The CLI counts as ``refused`` when it exits 1 or 2 with one line on standard error, and as a
``crash`` when an exception escapes ``planner.cli.main``. The same seed gives the same inputs
and, the tests require, the same outcomes. Writes ``benchmarks/results/fuzz.{csv,md}``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import stamp, write

from planner import cli
from planner.decomposition import project, project_batch, solve_decomposition
from planner.exceptions import PlannerError
from planner.friction import EllipticLimitSurface, PowerLawPressure
from planner.kinematics import (
    contact_frame,
    contact_weights,
    planar_grasp_jacobian,
    spatial_grasp_jacobian,
)
from planner.plan import load_plan
from planner.problems import card, hemi_ellipsoid
from planner.spatial import FingertipSchedule, load_spatial_trajectory
from planner.surfaces import Ellipsoid
from planner.trajectory import PlanarTrajectory

OUTCOMES = ("refused", "returned", "crash", "nan")
TARGETS = (
    "cli",
    "decomposition",
    "ellipsoid",
    "file loaders",
    "fingertip schedule",
    "kinematics",
    "limit surface",
    "pressure model",
    "problems",
)


def bad_value(rng: np.random.Generator, shape: tuple[int, ...]) -> Any:
    """A value of one of the kinds users get wrong: special floats, wrong shapes and types."""
    kind = int(rng.integers(0, 12))
    good = rng.normal(size=shape) * 0.01
    if kind == 0:
        good.flat[int(rng.integers(0, max(good.size, 1)))] = np.nan
        return good
    if kind == 1:
        good.flat[int(rng.integers(0, max(good.size, 1)))] = np.inf * rng.choice([-1, 1])
        return good
    if kind == 2:
        return np.zeros(shape)
    if kind == 3:
        return -np.abs(good) - 1.0
    if kind == 4:  # wrong shape
        return rng.normal(size=(*shape, 2)) if shape else rng.normal(size=3)
    if kind == 5:
        return rng.normal(size=tuple(max(s - 1, 0) for s in shape) or (0,))
    if kind == 6:
        return "abc"
    if kind == 7:
        return None
    if kind == 8:
        return {"a": 1}
    if kind == 9:
        return [["x"] * 2] * 2
    if kind == 10:
        return good * 1e300
    return good  # sometimes valid


def _finite(result: Any) -> bool:
    """Whether every number reachable in a result is finite."""
    if result is None or isinstance(result, (str, bool)):
        return True
    if isinstance(result, (int, float, np.number)):
        return bool(np.isfinite(result))
    if isinstance(result, np.ndarray):
        return result.dtype.kind not in "fc" or bool(np.all(np.isfinite(result)))
    if isinstance(result, (list, tuple)):
        return all(_finite(r) for r in result)
    if hasattr(result, "__dict__"):
        return all(_finite(v) for v in vars(result).values() if not callable(v))
    return True


def run_one(call: Callable[[], Any]) -> tuple[str, str]:
    """``(outcome, detail)`` of one call."""
    try:
        result = call()
    except PlannerError as exc:
        return "refused", type(exc).__name__
    except Exception as exc:  # a fault: anything else escaped
        return "crash", f"{type(exc).__name__}: {exc}"[:200]
    if _finite(result) or (
        getattr(call, "allow_inf", False) and not np.any(np.isnan(np.asarray(result, float)))
    ):
        return "returned", ""
    cells = [c.cell_contents for c in (call.__closure__ or ())]
    shown = ", ".join(
        np.array2string(c, precision=3, threshold=8) if isinstance(c, np.ndarray) else repr(c)
        for c in cells
        if not callable(c)
    )
    return "nan", f"non-finite result from ({shown})"[:300].replace("\n", " ")


# --- targets: each draws its bad arguments and returns the call ----------------------------------


def _surface(rng: np.random.Generator) -> Callable[[], Any]:
    n = int(rng.integers(1, 4))
    args = [bad_value(rng, (n,)) if rng.random() < 0.5 else np.full(n, 0.5) for _ in range(3)]
    method = rng.choice(["gauge", "wrench_from_slip", "classify", "dissipation", "slip_direction"])
    wrench = bad_value(rng, (n, 3))

    def call() -> Any:
        return getattr(EllipticLimitSurface(*args), str(method))(wrench)

    # An infinite gauge is an answer: a load the contact cannot carry at all (a moment on a
    # hard finger, any load at zero normal force) is infinitely far outside its surface.
    call.allow_inf = method == "gauge"  # type: ignore[attr-defined]
    return call


def _pressure(rng: np.random.Generator) -> Callable[[], Any]:
    args = [bad_value(rng, ()) for _ in range(3)]
    return lambda: PowerLawPressure(*args).max_moment(bad_value(rng, ()))


def _kinematics(rng: np.random.Generator) -> Callable[[], Any]:
    n = int(rng.integers(1, 5))
    which = int(rng.integers(0, 4))
    if which == 0:
        points, angles = bad_value(rng, (n, 2)), bad_value(rng, (n,))
        return lambda: planar_grasp_jacobian(points, angles)
    if which == 1:
        normal = bad_value(rng, (n, 3))
        return lambda: contact_frame(normal)
    if which == 2:
        points, frames = bad_value(rng, (n, 3)), bad_value(rng, (n, 3, 3))
        return lambda: spatial_grasp_jacobian(points, frames)
    radius = bad_value(rng, (n,))
    return lambda: contact_weights(radius)


def _decomposition(rng: np.random.Generator) -> Callable[[], Any]:
    n = int(rng.integers(2, 4))
    J = planar_grasp_jacobian(rng.uniform(-0.03, 0.03, (n, 2)), np.zeros(n))
    v, W = rng.normal(size=3 * n) * 1e-3, np.tile([1.0, 1.0, 1e-4], n)
    slot = int(rng.integers(0, 3))
    args: list[Any] = [J, v, W]
    args[slot] = bad_value(rng, np.shape(args[slot]))
    which = int(rng.integers(0, 3))
    if which == 0:
        return lambda: project(*args)
    if which == 1:
        return lambda: project_batch(
            np.asarray(args[0])[None] if slot else args[0], args[1], args[2]
        )
    solver = str(rng.choice(["osqp", "nope", "daqp"]))
    return lambda: solve_decomposition(*args, solver=solver)


def _problems(rng: np.random.Generator) -> Callable[[], Any]:
    module = card if rng.random() < 0.5 else hemi_ellipsoid
    names = [n for n in (card.PARAMETERS if module is card else hemi_ellipsoid.PARAMETERS)]
    name = str(rng.choice([*names, "speed"]))
    value = bad_value(rng, ())
    return lambda: module.make(**{name: value})


def _surfaces(rng: np.random.Generator) -> Callable[[], Any]:
    axes = [bad_value(rng, ()) if rng.random() < 0.3 else 0.03 for _ in range(3)]
    z, psi = bad_value(rng, (2,)), bad_value(rng, (2,))
    return lambda: Ellipsoid(*axes).point_at(z, psi)


def _schedule(rng: np.random.Generator) -> Callable[[], Any]:
    t, v = bad_value(rng, (3,)), bad_value(rng, (2, 3, 2))
    return lambda: FingertipSchedule(t, v)


def _cli(rng: np.random.Generator, folder: Path) -> Callable[[], Any]:
    """A command whose bad option must be refused before any long computation."""
    junk = str(rng.choice(["nan", "-1", "abc", "inf", "1e400", "", "0", "3deg", "x=1"]))
    options = [
        ["thesis", "card", "--set", f"{rng.choice(['y0', 'mu', 'fn', 'v', 'dtau', 'zz'])}={junk}"],
        ["thesis", "hemi-ellipsoid", "--set", f"{rng.choice(['a', 'z0', 'dt', 'q'])}={junk}"],
        ["simulate", "card", "--set", f"{rng.choice(['y0', 'mu', 'width', 'w'])}={junk}"],
        ["simulate", "card", "--dt", junk, "--mode", "thesis"],
        ["plan", "card", "--goal", f"theta={junk}", "--out", str(folder / "p.json")],
        ["plan", "card", "--goal", "theta=-10deg", "--goal", f"contact1={junk}"],
        ["plan", "hemi-ellipsoid", "--goal", f"yaw={junk}", "--goal", "heights=0.02"],
        ["plan", "hemi-ellipsoid", "--goal", "yaw=-1deg", "--goal", f"heights={junk}"],
        ["plan", "card", "--goal", "theta=-1deg", "--out", str(folder / f"no/{junk}.json")],
        ["figure", str(rng.choice(["4.4", "9.9", junk])), "--out", str(folder / f"f{junk}.jpg")],
        ["verify", str(folder / f"missing{junk}.json")],
    ]
    argv = options[int(rng.integers(0, len(options)))]
    if argv[0] == "plan":
        # One knot is refused when the NLP is built, after the goal is parsed: a junk value
        # that happens to be a valid goal does not start a solve.
        argv = [*argv, "--knots", "1"]
        if "--out" not in argv:
            argv = [*argv, "--out", str(folder / "p.json")]

    def call() -> Any:
        err = io.StringIO()
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            try:
                code = cli.main(argv)
            except SystemExit as exc:  # argparse's own usage errors: exit 2, one message
                code = exc.code if isinstance(exc.code, int) else 2
        lines = [line for line in err.getvalue().splitlines() if line.strip()]
        if code == 0:
            return None
        if code in (1, 2) and "Traceback" not in err.getvalue() and lines:
            raise PlannerError(lines[-1])  # counted as refused: a clear one-line answer
        raise RuntimeError(f"exit {code}: {err.getvalue()[:200]}")

    return call


def _files(rng: np.random.Generator, folder: Path, seeds: dict[str, str]) -> Callable[[], Any]:
    """A damaged copy of a valid result file, read by its loader."""
    kind = str(rng.choice(list(seeds)))
    text = seeds[kind]
    damage = int(rng.integers(0, 7))
    if damage == 0:  # truncated
        text = text[: int(rng.integers(0, len(text)))]
    elif damage == 1:  # NaN literal
        text = text.replace("0.", "NaN, 0.", 1)
    elif damage in (2, 3, 4, 5):
        doc = json.loads(text)
        keys = [k for k in doc if k != "format"]
        key = str(rng.choice(keys))
        if damage == 2:
            del doc[key]
        elif damage == 3:
            doc[key] = str(rng.choice(["abc", "[1, 2"]))
        elif damage == 4:
            doc[key] = [[1e308] * 3] * 5
        else:
            doc["format"] = doc["format"].replace("/1", "/2")
        text = json.dumps(doc)
    else:  # enormous
        text = json.dumps({"format": json.loads(seeds[kind])["format"], "t": [0.0] * 200_000})
    path = folder / f"damaged-{kind}.json"
    path.write_text(text, encoding="utf-8")
    loader = {
        "plan": load_plan,
        "hemi-plan": load_plan,
        "trajectory": PlanarTrajectory.from_json,
        "spatial": load_spatial_trajectory,
    }[kind]
    return lambda: loader(path)


def seed_files(folder: Path) -> dict[str, str]:
    """Valid files of every kind, made once (small: a 6-knot plan, short simulations)."""
    from planner.planning import CardPlanner
    from planner.simulate import simulate_card
    from planner.spatial import simulate_hemi_ellipsoid
    from planner.spatial_planning import HemiEllipsoidPlanner

    plan = CardPlanner(knots=6).plan(np.radians(-20.0), verify=False)
    hemi = HemiEllipsoidPlanner(knots=6).plan(np.radians(-10.0), 0.03, verify=False)
    out = {
        "plan": plan.save(folder / "plan.json"),
        "hemi-plan": hemi.save(folder / "hemi.json"),
        "trajectory": simulate_card().to_json(folder / "card.json"),
        "spatial": simulate_hemi_ellipsoid().to_json(folder / "hemi-trajectory.json"),
    }
    return {k: Path(p).read_text(encoding="utf-8") for k, p in out.items()}


def fuzz(
    inputs: int, seed: int, seeds: dict[str, str] | None = None
) -> tuple[Counter[tuple[str, str]], list[list[Any]]]:
    """Throw ``inputs`` generated inputs at the public surface; outcomes per target.

    ``seeds``: the valid files to damage (default: made by :func:`seed_files`).
    """
    rng = np.random.default_rng(seed)
    counts: Counter[tuple[str, str]] = Counter()
    faults: list[list[Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        seeds = seed_files(folder) if seeds is None else seeds
        targets: dict[str, Callable[[np.random.Generator], Callable[[], Any]]] = {
            "limit surface": _surface,
            "pressure model": _pressure,
            "kinematics": _kinematics,
            "decomposition": _decomposition,
            "problems": _problems,
            "ellipsoid": _surfaces,
            "fingertip schedule": _schedule,
            "cli": lambda r: _cli(r, folder),
            "file loaders": lambda r: _files(r, folder, seeds),
        }
        names = list(targets)
        with np.errstate(all="ignore"):
            for i in range(inputs):
                name = names[i % len(names)]
                outcome, detail = run_one(targets[name](rng))
                counts[(name, outcome)] += 1
                if outcome in ("crash", "nan"):
                    faults.append([i, name, outcome, detail])
                if (i + 1) % 1000 == 0:
                    print(f"{i + 1}/{inputs}", file=sys.stderr, flush=True)
    return counts, faults


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--inputs", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=20261213)
    args = parser.parse_args()
    counts, faults = fuzz(args.inputs, args.seed)
    targets = sorted({name for name, _ in counts})
    rows = [[name, *(counts[(name, o)] for o in OUTCOMES)] for name in targets]
    total = [sum(counts[(n, o)] for n in targets) for o in OUTCOMES]
    lines = [
        "# Fuzzing the public surface",
        "",
        stamp(),
        "",
        f"`python benchmarks/fuzz.py --inputs {args.inputs} --seed {args.seed}`: generated bad "
        "inputs (NaN, ±inf, zero, negative, wrong shapes and types, unknown names, damaged "
        "files) at the API, the CLI and the file loaders. *refused*: the package's own error "
        "(or, for the CLI, exit 1/2 with one line on standard error); *returned*: a finite "
        "result; *crash*: another exception escaped; *nan*: a non-finite result.",
        "",
        "| target (index in the CSV) | " + " | ".join(OUTCOMES) + " |",
        "|" + "---|" * (len(OUTCOMES) + 1),
        *[
            f"| {r[0]} ({TARGETS.index(r[0])}) | " + " | ".join(str(v) for v in r[1:]) + " |"
            for r in rows
        ],
        "| **all** | " + " | ".join(str(v) for v in total) + " |",
        "",
    ]
    if faults:
        lines += ["## Faults", "", "| input | target | outcome | detail |", "|---|---|---|---|"]
        lines += [f"| {f[0]} | {f[1]} | {f[2]} | {f[3]} |" for f in faults[:50]]
        lines.append("")
    # The CSV: one row per target (numbered as in TARGETS), the outcome counts.
    numbered = [[float(TARGETS.index(r[0])), *map(float, r[1:])] for r in rows]
    write("fuzz", ["target_index", *OUTCOMES], numbered, "\n".join(lines))
    print("\n".join(lines))
    if faults:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
