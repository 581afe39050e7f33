"""The report's study sections (`foam compare --study DIR`, `compare.studies`), without a run.

The committed outputs in docs/studies (box ladders at LB 7 and 20, the small size scan) and
small synthetic JSONs are read back; the tests check that each number in a section is the one
in its JSON, that a refused fit prints its reason and no number, that the box verdicts use the
project's words (docs/studies/README.md) where the README says them, and that a folder that is
missing or no study stops `foam compare` with status 2 before any run, leaving nothing behind.
"""

from __future__ import annotations

import json
import math
import re
import struct
import zlib
from pathlib import Path

import pytest

from compare import experiments
from compare.cli import main
from compare.experiments import Comparison, size_ratio
from compare.report import size_section as size_rules
from compare.report import write_report
from compare.report.study_inputs import StudyInputError, load_study, without_text_chunks
from compare.scene import load_scene
from tests.compare.test_report import _decode_png, _parse

STUDIES = Path(__file__).resolve().parents[2] / "docs" / "studies"
BOXES = sorted(p.name for p in STUDIES.glob("box-*"))
Z_95 = 1.959963984540054


def _report(tmp_path: Path, *folders: Path):
    """The report of an empty comparison (no model run) with these study folders."""
    scene = load_scene("quick")
    comparison = Comparison(scene=scene, size_ratio=size_ratio(scene))
    studies = [load_study(folder) for folder in folders]
    out = tmp_path / "report"
    out.mkdir()
    return _parse(write_report(comparison, out, studies=studies))


def _pair(text: str) -> tuple[float, float]:
    low, high = re.fullmatch(r"\[(\S+), (\S+)\]", text).groups()
    return float(low), float(high)


def _write(folder: Path, name: str, data: dict) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(json.dumps(data), encoding="utf-8")
    return folder


def test_report_rules_are_the_studies_rules():
    # a power law has 2 parameters: 2 more points than that (compare.experiments)
    assert size_rules.MIN_SIZES_FOR_EXPONENT == experiments.MIN_SIZES_FOR_EXPONENT
    assert size_rules.MIN_SIZE_SPAN_FOR_EXPONENT == experiments.MIN_SIZE_SPAN_FOR_EXPONENT


# --------------------------------------------------------------------------- box ladders


@pytest.mark.parametrize("name", BOXES)
def test_box_section_numbers_are_the_json_numbers(tmp_path, name):
    summary = json.loads((STUDIES / name / "box_convergence.json").read_text())
    page = _report(tmp_path, STUDIES / name)
    rows = page.tables["tab-study-1-box"]
    assert len(rows) == len(summary["rows"])
    for cells, row in zip(rows, summary["rows"], strict=True):
        assert cells[0] == f"{row['nx']} x {row['ny']}"
        assert float(cells[3]) == pytest.approx(row["v_threshold"], rel=5e-4)
        assert _pair(cells[4]) == pytest.approx((row["interval_low"], row["interval_high"]), 5e-4)
        velocity, stderr = row["lb_relative_velocity"], row["lb_relative_velocity_stderr"]
        assert float(cells[7]) == pytest.approx(velocity, rel=5e-4)
        half = Z_95 * stderr
        assert _pair(cells[8]) == pytest.approx((velocity - half, velocity + half), rel=5e-4)
        assert float(cells[10]) == pytest.approx(row["cpu_seconds"], rel=5e-4)
    text = " ".join(page.text)
    assert f"command: {summary['command']}" in text
    assert f"CPU time: {summary['cpu_seconds']:.4g} CPU s" in text
    assert "measured on another scene" in text  # none of them is the quick scene
    assert page.figures["fig-study-1-box"][0].startswith("data:image/png;base64,")


