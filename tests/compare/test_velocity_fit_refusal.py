"""When the report refuses to fit a velocity law (compare.experiments._fit, issue 9 item 5).

Synthetic curves made from eq anal_approx itself, so the right answer is known: a fit from
enough points well above v_th recovers it; fewer than 4 points, or a v_th that the law's
singular onset pins onto a data point, give no fit and a reason.
"""

import numpy as np
import pandas as pd
import pytest

from compare.experiments import MIN_POINTS_FOR_LAW_FIT, _fit
from compare.theory import relative_velocity_approx

SIZE_RATIO = 2.7
PREFACTOR = 0.25


def _curve(v0, v_threshold, relative_error=0.05):
    v0 = np.asarray(v0, dtype=float)
    velocity = PREFACTOR * v0 * SIZE_RATIO * relative_velocity_approx(v_threshold / v0)
    return pd.DataFrame(
        {
            "v0": v0,
            "lb_relative_velocity": velocity,
            "stderr": relative_error * velocity,
            "migrating": np.ones(v0.size, dtype=bool),
        }
    )


def test_points_well_above_the_threshold_give_it_back():
    """v_th = 0.03 from five points between 0.04 and 0.1: recovered to round-off (the data are
    the law), with an error (5 % per point) far below the spacing, and not refused."""
    fit, reason = _fit(_curve([0.04, 0.05, 0.06, 0.08, 0.1], 0.03), SIZE_RATIO, exact=False)
    assert reason == ""
    assert fit.v_threshold == pytest.approx(0.03, rel=1e-6)
    assert fit.prefactor == pytest.approx(PREFACTOR, rel=1e-6)
    assert 0 < fit.v_threshold_stderr < 0.005
    assert fit.dof == 3


def test_fewer_than_four_points_are_not_fitted():
    curve = _curve([0.04, 0.06, 0.1], 0.03)
    assert len(curve) == MIN_POINTS_FOR_LAW_FIT - 1
    fit, reason = _fit(curve, SIZE_RATIO, exact=False)
    assert fit is None
    assert "at least 4" in reason


def test_plug_points_do_not_count():
    """Four points of which one is plug: three migrating points, refused."""
    curve = _curve([0.04, 0.05, 0.06, 0.08], 0.03)
    curve.loc[0, "migrating"] = False
    fit, reason = _fit(curve, SIZE_RATIO, exact=False)
    assert fit is None and "3 migrating points" in reason


def test_a_threshold_pinned_onto_a_point_is_refused():
    """The issue's case: v_th = 0.04548 just below the first point at 0.04549. The least
    squares land there with an error of ~5e-6, i.e. 1/1000 of the spacing (0.0045): the
    onset's infinite slope, not a measurement, so no fit and the reason names the point."""
    fit, reason = _fit(_curve([0.04549, 0.05, 0.06, 0.08, 0.1], 0.04548), SIZE_RATIO, exact=False)
    assert fit is None
    assert "lands on the point v0 = 0.04549" in reason
    assert "not a measurement" in reason
