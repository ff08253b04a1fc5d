"""Pictures of a plan: the panels draw the plan's own data; the files are PNG and GIF."""

from __future__ import annotations

import numpy as np
import pytest

from planner.exceptions import InputError
from planner.planning import CardPlanner
from planner.plotting import animate_plan, plot_plan, save_figure

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def plan():
    return CardPlanner(knots=10).plan(np.radians(-40.0))


def test_plan_figure_has_its_three_panels(plan):
    fig = plot_plan(plan)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles[0].startswith("Fingertip trajectories")
    assert titles[1] == "Contact wrenches on their limit surfaces"
    assert titles[2] == "RB and NRB components of the fingertip velocity"
    assert len(fig.axes) == 4  # the RB fraction's twin axis


def test_plan_panels_draw_the_plan(plan):
    paths, surfaces, _, twin = plot_plan(plan).axes
    tip = next(ln for ln in paths.lines if ln.get_label() == "fingertip 1")
    np.testing.assert_allclose(tip.get_xydata(), plan.contacts_world()[:, 0] * 1e3)
    # The card's normal force is fixed: wrenches in N and N·mm, on or inside the ellipse.
    F = plan.mu[0] * plan.normal_force[0, 0]
    ft, mn = surfaces.lines[0].get_xydata().T
    assert np.all((ft / F) ** 2 + (mn / (F * plan.lam[0] * 1e3)) ** 2 <= 1 + 1e-6)
    fraction = twin.lines[0].get_ydata()
    np.testing.assert_allclose(fraction, plan.decomposition().rb_fraction())
    assert np.all((fraction >= 0) & (fraction <= 1))


def test_plan_pictures_are_png_and_gif(plan, tmp_path):
    png = save_figure(plot_plan(plan), tmp_path / "plan.png")
    gif = animate_plan(plan, tmp_path / "plan.gif", frames=3)
    assert png.read_bytes().startswith(PNG)
    assert gif.read_bytes().startswith(b"GIF8")
    with pytest.raises(InputError, match="gif"):
        animate_plan(plan, tmp_path / "plan.png", frames=3)
