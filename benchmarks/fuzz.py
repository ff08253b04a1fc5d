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
import inspect
import io
import json
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

matplotlib.use("Agg")  # files only: never open a window
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import stamp, write

from planner import cli, plotting
from planner.decomposition import project, project_batch, solve_decomposition
from planner.exceptions import PlannerError
from planner.friction import EllipticLimitSurface, PowerLawPressure
from planner.kinematics import (
    contact_frame,
    contact_weights,
    planar_grasp_jacobian,
    spatial_grasp_jacobian,
)
from planner.nlp import PlanarPlanProblem, build_plan_nlp
from planner.plan import load_plan
from planner.problems import card, hemi_ellipsoid
from planner.simulate import simulate_card, simulate_planar_motion
from planner.spatial import (
    FingertipSchedule,
    HemiEllipsoidSetup,
    load_spatial_trajectory,
    simulate_hemi_ellipsoid,
)
from planner.spatial_nlp import HemiPlanProblem, build_hemi_plan_nlp, objective_weights
from planner.surfaces import Ellipsoid
from planner.trajectory import PlanarTrajectory

OUTCOMES = ("refused", "returned", "crash", "nan")

#: Faults the fuzz found and that are not fixed yet (left out of the generated inputs until
#: they are): none at present.
DEFERRED: tuple[str, ...] = ()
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
    "card simulator",
    "planar simulator",
    "hemi simulator",
    "card planner",
    "card goals",
    "hemi planner",
    "nlp builders",
    "plotting",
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


JUNK = ("nan", "-1", "abc", "inf", "-inf", "1e400", "", "0", "3deg", "x=1", "--", "1,2", "é")


