"""The LB shape measure (compare.adapters.lb_shape) on polygons of known moments."""

import math

import numpy as np
import pytest

from compare.adapters.lb_shape import pixel_shape, polygon_shape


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


@pytest.mark.parametrize("shift", [(0, 0), (37, 5), (70, 60)])
def test_a_pixel_ellipse_across_the_periodic_edges(shift):
    """A rasterised ellipse of semi-axes 30 and 10 pixels, stretched across the flow (along y),
    rolled so that it wraps across both periodic edges: the same moments wherever it sits
    (to round-off), an axes ratio of 3 within the rasterisation error (2 %), the long axis at
    90 degrees."""
    ny, nx = 100, 120
    y, x = np.mgrid[0:ny, 0:nx]
    mask = ((x - 60 + 0.5) / 10.0) ** 2 + ((y - 50 + 0.5) / 30.0) ** 2 <= 1.0
    unwrapped = pixel_shape(mask)
    elongation, direction = pixel_shape(np.roll(mask, shift, axis=(0, 1)))
    assert elongation == pytest.approx(unwrapped[0], rel=1e-12)
    assert elongation == pytest.approx(3.0, rel=0.02)
    assert direction == pytest.approx(math.pi / 2, abs=1e-6)


def test_one_pixel_is_round_and_an_empty_mask_is_refused():
    mask = np.zeros((10, 10), dtype=bool)
    with pytest.raises(ValueError, match="no pixel"):
        pixel_shape(mask)
    mask[0, 9] = True
    assert pixel_shape(mask)[0] == pytest.approx(1.0)
