"""Protocols over many runs, with the runs replaced by a synthetic classifier of known answer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare import experiments
from compare.experiments import SweepOptions, majority, size_ratio, size_scan
from compare.scene import load_scene
from compare.threshold import RunEvidence


def _synthetic(scene, model, velocities, options, seeds=1):
    """Threshold v* = 0.05 (D/d)^-3; an LB below 5 areas never migrates."""
    ratio = scene["large_bubble.area_ratio"]
    v_star = 0.05 * size_ratio(scene) ** -3.0
    return [
        RunEvidence(v, ratio >= 5 and v > v_star, 0.1 * v, 0.01 * v, {"wall_seconds": 1.0})
        for v in velocities
    ]


def test_size_scan_fits_the_exponent_and_keeps_sizes_without_a_bracket(monkeypatch):
    monkeypatch.setattr(experiments, "classify", _synthetic)
    scene = load_scene(
        "quick",
        [
            "compare.relative_precision=0.02",
            "compare.max_runs=30",
            "compare.vertex_bracket=[0.001, 0.1]",
        ],
    )
    table, fit = size_scan(scene, "vertex", [3.0, 6.0, 9.0, 14.0], SweepOptions(workers=1))
    # The LB of 3 never migrates: a row without a threshold, and its reason.
    small = table[table["area_ratio"] == 3.0].iloc[0]
    assert math.isnan(small["v_threshold"]) and "bracket" in small["note"]
    found = table[np.isfinite(table["v_threshold"])]
    expected = 0.05 * found["size_ratio"] ** -3.0
    assert np.allclose(found["v_threshold"], expected, rtol=0.02)
    assert fit.exponent == pytest.approx(-3.0, abs=0.05)
    assert table["cpu_seconds"].sum() == table["runs"].sum()  # 1 s per synthetic run


def test_majority_votes_and_takes_the_scatter_of_the_seeds():
    runs = [
        RunEvidence(0.1, migrating, velocity, 0.001, {"t1_lb_in_window": 2, "wall_seconds": 1.0})
        for migrating, velocity in ((True, 0.03), (False, 0.01), (True, 0.05))
    ]
    vote = majority(runs)
    assert vote.migrating and not majority(runs[:2]).migrating  # 2 of 3; a tie is not a majority
    assert vote.lb_relative_velocity == pytest.approx(0.03)
    # The seeds scatter (std 0.02) far more than each run's own error (0.001) says.
    assert vote.stderr == pytest.approx(0.02 / np.sqrt(3))
    assert vote.details["seed_votes"] == [True, False, True]
    assert vote.details["t1_lb_in_window"] == 6


class _RecordingOptions(SweepOptions):
    """Runs nothing: records the specs and answers a fixed summary per run."""

    def run(self, specs):
        self.specs = list(specs)
        return [
            {"v0": s.scene["effects.flow.velocity"], "migrating": True, "lb_relative_velocity": 0.1}
            for s in specs
        ]


@pytest.mark.parametrize(
    ("model", "overrides", "runs_per_v0"),
    [
        ("vertex", [], 1),  # monodisperse honeycomb, deterministic model: 3 identical runs
        ("vertex", ["foam.polydispersity=0.1"], 3),  # the seed draws the target areas
        ("vertex", ["foam.kind='voronoi'"], 3),
        ("potts", [], 3),  # the seed drives the Metropolis draws
    ],
)
def test_classify_reruns_only_what_the_seed_changes(model, overrides, runs_per_v0):
    scene = load_scene("quick", overrides)
    options = _RecordingOptions(workers=1)
    evidence = experiments.classify(scene, model, [0.1, 0.2], options, seeds=3)
    assert len(evidence) == 2 and len(options.specs) == 2 * runs_per_v0
    seeds = {spec.scene["foam.seed"] for spec in options.specs}
    assert len(seeds) == runs_per_v0