def _cli(rng: np.random.Generator, folder: Path, paths: dict[str, Path]) -> Callable[[], Any]:
    """Every command and option of the CLI, one given junk, the rest valid and cheap.

    Whatever could start a long computation is paired with an argument that is refused
    before it (``--knots 1``, an unknown ``--set``), so a junk value that happens to be
    valid is still checked and then stops; a few cheap commands run for real.
    """
    junk = str(rng.choice(JUNK))
    out = str(folder / "p.json")
    missing = str(folder / "none" / f"x{junk}")
    path = [str(folder / f"o{junk}"), missing, str(folder), str(folder / f"o{junk}.txt")][
        int(rng.integers(0, 4))
    ]
    plan_file = str(rng.choice([str(paths["plan"]), str(paths["hemi-plan"])]))
    stop = ["--knots", "1"]  # refused by the NLP build, after the goal and the outputs
    card_goal = ["--goal", "theta=-10deg"]
    hemi_goal = ["--goal", "yaw=-5deg", "--goal", "heights=0.035"]
    card_names = ["y0", "mu", "fn", "v", "dtau", "zz", "width", "mn_max", "n_max", "rate"]
    hemi_names = ["a", "z0", "dt", "q", "n_fingers", "mu", "support_force", "mass", "t_end"]
    sim_card = ["simulate", "card"]
    sim_hemi = ["simulate", "hemi-ellipsoid"]
    spoil = ["--set", "zz=1"]  # refused after the output paths were checked
    options: list[list[str]] = [
        # top level
        [str(rng.choice(["--help", "--version", "-h", "--nope", "nope", "-x", junk]))],
        [],
        [str(rng.choice(["thesis", "simulate", "plan"]))],
        # thesis
        ["thesis", "card", "--set", f"{rng.choice(card_names)}={junk}"],
        ["thesis", "card", "--set", str(rng.choice(["y0", "=1", "y0=", junk]))],
        ["thesis", "card", "--rate", junk],
        ["thesis", "card", "--csv", path],
        ["thesis", "hemi-ellipsoid", "--set", f"{rng.choice(hemi_names)}={junk}"],
        ["thesis", "hemi-ellipsoid", "--csv", path],
        ["thesis", str(rng.choice(["square", junk]))],
        # simulate
        [*sim_card, "--set", f"{rng.choice(card_names)}={junk}"],
        [*sim_card, "--dt", junk, "--mode", "thesis"],
        [*sim_card, "--mode", junk, *spoil],
        [*sim_card, str(rng.choice(["--csv", "--json", "--plot", "--animate"])), path, *spoil],
        [*sim_hemi, "--set", f"{rng.choice(hemi_names)}={junk}", "--set", "zz=1"],
        [*sim_hemi, "--set", f"{rng.choice(hemi_names)}={junk}", "--dt", "-1"],
        [*sim_hemi, "--dt", junk, "--mode", "thesis"],
        [*sim_hemi, "--mode", junk, *spoil],
        [*sim_hemi, str(rng.choice(["--csv", "--json", "--plot", "--animate"])), path, *spoil],
        # plan card
        ["plan", "card", "--goal", f"theta={junk}", *stop],
        ["plan", "card", *card_goal, "--goal", f"{rng.choice(['contact1', 'contact2'])}={junk}"],
        ["plan", "card", *card_goal, "--goal", f"{rng.choice(['x', 'y', 'z'])}={junk}", *stop],
        ["plan", "card", "--goal", str(rng.choice(["theta", "=1", junk])), *stop],
        ["plan", "card", *card_goal, "--knots", str(rng.choice([*JUNK, "1", "-5", "2.5"]))],
        ["plan", "card", *card_goal, "--objective", junk, *stop],
        ["plan", "card", *card_goal, "--duration", junk, *stop],
        ["plan", "card", *card_goal, "--spin", junk, *stop],
        ["plan", "card", *card_goal, "--set", f"{rng.choice(card_names)}={junk}", *stop],
        ["plan", "card", *card_goal, str(rng.choice(["--out", "--plot", "--animate"])), path],
        ["plan", "card", *card_goal, "--knots", "1", "NO-OUT"],  # argparse refuses
        # plan hemi-ellipsoid
        ["plan", "hemi-ellipsoid", "--goal", f"yaw={junk}", "--goal", "heights=0.03", *stop],
        ["plan", "hemi-ellipsoid", "--goal", "yaw=-1deg", "--goal", f"heights={junk}", *stop],
        ["plan", "hemi-ellipsoid", "--goal", f"{rng.choice(['pitch', 'yaw'])}={junk}", *stop],
        ["plan", "hemi-ellipsoid", *hemi_goal, "--knots", str(rng.choice([*JUNK, "1", "-2"]))],
        ["plan", "hemi-ellipsoid", *hemi_goal, "--objective", junk, *stop],
        ["plan", "hemi-ellipsoid", *hemi_goal, "--duration", junk, *stop],
        ["plan", "hemi-ellipsoid", *hemi_goal, "--spin", junk, *stop],
        ["plan", "hemi-ellipsoid", *hemi_goal, "--set", f"{rng.choice(hemi_names)}={junk}", *stop],
        [
            "plan",
            "hemi-ellipsoid",
            *hemi_goal,
            str(rng.choice(["--out", "--plot", "--animate"])),
            path,
        ],
        # verify, replay, export-mjcf: bad files and bad outputs
        ["verify", str(rng.choice([path, missing, str(folder)]))],
        ["verify", str(paths[str(rng.choice(["trajectory", "spatial"]))])],
        ["verify", plan_file, junk],
        ["replay", str(rng.choice([path, missing, str(paths["trajectory"])]))],
        ["replay", str(paths["trajectory"]), str(rng.choice(["--out", "--plot", "--video"])), path],
        [
            "export-mjcf",
            str(rng.choice([path, missing, str(paths["hemi-plan"])])),
            str(folder / "m.xml"),
        ],
        ["export-mjcf", str(paths["plan"]), path],
        # figure
        ["figure", str(rng.choice(["4.4", "9.9", junk])), "--out", str(folder / f"f{junk}.jpg")],
        ["figure", str(rng.choice(["4.1", "2.5"])), "--out", path],
        ["figure", str(rng.choice(["4.1", junk]))],
        ["figure", "--list", junk],
        # bench: never started (a bad choice, a bad preset, or --out an existing file)
        ["bench", junk],
        ["bench", "qp", "--settings", junk],
        ["bench", str(rng.choice(["qp", "nlp", "all"])), "--out", str(paths["plan"])],
    ]
    argv = options[int(rng.integers(0, len(options)))]
    if argv[-1:] == ["NO-OUT"]:
        argv = argv[:-1]
    elif argv[:1] == ["plan"] and len(argv) > 2 and "--out" not in argv:
        argv = [*argv, "--out", out]

    def call() -> Any:
        err = io.StringIO()
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            try:
                code = cli.main(argv)
            except SystemExit as exc:  # argparse's own usage errors: exit 2, one message
                code = exc.code if isinstance(exc.code, int) else 2
        text = err.getvalue()
        lines = [line for line in text.splitlines() if line.strip()]
        if code == 0 and "Traceback" not in text:
            return None
        if code in (1, 2) and "Traceback" not in text and lines:
            raise PlannerError(lines[-1])  # counted as refused: a clear one-line answer
        raise RuntimeError(f"exit {code} {argv}: {text[-200:]}")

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


