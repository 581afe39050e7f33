"""The adaptive threshold measurement (compare.threshold_search) on synthetic ensembles."""

import math

import numpy as np
import pytest
from scipy.special import ndtr

from compare.threshold import RunEvidence
from compare.threshold_search import measure_threshold


def probit_ensemble(v_threshold, width, seed, calls=None):
    """Each run migrates with p = Phi(ln(v0/v_th)/width), like seeds of a noisy model."""
    rng = np.random.default_rng(seed)

    def classify_many(velocities):
        if calls is not None:
            calls.append(list(velocities))
        p = ndtr(np.log(np.asarray(velocities) / v_threshold) / max(width, 1e-12))
        return [RunEvidence(v, bool(rng.random() < q)) for v, q in zip(velocities, p, strict=True)]

    return classify_many


def test_a_sharp_step_is_measured_to_the_precision_from_a_far_start():
    """A deterministic step at 0.0314 (each level one run) started 10x above: the search steps
    down, then splits the gap; the interval holds 0.0314 and is within +-5 %."""
    result = measure_threshold(
        probit_ensemble(0.0314, 0.0, 1), (0.3, 1.2), precision=0.05, max_runs=40
    )
    lo, hi = result.interval
    assert result.measured and result.converged
    assert lo <= 0.0314 <= hi and result.relative_uncertainty < 0.05
    assert result.fit.separated


def test_a_smooth_transition_is_covered_and_its_width_measured():
    """p(v0) of width s = 0.25 in ln v0, 4 replicas per level, 15 searches with their own
    seeds: the interval holds the true threshold in at least 12 (coverage 95 %: expected
    14.25; 11 or fewer has probability 0.5 %) and the median fitted width is within 40 % of
    0.25 (each search has ~100 runs, not enough for a tighter width)."""
    covered, widths = 0, []
    for seed in range(15):
        result = measure_threshold(
            probit_ensemble(0.05, 0.25, seed),
            (0.02, 0.1),
            precision=0.1,
            max_runs=120,
            replicas=4,
            batch_levels=2,
            seed=seed,
        )
        lo, hi = result.interval
        covered += bool(result.measured and lo <= 0.05 <= hi)
        widths.append(result.fit.log_width)
    assert covered >= 12
    assert np.median(widths) == pytest.approx(0.25, rel=0.4)


def test_runs_are_placed_around_the_threshold_not_at_fixed_steps():
    """Started 5x either side, the search closes in: its last two batches lie within a factor
    2 of the threshold and their spread in ln v0 is less than a third of the first batch's
    (a fixed geometric bisection keeps a batch's spread at half the previous one)."""
    calls = []
    measure_threshold(
        probit_ensemble(0.05, 0.2, 3, calls),
        (0.01, 0.5),
        precision=0.1,
        max_runs=80,
        replicas=4,
    )
    last = np.array([v for batch in calls[-2:] for v in batch])
    assert np.all(np.abs(np.log(last / 0.05)) < math.log(2.0))
    assert np.ptp(np.log(last)) < np.ptp(np.log(calls[0])) / 3


def test_no_transition_in_the_budget_is_a_result_with_its_runs_not_an_error():
    result = measure_threshold(
        lambda vs: [RunEvidence(v, False) for v in vs], (0.01, 0.02), precision=0.1, max_runs=8
    )
    assert not result.measured and "no run migrated" in result.reason
    assert len(result.runs) == 8 and max(r.v0 for r in result.runs) == pytest.approx(0.02 * 2**6)
    assert math.isnan(result.v_threshold)


def test_invalid_runs_are_kept_but_are_no_evidence():
    """Runs marked invalid (a broken network) at every level above 0.1 would, if counted as
    plug, make p(v0) non-monotone; they are skipped, so the step at 0.05 is still found."""

    def classify_many(velocities):
        out = []
        for v in velocities:
            invalid = v > 0.1
            details = {"verdict": "invalid" if invalid else ("migrating" if v > 0.05 else "plug")}
            out.append(RunEvidence(v, v > 0.05 and not invalid, details=details))
        return out

    result = measure_threshold(classify_many, (0.02, 0.2), precision=0.05, max_runs=30)
    lo, hi = result.interval
    assert result.measured and lo <= 0.05 <= hi
    assert result.invalid_runs >= 1
    assert result.fit.n_runs == len(result.runs) - result.invalid_runs


def test_threshold_json_holds_every_run_and_the_fitted_curve():
    result = measure_threshold(
        probit_ensemble(0.05, 0.2, 5), (0.02, 0.1), precision=0.15, max_runs=40, replicas=4
    )
    data = result.to_dict()
    assert len(data["runs"]) == len(result.runs) == data["n_runs"]
    assert data["interval_95"][0] <= data["v_threshold"] <= data["interval_95"][1]
    p = np.array(data["fitted_curve"]["p"], dtype=float)
    assert np.all(np.diff(p) >= 0) and p[0] < 0.5 < p[-1]  # monotone, crosses 1/2
    levels = data["fit"]["levels"]
    assert sum(level["runs"] for level in levels) == data["n_runs"]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"first_bracket": (0.1, 0.05)}, "first bracket"),
        ({"precision": 0.0}, "precision"),
        ({"replicas": 0}, "replicas"),
        ({"max_runs": 3, "replicas": 2}, "max_runs"),
    ],
)
def test_bad_arguments_are_refused_with_their_name(kwargs, match):
    arguments = {"first_bracket": (0.01, 0.1), "precision": 0.1, "max_runs": 20, **kwargs}
    with pytest.raises(ValueError, match=match):
        measure_threshold(lambda vs: [RunEvidence(v, v > 0.05) for v in vs], **arguments)
