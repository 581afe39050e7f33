"""The migration-probability fit (compare.probability) on data drawn from a known probit."""

import math

import numpy as np
import pytest
from scipy.special import ndtr

from compare.probability import CHI2_95_ONE_DOF, fit_migration_probability


def draw(rng, velocities, v_threshold, width, replicas):
    v0 = np.repeat(velocities, replicas)
    return v0, rng.random(v0.size) < ndtr(np.log(v0 / v_threshold) / width)


def test_interval_covers_the_true_threshold_at_its_stated_rate():
    """Over 200 data sets of 8 levels x 6 runs from p = Phi(ln(v0/1)/0.3), the 95 % profile
    interval holds the true threshold in 95 % of them: with 200 trials the binomial standard
    error of the coverage is 1.5 %, so 0.91 <= coverage is a 2.7 sigma bound below 0.95 (an
    interval from the curvature of a separated fit, or a wrong cut, covers far less)."""
    rng = np.random.default_rng(20261216)
    levels = np.geomspace(0.6, 1.7, 8)
    covered = 0
    widths = []
    for _ in range(200):
        v0, moved = draw(rng, levels, 1.0, 0.3, 6)
        fit = fit_migration_probability(v0, moved, bootstrap=0)
        lo, hi = fit.interval
        covered += bool(lo <= 1.0 <= hi)
        widths.append(fit.log_width)
    assert covered / 200 >= 0.91
    # The width is estimated without gross bias: median within 25 % of 0.3 (48 runs each).
    assert np.median(widths) == pytest.approx(0.3, rel=0.25)


def test_separated_runs_give_the_gap_as_interval_and_a_step():
    """All plug up to 0.050 and all migrating from 0.055 (4 runs each level): the threshold is
    inside the gap; with 4 runs at each end a wider transition would misclassify several of
    them, so the interval is the gap itself (to the grid's 0.5 %), and the width is a step."""
    velocities = [0.03, 0.04, 0.05, 0.055, 0.06, 0.08]
    v0 = np.repeat(velocities, 4)
    fit = fit_migration_probability(v0, v0 > 0.052, bootstrap=0)
    lo, hi = fit.interval
    assert fit.separated and fit.measured
    assert 0.05 <= fit.v_threshold <= 0.055
    assert 0.0495 < lo < 0.0505 and 0.0545 < hi < 0.0555
    assert fit.log_width_upper < math.log(0.06 / 0.04)


def test_a_non_monotone_ensemble_is_rejected_and_gives_no_threshold():
    """4 of 4 migrate at 2, 0 of 4 at 3, 4 of 4 at 4: no probit allows this (p = 0.003 in the
    bootstrap), so no threshold is reported and the reason says why."""
    v0 = np.repeat([1.0, 2.0, 3.0, 4.0], 4)
    moved = np.repeat([False, True, False, True], 4)
    fit = fit_migration_probability(v0, moved, bootstrap=300, seed=1)
    assert fit.p_value < 0.05
    assert not fit.measured and "reject a monotone" in fit.reason
    # The same data with a monotone outcome pass the test.
    fit = fit_migration_probability(v0, np.repeat([False, False, True, True], 4), bootstrap=300)
    assert fit.p_value > 0.05 and fit.measured


def test_data_drawn_from_the_probit_are_rejected_at_about_five_percent():
    """The bootstrap test's size: of 60 data sets drawn from the model, the number rejected at
    0.05 is binomial(60, 0.05), mean 3; 9 or more happens with probability 0.3 %."""
    rng = np.random.default_rng(7)
    rejected = 0
    for _ in range(60):
        v0, moved = draw(rng, np.geomspace(0.5, 2.0, 6), 1.0, 0.4, 5)
        fit = fit_migration_probability(v0, moved, bootstrap=100, seed=int(rng.integers(1e6)))
        rejected += bool(fit.p_value < 0.05)
    assert rejected < 9


def test_one_outcome_only_is_not_a_measurement():
    fit = fit_migration_probability([0.1, 0.2, 0.4], [False, False, False])
    assert not fit.measured and "no run migrated" in fit.reason
    fit = fit_migration_probability([0.1, 0.2], [True, True])
    assert not fit.measured and "every run migrated" in fit.reason


def test_too_few_runs_leave_the_interval_open():
    """One plug run and one migrating run bound nothing: a probit of any width fits both."""
    fit = fit_migration_probability([0.03, 0.06], [False, True], bootstrap=0)
    assert not fit.measured and "do not bound" in fit.reason


def test_profile_cut_is_wilks_95():
    assert CHI2_95_ONE_DOF == pytest.approx(1.959963984540054**2)


@pytest.mark.parametrize(
    ("velocities", "migrating"),
    [([], []), ([0.1, 0.2], [True]), ([0.1, -0.2], [True, False]), ([math.nan], [True])],
)
def test_bad_input_names_the_problem(velocities, migrating):
    with pytest.raises(ValueError, match="velocities"):
        fit_migration_probability(velocities, migrating)