# --- the expensive targets: simulators, planners, NLP builders, plots, every CLI option --------
#
# Each draws one argument to spoil and leaves the others valid and cheap (short motions, few
# knots), so that most inputs are refused by the validation layer before any integration or
# solve; a few valid-but-odd inputs run a real, cheap one.


def bad_scalar(rng: np.random.Generator, good: Any, valid: float = 0.05) -> Any:
    """A scalar argument of a kind users get wrong; ``good`` itself with probability ``valid``."""
    if rng.random() < valid:
        return good
    kinds: list[Any] = [
        np.nan,
        np.inf,
        -np.inf,
        0.0,
        -1.0,
        "abc",
        None,
        [1.0, 2.0],
        {"a": 1},
        1e300,
        -1e-300,
        np.array([np.nan]),
        "1",
        1 + 2j,
    ]
    return kinds[int(rng.integers(0, len(kinds)))]


#: Values that are not real numbers at all (for arguments whose every number starts a solve).
NOT_NUMBERS: tuple[Any, ...] = (np.nan, np.inf, -np.inf, "abc", None, [1.0, 2.0], {"a": 1}, "1")
NOT_NUMBERS += (np.array([np.nan]), 1 + 2j, True)


def _not_finite(rng: np.random.Generator, value: Any) -> Any:
    """``value``, with a NaN put in if it is an array of finite numbers (which would be a goal
    that starts a solve: the solver, not a check, refuses a goal off the card; see DEFERRED)."""
    if isinstance(value, np.ndarray) and value.size and np.all(np.isfinite(value)):
        value = value.copy()
        value.flat[int(rng.integers(0, value.size))] = np.nan
    return value


class Context:
    """What the expensive targets share: a scratch folder, valid objects, built planners."""

    def __init__(self, folder: Path, seeds: dict[str, str]) -> None:
        self.folder = folder
        paths = {}
        for kind, text in seeds.items():
            paths[kind] = folder / f"seed-{kind}.json"
            paths[kind].write_text(text, encoding="utf-8")
        self.paths = paths
        self.plan = load_plan(paths["plan"])
        self.hemi_plan = load_plan(paths["hemi-plan"])
        self.trajectory = PlanarTrajectory.from_json(paths["trajectory"])
        self.spatial = load_spatial_trajectory(paths["spatial"])
        self._planners: dict[str, Any] = {}

    def planner(self, which: str) -> Any:
        """A small planner, built once per fuzz run (its warm starts are part of the run)."""
        from planner.planning import CardPlanner
        from planner.spatial_planning import HemiEllipsoidPlanner

        if which not in self._planners:
            self._planners[which] = {
                "card": lambda: CardPlanner(knots=4),
                "card-contacts": lambda: CardPlanner(knots=4, contact_goal=True),
                "card-position": lambda: CardPlanner(knots=4, translation_goal=True),
                "hemi": lambda: HemiEllipsoidPlanner(knots=4),
            }[which]()
        return self._planners[which]


def _dict(obj: Any) -> dict[str, Any]:
    """A dataclass' fields by name."""
    import dataclasses

    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}


def _fields(obj: Any) -> list[Any]:
    """The values of a dataclass' fields (what a built object was built from)."""
    import dataclasses

    return [getattr(obj, f.name) for f in dataclasses.fields(obj)]


def _card_simulator(rng: np.random.Generator) -> Callable[[], Any]:
    # Thesis mode over 2 s: two Euler steps when every argument is valid.
    kwargs: dict[str, Any] = {"mode": "thesis", "dt": 1.0, "t_max": 2.0}
    slot = str(rng.choice(["card", "mode", "dt", "t_max", "stop_edge", "rtol"]))
    if slot == "card":
        options: list[Any] = ["abc", None, {"y0": 0.01}, 3.0, hemi_ellipsoid.make(), [0.01]]
        options.append(card.make(y0=0.0239, mn_max=1e-9))  # valid, odd: near the edge, hard
        value = options[int(rng.integers(0, len(options)))]
        return lambda: simulate_card(value, **kwargs)
    if slot == "mode":
        kwargs["mode"] = ["nope", "", None, 3, "THESIS", "converged", ["thesis"]][
            int(rng.integers(0, 7))
        ]
    else:
        good = {"dt": 1.0, "t_max": 2.0, "stop_edge": False, "rtol": 1e-6}[slot]
        kwargs[slot] = bad_scalar(rng, good)
    return lambda: simulate_card(**kwargs)


