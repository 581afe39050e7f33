"""Matched physics (compare.matched): the agreement statistic, the relaxation time, V*."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from compare import experiments, matched
from compare.cli import main
from compare.experiments import SweepOptions
from compare.matched_outputs import write_matched
from compare.scene import load_scene
from compare.threshold import RunEvidence


def test_the_chi_square_is_worked_by_hand():
    """a = (1, 2), b = (1.3, 2), errors 0.1 each: chi2 = 0.3^2 / 0.02 = 4.5 over 2 dof,
    p = exp(-4.5 / 2) = 0.1054 (the chi2 survival function at 2 dof): they agree."""
    result = matched.agreement([1.0, 2.0], [0.1, 0.1], [1.3, 2.0], [0.1, 0.1])
    assert result.chi2 == pytest.approx(4.5)
    assert result.dof == 2 and result.chi2_per_dof == pytest.approx(2.25)
    assert result.p_value == pytest.approx(math.exp(-2.25), rel=1e-10)
    assert result.agree is True


def test_the_p_value_is_uniform_under_agreement_and_catches_a_three_sigma_offset():
    """Two sets of 5 points from one truth with their stated errors: p < 0.05 in 5 % of 2000
    draws (binomial 2-sigma band 4.0 .. 6.0 %). Shifted by 3 combined sigmas at every point,
    chi2 ~ 45 over 5: rejected in more than 99 % of the draws."""
    rng = np.random.default_rng(11)
    truth = np.array([0.1, 0.2, 0.3, 0.35, 0.4])
    sa, sb = np.full(5, 0.02), np.full(5, 0.03)
    combined = np.hypot(sa, sb)
    rejected = shifted = 0
    for _ in range(2000):
        a = truth + rng.normal(0, sa)
        b = truth + rng.normal(0, sb)
        rejected += matched.agreement(a, sa, b, sb).agree is False
        shifted += matched.agreement(a, sa, b + 3 * combined, sb).agree is False
    assert 0.040 <= rejected / 2000 <= 0.060
    assert shifted / 2000 > 0.99


def test_the_resolution_is_the_half_width_of_a_common_offset_and_wide_agreement_is_named():
    """Four pairs of combined error 0.05 each: a common offset is known to 0.05 / 2 = 0.025, so
    its 95 % half-width is 1.96 * 0.025 = 0.049. Thresholds of log sigma 0.7 (the Potts quick
    scene's, 24 runs) against 0.05 agree at any ratio below x4, which must be said."""
    result = matched.agreement(np.zeros(4), np.full(4, 0.03), np.zeros(4), np.full(4, 0.04))
    assert result.resolution == pytest.approx(1.959963984540054 * 0.025, rel=1e-12)
    from compare.matched_outputs import _verdict

    wide = matched.agreement(math.log(0.040), 0.05, math.log(0.046), 0.7)
    assert wide.agree is True and math.exp(wide.resolution) > 3.9
    text = _verdict(wide, "reduced thresholds", log_units=True)
    assert "not resolved" in text and "not a measurement" in text
    tight = matched.agreement(math.log(0.040), 0.02, math.log(0.041), 0.03)
    assert "not a measurement" not in _verdict(tight, "reduced thresholds", log_units=True)


def test_a_common_offset_is_resolved_where_the_point_by_point_chi_square_passes():
    """The committed quick study's curves (matched-quick): Potts above the matched vertex model
    by 0.028, 0.019, 0.046, 0.019 with combined errors 0.019, 0.022, 0.028, 0.015. chi2 = 7.2
    over 4 passes (p = 0.13), but the weighted mean offset is 0.0247 +- 0.0098 (2.5 sigma),
    worked by hand: weights 1/sigma^2 = 2740, 2011, 1250, 4386 (sum 10387)."""
    from compare.matched_outputs import _verdict

    vertex = np.array([0.10488, 0.12183, 0.12466, 0.12230])
    vertex_err = np.array([0.00079, 0.00070, 0.00101, 0.00134])
    potts = np.array([0.13333, 0.14076, 0.17096, 0.14124])
    potts_err = np.array([0.01912, 0.02227, 0.02824, 0.01504])
    result = matched.agreement(potts, potts_err, vertex, vertex_err)
    assert result.agree is True and result.p_value == pytest.approx(0.126, abs=0.002)
    assert result.offset == pytest.approx(0.0247, abs=3e-4)
    assert result.offset_stderr == pytest.approx(0.0098, abs=2e-4)
    text = _verdict(result, "reduced velocity curves", log_units=False)
    assert "common offset of +0.025 +- 0.010 is resolved (2.5 sigma)" in text
    same = matched.agreement(vertex, vertex_err + 0.02, vertex, potts_err)
    assert "is resolved" not in _verdict(same, "curves", log_units=False)


def test_pairs_with_a_missing_value_are_left_out():
    result = matched.agreement([1.0, math.nan], [0.1, 0.1], [1.0, 5.0], [0.1, 0.1])
    assert result.dof == 1 and result.chi2 == 0.0
    none = matched.agreement([math.nan], [0.1], [1.0], [0.1])
    assert none.dof == 0 and none.agree is None and math.isnan(none.p_value)


def test_the_relaxation_time_of_an_exponential_is_exact_from_its_peak():
    """exp(-(t - 1)/3.7) after a rise over the first MCS (the lattice's roughening), sampled
    every 1.0: log-linear interpolation gives 3.7 exactly, counted from the peak."""
    t = np.arange(0.0, 30.0)
    excess = np.where(t < 1.0, 0.4, np.exp(-(t - 1.0) / 3.7))
    assert matched.relaxation_time(t, excess) == pytest.approx(3.7, rel=1e-12)
    assert math.isnan(matched.relaxation_time(t[:3], excess[:3]))  # never reached 1/e


def test_the_vertex_velocity_scale_is_inverse_in_the_friction_prefactor():
    """Linear friction: the vertex dynamics xi dx/dt = F is a pure time rescaling by
    xi = lambda eta_w, so V* measured by relaxation halves when lambda doubles (2 %, the
    adaptive time step's rounding; measured 0.50000 on the quick foam, loaded machine)."""
    scene = load_scene("quick", ["effects.friction.exponent=1.0"])
    base = matched.velocity_scale(scene, "vertex", seeds=1)
    doubled = matched.velocity_scale(
        scene.with_overrides(["effects.friction.prefactor=20.0"]), "vertex", seeds=1
    )
    assert doubled.velocity / base.velocity == pytest.approx(0.5, rel=0.02)
    assert base.velocity == pytest.approx(base.length_scale / base.tau)


# A synthetic trio: V* of each variant, the reduced threshold u_th they share (or not).
V_STAR = {"vertex1": 10.0, "vertex23": 1.5, "potts": 2.0}


def _variant(scene, model):
    if model == "potts":
        return "potts"
    return "vertex1" if scene["effects.friction.exponent"] == 1.0 else "vertex23"


def _fakes(monkeypatch, u_threshold):
    def fake_scale(scene, model, seeds=4, jitter=0.2):
        v = V_STAR[_variant(scene, model)]
        return matched.VelocityScale(v, 0.01 * v, 1.0 / v, 0.01 / v, (1.0 / v,), 1.0, 1.0)

    def fake_classify(scene, model, velocities, options):
        v_star = u_threshold[_variant(scene, model)] * V_STAR[_variant(scene, model)]
        return [RunEvidence(v, v > v_star, details={"wall_seconds": 1.0}) for v in velocities]

    def fake_curve(scene, model, velocities, options):
        v_star = V_STAR[_variant(scene, model)]
        u = np.asarray(velocities) / v_star
        u_th = u_threshold[_variant(scene, model)]
        return pd.DataFrame(
            {
                "v0": velocities,
                "lb_relative_velocity": 0.3 * (1 - u_th / u) * np.asarray(velocities),
                "stderr": 0.01 * np.asarray(velocities),
                "migrating": [True] * len(velocities),
                "wall_seconds": [2.0] * len(velocities),
            }
        )

    monkeypatch.setattr(matched, "velocity_scale", fake_scale)
    monkeypatch.setattr(experiments, "classify_each", fake_classify)
    monkeypatch.setattr(matched, "velocity_curve", fake_curve)


def _scene():
    overrides = ["compare.relative_precision=0.03", "compare.max_runs=40"]
    return load_scene("quick", overrides + ["compare.seeds_per_velocity=1", "foam.jitter=0.0"])


def test_models_that_agree_in_reduced_units_are_found_to_agree(monkeypatch, tmp_path):
    """Thresholds 0.2, 0.03 and 0.04 in model units are all u_th = 0.02 once divided by each
    model's V*: the reduced thresholds agree, the curves at the same u coincide."""
    _fakes(monkeypatch, {"vertex1": 0.02, "vertex23": 0.02, "potts": 0.02})
    study = matched.matched_study(_scene(), SweepOptions(workers=1))
    table = study.table.set_index("variant")
    assert table["u_threshold"].to_numpy() == pytest.approx([0.02] * 3, rel=0.06)
    assert (table["u_low"] <= 0.02).all() and (table["u_high"] >= 0.02).all()
    pair = study.agreements["vertex, alpha = 1 vs potts"]
    assert pair["threshold"].agree and pair["curve"].agree
    assert pair["curve"].dof == len(_scene()["compare.velocity_factors"])
    write_matched(study, tmp_path, _scene(), "foam study matched quick")
    written = json.loads((tmp_path / "matched.json").read_text())
    assert (
        "reduced thresholds: chi2/dof" in written["summary"] and "they agree" in written["summary"]
    )
    assert len(pd.read_csv(tmp_path / "matched_curves.csv")) == 3 * pair["curve"].dof


def test_a_potts_threshold_twice_as_high_in_reduced_units_is_a_disagreement(monkeypatch):
    """Potts u_th = 0.04 against the vertex model's 0.02, each known to ~3 %: both the
    thresholds (ln 2 over ~0.03) and the curves (relative velocities 0.3 (1 - u_th/u) differ by
    up to 0.1 against errors of 0.014) are rejected."""
    _fakes(monkeypatch, {"vertex1": 0.02, "vertex23": 0.01, "potts": 0.04})
    study = matched.matched_study(_scene(), SweepOptions(workers=1))
    pair = study.agreements["vertex, alpha = 1 vs potts"]
    assert pair["threshold"].agree is False and pair["threshold"].p_value < 1e-6
    assert pair["curve"].agree is False
    assert "vertex, alpha = 0.667 vs potts" in study.agreements


@pytest.mark.parametrize(
    ("setting", "named"),
    [("foam.nx=1", "foam.nx"), ("effects.friction=off", "effects.friction")],
)
def test_bad_matched_input_exits_2_and_writes_nothing(tmp_path, capsys, setting, named):
    out = tmp_path / "out"
    status = main(["study", "matched", "quick", "--set", setting, "--quiet", "--out", str(out)])
    assert status == 2 and not out.exists()
    assert named in capsys.readouterr().err
