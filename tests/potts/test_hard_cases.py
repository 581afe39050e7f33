"""Hard cases of the Potts model: runs that must stop and say why rather than go silently wrong."""

import subprocess
import sys

import numpy as np
import pytest

from potts.model import CENTROID_MARGIN, PottsModel, PottsParameters
from potts.tiles import largest_bubble_reach


def _growing_bubble_model(random_foam, **extra):
    """Bubble 0 of the 32 x 40 foam told to fill 60 % of the box: it must outgrow half the box."""
    target = np.bincount(random_foam.ravel()).astype(float)
    target[0] = 0.6 * random_foam.size
    target[1:] = (random_foam.size - target[0]) / (target.size - 1)
    parameters = PottsParameters(temperature=1.0, target_area=target, **extra)
    return PottsModel(random_foam, parameters, seed=1)


def test_a_bubble_outgrowing_half_the_box_stops_the_run_at_the_last_valid_sample(random_foam):
    model = _growing_bubble_model(random_foam, drive_force=0.01)
    samples = model.run(400, sample_every=10)
    assert model.invalid_time is not None and model.invalid_time < 400
    assert "half the box" in model.invalid_reason
    # The samples end before the stop; the reach there is within the margin of half the box.
    assert samples == [] or samples[-1]["time"] < model.invalid_time
    state = model.state
    tracked = np.ones(state.n_bubbles, dtype=bool)
    reach = largest_bubble_reach(state.labels, state.sum_x, state.sum_y, state.area, tracked)
    assert max(reach[0] - 20, reach[1] - 16) >= -CENTROID_MARGIN
    # A stopped run stays stopped, and a checkpoint keeps why.
    assert model.run(10, sample_every=1) == []
    saved = model.checkpoint()
    fresh = _growing_bubble_model(random_foam, drive_force=0.01)
    fresh.restore(saved)
    assert fresh.invalid_time == model.invalid_time and fresh.run(5) == []


def test_the_same_growth_without_drive_or_samples_runs_on(random_foam):
    # Centroids are read only by the samples and the drive: area statistics need neither.
    model = _growing_bubble_model(random_foam)
    model.run(100, sample_every=None)
    assert model.invalid_time is None and model.state.time == pytest.approx(100, abs=0.01)
    assert model.state.area[0] > 0.5 * random_foam.size


def test_a_large_bubble_too_big_for_its_box_ends_the_command_with_the_reason(tmp_path):
    # 4 x 4 bubbles and an LB of 8: the LB reaches half the box height. No summary to write:
    # status 1 (a run that failed, not bad input), the reason, nothing left behind.
    out = tmp_path / "out"
    command = [sys.executable, "-m", "compare", "run", "quick", "--model", "potts", "--quiet"]
    settings = ["foam.nx=4", "foam.ny=4", "large_bubble.area_ratio=8", "effects.flow.velocity=0.05"]
    arguments = [item for setting in settings for item in ("--set", setting)]
    done = subprocess.run([*command, *arguments, "--out", str(out)], capture_output=True, text=True)
    assert done.returncode == 1
    assert "stopped" in done.stderr and "half the box" in done.stderr
    assert not out.exists()
