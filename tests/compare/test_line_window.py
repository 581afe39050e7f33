"""The window's end before the LB reaches the driven line L (compare.adapters.line_window)."""

import numpy as np
import pandas as pd
import pytest

from compare.adapters.line_window import line_approach_time, line_gaps, line_positions

BOX = 20.0
AREA = np.pi  # an LB of radius 1


def trajectory(time, lb_x):
    return pd.DataFrame({"time": time, "lb_x": lb_x, "lb_area": np.full(time.size, AREA)})


def test_an_lb_gaining_on_the_line_is_stopped_one_radius_before_it():
    """L starts 10 ahead and moves at v0 = 1; the LB moves at 1.5, so its edge-to-L gap is
    10 - 0.5 t - 1 radii: below 1 radius from t = 16 on."""
    time = np.linspace(0.0, 20.0, 201)
    gaps = line_gaps(trajectory(time, 1.5 * time), BOX, 10.0, 1.0, [])
    np.testing.assert_allclose(gaps[:150], 9.0 - 0.5 * time[:150])
    assert line_approach_time(time, gaps, after=2.0) == pytest.approx(16.1)
    # Not gaining (plug flow): never stopped.
    plug = line_gaps(trajectory(time, 1.0 * time), BOX, 10.0, 1.0, [])
    assert line_approach_time(time, plug, after=2.0) is None


def test_the_gap_is_periodic_and_counts_both_sides():
    """An LB falling behind the foam approaches the line behind it: L at +10 in a box of 20 is
    also 10 behind; an LB at 0.5 v0 closes that gap at 0.5 per unit time."""
    time = np.linspace(0.0, 20.0, 201)
    gaps = line_gaps(trajectory(time, 0.5 * time), BOX, 10.0, 1.0, [])
    assert gaps.min() == pytest.approx(-1.0)  # the LB's centre on L at t = 20
    assert line_approach_time(time, gaps, after=0.0) == pytest.approx(16.1)


def test_a_rewalk_moves_the_line_and_its_clock():
    time = np.array([0.0, 1.0, 2.0, 3.0])
    x = line_positions(time, 5.0, 2.0, [{"time": 2.0, "x": 30.0}])
    np.testing.assert_allclose(x, [5.0, 7.0, 30.0, 32.0])
