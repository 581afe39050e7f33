"""The size study (compare.size_study): the exponent's fit, its refusals, the scaled boxes."""

import json
import math

import numpy as np
import pytest

from compare import experiments, size_study, studies, theory
from compare.cli import main
from compare.experiments import SweepOptions
from compare.fitting import fit_power_law
from compare.foam.hexagonal import hexagonal_box
from compare.scene import SceneError, load_scene
from compare.size_outputs import write_size_study
from compare.threshold import RunEvidence

from .test_studies import fake_curve


def test_the_predicted_exponents_are_the_ones_worked_by_hand_from_eq_vth():
    """Ca_th ~ (h L_geo / D^2)^(1/alpha): L_geo = d gives D^(-2/alpha), L_geo = D gives
    D^(-1/alpha). By hand: alpha = 2/3 -> -3 and -1.5; alpha = 1 -> -2 and -1; alpha = 1/2
    (the experiment's) -> -4 and -2."""
    for alpha, (small, large) in ((2 / 3, (-3.0, -1.5)), (1.0, (-2.0, -1.0)), (0.5, (-4.0, -2.0))):
        predicted = theory.predicted_size_exponents(alpha)
        assert predicted["L_geo = d"] == pytest.approx(small, rel=1e-12)
        assert predicted["L_geo = D"] == pytest.approx(large, rel=1e-12)


def test_the_experiment_in_physical_units_is_worked_by_hand():
    """h = 1 mm, A = 1e-5 m^2, LB of 20 A: D = sqrt(4 * 20 * 1e-5 / pi) = 15.958 mm,
    h/D = 0.062666, Ca_th = 68 * 0.062666^3.7 = 2.4072e-3, v_th = Ca gamma / eta_w =
    2.4072e-3 * 0.025 / 1e-3 = 0.06018 m/s (the quick scene's vertex threshold is ~0.04)."""
    scene = load_scene("quick")
    assert size_study.experiment_velocity(scene, 20.0) == pytest.approx(0.06018, rel=1e-3)


def test_the_fit_recovers_a_known_exponent_and_its_interval_covers_it():
    """Thresholds 0.05 (D/d)^-3 drawn with log-normal errors of known sigma (8 % to 20 %): the
    goodness of fit refuses 5 % of 400 draws (binomial 3-sigma band 1.7 .. 8.3 %; this seed's
    11 of 400 lie 2.1 sigma low); among the
    others the 95 % interval holds -3 in 95 % (in a weighted linear fit the residual chi2 is
    independent of the slope, so refusing on it leaves the coverage; 2-sigma band for n
    accepted), chi2/dof averages 1, and noiseless thresholds give -3 to machine precision."""
    rng = np.random.default_rng(7)
    x = np.array([1.2, 1.6, 2.1, 2.8, 3.8, 4.9, 6.1])
    sigma = np.linspace(0.08, 0.2, x.size)
    exact, reason = size_study.fit_size_exponent(x, 0.05 * x**-3.0, sigma)
    assert reason == "" and exact.exponent == pytest.approx(-3.0, abs=1e-12)
    assert exact.meets_acceptance  # 7 sizes over 5.1x
    covered, accepted, chi2 = 0, 0, []
    for _ in range(400):
        y = 0.05 * x**-3.0 * np.exp(rng.normal(0.0, sigma))
        raw = fit_power_law(x, y, sigma)
        chi2.append(raw.chi2 / raw.dof)
        fit, _ = size_study.fit_size_exponent(x, y, sigma)
        if fit is None:
            continue
        accepted += 1
        covered += fit.interval[0] <= -3.0 <= fit.interval[1]
    assert 0.917 <= accepted / 400 <= 0.983
    band = 2 * math.sqrt(0.95 * 0.05 / accepted)
    assert 0.95 - band <= covered / accepted <= 0.95 + band
    assert np.mean(chi2) == pytest.approx(1.0, abs=0.1)