def _planar_simulator(rng: np.random.Generator) -> Callable[[], Any]:
    """Motion control: fingertip velocities given, 0.2 s of motion."""
    n = int(rng.integers(1, 4))
    kwargs: dict[str, Any] = {
        "contacts_body": rng.uniform(-0.01, 0.01, (n, 2)),
        "fingertip_velocity": rng.normal(0, 3e-3, (n, 2)),
        "mu": np.full(n, 0.5),
        "fn": np.full(n, 1.0),
        "lam": np.full(n, 0.005),
        "duration": 0.2,
        "mode": "thesis",
        "dt": 0.1,
        "half_extent": (0.02, 0.02),
    }
    slot = str(rng.choice([*kwargs, "pose", "fingertip_spin", "external_wrench_world", "support"]))
    if slot in ("duration", "dt"):
        kwargs[slot] = bad_scalar(rng, kwargs[slot])
    elif slot == "mode":
        kwargs[slot] = ["nope", None, 1, "converged"][int(rng.integers(0, 4))]
    elif slot == "fingertip_velocity" and rng.random() < 0.3:
        bad = bad_value(rng, (n, 2))
        kwargs[slot] = lambda t: bad  # a function that returns junk
    elif slot == "half_extent":
        kwargs[slot] = bad_value(rng, (2,))
    elif slot == "support":
        kwargs[slot] = [bad_scalar(rng, 0.3, 0.5), bad_scalar(rng, 1.0, 0.5), 0.01]
    else:
        shape = {"pose": (3,), "fingertip_spin": (n,), "external_wrench_world": (3,)}
        kwargs[slot] = bad_value(rng, shape.get(slot, np.shape(kwargs.get(slot))))
    return lambda: simulate_planar_motion(**kwargs)


_SETUP_GOOD = {
    "mu": 1.0,
    "support_mu": 0.5,
    "support_force": 2.0,
    "support_radius": 0.02,
    "z_stop": 0.01,
    "t_end": 0.3,
    "mass": 0.01,
    "gravity": 9.81,
}


def _hemi_simulator(rng: np.random.Generator) -> Callable[[], Any]:
    # 0.3 s of the thesis' motion in one Euler step, when every argument is valid.
    kwargs: dict[str, Any] = {"mode": "thesis", "dt": 0.5}
    setup: dict[str, Any] = {"t_end": 0.3}
    problem: Any = None
    slot = str(rng.choice(["problem", "setup", "setup", "mode", "dt", "rtol", "schedule"]))
    if slot == "problem":
        options: list[Any] = ["abc", 3.0, card.make(), {"a": 0.03}]
        options.append(hemi_ellipsoid.make(n_fingers=4, z0=0.045))  # valid, odd: 4 fingers
        problem = options[int(rng.integers(0, len(options)))]
    elif slot == "setup":
        name = str(rng.choice(list(_SETUP_GOOD)))
        setup[name] = bad_scalar(rng, _SETUP_GOOD[name])
        if rng.random() < 0.1:
            setup = {"__bad__": "abc"}  # not a setup at all
    elif slot == "mode":
        kwargs["mode"] = ["nope", None, 2, "converged"][int(rng.integers(0, 4))]
    elif slot in ("dt", "rtol"):
        kwargs[slot] = bad_scalar(rng, {"dt": 0.5, "rtol": 1e-6}[slot])
    else:
        kwargs["mode"], kwargs["rtol"] = "converged", 1e-6
        n = 2 if rng.random() < 0.2 else 3  # a schedule for the wrong number of fingers
        t = np.array([0.0, 0.05, 0.1])
        velocity = rng.normal(0, 5e-3, (2, n, 2))
        spin: Any = None
        part = int(rng.integers(0, 4))
        if part == 0:
            t = bad_value(rng, (3,))
        elif part == 1:
            velocity = bad_value(rng, (2, n, 2))
        elif part == 2:
            spin = bad_value(rng, (2, n))
        else:
            velocity = velocity * 5  # valid, odd: fast fingertips
        schedule: list[Any] = []

        def call() -> Any:
            schedule.append(FingertipSchedule(t, velocity, spin))
            return simulate_hemi_ellipsoid(schedule=schedule[-1], **kwargs)

        return call

    def run() -> Any:
        made = setup.get("__bad__") or HemiEllipsoidSetup(**setup)
        return simulate_hemi_ellipsoid(problem, made, **kwargs)

    return run


