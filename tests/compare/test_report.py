"""The HTML report on a synthetic comparison: every figure and table present, self-contained.

The comparison is built from known laws (no model is run): velocity curves from eq anal_approx
with prefactors 0.22 (vertex) and 0.19 (Potts) and 3 % noise, size scans from v_th ~ (D/d)^-3
(vertex) and (D/d)^-2 (Potts), and tiny fake example runs with a sawtooth LB motion.
"""

from __future__ import annotations

import base64
import io
import json
import math
import struct
import warnings
from dataclasses import replace
from html.parser import HTMLParser
from pathlib import Path
from types import SimpleNamespace

import matplotlib.image
import numpy as np
import pandas as pd
import pytest

from compare import theory
from compare.experiments import Comparison, ModelComparison, size_ratio
from compare.fitting import (
    fit_power_law,
    fit_velocity_law_approx,
    fit_velocity_law_exact,
    reduced_relative_velocity,
)
from compare.report import FIGURE_IDS, TABLE_IDS, write_report
from compare.report.accuracy_section import AccuracyInputError, load_accuracy
from compare.report.series import lb_velocity, moving_average, relative_trajectory
from compare.report.tables import agreement
from compare.result import empty_t1_table
from compare.scene import load_scene
from compare.threshold import RunEvidence
from compare.threshold_search import MeasuredThreshold, measure_threshold

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PREFACTORS = {"vertex": 0.22, "potts": 0.19}
THRESHOLDS = {"vertex": 0.02, "potts": 0.05}  # m/s and pixels/MCS: different units on purpose
SIZE_EXPONENTS = {"vertex": -3.0, "potts": -2.0}
UNITS = {
    "vertex": {"length": "m", "time": "s", "velocity": "m/s"},
    "potts": {"length": "pixel", "time": "MCS", "velocity": "pixel/MCS"},
}
LENGTH_SCALES = {"vertex": math.sqrt(1e-5), "potts": 8.0}


# --------------------------------------------------------------------------- synthetic data


def _threshold(v_th: float) -> MeasuredThreshold:
    """A measured threshold: a step at v_th, 4 runs per level, searched to +-4 %."""

    def classify_many(velocities):
        return [
            RunEvidence(v, v > v_th, 0.3 * (v - v_th) if v > v_th else 0.0, 0.01 * v_th)
            for v in velocities
        ]

    return measure_threshold(
        classify_many, (0.5 * v_th, 2.0 * v_th), precision=0.04, max_runs=80, replicas=4
    )


def _curve(model: str, ratio: float, rng: np.random.Generator) -> pd.DataFrame:
    v_th = THRESHOLDS[model]
    v0 = v_th * np.array([0.8, 1.2, 1.5, 2.0, 3.0, 5.0, 8.0])
    law = PREFACTORS[model] * v0 * ratio * theory.relative_velocity_approx(v_th / v0)
    stderr = np.maximum(0.03 * law, 1e-3 * v_th)
    measured = law + stderr * rng.standard_normal(v0.size)
    migrating = v0 > v_th
    measured[~migrating] = 0.0
    reduced = reduced_relative_velocity(v0, measured, stderr, ratio, v_th)
    return pd.DataFrame(
        {
            "v0": v0,
            "lb_relative_velocity": measured,
            "stderr": stderr,
            "migrating": migrating,
            "t1_lb_in_window": np.where(migrating, 6, 0),
            "x": reduced.x,
            "y": reduced.y,
            "y_err": reduced.y_err,
        }
    )


def _sizes(model: str, rng: np.random.Generator, area_ratios: list[float]) -> pd.DataFrame:
    ratios = np.array([theory.bubble_sizes(1.0, a).ratio for a in area_ratios])
    v_th = THRESHOLDS[model] * (ratios / ratios[-1]) ** SIZE_EXPONENTS[model]
    v_th = v_th * np.exp(0.02 * rng.standard_normal(v_th.size))
    return pd.DataFrame(
        {
            "area_ratio": area_ratios,
            "size_ratio": ratios,
            "v_threshold": v_th,
            "interval_low": v_th / 1.04,
            "interval_high": v_th * 1.04,
            "log_sigma": np.full(v_th.size, math.log(1.04**2) / (2 * 1.96)),
            "note": "",
            "runs": np.full(v_th.size, 7),
        }
    )


