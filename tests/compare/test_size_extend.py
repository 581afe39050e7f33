"""Extending a written size study (compare.size_extend, `foam study size --extend DIR`).

The studies here measure a fake model at the level of one size's measurement
(``threshold_and_velocity``): v_th = 0.05 (D/d)^-3 (1 + 0.1/nx), the law of
test_size_study's fake classifier, with a 95 % interval of a factor 1.1 either side and a
relative velocity 0.3 +- 0.01; no run and no threshold search, so each study takes
milliseconds.
"""

import json
import math
import shlex
import sys

import pandas as pd
import pytest

from compare import size_study, theory
from compare.cli import main
from compare.experiments import SweepOptions
from compare.scene import SceneError, load_scene
from compare.size_extend import compare_repeat, extended_size_study
from compare.size_outputs import refit_written_study, write_size_study

OVERRIDES = [
    "compare.relative_precision=0.03",
    "compare.max_runs=40",
    "compare.seeds_per_velocity=1",
    "foam.jitter=0.0",
]
K = 3.5
ALL = [4.0, 9.0, 18.0, 40.0]
MEASURED = [
    "area_ratio",
    "size_ratio",
    "nx",
    "ny",
    "reference_pressure",
    "v_threshold",
    "interval_low",
    "interval_high",
    "log_sigma",
    "lb_relative_velocity",
    "runs",
    "cpu_seconds",
    "over_experiment",
]


def fake_measurement(scene, model, options):
    """One size's row of ``compare.studies.threshold_and_velocity`` for the fake law."""
    ratio = theory.bubble_sizes(1.0, scene["large_bubble.area_ratio"]).ratio
    v_star = 0.05 * ratio**-3.0 * (1.0 + 0.1 / scene["foam.nx"])
    return {
        "v_threshold": v_star,
        "interval_low": v_star / 1.1,
        "interval_high": v_star * 1.1,
        "relative_uncertainty": 0.1,
        "width_ratio": 1.2,
        "lb_relative_velocity": 0.3,
        "lb_relative_velocity_stderr": 0.01,
        "runs": 24,
        "cpu_seconds": float(scene["foam.nx"] * scene["foam.ny"]),  # grows with the box
        "note": None,
    }


@pytest.fixture
def fake_model(monkeypatch):
    monkeypatch.setattr(size_study, "threshold_and_velocity", fake_measurement)


def _study(ratios, scene=None):
    scene = scene or load_scene("quick", OVERRIDES)
    return size_study.size_study(scene, "vertex", ratios, SweepOptions(workers=1), K)


def _written(folder, ratios):
    folder.mkdir()
    scene = load_scene("quick", OVERRIDES)
    command = f"foam study size quick --area-ratios {','.join(map(str, ratios))}"
    study = _study(ratios, scene)
    write_size_study(study, folder, scene, "vertex", command)
    return study


def _same_fit(joined, whole):
    assert joined.fit is not None and whole.fit is not None, (joined.reason, whole.reason)
    for name in ("exponent", "stderr", "prefactor", "chi2", "p_value", "span"):
        assert getattr(joined.fit, name) == pytest.approx(getattr(whole.fit, name), rel=1e-12)
    assert (joined.fit.dof, joined.fit.sizes) == (whole.fit.dof, whole.fit.sizes)
    for name, against in whole.predictions.items():
        assert joined.predictions[name]["sigmas"] == pytest.approx(against["sigmas"], rel=1e-12)
        assert joined.predictions[name]["inside_95"] == against["inside_95"]


