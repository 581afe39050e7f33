"""The LB shape measure (compare.adapters.lb_shape) on polygons of known moments."""

import math

import numpy as np
import pytest

from compare.adapters.lb_shape import polygon_shape


@pytest.mark.parametrize("angle", [0.0, 0.4, math.pi / 2, 2.5])
def test_an_ellipse_has_its_axis_ratio_and_direction(angle):
    """A 400-gon inscribed in an ellipse of semi-axes 3 and 1 rotated by ``angle``: axes ratio
    3 to 1e-4 (the inscribed polygon's moments differ from the ellipse's at order 1/n^2) and the
    long axis along ``angle``; clockwise order gives the same."""
    t = np.linspace(0.0, 2 * np.pi, 400, endpoint=False)
    ellipse = np.column_stack([3 * np.cos(t), np.sin(t)])
    rotation = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    polygon = ellipse @ rotation.T + np.array([10.0, -4.0])
    for points in (polygon, polygon[::-1]):
        elongation, direction = polygon_shape(points)
        assert elongation == pytest.approx(3.0, rel=1e-4)
        assert math.isclose(direction, angle % math.pi, abs_tol=1e-6) or math.isclose(
            abs(direction - angle % math.pi), math.pi, abs_tol=1e-6
        )


def test_a_square_is_round():
    elongation, _ = polygon_shape(np.array([[0, 0], [2, 0], [2, 2], [0, 2]], dtype=float))
    assert elongation == pytest.approx(1.0)