def test_box_ladders_at_lb_20_did_not_converge(tmp_path):
    """docs/studies/README.md: the 36 x 20 -> 48 x 28 steps the CSVs call converged are steps
    within intervals of +-48 % (vertex) and +-38 % (Potts): "no change resolved at this
    precision", not a converged box; 24 x 14 -> 36 x 20 moved the threshold by 5.2 sigmas."""
    page = _report(
        tmp_path,
        STUDIES / "box-vertex-default-a",
        STUDIES / "box-vertex-default-b",
        STUDIES / "box-potts-default",
        STUDIES / "box-potts-quick",
    )
    vertex_a, vertex_b = page.tables["tab-study-1-box"], page.tables["tab-study-2-box"]
    assert vertex_a[0][12].startswith("not converged: v_th moved 5.2 σ")
    assert vertex_b[0][12].startswith("no change resolved at this precision")
    assert "v_th ±48 % at 48 x 28" in vertex_b[0][12]
    potts = page.tables["tab-study-3-box"]
    assert potts[0][12].startswith("not converged: v_th moved 5.2 σ")
    assert potts[1][12].startswith("no change resolved at this precision")
    assert "v_th ±38 % at 48 x 28" in potts[1][12]
    quick = page.tables["tab-study-4-box"]  # README: 18 x 12 -> 24 x 14, +-22 % and +-28 %
    assert "v_th ±22 % at 18 x 12" in quick[1][12] and "v_th ±28 % at 24 x 14" in quick[1][12]
    for index in range(1, 5):
        assert page.paragraphs[f"study-{index}-box-verdict"].startswith("not converged")
        assert "converged at this precision" not in page.paragraphs[f"study-{index}-box-verdict"]


def _box_row(nx: int, v: float, half: float, velocity: float, se: float, step=None) -> dict:
    return {
        "nx": nx,
        "ny": nx // 2,
        "bubbles": nx * nx // 2,
        "reference_pressure": 1000.0,
        "v_threshold": v,
        "interval_low": v * (1 - half),
        "interval_high": v * (1 + half),
        "relative_uncertainty": half,
        "width_ratio": 1.0,
        "lb_relative_velocity": velocity,
        "lb_relative_velocity_stderr": se,
        "runs": 20,
        "cpu_seconds": 10.0,
        "note": "",
        "threshold_step_sigma": None if step is None else step[0],
        "velocity_step_sigma": None if step is None else step[1],
        "converged": step is not None and max(step) < Z_95,
    }


def test_a_precise_ladder_converges_and_a_wide_one_is_not_resolved(tmp_path):
    """The same steps (0.5 and 0.3 sigmas) are 'converged' with intervals of +-4 % (the study
    asked for 10 %) and 'no change resolved' with +-30 %; a converged step followed by a jump
    leaves the ladder 'not converged'."""
    scene = {"compare": {"relative_precision": 0.1}}
    precise = [
        _box_row(20, 0.030, 0.20, 0.50, 0.01, (6.0, 1.0)),
        _box_row(30, 0.020, 0.04, 0.60, 0.01, (0.5, 0.3)),
        _box_row(40, 0.0203, 0.04, 0.605, 0.01),
    ]
    wide = [_box_row(20, 0.02, 0.30, 0.6, 0.01, (0.5, 0.3)), _box_row(30, 0.021, 0.30, 0.6, 0.01)]
    jump = [precise[1], precise[2] | {"converged": False, "threshold_step_sigma": 8.0}]
    jump.append(_box_row(50, 0.03, 0.04, 0.61, 0.01))
    for name, rows in (("precise", precise), ("wide", wide), ("jump", jump)):
        _write(
            tmp_path / name,
            "box_convergence.json",
            {
                "model": "vertex",
                "command": f"foam study box {name}",
                "cpu_seconds": 30.0,
                "smallest_converged": [rows[-2]["nx"], rows[-2]["ny"]],
                "rows": rows,
                "scene": scene,
            },
        )
    page = _report(tmp_path, tmp_path / "precise", tmp_path / "wide", tmp_path / "jump")
    assert page.tables["tab-study-1-box"][0][12].startswith("not converged: v_th moved 6.0 σ")
    assert page.tables["tab-study-1-box"][1][12].startswith("converged at this precision")
    assert page.paragraphs["study-1-box-verdict"].startswith(
        "converged at this precision from 30 x 15"
    )
    assert page.tables["tab-study-2-box"][0][12].startswith("no change resolved at this precision")
    assert page.paragraphs["study-2-box-verdict"].startswith("not converged")
    # a converged step followed by a jump of 8 sigmas: the ladder is not converged
    assert page.tables["tab-study-3-box"][0][12].startswith("converged at this precision")
    assert page.paragraphs["study-3-box-verdict"].startswith(
        "not converged: the step from 30 x 15 is within its intervals, but a later step"
    )


