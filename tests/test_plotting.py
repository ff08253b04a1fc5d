"""Figures draw the data they claim to (checked on the artists, not by eye)."""

from __future__ import annotations

import numpy as np
import pytest

from planner.exceptions import InputError, UnknownNameError
from planner.plotting import (
    make_figure,
    plot_fingertip_paths,
    plot_hemi_ellipsoid,
    plot_rate,
    save_figure,
)
from planner.simulate import simulate_card
from planner.spatial import simulate_hemi_ellipsoid
from planner.thesis import hemi_ellipsoid_program


@pytest.fixture(scope="module")
def card():
    return simulate_card()


def test_fingertip_paths_are_the_trajectory_in_mm(card):
    fig = plot_fingertip_paths(card)
    lines = [ln for ln in fig.axes[0].lines if ln.get_label() == "fingertip 1"]
    np.testing.assert_allclose(lines[0].get_xydata(), card.contacts_world()[:, 0] * 1e3)


def test_rate_plot_is_the_angular_speed(card):
    fig = plot_rate(card)
    np.testing.assert_allclose(fig.axes[0].lines[0].get_ydata(), np.abs(card.object_twist[:, 2]))


def test_hemi_summary_has_the_thesis_beside_the_model():
    fig = plot_hemi_ellipsoid(simulate_hemi_ellipsoid(), hemi_ellipsoid_program())
    assert len(fig.axes) == 4
    labels = [ln.get_label() for ln in fig.axes[0].lines]
    assert "Z, thesis (Table 4.1)" in labels
    z = next(ln for ln in fig.axes[0].lines if ln.get_label() == "Z, thesis (Table 4.1)")
    assert z.get_ydata()[-1] == pytest.approx(0.846, abs=5e-4)


def test_save_figure_refuses_unknown_formats(tmp_path, card):
    with pytest.raises(InputError, match="png"):
        save_figure(plot_rate(card), tmp_path / "x.bmp")
    assert not list(tmp_path.iterdir())


def test_unknown_figure_lists_the_names():
    with pytest.raises(UnknownNameError, match=r"table-4\.1"):
        make_figure("5.1")