def _card_planner(rng: np.random.Generator) -> Callable[[], Any]:
    """Building a card planner (an NLP build, no solve)."""
    from planner.planning import CardPlanner

    kwargs: dict[str, Any] = {"knots": 3}
    slot = str(
        rng.choice(["card", "knots", "objective", "fn_bounds", "solver", "flags", "max_speed"])
    )
    if slot == "card":
        kwargs["card"] = [
            card.make(y0=0.0239, v=1e-6),  # valid, odd
            {"y0": 0.015},
            "card",
            hemi_ellipsoid.make(),
        ][int(rng.integers(0, 4))]
    elif slot == "max_speed":
        kwargs["max_speed"] = bad_scalar(rng, 0.01)
    elif slot == "knots":
        kwargs["knots"] = [0, 1, -3, 2.5, "4", None, True, np.nan, 2][int(rng.integers(0, 9))]
    elif slot == "objective":
        kwargs["objective"] = ["nope", "", None, 3, ["nrb"], "time"][int(rng.integers(0, 6))]
    elif slot == "fn_bounds":
        kwargs["fn_bounds"] = [bad_scalar(rng, 0.5, 0.5), bad_scalar(rng, 2.0, 0.5)]
    elif slot == "solver":
        kwargs["solver"] = ["nope", "", None, 3, "IPOPT", "sqpmethod"][int(rng.integers(0, 6))]
    else:
        name = str(rng.choice(["contact_goal", "translation_goal", "allow_spin"]))
        kwargs[name] = ["yes", None, 2, True, np.nan][int(rng.integers(0, 5))]

    def call() -> Any:
        built = CardPlanner(**kwargs)
        return _fields(built.problem)

    return call


def _card_goals(rng: np.random.Generator, ctx: Context) -> Callable[[], Any]:
    """Goals given to a built card planner: refused before the solve, or (rarely) planned."""
    which = str(rng.choice(["card", "card-contacts", "card-position"]))
    contacts: Any = [[0.002, 0.012], [-0.002, -0.012]] if which == "card-contacts" else None
    position: Any = [0.001, 0.0] if which == "card-position" else None
    theta: Any = np.radians(-10.0)
    duration: Any = None
    slot = int(rng.integers(0, 5))
    if slot == 0:
        theta = bad_scalar(rng, theta, 0.02 if which == "card" else 0.0)
        if theta is None or (isinstance(theta, float) and theta in (0.0, -1.0, 1e300, -1e-300)):
            theta = NOT_NUMBERS[int(rng.integers(0, len(NOT_NUMBERS)))]
    elif slot == 1:
        if which == "card-contacts" and rng.random() < 0.3:
            contacts = [[0.03, 0.012], [-0.002, -0.05]]  # finite, off the 36 × 48 mm card
        else:
            contacts = _not_finite(rng, bad_value(rng, (2, 2))) if rng.random() < 0.8 else [[0.0]]
    elif slot == 2:
        position = _not_finite(rng, bad_value(rng, (2,))) if rng.random() < 0.8 else [1.0, 2, 3]
    elif slot == 3:
        duration = bad_scalar(rng, 3.0, 0.0)
        if duration is None or (isinstance(duration, float) and duration in (1e300,)):
            duration = np.nan  # legal numbers here start solves: keep them to the CLI fuzz
    else:
        plan, tol = ctx.plan, str(rng.choice(["rotation_tol", "contact_tol", "position_tol"]))
        value = bad_scalar(rng, 1e-3, 0.01)
        return lambda: plan.verify(**{tol: value})
    planner = ctx.planner(which)
    return lambda: planner.plan(theta, contacts, position=position, duration=duration)


