"""The box-convergence ladder (compare.studies) on a synthetic model of known box bias."""

import math

import numpy as np
import pandas as pd
import pytest

from compare import experiments, studies
from compare.experiments import SweepOptions
from compare.scene import SceneError, load_scene
from compare.threshold import RunEvidence


def bias(nx):
    """A threshold 0.05 (1 + 40/nx^2): 7 % high at nx = 24, 0.8 % at 72."""
    return 0.05 * (1.0 + 40.0 / nx**2)


def fake_classify(scene, model, velocities, options):
    v_star = bias(scene["foam.nx"])
    return [RunEvidence(v, v > v_star, details={"wall_seconds": 1.0}) for v in velocities]


def fake_curve(scene, model, velocities, options):
    # A relative velocity 0.3 v0, known to +-0.01 v0, independent of the box.
    return pd.DataFrame(
        {
            "v0": velocities,
            "lb_relative_velocity": [0.3 * v for v in velocities],
            "stderr": [0.01 * v for v in velocities],
            "migrating": [True] * len(velocities),
            "wall_seconds": [4.0] * len(velocities),
        }
    )


def test_the_ladder_finds_the_smallest_box_whose_next_step_is_within_errors(monkeypatch):
    """Thresholds measured to +-2 %: the step 24 -> 36 (7.0 % -> 3.1 %) is resolved, the step
    36 -> 48 (3.1 % -> 1.7 %) and beyond are not: the smallest converged box is 36 x 20. P0
    grows with the box length."""
    monkeypatch.setattr(experiments, "classify_each", fake_classify)
    monkeypatch.setattr(studies, "velocity_curve", fake_curve)
    scene = load_scene(
        "default",
        [
            "compare.relative_precision=0.02",
            "compare.max_runs=40",
            "compare.seeds_per_velocity=1",
            "foam.jitter=0.0",
        ],
    )
    boxes = [(24, 14), (36, 20), (48, 28), (72, 42)]
    study = studies.box_convergence(scene, "vertex", boxes, SweepOptions(workers=1))
    table = study.table
    truth = np.array([bias(nx) for nx, _ in boxes])
    assert np.all(table["interval_low"] <= truth) and np.all(truth <= table["interval_high"])
    assert table["lb_relative_velocity"].tolist() == pytest.approx([0.3] * 4)
    assert table["reference_pressure"].tolist() == pytest.approx([1000, 1500, 2000, 3000])
    assert table["threshold_step_sigma"].iloc[0] > 1.96
    assert study.smallest_converged == (36, 20)
    assert math.isnan(table["threshold_step_sigma"].iloc[-1])  # no larger box to compare with
    assert study.cpu_seconds == table["cpu_seconds"].sum() > 0


@pytest.mark.parametrize("text", ["24x14", "24x14,big", "24x14,1x9", "24-14,36x20"])
def test_bad_ladders_are_refused_naming_the_item(text):
    with pytest.raises(SceneError, match="--boxes"):
        studies.parse_boxes(text)
