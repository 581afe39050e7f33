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
        ({"velocity_floor": -1e-4}, "velocity_floor"),
        ({"velocity_floor": 0.01}, "velocity_floor"),  # the bracket's lower end itself
        ({"velocity_floor": 0.05}, "velocity_floor"),
        ({"velocity_floor": math.nan}, "velocity_floor"),
        ({"velocity_floor": math.inf}, "velocity_floor"),
    ],
)
def test_bad_arguments_are_refused_with_their_name(kwargs, match):
    arguments = {"first_bracket": (0.01, 0.1), "precision": 0.1, "max_runs": 20, **kwargs}
    with pytest.raises(ValueError, match=match):
        measure_threshold(lambda vs: [RunEvidence(v, v > 0.05) for v in vs], **arguments)


def recorded(classify_many, calls):
    """classify_many that also keeps every batch it was asked for."""

    def wrapped(velocities):
        calls.append(list(velocities))
        return classify_many(velocities)

    return wrapped


def levels_of(calls):
    return sorted({v for batch in calls for v in batch})


@pytest.mark.parametrize("batch_levels", [1, 2, 4])
@pytest.mark.parametrize("factor", [64.0, 50.0])
def test_a_foam_that_always_migrates_stops_at_the_floor(batch_levels, factor):
    """Every run migrates (a fluidised foam): the search steps down to the floor, runs it once
    with every replica, never asks below it and stops with no threshold and the floor's
    reason, within log2(lo / floor) + 3 levels (the bracket, the halvings, the floor)."""
    calls = []
    lo, floor, replicas = 0.02, 0.02 / factor, 4
    result = measure_threshold(
        recorded(lambda vs: [RunEvidence(v, True) for v in vs], calls),
        (lo, 0.08),
        precision=0.1,
        max_runs=400,
        replicas=replicas,
        batch_levels=batch_levels,
        velocity_floor=floor,
    )
    asked = [v for batch in calls for v in batch]
    assert min(asked) == floor and asked.count(floor) == replicas
    assert len(levels_of(calls)) <= math.ceil(math.log2(lo / floor)) + 3
    assert len(result.runs) == len(asked) < 400
    assert not result.measured and result.floor_reached and not result.converged
    assert "every run migrated" in result.reason and "floor v0 = " in result.reason
    assert f"1/{factor:.3g} of the first bracket" in result.reason
    assert math.isnan(result.v_threshold)
    data = result.to_dict()
    assert data["floor_reached"] and data["velocity_floor"] == floor
    assert data["reason"] == result.reason and not data["measured"]


def test_without_a_floor_the_same_foam_steps_down_until_the_budget():
    """The behaviour the floor removes: with velocity_floor = 0 the search keeps halving v0."""
    calls = []
    measure_threshold(
        recorded(lambda vs: [RunEvidence(v, True) for v in vs], calls),
        (0.02, 0.08),
        precision=0.1,
        max_runs=80,
        replicas=4,
        batch_levels=2,
    )
    assert min(v for batch in calls for v in batch) < 0.02 / 64


@pytest.mark.parametrize(
    ("v_threshold", "width", "bracket", "replicas", "max_runs"),
    [
        (0.05, 0.25, (0.02, 0.1), 4, 120),  # bracketed from the start
        (0.0314, 0.0, (0.3, 1.2), 1, 40),  # steps down 10x, then splits the gap
        (0.05, 0.2, (0.01, 0.5), 4, 80),
    ],
)
def test_a_threshold_well_above_the_floor_gives_the_same_search(
    v_threshold, width, bracket, replicas, max_runs
):
    """A floor at lo / 64 that the search never comes down to changes nothing: the same
    velocities asked in the same order, the same threshold, interval and reason."""
    outcomes = []
    for floor in (0.0, bracket[0] / 64):
        calls = []
        result = measure_threshold(
            probit_ensemble(v_threshold, width, 7, calls),
            bracket,
            precision=0.1,
            max_runs=max_runs,
            replicas=replicas,
            velocity_floor=floor,
        )
        assert not result.floor_reached
        outcomes.append((calls, result))
    (calls_0, plain), (calls_1, floored) = outcomes
    assert calls_0 == calls_1
    assert plain.measured == floored.measured and plain.reason == floored.reason
    assert plain.fit.v_threshold == floored.fit.v_threshold
    assert plain.interval == floored.interval


def test_a_threshold_below_the_floor_is_not_measured():
    """A step at lo / 200 under a floor at lo / 64: every run migrates down to the floor, so
    the search stops there and reports the floor, not a threshold."""
    lo = 0.02
    calls = []
    result = measure_threshold(
        probit_ensemble(lo / 200, 0.0, 1, calls),
        (lo, 0.08),
        precision=0.1,
        max_runs=200,
        replicas=4,
        batch_levels=2,
        velocity_floor=lo / 64,
    )
    assert min(v for batch in calls for v in batch) == lo / 64
    assert not result.measured and result.floor_reached
    assert "every run migrated" in result.reason and "floor" in result.reason


def test_a_few_plug_runs_at_the_floor_do_not_anchor_a_threshold_below_it():
    """The case measured on the T = 4 Potts foam: one replica in four comes out plug at the
    floor, every other run migrates. The probit through them puts v_th below the floor; the
    search stops there and reports no threshold instead of asking for slower runs."""
    lo, floor = 0.02, 0.02 / 64
    calls = []

    def classify_many(velocities):
        seen = {}
        out = []
        for v in velocities:
            seen[v] = seen.get(v, 0) + 1
            out.append(RunEvidence(v, not (v <= floor * (1 + 1e-9) and seen[v] == 1)))
        return out

    result = measure_threshold(
        recorded(classify_many, calls),
        (lo, 0.08),
        precision=0.1,
        max_runs=200,
        replicas=4,
        batch_levels=2,
        velocity_floor=floor,
    )
    assert min(v for batch in calls for v in batch) >= floor
    assert result.fit.v_threshold < floor  # the raw fit extrapolates below the floor
    assert not result.measured and result.floor_reached and math.isnan(result.v_threshold)
    assert "lies below the floor" in result.reason
    assert len(result.runs) < 200


def test_the_posterior_quantiles_are_clipped_to_the_floor():
    """A wide transition centred just above the floor: the bracketed search asks for no v0
    below the floor and never for one velocity twice in a batch."""
    lo, floor = 0.02, 0.02 / 8
    for seed in range(5):
        calls = []
        measure_threshold(
            probit_ensemble(1.5 * floor, 0.6, seed, calls),
            (lo, 0.08),
            precision=0.1,
            max_runs=120,
            replicas=4,
            batch_levels=4,
            velocity_floor=floor,
        )
        for batch in calls:
            assert min(batch) >= floor
            assert all(batch.count(v) == 4 for v in set(batch))
