"""The outlines' inside rows (the planner's constraints) against their margins (the events')."""

import casadi as ca
import numpy as np
import pytest

from planner.shapes import ConvexPolygon, Disc, Ellipse, Rectangle

SHAPES = [
    Rectangle(0.06, 0.04),
    Disc(0.03),
    Ellipse(0.04, 0.025),
    ConvexPolygon([[0.03, 0.0], [0.0, 0.03], [-0.03, 0.01], [-0.02, -0.025], [0.02, -0.02]]),
]


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.kind)
@pytest.mark.parametrize("margin", [0.0, 0.5e-3, 5e-3])
def test_inside_rows_hold_exactly_where_the_margin_is_at_least_the_given_one(shape, margin):
    p = ca.SX.sym("p", 2)
    rows = ca.Function("rows", [p], [shape.inside_expr(p, margin)])
    points = np.random.default_rng(3).uniform(-1.2 * shape.size, 1.2 * shape.size, (2000, 2))
    g = shape.margin(points)
    inside = np.array([np.all(rows(q).full() >= 0.0) for q in points])
    clear = np.abs(g - margin) > 1e-12  # not on the level set itself
    np.testing.assert_array_equal(inside[clear], (g >= margin)[clear])
    assert inside.any()
    assert not inside.all()


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.kind)
def test_inside_rows_are_smooth_at_the_origin(shape):
    p = ca.SX.sym("p", 2)
    slope = ca.Function("slope", [p], [ca.jacobian(shape.inside_expr(p, 1e-3), p)])
    assert np.all(np.isfinite(slope([0.0, 0.0]).full()))