def test_thresholds_that_reject_the_power_law_get_no_exponent():
    """Scatter 3x the stated errors: chi2/dof ~ 9, p < 0.05: no exponent and no interval (no
    interval from a model the data reject), the reason names chi2/dof and p. The vertex scan
    of the quick foam (LB 4, 7, 12, 20, 40: v_th 0.245, 0.0529, 0.189, 0.0184, 0.0086 m/s,
    +-9 .. 14 %) is refused the same way (chi2/dof = 368 from the rounded numbers here, 401
    in the study)."""
    rng = np.random.default_rng(3)
    x = np.geomspace(1.2, 6.0, 7)
    sigma = np.full(x.size, 0.05)
    y = 0.05 * x**-2.0 * np.exp(rng.normal(0.0, 3 * sigma))
    raw = fit_power_law(x, y, sigma)
    assert raw.chi2 / raw.dof > 3
    fit, reason = size_study.fit_size_exponent(x, y, sigma)
    assert fit is None and "reject a single power law" in reason and "p = " in reason
    measured = size_study.fit_size_exponent(
        [1.2125, 1.6040, 2.1002, 2.7113, 3.8343],
        [0.244773, 0.052866, 0.188672, 0.018386, 0.008588],
        [0.0903 / 1.96, 0.0886 / 1.96, 0.0894 / 1.96, 0.0909 / 1.96, 0.1428 / 1.96],
    )
    assert measured[0] is None and "chi2/dof = 368 over 3" in measured[1]


@pytest.mark.parametrize(
    ("x", "v", "match"),
    [
        ([1.2, 2.0, 4.0], [1.0, 0.5, 0.1], "3 LB size"),
        ([1.2, 2.0, 4.0, 6.0, 8.0], [1.0, math.nan, math.nan, 0.1, 0.05], "3 LB size"),
        ([1.2, 1.6, 2.0, 2.5, 3.0], [1.0, 0.6, 0.4, 0.3, 0.2], "span 2.50x"),
    ],
)
def test_no_exponent_from_too_few_sizes_or_too_narrow_a_span(x, v, match):
    fit, reason = size_study.fit_size_exponent(x, v, np.full(len(x), 0.1))
    assert fit is None and match in reason


def test_the_box_is_k_lb_diameters_long_with_the_scene_aspect_and_an_even_ny():
    scene = load_scene("quick")
    k = size_study.scene_box_per_diameter(scene)
    assert size_study.scaled_box(scene, 7.0, k) == (12, 8)  # the scene's own box
    spacing = float(hexagonal_box(1, 2)[0])
    for ratio in (4.0, 20.0, 100.0):
        nx, ny = size_study.scaled_box(scene, ratio, 4.0)
        length = float(hexagonal_box(nx, ny)[0])
        diameter = theory.bubble_sizes(1.0, ratio).lb_size
        assert abs(length - 4.0 * diameter) <= spacing / 2 + 1e-12
        assert ny % 2 == 0 and abs(ny - nx * 8 / 12) <= 1.0


def fake_threshold(scene, model, velocities, options):
    """A sharp classifier with v_th = 0.05 (D/d)^-3 (1 + 0.1/nx): a known exponent, a box bias."""
    ratio = theory.bubble_sizes(1.0, scene["large_bubble.area_ratio"]).ratio
    v_star = 0.05 * ratio**-3.0 * (1.0 + 0.1 / scene["foam.nx"])
    return [RunEvidence(v, v > v_star, details={"wall_seconds": 1.0}) for v in velocities]