def _example(model: str) -> SimpleNamespace:
    """A RunResult-like object: LB sawtooth ahead of the flow, one LB T1 per cycle."""
    v0, length = 2.0 * THRESHOLDS[model], LENGTH_SCALES[model]
    gain = 0.4 if model == "vertex" else 0.25  # bubble sizes gained per cycle
    time = np.linspace(0.0, 10.0 * length / v0, 201)
    period = 2.0 * length / v0
    phase = (time % period) / period
    lb_x = v0 * time + gain * length * (time / period + 0.3 * np.sin(2 * np.pi * phase))
    trajectory = pd.DataFrame(
        {
            "time": time,
            "lb_x": lb_x,
            "lb_y": 0.2 * length * np.sin(time / period),
            "mean_foam_vx": np.full(time.size, v0),
            "mean_foam_vy": np.zeros(time.size),
            "lb_sides": np.full(time.size, 12),
            "t1_total": np.arange(time.size) // 20,
            "t1_lb": np.arange(time.size) // 40,
        }
    )
    t1_times = np.arange(period, time[-1], period)
    t1 = pd.concat(
        [
            empty_t1_table(),
            pd.DataFrame(
                {
                    "time": t1_times,
                    "edge": -1,
                    "bubble_a": 0,
                    "bubble_b": 1,
                    "bubble_c": 2,
                    "bubble_d": 3,
                    "involves_lb": True,
                }
            ),
        ],
        ignore_index=True,
    )

    def draw(ax):
        for k in range(6):
            angle = np.linspace(0, 2 * np.pi, 7) + k
            ax.fill(k + 0.4 * np.cos(angle), 0.4 * np.sin(angle), color=f"C{k}")
        ax.set_xlim(-1, 6)
        ax.set_ylim(-1, 1)

    model_run = SimpleNamespace(draw=draw, length_scale=length, flow_velocity=v0)
    summary = {"v0": v0, "units": UNITS[model], "window": [0.2 * time[-1], time[-1]]}
    return SimpleNamespace(
        summary=summary, trajectory=trajectory, t1_events=t1, model_run=model_run
    )


def _model(model: str, ratio: float, seed: int, area_ratios: list[float]) -> ModelComparison:
    rng = np.random.default_rng(seed)
    curve = _curve(model, ratio, rng)
    above = curve[curve["migrating"]]
    points = (above["v0"], above["lb_relative_velocity"], above["stderr"], ratio)
    fit = fit_velocity_law_approx(*points)
    # the vertex curve is fitted to eq anal_exact too, as compare_model does (a poor fit here:
    # the data follow anal_approx; the report only has to draw and tabulate it)
    exact = fit_velocity_law_exact(*points) if model == "vertex" else None
    sizes = _sizes(model, rng, area_ratios)
    size_fit = None
    if len(sizes) >= 2:
        size_fit = fit_power_law(sizes["size_ratio"], sizes["v_threshold"], sizes["log_sigma"])
    return ModelComparison(
        model=model,
        units=UNITS[model],
        threshold=_threshold(THRESHOLDS[model]),
        curve=curve,
        fit_approx=fit,
        fit_exact=exact,
        sizes=sizes,
        size_fit=size_fit,
        example=_example(model),
        n_runs=40,
        cpu_seconds=123.0,
    )


@pytest.fixture(scope="module")
def scene():
    return load_scene("quick", ["large_bubble.area_ratio=20.0"])


@pytest.fixture(scope="module")
def comparison(scene) -> Comparison:
    ratio = size_ratio(scene)
    area_ratios = [7.0, 14.0, 20.0, 40.0]
    models = {name: _model(name, ratio, seed, area_ratios) for seed, name in enumerate(PREFACTORS)}
    return Comparison(scene=scene, size_ratio=ratio, models=models, wall_seconds=42.0)


# --------------------------------------------------------------------------- page parsing


