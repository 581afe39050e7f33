"""Local slopes and the curved law of a size scan (compare.size_slopes)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.size_slopes import curved_fit, local_slopes, shape_sentence, size_shape

SIZES = np.array([1.36, 1.6, 2.1, 2.71, 3.59, 4.7, 6.06])


def _law(x, a=-2.0, b=-3.0, c=-0.5, x_ref=2.7):
    u = np.log(x / x_ref)
    return np.exp(a + b * u + c * u**2)


def test_local_slopes_of_a_power_law_are_its_exponent_with_quadrature_errors():
    y = 0.3 * SIZES**-3.7
    sigma = np.full(SIZES.size, 0.1)
    slopes = local_slopes(SIZES, y, sigma)
    assert len(slopes) == SIZES.size - 1
    for s in slopes:
        assert s["slope"] == pytest.approx(-3.7, abs=1e-12)
        assert s["stderr"] == pytest.approx(math.sqrt(2) * 0.1 / math.log(s["to"] / s["from"]))


def test_unmeasured_sizes_are_left_out_of_the_slopes():
    y = 0.3 * SIZES**-2.0
    y[2] = np.nan
    slopes = local_slopes(SIZES, y, np.full(SIZES.size, 0.1))
    assert [(s["from"], s["to"]) for s in slopes][1] == (1.6, 2.71)


def test_curved_law_recovers_its_curvature_and_end_exponents_within_intervals():
    """Noisy thresholds from a known curved law: 95 % intervals cover it in ~95 % of draws."""
    rng = np.random.default_rng(7)
    sigma = np.full(SIZES.size, 0.08)
    covered_c = covered_end = 0
    draws = 400
    for _ in range(draws):
        y = _law(SIZES) * np.exp(rng.normal(0.0, sigma))
        fit = curved_fit(SIZES, y, sigma)
        if "curvature" not in fit:
            continue  # rejected by the goodness of fit: ~5 % of draws
        low = fit["curvature"] - 1.96 * fit["stderr"]
        covered_c += low <= -0.5 <= fit["curvature"] + 1.96 * fit["stderr"]
        end = fit["exponent_at"][1]
        # the true effective exponent at the largest size: b + 2 c ln(x / x_ref)
        truth = -3.0 + 2 * -0.5 * math.log(SIZES[-1] / 2.7)
        true_at_fit_ref = truth  # the law's derivative does not depend on the fit's x_ref
        covered_end += end["interval"][0] <= true_at_fit_ref <= end["interval"][1]
    assert 0.91 * draws <= covered_c <= 0.99 * draws
    assert 0.88 * draws <= covered_end <= 0.99 * draws


def test_a_power_law_shows_no_resolved_curvature_in_most_draws():
    rng = np.random.default_rng(3)
    sigma = np.full(SIZES.size, 0.1)
    resolved = sum(
        curved_fit(SIZES, SIZES**-3.0 * np.exp(rng.normal(0, sigma)), sigma).get(
            "curvature_resolved", False
        )
        for _ in range(300)
    )
    assert resolved <= 0.09 * 300


def test_curved_law_needs_five_sizes_and_is_refused_when_rejected():
    sigma = np.full(4, 0.1)
    assert "needs at least 5" in curved_fit(SIZES[:4], _law(SIZES[:4]), sigma)["reason"]
    zigzag = _law(SIZES) * np.exp(np.array([0, 1, -1, 1, -1, 1, 0]) * 0.5)
    refused = curved_fit(SIZES, zigzag, np.full(SIZES.size, 0.05))
    assert "reject the curved law" in refused["reason"]
    assert "exponent_at" not in refused
    assert "no curved law" in shape_sentence(size_shape(SIZES, zigzag, np.full(SIZES.size, 0.05)))
