"""Threshold extraction (compare.threshold) on synthetic classifiers with a known threshold."""

import json
import math

import numpy as np
import pytest

from compare.theory import relative_velocity_approx
from compare.threshold import (
    RunEvidence,
    ThresholdNotBracketedError,
    bisection_runs_needed,
    find_threshold,
)


def sharp_classifier(true_threshold, calls=None):
    """Migrating iff v0 > v*, with a relative velocity from eq anal_approx for realism."""

    def classify(v0):
        if calls is not None:
            calls.append(v0)
        relative = 0.2 * v0 * 3.0 * float(relative_velocity_approx(true_threshold / v0))
        return RunEvidence(v0, v0 > true_threshold, relative, 0.01, {"t1_lb": 3})

    return classify


def test_finds_known_thresholds_within_precision_from_any_start():
    rng = np.random.default_rng(20260514)
    for _ in range(300):
        true_threshold = 10 ** rng.uniform(-3, 2)
        v_low = true_threshold * 10 ** rng.uniform(-2, 1.5)  # often above the threshold
        v_high = v_low * 10 ** rng.uniform(0.05, 2)  # often below it
        precision = 10 ** rng.uniform(-4, -0.5)
        result = find_threshold(sharp_classifier(true_threshold), v_low, v_high, precision)
        lo, hi = result.bracket
        assert lo <= true_threshold < hi  # plug at lo, migrating at hi
        assert (hi - lo) / lo < precision
        assert abs(result.v_threshold / true_threshold - 1) < precision
        assert result.relative_uncertainty == pytest.approx(math.sqrt(hi / lo) - 1)
        assert result.converged and result.monotone
        assert all(run.migrating == (run.v0 > true_threshold) for run in result.runs)


def test_bisection_count_when_the_start_brackets():
    calls = []
    result = find_threshold(sharp_classifier(0.123, calls), 0.05, 0.8, 0.01)
    expected = 2 + bisection_runs_needed(0.05, 0.8, 0.01)  # log2(ln16 / ln1.01) -> 9 halvings
    assert len(calls) == len(result.runs) == expected == 11
    assert [run.v0 for run in result.runs] == calls


def test_parallel_k_section_needs_fewer_rounds_and_agrees():
    batches = []
    classify = sharp_classifier(0.0314)

    def classify_many(velocities):
        batches.append(list(velocities))
        return [classify(v0) for v0 in velocities]

    result = find_threshold(None, 1.0, 3.0, 1e-3, classify_many=classify_many, batch_size=4)
    lo, hi = result.bracket
    assert lo <= 0.0314 < hi and (hi - lo) / lo < 1e-3
    assert len(batches[0]) == 2 and all(len(batch) <= 4 for batch in batches[1:])
    # Stepping down from 1.0 by 2^k (4 at a time) reaches below 0.0314 in 2 batches; each
    # 4-section round shrinks ln(hi/lo) five-fold: ln 2 / ln 1.001 = 693 -> 5 rounds.
    assert len(batches) == 1 + 2 + 5
    serial = find_threshold(classify, 1.0, 3.0, 1e-3)
    assert len(batches) < len(serial.runs)


def test_non_monotone_classifier_is_flagged():
    def noisy(v0):  # migrates above 0.2, and also in a spurious window around 0.05
        return RunEvidence(v0, v0 > 0.2 or 0.04 < v0 < 0.06)

    result = find_threshold(noisy, 0.05, 0.1, 0.01)  # 0.05 migrates, 0.1 is plug
    assert not result.monotone
    lo, hi = result.bracket
    assert lo < hi and (hi - lo) / lo < 0.01


def test_to_dict_is_json_with_required_keys():
    result = find_threshold(sharp_classifier(0.1), 0.05, 0.5, 0.05)
    data = json.loads(json.dumps(result.to_dict()))
    assert {"v_threshold", "bracket", "relative_uncertainty", "runs"} <= data.keys()
    assert len(data["bracket"]) == 2 and data["n_runs"] == len(result.runs)
    assert {"v0", "migrating", "lb_relative_velocity"} <= data["runs"][0].keys()
    assert data["runs"][0]["t1_lb"] == 3
    assert RunEvidence(0.1, False).to_dict()["stderr"] is None  # NaN is not JSON
    assert result.log_sigma == pytest.approx(
        math.log(result.bracket[1] / result.bracket[0]) / 12**0.5
    )


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"v_low": 0.0}, "v_low"),
        ({"v_low": -1.0}, "v_low"),
        ({"v_high": float("inf")}, "v_high"),
        ({"v_low": 2.0, "v_high": 1.0}, "v_low"),
        ({"relative_precision": 0.0}, "relative_precision"),
        ({"relative_precision": -0.1}, "relative_precision"),
        ({"growth": 1.0}, "growth"),
        ({"max_runs": 1}, "max_runs"),
        ({"batch_size": 0}, "batch_size"),
    ],
)
def test_bad_input_names_the_parameter(kwargs, name):
    arguments = {"v_low": 0.1, "v_high": 1.0, "relative_precision": 0.01} | kwargs
    with pytest.raises(ValueError, match=name):
        find_threshold(sharp_classifier(0.5), **arguments)


def test_no_bracket_within_max_runs_raises_and_keeps_runs():
    with pytest.raises(ThresholdNotBracketedError, match="all plug") as error:
        find_threshold(sharp_classifier(1e6), 0.1, 1.0, 0.01, max_runs=6)
    assert len(error.value.runs) == 6
    with pytest.raises(ThresholdNotBracketedError, match="all migrating"):
        find_threshold(lambda v0: RunEvidence(v0, True), 0.1, 1.0, 0.01, max_runs=5)


def test_budget_exhausted_in_bisection_reports_not_converged():
    result = find_threshold(sharp_classifier(0.3), 0.1, 1.0, 1e-6, max_runs=6)
    assert not result.converged and len(result.runs) == 6
    lo, hi = result.bracket
    assert lo <= 0.3 < hi


def test_out_of_order_results_are_rejected():
    def reversed_many(velocities):
        return [RunEvidence(v0, v0 > 0.3) for v0 in reversed(velocities)]

    with pytest.raises(ValueError, match="out of order"):
        find_threshold(None, 0.1, 1.0, 0.01, classify_many=reversed_many, batch_size=3)