class _Page(HTMLParser):
    """Figures with their images, tables with their cells, every src/href, the text of ids."""

    def __init__(self):
        super().__init__()
        self.figures: dict[str, list[str]] = {}
        self.tables: dict[str, list[list[str]]] = {}
        self.links: list[str] = []
        self.tags: set[str] = set()
        self.text: list[str] = []
        self.paragraphs: dict[str, str] = {}
        self._paragraph: str | None = None
        self._figure = self._table = None
        self._row: list[str] | None = None
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        self.tags.add(tag)
        self.links += [attrs[key] for key in ("src", "href") if key in attrs]
        if tag == "p" and attrs.get("id"):
            self._paragraph = attrs["id"]
            self.paragraphs[self._paragraph] = ""
        if tag == "figure":
            self._figure = attrs.get("id")
            self.figures[self._figure] = []
        elif tag == "img" and self._figure is not None:
            self.figures[self._figure].append(attrs.get("src", ""))
        elif tag == "table":
            self._table = attrs.get("id")
            self.tables[self._table] = []
        elif tag == "tr" and self._table is not None:
            self._row = []
        elif tag == "td" and self._row is not None:
            self._cell = []

    def handle_endtag(self, tag):
        if tag == "p":
            self._paragraph = None
        if tag == "figure":
            self._figure = None
        elif tag == "table":
            self._table = None
        elif tag == "td" and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr" and self._row is not None:
            if self._row:  # header rows hold <th> only
                self.tables[self._table].append(self._row)
            self._row = None

    def handle_data(self, data):
        self.text.append(data)
        if self._paragraph is not None:
            self.paragraphs[self._paragraph] += data
        if self._cell is not None:
            self._cell.append(data)


def _parse(index) -> _Page:
    parser = _Page()
    parser.feed(index.read_text(encoding="utf-8"))
    return parser


def _decode_png(src: str) -> bytes:
    prefix = "data:image/png;base64,"
    assert src.startswith(prefix), src[:40]
    return base64.b64decode(src[len(prefix) :], validate=True)