# --------------------------------------------------------------------------- size scans


def test_size_section_prints_the_refusal_not_an_exponent(tmp_path):
    summary = json.loads((STUDIES / "size-vertex-small" / "size_scan.json").read_text())
    page = _report(tmp_path, STUDIES / "size-vertex-small")
    sentence = page.paragraphs["study-1-size-exponent"]
    assert sentence.startswith(f"no exponent: {summary['reason']}")
    assert "an exponent needs at least 4" in sentence and "p =" not in sentence
    assert "no curved law" in sentence  # two sizes: a local slope, no curve
    predictions = page.tables["tab-study-1-size-predictions"]
    assert {row[2] for row in predictions} == {"not compared: no exponent"}
    rows = page.tables["tab-study-1-size"]
    assert rows[0][3] == f"not measured: {summary['rows'][0]['note']}"
    for cells, row in zip(rows[1:], summary["rows"][1:], strict=True):
        assert float(cells[3]) == pytest.approx(row["v_threshold"], rel=5e-4)
        assert _pair(cells[4]) == pytest.approx((row["interval_low"], row["interval_high"]), 5e-4)
        assert float(cells[10]) == pytest.approx(row["over_experiment"], rel=5e-3)
    png = _decode_png(page.figures["fig-study-1-size"][0])
    assert b"tEXt" not in png and b"http" not in png  # matplotlib's address stripped


def _size_row(ratio: float, v: float) -> dict:
    return {
        "area_ratio": ratio**2,
        "size_ratio": ratio,
        "nx": 10,
        "ny": 6,
        "v_threshold": v,
        "interval_low": v / 1.1,
        "interval_high": v * 1.1,
        "relative_uncertainty": 0.1,
        "log_sigma": math.log(1.21) / (2 * Z_95),
        "lb_relative_velocity": 0.2,
        "lb_relative_velocity_stderr": 0.01,
        "runs": 20,
        "cpu_seconds": 5.0,
        "note": "",
    }


FIT = {
    "exponent": -2.9,
    "stderr": 0.1,
    "interval": [-3.096, -2.704],
    "prefactor": 1.0,
    "chi2": 3.0,
    "dof": 4,
    "p_value": 0.56,
    "scaled": False,
    "sizes": 6,
    "span": 5.0,
    "meets_acceptance": True,
    "note": "",
}


def _size_json(rows: list[dict], fit: dict | None, reason: str) -> dict:
    predictions = {"eq vth, L_geo = d, alpha = 0.667": {"predicted": -3.0}}
    if fit:
        predictions = {
            "eq vth, L_geo = d, alpha = 0.667": {"predicted": -3.0, "sigmas": 1.0, "inside_95": 1}
        }
    return {
        "model": "vertex",
        "command": "foam study size synthetic",
        "cpu_seconds": 60.0,
        "units": "m/s",
        "box_per_diameter": 4.0,
        "fit": fit,
        "reason": reason,
        "predictions": predictions,
        "rows": rows,
    }