def test_joined_rows_and_fit_equal_one_study_of_all_sizes(fake_model, tmp_path):
    """LB 4 and 9 written, 18 and 40 computed now (or written too): the joined table and its
    fit are those of the four sizes measured in one study (the CSV round trip loses nothing),
    the fit holds the fake's exponent -3, every row names its source, and the CPU time is the
    sum of the parts."""
    whole = _study(ALL)
    first = _written(tmp_path / "a", ALL[:2])
    second = _written(tmp_path / "b", ALL[2:])
    scene = load_scene("quick", OVERRIDES)
    options = SweepOptions(workers=1)
    joined = extended_size_study(scene, "vertex", ALL[2:], options, [tmp_path / "a"], K)
    table = joined.table
    pd.testing.assert_frame_equal(
        table[MEASURED], whole.table[MEASURED], check_dtype=False, rtol=1e-12
    )
    _same_fit(joined, whole)
    assert joined.fit.interval[0] <= -3.0 <= joined.fit.interval[1]
    assert table["source"].tolist() == [str(tmp_path / "a")] * 2 + ["computed"] * 2
    assert table["source_command"].tolist()[0] == "foam study size quick --area-ratios 4.0,9.0"
    assert joined.cpu_seconds == pytest.approx(first.cpu_seconds + second.cpu_seconds)
    assert [p["source"] for p in joined.cpu_parts] == ["computed", str(tmp_path / "a")]
    assert joined.extended[0]["kept"] == [4.0, 9.0] and joined.repeats == []
    # Two written studies, nothing computed: the same study.
    offline = extended_size_study(scene, "vertex", [], options, [tmp_path / "b", tmp_path / "a"], K)
    pd.testing.assert_frame_equal(
        offline.table[MEASURED], whole.table[MEASURED], check_dtype=False, rtol=1e-12
    )
    _same_fit(offline, whole)
    # Written and refitted, the joined study keeps its fit, its sources and its parts.
    out = tmp_path / "joined"
    out.mkdir()
    write_size_study(joined, out, scene, "vertex", "foam study size ... --extend a")
    refitted = refit_written_study(out)
    _same_fit(refitted, whole)
    record = json.loads((out / "size_scan.json").read_text())
    assert [r["source"] for r in record["rows"]] == table["source"].tolist()
    assert record["extended"][0]["command"] == "foam study size quick --area-ratios 4.0,9.0"
    assert record["cpu_seconds"] == pytest.approx(
        sum(p["cpu_seconds"] for p in record["cpu_parts"])
    )


@pytest.mark.parametrize(
    ("overrides", "model", "k", "scale_pressure", "named"),
    [
        (["foam.jitter=0.02"], "vertex", K, True, "scene key foam.jitter differs: written 0.0, "),
        (["foam.seed=2"], "vertex", K, True, "seed differs: written 1, this study 2"),
        ([], "potts", K, True, "model differs: written 'vertex', this study 'potts'"),
        ([], "vertex", 4.0, True, "box_per_diameter differs: written 3.5, this study 4.0"),
        ([], "vertex", K, False, "LB 4's reference_pressure differs: written 583.33"),
        (["effects.friction.exponent=1.0"], "vertex", K, True, "alpha differs"),
    ],
)
def test_a_written_study_of_another_scene_is_refused_by_name(
    fake_model, tmp_path, overrides, model, k, scale_pressure, named
):
    _written(tmp_path / "a", ALL[:2])
    scene = load_scene("quick", OVERRIDES + overrides)
    with pytest.raises(SceneError, match="--extend .*" + named.replace("(", r"\(")):
        extended_size_study(
            scene, model, [18.0], SweepOptions(workers=1), [tmp_path / "a"], k, scale_pressure
        )


def test_a_folder_that_is_no_size_study_is_refused(tmp_path):
    scene = load_scene("quick", OVERRIDES)
    with pytest.raises(SceneError, match="size_scan.json, size_scan.csv"):
        extended_size_study(scene, "vertex", [18.0], SweepOptions(workers=1), [tmp_path], K)


def test_a_size_measured_twice_is_compared_and_a_disagreement_is_loud(fake_model, tmp_path):
    """LB 9 written and computed again: the computed row is kept. The deterministic fake gives
    the same threshold and the same recorded run times: "identical", the same runs, their CPU
    counted once (the total is the four-size study's). A written LB 9 at twice the threshold
    (intervals 2x apart, no overlap) is a DISAGREE in the summary and the JSON."""
    whole = _study(ALL)
    _written(tmp_path / "a", ALL[:2])
    scene = load_scene("quick", OVERRIDES)
    options = SweepOptions(workers=1)
    joined = extended_size_study(scene, "vertex", ALL[1:], options, [tmp_path / "a"], K)
    assert joined.table["source"].tolist() == [str(tmp_path / "a")] + ["computed"] * 3
    (repeat,) = joined.repeats
    assert repeat["area_ratio"] == 9.0 and repeat["verdict"] == "identical"
    assert repeat["agree"] and repeat["same_runs"]
    assert joined.cpu_seconds == pytest.approx(whole.cpu_seconds)
    _same_fit(joined, whole)

    csv = tmp_path / "a" / "size_scan.csv"
    table = pd.read_csv(csv)
    nine = table["area_ratio"] == 9.0
    for column in ("v_threshold", "interval_low", "interval_high"):
        table.loc[nine, column] *= 2.0
    table.loc[nine, "cpu_seconds"] += 7.0
    table.to_csv(csv, index=False)
    joined = extended_size_study(scene, "vertex", ALL[1:], options, [tmp_path / "a"], K)
    (repeat,) = joined.repeats
    assert repeat["verdict"] == "DISAGREE" and not repeat["agree"] and not repeat["same_runs"]
    kept = joined.table.set_index("area_ratio").loc[9.0, "v_threshold"]
    assert kept == pytest.approx(whole.table.set_index("area_ratio").loc[9.0, "v_threshold"])
    out = tmp_path / "joined"
    out.mkdir()
    write_size_study(joined, out, scene, "vertex", "foam study size ...")
    record = json.loads((out / "size_scan.json").read_text())
    assert record["summary"].startswith("REPRODUCIBILITY: LB 9 DISAGREE")
    assert "do not overlap" in record["summary"]
    assert record["repeats"][0]["verdict"] == "DISAGREE"