def test_the_study_recovers_the_exponent_of_a_model_of_known_threshold(monkeypatch, tmp_path):
    """A fake model with v_th ~ (D/d)^-3 and a small box bias: the study's boxes grow with the
    LB, P0 with the box, and the exponent's interval holds -3 and excludes eq vth's L_geo = D
    prediction (-1.5)."""
    monkeypatch.setattr(experiments, "classify_each", fake_threshold)
    monkeypatch.setattr(studies, "velocity_curve", fake_curve)
    scene = load_scene(
        "quick",
        ["compare.relative_precision=0.03", "compare.max_runs=40", "compare.seeds_per_velocity=1"],
    )
    scene = scene.with_overrides(["foam.jitter=0.0"])
    study = size_study.size_study(
        scene, "vertex", [4, 9, 18, 40], SweepOptions(workers=1), 3.5, check_box=1.5
    )
    table = study.table
    assert table["nx"].tolist() == [7, 11, 16, 23]
    assert table["reference_pressure"].tolist() == pytest.approx(
        [1000 * n / 12 for n in (7, 11, 16, 23)]
    )
    assert study.fit is not None, study.reason
    assert study.fit.interval[0] <= -3.0 <= study.fit.interval[1]
    assert not study.fit.meets_acceptance  # 4 sizes over 3.2x
    against = study.predictions
    assert against["eq vth, L_geo = d, alpha = 0.667"]["inside_95"]
    assert not against["eq vth, L_geo = D, alpha = 0.667"]["inside_95"]
    assert table["lb_relative_velocity"].tolist() == pytest.approx([0.3] * 4)
    assert table["over_experiment"].notna().all()
    # The box check: the smallest and largest LB in boxes 1.5x longer move v_th by
    # 0.1 (1/7 - 1/11) = 0.5 % and 0.1 (1/23 - 1/35) = 0.15 %, well within +-3 %: converged.
    checks = study.box_checks
    assert [c["area_ratio"] for c in checks] == [4.0, 40.0]
    assert [c["boxes"][1][0] for c in checks] == [11, 35]
    assert all(c["converged"] and c["threshold_step_sigma"] < 1.96 for c in checks)
    write_size_study(study, tmp_path, scene, "vertex", "foam study size quick")
    written = json.loads((tmp_path / "size_scan.json").read_text())
    assert written["fit"]["exponent"] == pytest.approx(study.fit.exponent)
    assert written["command"] == "foam study size quick" and written["cpu_seconds"] > 0
    assert (tmp_path / "size_scan.png").stat().st_size > 0


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--area-ratios", "4,x"], "--area-ratios"),
        (["--area-ratios", "9,4"], "--area-ratios"),
        (["--area-ratios", "4,9", "--box-per-diameter", "1"], "--box-per-diameter"),
        (["--area-ratios", "4,60", "--box-per-diameter", "1.5"], "large_bubble.area_ratio"),
    ],
)
def test_bad_size_study_input_exits_2_and_writes_nothing(tmp_path, capsys, args, named):
    out = tmp_path / "out"
    status = main(["study", "size", "quick", "--quiet", "--out", str(out), *args])
    assert status == 2 and not out.exists()
    assert named in capsys.readouterr().err


def test_parse_area_ratios():
    assert size_study.parse_area_ratios("4,7,12") == [4.0, 7.0, 12.0]
    with pytest.raises(SceneError, match="> 1"):
        size_study.parse_area_ratios("1,4")


def test_a_written_study_refitted_says_what_the_rules_say_now(tmp_path):
    """The committed Potts scan (6 thresholds over 3.46x, chi2/dof = 3.09 over 4) was written
    with a widened interval; refitted in place it has no fit, the reason in its summary, and
    its thresholds and CPU time unchanged."""
    import json
    import shutil
    from pathlib import Path

    from compare.size_outputs import refit_written_study

    source = Path(__file__).resolve().parents[2] / "docs" / "studies" / "size-potts-quick"
    folder = tmp_path / "scan"
    shutil.copytree(source, folder)
    before = json.loads((folder / "size_scan.json").read_text())
    study = refit_written_study(folder)
    after = json.loads((folder / "size_scan.json").read_text())
    assert study.fit is None and "reject a single power law" in study.reason
    assert after["fit"] is None and after["summary"].startswith(f"no exponent: {study.reason}")
    assert after["rows"] == before["rows"] and after["cpu_seconds"] == before["cpu_seconds"]
    assert "chi2/dof = 3.09 over 4" in study.reason
    # What the refused scan still measures: the slope between 35 and 60 areas, and a curved
    # law the 6 sizes accept (p = 0.057), whose effective exponent at D/d 4.7 is -3.9 +- 0.25.
    slopes = after["shape"]["local_slopes"]
    assert slopes[-1]["slope"] == pytest.approx(-4.30, abs=0.01)
    curved = after["shape"]["curved"]
    assert curved["p_value"] > 0.05 and curved["exponent_at"][1]["exponent"] == pytest.approx(
        -3.93, abs=0.01
    )
    assert "effective exponent" in after["summary"]


def test_refitting_a_folder_that_is_no_size_study_names_it_and_writes_nothing(tmp_path):
    from compare.size_outputs import refit_written_study

    with pytest.raises(ValueError, match="size_scan.json, size_scan.csv"):
        refit_written_study(tmp_path)
    assert list(tmp_path.iterdir()) == []