def _hemi_planner(rng: np.random.Generator, ctx: Context) -> Callable[[], Any]:
    """Building a hemi-ellipsoid planner, or goals given to a built one."""
    from planner.spatial_planning import HemiEllipsoidPlanner

    if rng.random() < 0.5:
        planner = ctx.planner("hemi")
        yaw: Any = np.radians(-5.0)
        heights: Any = 0.035
        duration: Any = None
        slot = int(rng.integers(0, 4))
        if slot == 0:
            yaw = NOT_NUMBERS[int(rng.integers(0, len(NOT_NUMBERS)))]
        elif slot == 1:
            heights = bad_value(rng, (3,)) if rng.random() < 0.5 else bad_scalar(rng, 0.0, 0.0)
            if isinstance(heights, np.ndarray) and np.all(np.isfinite(heights)):
                heights = heights - 1.0  # finite: below the object's base
        elif slot == 2:
            duration = np.nan if rng.random() < 0.5 else "abc"
        else:
            plan, value = ctx.hemi_plan, bad_scalar(rng, 1e-3, 0.0)
            value = np.nan if value == 1e300 else value  # valid: a 4 s replay
            tol = str(rng.choice(["yaw_tol", "contact_tol", "rtol"]))
            return lambda: plan.verify(**{tol: value})
        return lambda: planner.plan(yaw, heights, duration=duration)
    kwargs: dict[str, Any] = {"knots": 2}
    slot = str(
        rng.choice(["problem", "setup", "knots", "objective", "solver", "max_speed", "bounds"])
    )
    if slot == "problem":
        kwargs["problem"] = ["abc", card.make(), 2.0][int(rng.integers(0, 3))]
    elif slot == "setup":
        name = str(rng.choice(list(_SETUP_GOOD)))
        kwargs["setup"] = HemiEllipsoidSetup(**{name: bad_scalar(rng, _SETUP_GOOD[name])})
    elif slot == "knots":
        kwargs["knots"] = [0, 1, -3, 2.5, "4", None, False, np.inf][int(rng.integers(0, 8))]
    elif slot == "objective":
        kwargs["objective"] = [
            "nope",
            {},
            {"nrb": np.nan},
            {"nrb": -1.0},
            {"time": 1.0, "nrb": 1.0},
            {"zz": 1.0},
            None,
            3,
            {"effort": 1.0, "slip": 1e-3},
        ][int(rng.integers(0, 9))]
    elif slot == "solver":
        kwargs["solver"] = ["nope", None, 7, "Ipopt"][int(rng.integers(0, 4))]
    elif slot == "max_speed":
        kwargs["max_speed"] = bad_scalar(rng, 0.01)
    else:
        kwargs["height_bounds"] = [bad_scalar(rng, 0.01, 0.3), bad_scalar(rng, 0.045, 0.3)]

    def call() -> Any:
        built = HemiEllipsoidPlanner(**kwargs)
        return _fields(built.problem)

    return call


def _nlp_builders(rng: np.random.Generator) -> Callable[[], Any]:
    """The NLP builders themselves, on problems with one spoilt field."""
    which = int(rng.integers(0, 3))
    if which == 0:
        problem = PlanarPlanProblem(
            contacts_body=np.array([[0.0, 0.015], [0.0, -0.015]]),
            mu=np.full(2, 0.38),
            fn=np.full(2, 1.0),
            lam=np.full(2, 0.0065),
            half_extent=(0.018, 0.024),
        )
        kwargs: dict[str, Any] = {}
        slot = str(
            rng.choice(["knots", "objective", "solver", "fn_bounds", "solver_options", "field"])
        )
        field_name = str(
            rng.choice(
                ["contacts_body", "mu", "fn", "lam", "half_extent", "pose", "margin", "max_speed",
                 "max_spin", "allow_spin", "name"]
            )
        )  # fmt: skip
        field_value: Any = None
        if slot == "field":
            shapes = {"contacts_body": (2, 2), "mu": (2,), "fn": (2,), "lam": (2,),
                      "half_extent": (2,), "pose": (3,)}  # fmt: skip
            field_value = (
                bad_value(rng, shapes[field_name])
                if field_name in shapes
                else bad_scalar(rng, 0.01, 0.0)
            )
        if slot == "knots":
            kwargs["knots"] = [0, 1, -3, 2.5, "4", None, True, np.nan, 2][int(rng.integers(0, 9))]
        elif slot == "objective":
            kwargs["objective"] = ["nope", "", None, 3, "NRB", "slip"][int(rng.integers(0, 6))]
        elif slot == "solver":
            kwargs["solver"] = ["nope", "", None, 3, "fatrop!"][int(rng.integers(0, 5))]
        elif slot == "solver_options":
            kwargs["solver_options"] = [{"ipopt.nope": 1}, "abc", 3, [("a", 1)]][
                int(rng.integers(0, 4))
            ]
        bounds = [bad_scalar(rng, 0.5, 0.5), bad_scalar(rng, 2.0, 0.5)]

        def planar() -> Any:
            if slot == "fn_bounds":
                p = PlanarPlanProblem(**{**_dict(problem), "fn_bounds": bounds})
            elif slot == "field":
                p = PlanarPlanProblem(**{**_dict(problem), field_name: field_value})
            else:
                p = problem
            return _fields(build_plan_nlp(p, **{"knots": 3, **kwargs}).problem)

        return planar
    if which == 1:
        hemi: dict[str, Any] = {
            "problem": hemi_ellipsoid.make(),
            "setup": HemiEllipsoidSetup(),
            "height_bounds": None,
            "max_speed": None,
            "max_spin": 1.0,
            "min_support_force": 0.5,
        }
        name = str(rng.choice([*hemi, "solver_options"]))
        options: Any = None
        if name == "solver_options":
            options = ["abc", {"ipopt.nope": 1}, {"ipopt.max_iter": "x"}, 3][
                int(rng.integers(0, 4))
            ]
        elif name in ("problem", "setup"):
            hemi[name] = ["abc", None, 1.0][int(rng.integers(0, 3))]
        elif name == "height_bounds":
            hemi[name] = [bad_scalar(rng, 0.01, 0.4), bad_scalar(rng, 0.045, 0.4)]
        else:
            hemi[name] = bad_scalar(rng, 0.5)

        def spatial() -> Any:
            problem = HemiPlanProblem(**hemi)
            return _fields(build_hemi_plan_nlp(problem, 2, solver_options=options).problem)

        return spatial
    objective = [
        "nope",
        {"nrb": np.inf},
        {"slip": 0.0},
        {"effort": "1"},
        {3: 1.0},
        [],
        {"time": 1.0},
        "effort",
    ][int(rng.integers(0, 8))]
    return lambda: list(objective_weights(objective).values())


