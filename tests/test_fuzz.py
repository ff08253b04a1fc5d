"""The fuzz script (benchmarks/fuzz.py) on a slice: no crash, no NaN, the same answers twice;
and the faults it found, each pinned by a regression test."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

from planner import plotting
from planner.cli import main
from planner.exceptions import InputError
from planner.plan import load_plan
from planner.problems import card, hemi_ellipsoid
from planner.simulate import simulate_card, simulate_planar_motion
from planner.spatial import HemiEllipsoidSetup, load_spatial_trajectory, simulate_hemi_ellipsoid
from planner.spatial_nlp import HemiPlanProblem, build_hemi_plan_nlp
from planner.trajectory import PlanarTrajectory

FUZZ = Path(__file__).resolve().parents[1] / "benchmarks" / "fuzz.py"


@pytest.fixture(scope="module")
def fuzz_module():
    sys.path.insert(0, str(FUZZ.parent))
    try:
        spec = importlib.util.spec_from_file_location("fuzz_script", FUZZ)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.path.remove(str(FUZZ.parent))


@pytest.fixture(scope="module")
def seeds(fuzz_module, tmp_path_factory):
    folder = tmp_path_factory.mktemp("seeds")
    texts = fuzz_module.seed_files(folder)
    return folder, texts


def test_generated_bad_inputs_are_refused_and_reproducible(fuzz_module, seeds):
    _, texts = seeds
    n = 2 * len(fuzz_module.TARGETS) * 8
    first, faults = fuzz_module.fuzz(n, 7, texts)
    again, _ = fuzz_module.fuzz(n, 7, texts)
    assert faults == []
    assert first == again
    targets = {name for name, _ in first}
    assert targets == set(fuzz_module.TARGETS)
    # Most generated inputs are bad, and were refused with the package's own errors.
    assert sum(v for (_, o), v in first.items() if o == "refused") > 0.8 * n


# --- regressions: faults the fuzz found, fixed where the argument is first checked -----------


def _loaded(seeds, kind):
    folder, texts = seeds
    path = folder / f"regression-{kind}.json"
    path.write_text(texts[kind], encoding="utf-8")
    return {
        "plan": load_plan,
        "hemi-plan": load_plan,
        "trajectory": PlanarTrajectory.from_json,
        "spatial": load_spatial_trajectory,
    }[kind](path)


@pytest.mark.parametrize("bad", ["abc", {"y0": 0.01}, 3.0])
def test_simulate_card_refuses_what_is_not_a_card(bad):
    with pytest.raises(InputError, match="card"):
        simulate_card(bad)
    with pytest.raises(InputError, match="HemiEllipsoid"):
        simulate_card(hemi_ellipsoid.make())


@pytest.mark.parametrize(
    ("kwargs", "argument"),
    [
        ({"problem": card.make()}, "problem"),
        ({"problem": "abc"}, "problem"),
        ({"setup": {"mu": 1.0}}, "setup"),
        ({"setup": HemiEllipsoidSetup(mass="abc")}, "mass"),
        ({"setup": HemiEllipsoidSetup(gravity=np.nan)}, "gravity"),
        ({"setup": HemiEllipsoidSetup(support_radius=[0.01])}, "support_radius"),
        ({"setup": HemiEllipsoidSetup(support_radius=1e300)}, "support_radius"),
        ({"setup": HemiEllipsoidSetup(z_stop=1 + 2j)}, "z_stop"),
        ({"rtol": 2.0}, "rtol"),
        ({"rtol": "abc"}, "rtol"),
        ({"schedule": "abc"}, "schedule"),
    ],
)
def test_simulate_hemi_ellipsoid_refuses_bad_setups_before_integrating(kwargs, argument):
    with pytest.raises(InputError) as info:
        simulate_hemi_ellipsoid(**kwargs)
    assert info.value.argument == argument


@pytest.mark.parametrize(
    ("fields", "argument"),
    [
        ({"problem": "abc"}, "problem"),
        ({"setup": None}, "setup"),
        ({"max_spin": np.nan}, "max_spin"),
        ({"max_spin": -np.inf}, "max_spin"),
        ({"max_speed": "1"}, "max_speed"),
        ({"height_bounds": ("a", 0.04)}, "height_bounds[0]"),
        ({"height_bounds": 0.04}, "height_bounds"),
        ({"max_speed": 1e300}, "max_speed"),  # was an OverflowError
        ({"setup": HemiEllipsoidSetup(support_radius=1e300)}, "support_radius"),  # also
    ],
)
def test_the_hemi_plan_nlp_refuses_bad_problems_before_building(fields, argument):
    problem = HemiPlanProblem(
        **{"problem": hemi_ellipsoid.make(), "setup": HemiEllipsoidSetup(), **fields}
    )
    with pytest.raises(InputError) as info:
        build_hemi_plan_nlp(problem, 2)
    assert info.value.argument == argument


def test_plan_verification_refuses_bad_tolerances(seeds):
    plan, hemi = _loaded(seeds, "plan"), _loaded(seeds, "hemi-plan")
    for tol in ("rotation_tol", "contact_tol", "position_tol"):
        with pytest.raises(InputError, match=tol):
            plan.verify(**{tol: "abc"})
    for tol in ("yaw_tol", "contact_tol", "rtol"):
        with pytest.raises(InputError, match=tol):
            hemi.verify(**{tol: np.nan})


def test_plots_refuse_the_wrong_objects_counts_and_paths(seeds, tmp_path):
    tr, plan = _loaded(seeds, "trajectory"), _loaded(seeds, "plan")
    spatial, hemi = _loaded(seeds, "spatial"), _loaded(seeds, "hemi-plan")
    wrong = [
        (plotting.plot_rate, (plan,), "tr"),
        (plotting.plot_rb_nrb, (None,), "tr"),
        (plotting.plot_limit_surfaces, ("abc",), "tr"),
        (plotting.plot_summary, (spatial,), "tr"),
        (plotting.plot_fingertip_paths, (spatial,), "tr"),
        (plotting.plot_plan, (tr,), "plan"),
        (plotting.plot_hemi_path, (tr,), "tr"),
        (plotting.plot_hemi_rates, (hemi,), "tr"),
        (plotting.plot_hemi_sliding_angle, (spatial, "abc"), "thesis"),
        (plotting.plot_hemi_limit_surface, (np.zeros(3),), "tr"),
        (plotting.plot_hemi_ellipsoid, ({"t": [0.0]},), "tr"),
        (plotting.plot_spatial_plan, (spatial,), "plan"),
        (plotting.plot_replay, (plan, None), "replay"),
        (plotting.plot_rate, (tr, {"a": 1}), "ax"),
        (plotting.animate_spatial_plan, (plan, tmp_path / "a.gif"), "plan"),
    ]
    for function, args, argument in wrong:
        with pytest.raises(InputError) as info:
            function(*args)
        assert info.value.argument == argument, function.__name__
    for kwargs, argument in [({"frames": 0}, "frames"), ({"fps": np.nan}, "fps")]:
        with pytest.raises(InputError) as info:
            plotting.animate_planar(tr, tmp_path / "a.gif", **kwargs)
        assert info.value.argument == argument
    with pytest.raises(InputError, match="path"):
        plotting.animate_plan(plan, None)
    with pytest.raises(InputError, match="n_outlines"):
        plotting.plot_fingertip_paths(tr, n_outlines=10**9)
    fig = plt.figure()
    with pytest.raises(InputError, match="path"):
        plotting.save_figure(fig, None)
    with pytest.raises(InputError, match="fig"):
        plotting.save_figure("abc", tmp_path / "f.png")
    assert not list(tmp_path.iterdir())  # nothing half-written


def test_the_cli_without_a_command_exits_2_with_an_error_line(capsys):
    assert main([]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("planner: error:")
    assert "Traceback" not in "".join(err)


def test_a_euler_motion_of_endless_steps_is_refused_before_it_starts():
    # Found by the fuzz: duration=1e300 s at dt=0.1 s ran (practically) forever.
    with pytest.raises(InputError, match="dt"):
        simulate_planar_motion(
            contacts_body=[[0.005, 0.0]],
            fingertip_velocity=[[0.001, 0.0]],
            mu=[0.5],
            fn=[1.0],
            lam=[0.005],
            duration=1e300,
            mode="thesis",
            dt=0.1,
        )


def test_the_hemi_planner_refuses_a_duration_not_above_zero():
    # Found by the fuzz: a negative duration was silently replaced by 0.05 s.
    from planner.spatial_planning import HemiEllipsoidPlanner

    planner = HemiEllipsoidPlanner(knots=2)
    for duration in (-1.0, 0.0, np.nan, "abc"):
        with pytest.raises(InputError, match="duration"):
            planner.plan(np.radians(-5.0), 0.035, duration=duration)
    with pytest.raises(InputError, match="yaw_goal"):
        planner.nlp.solve("abc", np.full(3, 0.035), 1.0)


@pytest.mark.parametrize(
    ("kwargs", "argument"),
    [
        ({"objective": None}, "objective"),
        ({"objective": 3}, "objective"),
        ({"solver_options": "abc"}, "solver_options"),
        ({"solver_options": 3}, "solver_options"),
    ],
)
def test_the_hemi_plan_nlp_refuses_objectives_and_options_of_the_wrong_type(kwargs, argument):
    # Found by the fuzz: TypeError / ValueError from dict() and {**options}.
    problem = HemiPlanProblem(hemi_ellipsoid.make(), HemiEllipsoidSetup())
    with pytest.raises(InputError) as info:
        build_hemi_plan_nlp(problem, 2, **kwargs)
    assert info.value.argument == argument


_PLANAR = {
    "contacts_body": [[0.0, 0.015], [0.0, -0.015]],
    "mu": [0.38, 0.38],
    "fn": [1.0, 1.0],
    "lam": [0.0065, 0.0065],
    "half_extent": (0.018, 0.024),
}


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("contacts_body", [[np.nan, 0.015], [0.0, -0.015]]),
        ("contacts_body", [[0.0, 0.015]] * 3 + [[0.0]]),
        ("contacts_body", [[0.0, 0.03], [0.0, -0.015]]),  # off the 48 mm card
        ("mu", [0.38]),
        ("fn", [1.0, -1.0]),
        ("lam", [np.inf, 0.0]),
        ("half_extent", (0.018, 0.0)),
        ("pose", (0.0, np.nan)),
        ("margin", 0.05),
        ("max_speed", 1e300),
        ("max_spin", np.nan),
        ("allow_spin", np.nan),
        ("name", 3),
    ],
)
def test_a_planar_plan_problem_refuses_each_bad_field(field, value):
    from planner.nlp import PlanarPlanProblem

    with pytest.raises(InputError, match=field):
        PlanarPlanProblem(**{**_PLANAR, field: value})


def test_the_card_planner_refuses_bad_arguments_and_goals_before_solving():
    from planner.nlp import PlanarPlanProblem, build_plan_nlp
    from planner.planning import CardPlanner

    for kwargs, argument in (
        ({"card": {"y0": 0.015}}, "card"),
        ({"card": hemi_ellipsoid.make()}, "card"),
        ({"max_speed": np.nan}, "max_speed"),
        ({"max_speed": [1.0]}, "max_speed"),
        ({"allow_spin": np.nan}, "allow_spin"),
        ({"contact_goal": 1}, "contact_goal"),
    ):
        with pytest.raises(InputError, match=argument):
            CardPlanner(knots=3, **kwargs)
    problem = PlanarPlanProblem(**_PLANAR)
    for options in ("abc", 3, [("a", 1)]):
        with pytest.raises(InputError, match="solver_options"):
            build_plan_nlp(problem, 3, solver_options=options)
    with pytest.raises(InputError, match="problem"):
        build_plan_nlp({"mu": 1}, 3)
    planner = CardPlanner(knots=3, contact_goal=True)
    inside = [[0.002, 0.012], [-0.002, -0.012]]
    with pytest.raises(InputError, match="contacts"):
        planner.plan(-0.1, [[0.03, 0.012], [-0.002, -0.012]])  # off the card
    for duration in (0.0, -1.0):
        with pytest.raises(InputError, match="duration"):
            planner.plan(-0.1, inside, duration=duration)
    with pytest.raises(InputError, match="theta_goal"):
        planner.nlp.solve("abc", 1.0, contacts_goal=np.asarray(inside))
    assert planner.nlp.solves == 0  # nothing reached the solver