def test_a_fit_the_rules_refuse_is_not_shown_even_if_the_json_holds_one(tmp_path):
    """Four sizes over 1.5x in D/d: below the 3x span, so the report prints the reason, never
    the exponent the JSON carries; six sizes over 5x show the JSON's exponent and interval."""
    narrow = [_size_row(1.0 + 0.5 * k / 3, 0.1 * (1.0 + 0.5 * k / 3) ** -3) for k in range(4)]
    _write(tmp_path / "narrow", "size_scan.json", _size_json(narrow, FIT, ""))
    wide = [_size_row(5.0 ** (k / 5), 0.1 * 5.0 ** (-2.9 * k / 5)) for k in range(6)]
    _write(tmp_path / "wide", "size_scan.json", _size_json(wide, FIT, ""))
    page = _report(tmp_path, tmp_path / "narrow", tmp_path / "wide")
    refused = page.paragraphs["study-1-size-exponent"]
    assert refused.startswith("no exponent: the measured sizes span 1.50x in D/d")
    assert "-2.9" not in refused
    assert page.figures["fig-study-1-size"] == []  # no size_scan.png: "not available"
    shown = page.paragraphs["study-2-size-exponent"]
    assert shown.startswith("v_th ~ (D/d)^p, p = -2.9 (95 %: -3.1 .. -2.7) from 6 sizes")
    assert "chi2/dof = 0.75 over 4" in shown
    assert page.tables["tab-study-2-size-predictions"][0][2].startswith("+1.0 σ, inside")


def test_an_extended_size_study_shows_its_parts_sources_and_a_failed_repeat(tmp_path):
    """A study joined from a computation and a written study (`foam study size --extend`):
    the report names each row's source, the parts with their commands and CPU seconds, and a
    repeat whose intervals do not overlap in the style of a missing result."""
    rows = [_size_row(5.0 ** (k / 5), 0.1 * 5.0 ** (-2.9 * k / 5)) for k in range(6)]
    for k, row in enumerate(rows):
        row["source"] = "computed" if k >= 4 else "docs/studies/a"
    summary = _size_json(rows, FIT, "")
    summary["cpu_parts"] = [
        {"source": "computed", "cpu_seconds": 10.0},
        {"source": "docs/studies/a", "command": "foam study size a", "cpu_seconds": 50.0},
    ]
    summary["repeats"] = [
        {
            "area_ratio": rows[4]["area_ratio"],
            "verdict": "DISAGREE",
            "agree": False,
            "detail": "v_th 0.04 (0.036 .. 0.044) against 0.08 (0.072 .. 0.088)",
        }
    ]
    _write(tmp_path / "joined", "size_scan.json", summary)
    page = _report(tmp_path, tmp_path / "joined")
    assert [cells[-1] for cells in page.tables["tab-study-1-size"]] == [r["source"] for r in rows]
    joined = page.paragraphs["study-1-size-part-0"]
    assert joined == (
        "Joined from computed (10 CPU s); docs/studies/a: foam study size a (50 CPU s)"
    )
    assert page.paragraphs["study-1-size-part-1"].endswith(
        "measured twice: DISAGREE, v_th 0.04 (0.036 .. 0.044) against 0.08 (0.072 .. 0.088)"
    )


# --------------------------------------------------------------------------- matched, prefactor


def _agreement(chi2: float, dof: int, p: float, agree) -> dict:
    return {"chi2": chi2, "dof": dof, "p_value": p, "agree": agree, "chi2_per_dof": chi2 / dof}


