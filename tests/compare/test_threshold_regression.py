"""Regression tests on measured thresholds: each stored value must lie in the new 95 % interval.

Each case of ``tests/data/threshold_regression.json`` was measured with the protocol of
:mod:`compare.threshold_search` (an ensemble per v0, a probit p(v0), the 95 % profile-likelihood
interval) and stores its value and interval. A fresh measurement, never read back from a cache,
must hold the stored value inside its own 95 % interval: a change of the physics that moves the
threshold by more than the measurement resolves fails, a change within the noise does not (for
a correct interval that is a 5 % false-alarm rate per case; the vertex ensemble is itself
deterministic given the seeds, so its cases reproduce exactly unless the code changes).

The small cases run in CI (marker ``validate``, small configuration); the large ones carry
``"large": true`` and run with ``FOAMFLOW_VALIDATE=full`` (``make validate``).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from compare.experiments import SweepOptions, model_threshold
from compare.scene import load_scene

pytestmark = pytest.mark.validate

DATA = Path(__file__).parent.parent / "data"
REFERENCE = json.loads((DATA / "threshold_regression.json").read_text())
FULL = os.environ.get("FOAMFLOW_VALIDATE") == "full"
CASES = [case for case in REFERENCE["cases"] if FULL or not case.get("large")]


@pytest.fixture(scope="module")
def options(tmp_path_factory):
    cache = tmp_path_factory.mktemp("run-cache")
    return SweepOptions(workers=2, cache_dir=str(cache), progress=False)


@pytest.fixture(scope="module")
def measured(options):
    """Every case measured once (the tests below read the same measurements)."""
    out = {}
    for case in CASES:
        scene = load_scene(case["scene"], case["overrides"])
        out[case["name"]] = model_threshold(scene, case["model"], options)
    return out


@pytest.mark.parametrize("case", CASES, ids=lambda case: case["name"])
def test_stored_threshold_lies_in_the_new_interval(case, measured):
    result = measured[case["name"]]
    assert result.measured, f"{case['name']}: {result.reason}"
    lo, hi = result.interval
    stored = case["v_threshold"]
    assert lo <= stored <= hi, (
        f"{case['name']}: stored v_th {stored:.4g} outside the new 95 % interval "
        f"[{lo:.4g}, {hi:.4g}] (new v_th {result.v_threshold:.4g})"
    )
    # The measurement is as precise as when it was recorded (within the search's own stopping
    # rule: the budget may end a search slightly short of its target).
    assert result.relative_uncertainty < 1.5 * case["relative_uncertainty"]


@pytest.mark.parametrize("model", ["vertex", "potts"])
def test_a_larger_lb_migrates_at_a_lower_velocity(model, measured):
    """The LB-size dependence is tested, not assumed: the 14-area LB's threshold is below the
    7-area LB's and its 95 % interval ends where the other's begins or below (eq vth: v_th falls
    as (D/d)^(-2/alpha), D/d grows by sqrt(2)). Measured 2026-12-16: vertex 0.0428 .. 0.0510
    against 0.0509 .. 0.0603 m/s (at 0.051 m/s all four LB-14 foams migrate and no LB-7 foam
    does: the intervals touch at that shared level, hence the 1 % allowance), Potts 0.0246 ..
    0.0307 against 0.0550 .. 0.0719 pixel/MCS."""
    small, large = (measured.get(f"{model}-quick"), measured.get(f"{model}-quick-lb14"))
    if small is None or large is None:
        pytest.skip("both LB sizes are needed (FOAMFLOW_VALIDATE=full runs the large cases)")
    assert small.measured and large.measured
    assert large.v_threshold < small.v_threshold
    assert large.interval[1] < 1.01 * small.interval[0], (large.interval, small.interval)