def _row(v, low, high, runs=40, note=None, cpu=10.0, source="x"):
    return {
        "area_ratio": 6.0,
        "v_threshold": v,
        "interval_low": low,
        "interval_high": high,
        "runs": runs,
        "note": note,
        "cpu_seconds": cpu,
        "source": source,
    }


@pytest.mark.parametrize(
    ("other", "verdict"),
    [
        (_row(0.11, 0.09, 0.13, cpu=11.0), "agree"),  # overlapping intervals
        (_row(0.20, 0.15, 0.25, cpu=11.0), "DISAGREE"),  # 0.15 > 0.13
        (_row(math.nan, math.nan, math.nan, note="not bounded", cpu=11.0), "DISAGREE"),
    ],
)
def test_repeats_agree_when_their_intervals_overlap(other, verdict):
    kept = _row(0.10, 0.08, 0.13, source="computed")
    assert compare_repeat(kept, other)["verdict"] == verdict


def test_repeats_without_a_threshold_agree_only_when_the_same():
    none = _row(math.nan, math.nan, math.nan, note="rejects a monotone p(v0)")
    assert compare_repeat(none, dict(none))["verdict"] == "identical"
    assert compare_repeat(none, {**none, "runs": 44})["verdict"] == "DIFFER"
    silent = _row(math.nan, math.nan, math.nan, note=None)
    assert compare_repeat(silent, {**silent, "note": math.nan})["verdict"] == "identical"


def test_cli_extend_refuses_with_exit_2_and_writes_nothing(fake_model, tmp_path, capsys):
    _written(tmp_path / "a", ALL[:2])
    out = tmp_path / "out"
    sets = [a for o in OVERRIDES[:-1] for a in ("--set", o)] + ["--set", "foam.jitter=0.02"]
    args = ["study", "size", "quick", "--model", "vertex", "--area-ratios", "18,40"]
    args += ["--box-per-diameter", str(K), "--extend", str(tmp_path / "a"), "--out", str(out)]
    args += [*sets, "--workers", "1", "--no-cache", "--quiet"]
    assert main(args) == 2 and not out.exists()
    error = capsys.readouterr().err
    assert "scene key foam.jitter differs: written 0.0, this study 0.02" in error
    assert len(error.strip().splitlines()) == 1
    assert main(["study", "box", "quick", "--extend", str(tmp_path / "a")]) == 2
    assert "--extend is not allowed in foam study box" in capsys.readouterr().err


def test_cli_extend_writes_the_joined_study_with_its_command(fake_model, tmp_path, monkeypatch):
    _written(tmp_path / "a", ALL[:2])
    out = tmp_path / "out"
    sets = [a for o in OVERRIDES for a in ("--set", o)]
    args = ["study", "size", "quick", "--model", "vertex", "--area-ratios", "18,40"]
    args += ["--box-per-diameter", str(K), "--extend", str(tmp_path / "a"), "--out", str(out)]
    args += [*sets, "--workers", "1", "--no-cache", "--quiet"]
    monkeypatch.setattr(sys, "argv", ["foam", *args])
    assert main(args) == 0
    record = json.loads((out / "size_scan.json").read_text())
    assert record["command"] == "foam " + shlex.join(args)
    assert [r["area_ratio"] for r in record["rows"]] == ALL
    assert record["fit"]["sizes"] == 4 and record["extended"][0]["folder"] == str(tmp_path / "a")
