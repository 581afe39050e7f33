"""Protocols over many runs, with the runs replaced by a synthetic classifier of known answer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare import experiments
from compare.experiments import SweepOptions, majority, size_ratio, size_scan
from compare.scene import load_scene
from compare.threshold import RunEvidence


def _synthetic(scene, model, velocities, options):
    """Threshold v* = 0.05 (D/d)^-3 (a step); an LB below 5 areas never migrates."""
    ratio = scene["large_bubble.area_ratio"]
    v_star = 0.05 * size_ratio(scene) ** -3.0
    return [
        RunEvidence(v, ratio >= 5 and v > v_star, 0.1 * v, 0.01 * v, {"wall_seconds": 1.0})
        for v in velocities
    ]


def _sized_scene(extra=()):
    return load_scene(
        "quick",
        [
            "foam.nx=24",
            "foam.ny=14",
            "compare.relative_precision=0.02",
            "compare.max_runs=40",
            "compare.seeds_per_velocity=2",
            "compare.first_bracket='scene'",
            "compare.vertex_bracket=[0.001, 0.1]",
            *extra,
        ],
    )


def test_size_scan_fits_the_exponent_and_keeps_sizes_without_a_threshold(monkeypatch):
    monkeypatch.setattr(experiments, "classify_each", _synthetic)
    scene = _sized_scene()
    ratios = [3.0, 6.0, 12.0, 25.0, 50.0, 100.0]
    table, fit, note = size_scan(scene, "vertex", ratios, SweepOptions(workers=1))
    # The LB of 3 never migrates: a row without a threshold, and its reason.
    small = table[table["area_ratio"] == 3.0].iloc[0]
    assert math.isnan(small["v_threshold"]) and "no run migrated" in small["note"]
    found = table[np.isfinite(table["v_threshold"])]
    expected = 0.05 * found["size_ratio"] ** -3.0
    # Each threshold within its own 95 % interval of the truth, intervals within 2 %.
    assert np.all(found["interval_low"] <= expected) and np.all(expected <= found["interval_high"])
    assert np.allclose(found["v_threshold"], expected, rtol=0.03)
    assert note == "" and fit.exponent == pytest.approx(-3.0, abs=0.05)
    assert table["cpu_seconds"].sum() == table["runs"].sum()  # 1 s per synthetic run


@pytest.mark.parametrize(
    ("ratios", "why"),
    [([6.0, 9.0, 14.0], "needs at least 4"), ([6.0, 8.0, 10.0, 14.0], "span 1.5")],
)
def test_no_size_exponent_from_too_few_or_too_close_sizes(monkeypatch, ratios, why):
    """Through 3 sizes, or 4 spanning 1.5x in D/d, the exponent is not reported, and the reason
    is (issue 9, item 5)."""
    monkeypatch.setattr(experiments, "classify_each", _synthetic)
    table, fit, note = size_scan(_sized_scene(), "vertex", ratios, SweepOptions(workers=1))
    assert fit is None and why in note
    assert np.isfinite(table["v_threshold"]).all()


def test_first_bracket_scales_eq_vth_to_the_scene():
    """v_th ~ (D/d)^(-2/alpha) gamma lambda^(-1/alpha): a 4x smaller LB area (D/d / 2) raises
    the vertex guess 2^3 = 8x at alpha = 2/3 and the Potts guess 2^2 = 4x; doubling the tension
    doubles the vertex guess; the bracket is the guess x 1/2 and x 2."""
    base = load_scene("default", ["large_bubble.area_ratio=20.0"])
    small = base.with_overrides(["large_bubble.area_ratio=5.0"])
    ratio = size_ratio(base) / size_ratio(small)
    lo, hi = experiments.first_bracket(base, "vertex")
    assert hi / lo == pytest.approx(4.0)
    assert math.sqrt(lo * hi) == pytest.approx(experiments.VERTEX_REFERENCE["v_th"], rel=1e-3)
    small_lo, _ = experiments.first_bracket(small, "vertex")
    assert small_lo / lo == pytest.approx(ratio**3, rel=1e-9)
    potts_lo, _ = experiments.first_bracket(base, "potts")
    potts_small, _ = experiments.first_bracket(small, "potts")
    assert potts_small / potts_lo == pytest.approx(ratio**2, rel=1e-9)
    tense = base.with_overrides(["effects.tension.surface_tension=0.05"])
    assert experiments.first_bracket(tense, "vertex")[0] == pytest.approx(2 * lo)
    given = base.with_overrides(["compare.first_bracket='scene'"])
    assert experiments.first_bracket(given, "vertex") == tuple(given["compare.vertex_bracket"])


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

    def run(self, specs, on_failure="raise"):
        self.specs = list(specs)
        return [
            {"v0": s.scene["effects.flow.velocity"], "migrating": True, "lb_relative_velocity": 0.1}
            for s in specs
        ]


@pytest.mark.parametrize(
    ("model", "overrides", "runs_per_v0"),
    [
        ("vertex", ["foam.jitter=0.0"], 1),  # monodisperse honeycomb: 3 identical runs
        ("vertex", ["foam.jitter=0.05"], 3),  # the seed draws the vertex displacements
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


def test_size_scan_reuses_the_threshold_already_measured_for_the_scenes_own_lb(monkeypatch):
    """The comparison measures its own LB's threshold first; the size scan takes it as it is
    (no run repeated: a fresh machine has no cache to absorb them) and marks the row reused."""
    calls = []

    def counting(scene, model, velocities, options):
        calls.append(scene["large_bubble.area_ratio"])
        return _synthetic(scene, model, velocities, options)

    monkeypatch.setattr(experiments, "classify_each", counting)
    scene = _sized_scene()
    own = experiments.model_threshold(
        scene.with_overrides(["large_bubble.area_ratio=12.0"]), "vertex", SweepOptions(workers=1)
    )
    calls.clear()
    table, _, _ = size_scan(scene, "vertex", [6.0, 12.0], SweepOptions(workers=1), {12.0: own})
    assert set(calls) == {6.0}
    assert table["reused"].tolist() == [False, True]
    assert table.loc[1, "v_threshold"] == own.v_threshold


class _CannedRuns(SweepOptions):
    """Summaries instead of runs: seed 2 of every v0 fails (a worker died twice, or the run
    raised: the time step collapsed, docs/physics-findings.md item 29)."""

    def run(self, specs, on_failure="raise"):
        self.on_failure = on_failure
        out = []
        for spec in specs:
            seed, v0 = spec.scene["foam.seed"], spec.scene["effects.flow.velocity"]
            if seed == 2:
                out.append(
                    {
                        "verdict": "failed",
                        "failed": True,
                        "migrating": False,
                        "invalid_reason": "RunStoppedError: the time step collapsed",
                    }
                )
                continue
            relative = 0.1 * seed  # seeds 1, 3, 4: 0.1, 0.3, 0.4
            out.append(
                {
                    "v0": v0,
                    "seed": seed,
                    "migrating": True,
                    "verdict": "migrating",
                    "lb_relative_velocity": relative,
                    "lb_relative_velocity_stderr": 0.01,
                    "t1_lb_in_window": 3,
                    "wall_seconds": 2.0,
                }
            )
        return out


def test_a_failed_run_leaves_the_velocity_curve_and_does_not_stop_it():
    """Before, the curve's runs were made with on_failure = "raise": one crashed seed of eight
    stopped a whole size study. Now the failed seed is no evidence and the others are averaged."""
    scene = load_scene("quick", ["compare.seeds_per_velocity=4", "foam.jitter=0.05"])
    options = _CannedRuns(workers=1)
    curve = experiments.velocity_curve(scene, "vertex", [0.05, 0.1], options)
    assert options.on_failure == "report"
    valid = np.array([0.1, 0.3, 0.4])
    assert curve["lb_relative_velocity"].tolist() == pytest.approx([valid.mean()] * 2, rel=1e-12)
    expected_stderr = valid.std(ddof=1) / math.sqrt(3)
    assert curve["stderr"].tolist() == pytest.approx([expected_stderr] * 2, rel=1e-12)
    assert curve["migrating"].all()
