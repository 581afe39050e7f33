"""The prefactor study (compare.prefactor_study): interval arithmetic, the error column against
the reference setting, the refusals and bad input. Synthetic models, no Potts run."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from compare import experiments, prefactor_study
from compare.cli import main
from compare.experiments import SweepOptions
from compare.matched import VelocityScale
from compare.prefactor_outputs import study_sentence, write_prefactor
from compare.prefactor_study import (
    dependence,
    parse_prefactor_knob,
    prefactor_table,
    reduced_threshold,
)
from compare.scene import SceneError, load_scene
from compare.theory import relative_velocity_approx
from compare.threshold import RunEvidence


def test_the_reduced_interval_combines_each_side_with_the_velocity_scale_in_log():
    """v_th = 0.04 (0.03 .. 0.06), V* = 2 +- 0.1 (5 %): u = 0.02; below, ln(4/3) = 0.2877
    and 1.96 * 0.05 = 0.0980 give 0.3039, u_low = 0.02 e^-0.3039 = 0.014758; above ln 1.5 =
    0.4055 gives 0.4171, u_high = 0.030352; the standard error 0.02 * hypot(ln 2 / 3.92, 0.05)
    = 0.02 * 0.18376 = 0.0036752 (worked by hand)."""
    got = reduced_threshold(0.04, 0.03, 0.06, 2.0, 0.1)
    assert got["u_threshold"] == pytest.approx(0.02, rel=1e-12)
    assert got["u_low"] == pytest.approx(0.014758, rel=1e-4)
    assert got["u_high"] == pytest.approx(0.030352, rel=1e-4)
    assert got["u_stderr"] == pytest.approx(0.0036752, rel=1e-4)
    exact = reduced_threshold(0.04, 0.03, 0.06, 2.0, 0.0)  # an exact V*: v's interval / 2
    assert (exact["u_low"], exact["u_high"]) == pytest.approx((0.015, 0.03), rel=1e-12)


def test_a_missing_threshold_or_velocity_scale_leaves_the_reduced_threshold_missing():
    assert math.isnan(reduced_threshold(math.nan, math.nan, math.nan, 2.0, 0.1)["u_threshold"])
    assert math.isnan(reduced_threshold(0.04, 0.03, 0.06, math.nan, math.nan)["u_low"])


def test_a_constant_is_not_rejected_and_a_power_law_is_recovered():
    """Values equal within 1 % errors: chi2 = 0, not rejected, slope 0 inside its interval.
    y = 0.3 x^-0.5 with 2 % errors over x = 1 .. 8: slope -0.5 exactly, resolved, and the
    constant rejected (chi2 in the thousands over 3 dof)."""
    x = np.array([1.0, 2.0, 4.0, 8.0])
    flat = dependence(x, [0.1] * 4, [0.001] * 4)
    assert flat["constant"]["chi2"] == pytest.approx(0.0, abs=1e-20)
    assert not flat["constant"]["rejected"] and not flat["power"]["resolved"]
    falling = dependence(x, 0.3 * x**-0.5, 0.02 * 0.3 * x**-0.5)
    assert falling["power"]["slope"] == pytest.approx(-0.5, rel=1e-10)
    assert falling["power"]["resolved"] and falling["constant"]["rejected"]


def test_no_fit_from_fewer_than_parameters_plus_two_points():
    """A constant (1 parameter) needs 3 points, a power law (2) needs 4; NaNs are left out."""
    three = dependence([1, 2, 4, 8], [0.1, 0.2, 0.3, math.nan], [0.01] * 4)
    assert three["points"] == 3 and three["constant"] is not None and three["power"] is None
    assert "a power law needs at least 4" in three["reason"]
    two = dependence([1, 2, 4, 8], [0.1, math.nan, 0.3, math.nan], [0.01] * 4)
    assert two["constant"] is None and "a constant needs at least 3" in two["reason"]


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ("potts.tile_visit_mcs=1,2,3,4", "potts.tile_visit_mcs"),  # not a knob of this study
        ("potts.neighbour_order=2,3,4", "at least 4 settings"),
        ("potts.neighbour_order=2,3,4,7", "potts.neighbour_order"),  # schema: 1 .. 6
        ("potts.neighbour_order=2,3.5,4,6", "whole numbers"),
        ("potts.pixels_per_bubble=100,49,25,196", "increasing"),
        ("potts.pixels_per_bubble=9,25,49,100", "potts.pixels_per_bubble"),  # schema: >= 16
        ("potts.temperature=0.5,2,3,4", "the scene's own potts.temperature = 1"),
        ("potts.temperature=0.5,one,2,4", "must be numbers"),
    ],
)
def test_bad_knobs_are_refused_naming_them(text, named):
    with pytest.raises(SceneError, match=named.replace(".", r"\.")):
        parse_prefactor_knob(text, load_scene("quick"))


def test_the_default_temperature_ladder_is_around_the_scenes_own():
    _, settings = parse_prefactor_knob(
        "potts.temperature", load_scene("quick", ["potts.temperature=1.5"])
    )
    assert settings == [0.75, 1.5, 3.0, 6.0]


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--knob", "potts.neighbour_order=1,2"], "potts.neighbour_order"),
        (["--knob", "potts.temperature=0.1,0.2,0.3,0.4"], "potts.temperature"),
        (["--model", "vertex"], "--model"),
        (["--set", "large_bubble=off"], "large_bubble"),
    ],
)
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, argv, named):
    out = tmp_path / "out"
    status = main(["study", "prefactor", "quick", "--quiet", "--out", str(out), *argv])
    assert status == 2 and not out.exists()
    assert named in capsys.readouterr().err


# A synthetic Potts model: V* and u_th as functions of the setting; curves of c (1 - u_th/u).
def _fakes(monkeypatch, v_star, u_th, c=0.25, frozen_below=0.0, liquid_above=math.inf):
    def fake_scale(scene, model, seeds=4, jitter=0.2):
        if scene["potts.temperature"] < frozen_below:
            raise RuntimeError("potts: the excess film length of seed 1 did not fall to 1/e")
        v = v_star(scene)
        return VelocityScale(v, 0.02 * v, 8.0 / v, 0.16 / v, (8.0 / v,), 8.0, 3.0)

    def fake_classify(scene, model, velocities, options):
        v_th = 0.0 if scene["potts.temperature"] > liquid_above else u_th(scene) * v_star(scene)
        return [RunEvidence(v, v > v_th, details={"wall_seconds": 1.0}) for v in velocities]

    def fake_curve(scene, model, velocities, options):
        v0 = np.asarray(velocities)
        ratio = experiments.size_ratio(scene)
        x = np.clip(u_th(scene) * v_star(scene) / v0, 0.0, 1.0)
        law = np.asarray(relative_velocity_approx(x))
        return pd.DataFrame(
            {
                "v0": v0,
                "lb_relative_velocity": c * v0 * ratio * law,
                "stderr": 0.01 * c * v0 * ratio,
                "migrating": [True] * len(v0),
                "wall_seconds": [2.0] * len(v0),
            }
        )

    monkeypatch.setattr(prefactor_study, "calibrated_velocity_scale", fake_scale)
    monkeypatch.setattr(experiments, "classify_each", fake_classify)
    monkeypatch.setattr(prefactor_study, "velocity_curve", fake_curve)


def _scene():
    overrides = ["compare.relative_precision=0.08", "compare.max_runs=16"]
    return load_scene("quick", overrides + ["compare.seeds_per_velocity=1", "foam.jitter=0.0"])


def test_a_lattice_dependence_is_found_and_the_error_column_is_against_the_reference(
    monkeypatch, tmp_path
):
    """V* = 2 T (pixel/MCS), u_th = 0.02 order / 6: u_th does not depend on the temperature
    (v_th and V* scale together) but doubles from order 3 to 6. The error column of order 3 is
    then 0.5 against order 6 (the reference, empty), of T = 2 against T = 1 (the scene's) 0."""
    _fakes(
        monkeypatch,
        v_star=lambda s: 2.0 * s["potts.temperature"],
        u_th=lambda s: 0.02 * s["potts.neighbour_order"] / 6.0,
    )
    scene = _scene()
    knobs = [
        parse_prefactor_knob("potts.temperature", scene),
        parse_prefactor_knob("potts.neighbour_order", scene),
    ]
    study = prefactor_study.prefactor_study(scene, knobs, SweepOptions(workers=1))
    table = prefactor_table(study).set_index(["knob", "observable", "setting"]).sort_index()
    order_u = table.loc[("potts.neighbour_order", "u_threshold")]
    assert order_u.loc[6, "value"] == pytest.approx(0.02, rel=0.06)
    assert order_u.loc[3, "error"] == pytest.approx(0.5, abs=0.05)
    assert math.isnan(order_u.loc[6, "error"]) and bool(order_u.loc[6, "reference"])
    temp_u = table.loc[("potts.temperature", "u_threshold")]
    assert bool(temp_u.loc[1.0, "reference"]) and math.isnan(temp_u.loc[1.0, "error"])
    assert temp_u.loc[2.0, "error"] < 2 * temp_u.loc[2.0, "error_stderr"]
    assert table.loc[("potts.temperature", "v_star")].loc[4.0, "error"] == pytest.approx(3.0)
    prefactors = table.xs("prefactor", level="observable")["value"]
    assert prefactors.to_numpy() == pytest.approx(0.25, rel=1e-3)  # c recovered at every setting
    text = study_sentence(study)
    assert "depends on the lattice (potts.neighbour_order)" in text
    write_prefactor(study, tmp_path, scene, "foam study prefactor quick")
    written = pd.read_csv(tmp_path / "prefactor.csv")
    assert list(written.columns[:8]) == [
        "model",
        "knob",
        "setting",
        "observable",
        "value",
        "stderr",
        "error",
        "cpu_seconds",
    ]
    assert len(written) == 2 * 4 * 4  # knobs x settings x observables
    assert (tmp_path / "prefactor-potts.neighbour_order.png").stat().st_size > 0
    summary = json.loads((tmp_path / "prefactor.json").read_text())["summary"]
    assert any("potts.neighbour_order" in line for line in summary)


def test_a_frozen_setting_says_why_and_its_ladder_is_tested_on_what_is_left(monkeypatch):
    """Below T = 0.75 the synthetic foam has no V* (its relaxation never reaches 1/e): that
    setting has no u_th and the note says why; three settings remain, enough for a constant
    (not for a power law, which the reason says). Above T = 3 every run migrates (a liquid
    foam): no threshold, so no prefactor either (the law's v_th is the threshold)."""
    _fakes(
        monkeypatch, v_star=lambda s: 2.0, u_th=lambda s: 0.02, frozen_below=0.75, liquid_above=3
    )
    scene = _scene()
    study = prefactor_study.prefactor_study(
        scene, [parse_prefactor_knob("potts.temperature", scene)], SweepOptions(workers=1)
    )
    ladder = study.ladders[0]
    assert "no V*" in ladder.rows[0]["notes"] and math.isnan(ladder.rows[0]["u_threshold"])
    assert "no threshold" in ladder.rows[3]["notes"] and math.isnan(ladder.rows[3]["prefactor"])
    assert "no prefactor: no threshold" in ladder.rows[3]["notes"]
    test = ladder.tests["u_threshold"]
    assert test["points"] == 2 and test["constant"] is None and test["power"] is None
    assert ladder.tests["prefactor"]["points"] == 3 and ladder.tests["prefactor"]["power"] is None
    assert "not tested on potts.temperature" in study_sentence(study)