def test_matched_section_prints_chi2_per_dof_and_the_verdict_or_not_measured(tmp_path):
    rows = [
        {
            "variant": name,
            "model": model,
            "alpha": alpha,
            "v_star": v_star,
            "v_star_stderr": 0.01 * v_star,
            "tau": 1e-3,
            "v_threshold": 0.02 * v_star,
            "interval_low": 0.018 * v_star,
            "interval_high": 0.022 * v_star,
            "u_threshold": 0.02,
            "u_low": 0.018,
            "u_high": 0.022,
            "runs": 30,
            "cpu_seconds": 100.0,
            "note": "",
        }
        for name, model, alpha, v_star in (
            ("vertex, alpha = 1", "vertex", 1.0, 10.36),
            ("vertex, alpha = 0.667", "vertex", 0.667, 1.63),
            ("potts", "potts", 1.0, 1.93),
        )
    ]
    no_pairs = {"chi2": None, "dof": 0, "p_value": None, "agree": None, "chi2_per_dof": None}
    agreements = {
        "vertex, alpha = 1 vs potts": {
            "threshold": _agreement(0.81, 1, 0.37, True),
            "curve": _agreement(14.0, 4, 0.0073, False),
        },
        "vertex, alpha = 0.667 vs potts": {"threshold": no_pairs, "curve": no_pairs},
    }
    data = {"command": "foam study matched quick", "cpu_seconds": 300.0}
    _write(tmp_path / "m", "matched.json", {**data, "rows": rows, "agreements": agreements})
    page = _report(tmp_path, tmp_path / "m")
    table = page.tables["tab-study-1-matched-agreement"]
    assert table[0][:3] == ["vertex, alpha = 1 vs potts", "matched physics", "reduced thresholds"]
    assert table[0][3].startswith("chi2/dof = 0.81 over 1 dof, p = 0.37: the models agree")
    assert table[1][3].startswith("chi2/dof = 3.5 over 4 dof, p = 0.0073: the models disagree")
    assert table[2][1] == "beside it, not matched"
    assert table[2][3].startswith("not measured") and table[3][3].startswith("not measured")
    cells = page.tables["tab-study-1-matched"]
    assert [float(c[3]) for c in cells] == pytest.approx([10.36, 1.63, 1.93])


def test_prefactor_section_tabulates_the_csv_and_prints_refusals(tmp_path):
    folder = tmp_path / "p"
    folder.mkdir()
    (folder / "prefactor.csv").write_text(
        "model,knob,setting,observable,value,stderr,error,cpu_seconds\n"
        "vertex,foam.nx,24,prefactor,0.231,0.012,0.05,120.5\n"
        "vertex,foam.nx,36,prefactor,,,,80\n"
    )
    fits = [
        {"model": "vertex", "observable": "prefactor", "value": 0.22, "stderr": 0.01},
        {"model": "potts", "observable": "prefactor", "value": None, "reason": "3 points"},
    ]
    data = {"command": "foam study prefactor", "cpu_seconds": 200.5, "fits": fits}
    _write(folder, "prefactor.json", data)
    page = _report(tmp_path, folder)
    rows = page.tables["tab-study-1-prefactor"]
    assert float(rows[0][4]) == pytest.approx(0.231)
    assert _pair(rows[0][5]) == pytest.approx((0.231 - Z_95 * 0.012, 0.231 + Z_95 * 0.012), 1e-3)
    assert rows[1][4].startswith("not measured")
    fitted = page.tables["tab-study-1-prefactor-fits"]
    assert float(fitted[0][1]) == pytest.approx(0.22)
    assert fitted[1][1] == "no fit: 3 points" and fitted[1][2] == "n/a"
    assert "CPU time: 200.5 CPU s" in " ".join(page.text)


# --------------------------------------------------------------------------- bad folders, CLI