_PLOTS = (
    "plot_fingertip_paths",
    "plot_rate",
    "plot_rb_nrb",
    "plot_limit_surfaces",
    "plot_summary",
    "plot_plan",
    "plot_hemi_path",
    "plot_hemi_rates",
    "plot_hemi_sliding_angle",
    "plot_hemi_limit_surface",
    "plot_hemi_ellipsoid",
    "plot_spatial_plan",
    "animate_planar",
    "animate_plan",
    "animate_spatial_plan",
    "save_figure",
    "make_figure",
    "plot_replay",
)


def _plots(rng: np.random.Generator, ctx: Context) -> Callable[[], Any]:
    """Plotting functions given the wrong objects, counts and paths (drawing nothing)."""
    import matplotlib.pyplot as plt

    name = str(rng.choice(_PLOTS))
    function = getattr(plotting, name)
    right = {
        "plot_plan": ctx.plan,
        "animate_plan": ctx.plan,
        "plot_replay": ctx.plan,
        "plot_spatial_plan": ctx.hemi_plan,
        "animate_spatial_plan": ctx.hemi_plan,
    }.get(name, ctx.spatial if "hemi" in name else ctx.trajectory)
    wrong: list[Any] = [None, "abc", 3.0, {"t": [0.0]}, np.zeros(3)]
    wrong += [o for o in (ctx.plan, ctx.hemi_plan, ctx.trajectory, ctx.spatial) if o is not right]
    subject = wrong[int(rng.integers(0, len(wrong)))]
    if name == "make_figure":
        figure = ["nope", "", None, 4.1, "4.9", "2.5 "][int(rng.integers(0, 6))]
        return lambda: function(figure)
    if name == "save_figure":
        folder = ctx.folder
        target = [folder / "f.jpg", folder / "none" / "f.png", folder / "f", "abc", None, 3]
        path = target[int(rng.integers(0, len(target)))]

        def save() -> Any:
            fig = plt.figure()
            try:
                return function(fig, path) and None
            finally:
                plt.close(fig)

        return save
    args: list[Any] = [subject]
    kwargs: dict[str, Any] = {}
    if name.startswith("animate"):
        good_path = ctx.folder / "a.gif"
        path: Any = good_path
        slot = int(rng.integers(0, 4))
        if slot == 1:
            args[0] = right
            path = [ctx.folder / "a.png", ctx.folder / "none" / "a.gif", None, 3][
                int(rng.integers(0, 4))
            ]
        elif slot in (2, 3):
            args[0] = right
            kwargs["frames" if slot == 2 else "fps"] = [0, -2, np.nan, "abc", 2.5, None][
                int(rng.integers(0, 6))
            ]
        args.append(path)
    elif name == "plot_fingertip_paths" and rng.random() < 0.5:
        args[0] = right
        kwargs["n_outlines"] = [0, -1, np.nan, "abc", 2.5, None, 10**9][int(rng.integers(0, 7))]
    elif name == "plot_replay":
        args = [right, subject] if rng.random() < 0.5 else [subject, None]
    elif rng.random() < 0.2 and "ax" in inspect.signature(function).parameters:
        args = [right]
        kwargs["ax"] = ["abc", 3, {"a": 1}][int(rng.integers(0, 3))]

    def call() -> Any:
        try:
            out = function(*args, **kwargs)
            return None if out is None else type(out).__name__
        finally:
            plt.close("all")

    return call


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
    inputs: int,
    seed: int,
    seeds: dict[str, str] | None = None,
    seconds: dict[str, float] | None = None,
) -> tuple[Counter[tuple[str, str]], list[list[Any]]]:
    """Throw ``inputs`` generated inputs at the public surface; outcomes per target.

    ``seeds``: the valid files to damage (default: made by :func:`seed_files`);
    ``seconds``: filled with the time spent per target (not part of the deterministic result).
    """
    seconds = {} if seconds is None else seconds
    rng = np.random.default_rng(seed)
    counts: Counter[tuple[str, str]] = Counter()
    faults: list[list[Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        seeds = seed_files(folder) if seeds is None else seeds
        ctx = Context(folder, seeds)
        targets: dict[str, Callable[[np.random.Generator], Callable[[], Any]]] = {
            "limit surface": _surface,
            "pressure model": _pressure,
            "kinematics": _kinematics,
            "decomposition": _decomposition,
            "problems": _problems,
            "ellipsoid": _surfaces,
            "fingertip schedule": _schedule,
            "cli": lambda r: _cli(r, folder, ctx.paths),
            "file loaders": lambda r: _files(r, folder, seeds),
            "card simulator": _card_simulator,
            "planar simulator": _planar_simulator,
            "hemi simulator": _hemi_simulator,
            "card planner": _card_planner,
            "card goals": lambda r: _card_goals(r, ctx),
            "hemi planner": lambda r: _hemi_planner(r, ctx),
            "nlp builders": _nlp_builders,
            "plotting": lambda r: _plots(r, ctx),
        }
        names = list(targets)
        with np.errstate(all="ignore"):
            for i in range(inputs):
                name = names[i % len(names)]
                start = time.perf_counter()
                outcome, detail = run_one(targets[name](rng))
                seconds[name] = seconds.get(name, 0.0) + time.perf_counter() - start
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
    seconds: dict[str, float] = {}
    start = time.perf_counter()
    counts, faults = fuzz(args.inputs, args.seed, seconds=seconds)
    wall = time.perf_counter() - start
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
        "| target (index in the CSV) | " + " | ".join(OUTCOMES) + " | time [s] |",
        "|" + "---|" * (len(OUTCOMES) + 2),
        *[
            f"| {r[0]} ({TARGETS.index(r[0])}) | "
            + " | ".join(str(v) for v in r[1:])
            + f" | {seconds.get(r[0], 0.0):.1f} |"
            for r in rows
        ],
        "| **all** | " + " | ".join(str(v) for v in total) + f" | {wall:.0f} (wall) |",
        "",
        "What each target covers: *cli* every command and option of `planner` (each given one "
        "junk value; whatever could start a long computation paired with a value refused "
        "before it); *card simulator*, *planar simulator*, *hemi simulator* "
        "`simulate_card`, `simulate_planar_motion`, `simulate_hemi_ellipsoid` (incl. "
        "`schedule=` `FingertipSchedule` and `HemiEllipsoidSetup` fields); *card planner* "
        "`CardPlanner(...)`; *card goals* `CardPlanner.plan` and `Plan.verify`; *hemi planner* "
        "`HemiEllipsoidPlanner(...)`, its `plan` and `SpatialPlan.verify`; *nlp builders* "
        "`build_plan_nlp`, `HemiPlanProblem`/`build_hemi_plan_nlp`, `objective_weights`; "
        "*plotting* every public function of `planner.plotting` given the wrong objects, axes, "
        "counts and paths. The expensive targets are fuzzed mostly at their validation layer: "
        "a few valid-but-odd inputs run a real, short simulation or solve. The CSV holds the "
        "counts only, and is the same run after run.",
        "",
        "## Known faults left out of the inputs",
        "",
        *(
            ["Found by this fuzz and not fixed yet:", "", *[f"- {d}" for d in DEFERRED]]
            if DEFERRED
            else ["None: every fault the fuzz has found is fixed, and its inputs are in the run."]
        ),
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