@pytest.fixture(scope="module")
def full_report(comparison, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    with warnings.catch_warnings():
        # a figure or table that fails is replaced by "not available" with a warning: here, fail
        warnings.simplefilter("error")
        index = write_report(comparison, out)
    return out, _parse(index)


# --------------------------------------------------------------------------- tests


def test_every_figure_is_an_embedded_non_blank_png(full_report):
    _, page = full_report
    for identifier in FIGURE_IDS:
        assert identifier in page.figures, f"{identifier} missing"
        sources = page.figures[identifier]
        assert len(sources) == 1, f"{identifier}: {len(sources)} images"
        data = _decode_png(sources[0])
        assert data[:8] == PNG_SIGNATURE
        assert data[12:16] == b"IHDR"
        width, height = struct.unpack(">II", data[16:24])
        assert width > 100 and height > 100, (identifier, width, height)
        pixels = matplotlib.image.imread(io.BytesIO(data), format="png")
        assert pixels.std() > 0.0, f"{identifier} is blank"


def test_every_table_has_rows_and_no_empty_cell(full_report):
    _, page = full_report
    for identifier in TABLE_IDS:
        rows = page.tables.get(identifier)
        assert rows, f"{identifier} missing or without data rows"
        assert all(cell for row in rows for cell in row), f"{identifier} has an empty cell"
    # anal_approx for both models, anal_exact for the vertex model only
    laws = [(row[0], row[1]) for row in page.tables["tab-fits"]]
    assert laws == [("vertex", "anal_approx"), ("vertex", "anal_exact"), ("potts", "anal_approx")]
    assert len(page.tables["tab-cost"]) == 3  # two models and the total


def test_tables_hold_the_synthetic_numbers(full_report, comparison):
    _, page = full_report

    def leading(cell: str) -> float:
        return float(cell.split()[0])

    for row, name in zip(page.tables["tab-thresholds"], PREFACTORS, strict=True):
        assert row[0] == name
        v_th = comparison.models[name].threshold.v_threshold
        assert leading(row[1]) == pytest.approx(v_th, rel=1e-3)
        # a step at THRESHOLDS: the 95 % interval holds it and is within +-4 %
        lo, hi = (float(x) for x in row[2].strip("[]").split(","))
        assert lo <= THRESHOLDS[name] <= hi and math.sqrt(hi / lo) - 1 < 0.04
        assert row[7] == UNITS[name]["velocity"]
    approx = {row[0]: row for row in page.tables["tab-fits"] if row[1] == "anal_approx"}
    approx_dof = {name: comparison.models[name].fit_approx.dof for name in PREFACTORS}
    for name, prefactor in PREFACTORS.items():
        # the prefactor the synthetic curve was made with, recovered through 3 % noise
        assert leading(approx[name][4]) == pytest.approx(prefactor, abs=0.01)
        assert approx[name][5].endswith("(< 20 %)")
        assert approx[name][7] == str(approx_dof[name])
        assert approx[name][8] == "0.2"
    exponents = {row[0]: row for row in page.tables["tab-exponents"]}
    for name, exponent in SIZE_EXPONENTS.items():
        assert leading(exponents[name][2]) == pytest.approx(exponent, abs=0.15)
    assert page.tables["tab-cost"][-1][:2] == ["total", "80"]
    # the exponent is fitted from 4 sizes spanning 1.7x in D/d here (the table shows what it is
    # given; compare.experiments.size_scan refuses such a span: tested in test_experiments.py)


def test_page_is_self_contained(full_report):
    _, page = full_report
    assert "script" not in page.tags and "link" not in page.tags
    external = [link for link in page.links if link.lower().startswith(("http://", "https://"))]
    assert not external
    assert all(link.startswith("data:image/png;base64,") for link in page.links)


def test_agreement_states_the_prefactor_ratio(full_report, comparison):
    _, page = full_report
    text = page.paragraphs["agreement"]
    vertex = comparison.models["vertex"].fit_approx
    potts = comparison.models["potts"].fit_approx
    # the synthetic laws were 0.19 / 0.22 = 0.86; the fits on noisy data give their own ratio
    ratio = potts.prefactor / vertex.prefactor
    assert abs(ratio - 0.19 / 0.22) < 0.05
    assert f"ratio Potts / vertex = {ratio:.2f}" in text
    assert "within 2 σ of the vertex law" in text


def test_agreement_counts_points_within_two_sigma(comparison):
    found = agreement(comparison.models)
    assert found.points == 6  # the plug point at 0.8 v_th is not above threshold
    # 3 % Gaussian noise around the Potts law: a 2-sigma miss in 6 points is rare (seeded anyway)
    assert found.within_own_law >= 5
    # the vertex prefactor is 16 % higher than the Potts one, over five 3 % error bars away
    assert found.within_vertex_law <= 1


def test_data_files(full_report, comparison):
    out, _ = full_report
    for name in ("vertex", "potts"):
        data = json.loads((out / f"threshold-{name}.json").read_text())
        threshold = comparison.models[name].threshold
        assert data["v_threshold"] == pytest.approx(threshold.v_threshold)
        lo, hi = data["interval_95"]
        assert lo <= THRESHOLDS[name] <= hi
        assert data["relative_uncertainty"] == pytest.approx(math.sqrt(hi / lo) - 1.0)
        assert data["measured"] and data["reason"] == ""
        assert len(data["runs"]) == len(threshold.runs) == data["n_runs"]
        assert len(data["fitted_curve"]["v0"]) == len(data["fitted_curve"]["p"]) > 10
        for run in data["runs"]:
            assert {"v0", "migrating", "lb_relative_velocity"} <= set(run)
        table = pd.read_csv(out / f"results-{name}.csv")
        assert {"v0", "x", "y", "y_err"} <= set(table.columns)
        # the reduced column is the relative velocity over v0 D/d, read back from the file
        np.testing.assert_allclose(
            table["y"], table["lb_relative_velocity"] / (table["v0"] * comparison.size_ratio)
        )


def _missing_case(comparison, case: str) -> Comparison:
    models = dict(comparison.models)
    if case == "vertex only":
        del models["potts"]
    elif case == "no fits, one LB size":
        for name, model in models.items():
            models[name] = replace(model, sizes=model.sizes.iloc[:1], size_fit=None, fit_exact=None)
        models["potts"] = replace(models["potts"], fit_approx=None)
    elif case == "no models":
        models = {}
    elif case == "no example runs":
        models = {name: replace(model, example=None) for name, model in models.items()}
    elif case == "one-sample potts trajectory":
        run = models["potts"].example
        short = SimpleNamespace(**{**vars(run), "trajectory": run.trajectory.iloc[:1]})
        models["potts"] = replace(models["potts"], example=short)
    return replace(comparison, models=models)


@pytest.mark.parametrize(
    "case, reasons",
    [
        ("vertex only", ["potts was not run"]),
        (
            "no fits, one LB size",
            [
                "potts has no anal_approx fit",
                "has one LB size",
                "1 LB size",
                "anal_exact: no fitted prefactor",
            ],
        ),
        ("no example runs", ["no example run"]),
        ("no models", ["vertex was not run", "no model in the comparison"]),
        ("one-sample potts trajectory", ["potts: not available: fewer than two trajectory"]),
    ],
)
def test_missing_pieces_say_not_available(comparison, tmp_path, case, reasons):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # missing pieces are expected, failures are not
        page = _parse(write_report(_missing_case(comparison, case), tmp_path))
    text = " ".join(page.text)
    assert "not available" in text
    for reason in reasons:
        assert reason in text, reason
    assert set(FIGURE_IDS) <= set(page.figures)
    for identifier in TABLE_IDS:
        assert page.tables[identifier] and all(c for row in page.tables[identifier] for c in row)
    # every figure that kept its image still decodes as a PNG
    for sources in page.figures.values():
        for src in sources:
            assert _decode_png(src)[:8] == PNG_SIGNATURE


def test_report_leaves_pyplot_alone(comparison, tmp_path):
    import matplotlib
    import matplotlib.pyplot as plt

    backend, open_before = matplotlib.get_backend(), plt.get_fignums()
    write_report(comparison, tmp_path)
    # figures live on their own Agg canvases: none left open, the user's backend unchanged
    assert plt.get_fignums() == open_before
    assert matplotlib.get_backend() == backend


def test_out_dir_must_exist(comparison, tmp_path):
    with pytest.raises(NotADirectoryError, match="out_dir"):
        write_report(comparison, tmp_path / "missing")


def test_lb_velocity_recovers_a_constant_velocity():
    time = np.sort(np.random.default_rng(3).uniform(0.0, 5.0, 50))
    velocity = lb_velocity(time, 0.7 * time + 2.0)
    # central differences are exact on a line, and the renormalised average keeps a constant
    np.testing.assert_allclose(velocity, 0.7, rtol=1e-12)


def test_moving_average_keeps_the_mean_of_a_periodic_signal():
    samples = np.sin(2 * np.pi * np.arange(400) / 40.0) + 1.0
    smoothed = moving_average(samples, 5)
    # interior windows of 5 samples over a 40-sample period damp the amplitude by 4 %
    amplitude = (smoothed[40:-40].max() - smoothed[40:-40].min()) / 2.0
    expected = np.sum(np.cos(2 * np.pi * np.arange(-2, 3) / 40.0)) / 5.0
    assert amplitude == pytest.approx(expected, rel=1e-3)
    assert smoothed[40:-40].mean() == pytest.approx(1.0, abs=1e-3)
    with pytest.raises(ValueError, match="width = 4"):
        moving_average(samples, 4)


def test_relative_trajectory_removes_the_flow():
    time = np.linspace(0.0, 3.0, 31)
    table = pd.DataFrame({"time": time, "lb_x": 1.0 + 0.5 * time + 0.1 * time, "lb_y": 2.0 + time})
    path = relative_trajectory(table, v0=0.5, length_scale=0.2)
    np.testing.assert_allclose(path["x"], 0.1 * time / 0.2, atol=1e-12)
    np.testing.assert_allclose(path["y"], time / 0.2, atol=1e-12)


ACCURACY_DIR = Path(__file__).resolve().parents[2] / "docs" / "accuracy" / "vertex-quick"


def test_accuracy_section_shows_the_committed_ladders(comparison, tmp_path):
    """`foam compare --accuracy DIR`: the section's table holds, per knob, the cheapest settings
    of the committed `foam accuracy quick --model vertex` output (docs/accuracy/vertex-quick),
    "not reached" where it found none, every knob figure, and the warning that the ladders were
    measured on another scene than the one compared."""
    accuracy = load_accuracy(ACCURACY_DIR)
    summary = json.loads((ACCURACY_DIR / "accuracy.json").read_text())
    page = _parse(write_report(comparison, tmp_path, [accuracy]))
    rows = page.tables["tab-accuracy-vertex"]
    assert len(rows) == len(summary["ladders"])
    for row, ladder in zip(rows, summary["ladders"], strict=True):
        assert row[0] == ladder["knob"]
        setting = ladder["cheapest"]["0.1"]
        assert row[5].startswith("not reached" if setting is None else f"{setting:g}")
    for knob in {ladder["knob"] for ladder in summary["ladders"]}:
        assert f"fig-accuracy-vertex-{knob}" in page.figures
    assert "measured on another scene" in "".join(page.text)


def test_accuracy_input_must_be_a_foam_accuracy_output(tmp_path):
    with pytest.raises(AccuracyInputError, match="no accuracy.json"):
        load_accuracy(tmp_path)
    (tmp_path / "accuracy.json").write_text('{"model": "vertex"}')
    with pytest.raises(AccuracyInputError, match="lacks ladders, scene_hash"):
        load_accuracy(tmp_path)


def test_compare_refuses_a_bad_accuracy_folder_before_running(tmp_path, capsys):
    from compare.cli import main

    out = tmp_path / "report"
    status = main(["compare", "quick", "--accuracy", str(tmp_path / "none"), "--out", str(out)])
    assert status == 2
    assert "--accuracy" in capsys.readouterr().err
    assert not out.exists() and list(tmp_path.iterdir()) == []