def test_a_folder_that_is_no_study_is_refused_naming_it(tmp_path):
    with pytest.raises(StudyInputError, match="no such folder"):
        load_study(tmp_path / "missing")
    with pytest.raises(StudyInputError, match="holds none of them"):
        load_study(tmp_path)
    (tmp_path / "size_scan.json").write_text("{not json")
    with pytest.raises(StudyInputError, match="cannot be read"):
        load_study(tmp_path)
    (tmp_path / "size_scan.json").write_text('{"model": "vertex"}')
    with pytest.raises(StudyInputError, match="lacks command, cpu_seconds, rows, fit, reason"):
        load_study(tmp_path)
    (tmp_path / "matched.json").write_text("{}")
    with pytest.raises(StudyInputError, match="several: size, matched"):
        load_study(tmp_path)
    prefactor = _write(tmp_path / "p", "prefactor.json", {"command": "c", "cpu_seconds": 1})
    (prefactor / "prefactor.csv").write_text("model,value\nvertex,1\n")
    with pytest.raises(StudyInputError, match="lacks the column"):
        load_study(prefactor)


@pytest.fixture
def no_runs(monkeypatch):
    """compare_models replaced by an empty comparison; records the scene it was given."""
    seen = []

    def compare_models(scene, options, models=("vertex", "potts")):
        seen.append(scene)
        return Comparison(scene=scene, size_ratio=size_ratio(scene))

    monkeypatch.setattr(experiments, "compare_models", compare_models)
    return seen


@pytest.mark.parametrize("bad", ["missing", "empty", "garbled"])
@pytest.mark.parametrize("how", ["--study", "compare.studies"])
def test_compare_refuses_a_bad_study_folder_before_running(tmp_path, capsys, no_runs, bad, how):
    folder = tmp_path / bad
    if bad != "missing":
        folder.mkdir()
    if bad == "garbled":
        (folder / "box_convergence.json").write_text("[1, 2")
    out = tmp_path / "report"
    given = ["--study", str(folder)] if how == "--study" else ["--set", f"{how}={[str(folder)]!r}"]
    status = main(["compare", "quick", *given, "--out", str(out), "--quiet"])
    assert status == 2
    error = capsys.readouterr().err
    assert str(folder) in error and ("--study" if how == "--study" else how) in error
    assert no_runs == [] and not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ([] if bad == "missing" else [bad])


def test_compare_shows_scene_studies_then_command_line_studies(tmp_path, capsys, no_runs):
    out = tmp_path / "report"
    box = str(STUDIES / "box-vertex-default-b")
    status = main(
        [
            "compare",
            "quick",
            "--set",
            f"compare.studies={[box]!r}",
            "--study",
            str(STUDIES / "size-vertex-small"),
            "--study",
            box,  # named twice: shown once
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert status == 0
    page = _parse(out / "index.html")
    assert "tab-study-1-box" in page.tables and "tab-study-2-size" in page.tables
    assert not any(name.startswith("tab-study-3") for name in page.tables)
    # the runs are of the scene without the report-only key: they share the cache
    assert no_runs[0]["compare.studies"] == []
    assert no_runs[0].content_hash() == load_scene("quick").content_hash()


def test_text_chunks_are_stripped_and_the_pixels_kept():
    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(kind + data)
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)

    head = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", b"\x00" * 13)
    text = chunk(b"tEXt", b"Software\x00https://example.org")
    tail = chunk(b"IDAT", b"pixels") + chunk(b"IEND", b"")
    assert without_text_chunks(head + text + tail) == head + tail


def test_an_agreement_through_wide_intervals_is_not_called_a_measurement():
    """The committed quick study's thresholds: the Potts interval (log sigma 0.72 with 24 runs)
    makes any ratio within x4 pass; the section must say so, and not for a tight comparison."""
    from compare.report.studies_section import agreement_verdict

    wide = {"chi2_per_dof": 0.03, "dof": 1, "p_value": 0.86, "agree": True, "resolution": 1.42}
    text = agreement_verdict(wide, log_units=True)
    assert "x4.14 is not resolved" in text and "not a measurement" in text
    tight = dict(wide, resolution=0.1)
    assert "not a measurement" not in agreement_verdict(tight, log_units=True)
    curve = dict(wide, resolution=0.05)
    assert "offset below 0.050" in agreement_verdict(curve) and "not a measurement" in (
        agreement_verdict(curve)
    )
