"""foam accuracy: the ladder numerics on synthetic ladders with known answers, the refusals of
the command, and (marked validate) the vertex time-step and Potts resolution ladders."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.accuracy import KNOBS, accuracy_study, knobs_for, parse_knob
from compare.cli import main
from compare.convergence import (
    analyse_ladder,
    falls_monotonically,
    fit_convergence,
    relative_errors,
    select_cheapest,
    statistical_floor,
)
from compare.experiments import SweepOptions
from compare.scene import SceneError, load_scene
from compare.schema import SECTIONS


def _role(dotted: str) -> str:
    section, _, key = dotted.rpartition(".")
    return SECTIONS[section][key].role


# --------------------------------------------------------------------------- synthetic ladders


def test_target_picks_the_cheapest_setting_whose_error_bar_is_below_it():
    # Costs rise along the ladder. Setting 1 has an error of 3 % but a bar of 3 %: its upper end
    # (6 %) is above a 5 % target, so the answer is setting 2 (4 % + 0.5 %), not the cheaper 1.
    cpu = [1.0, 2.0, 4.0, 8.0]
    errors = [0.20, 0.03, 0.04, 0.01]
    bars = [0.01, 0.03, 0.005, 0.001]
    assert select_cheapest(cpu, errors, bars, 0.05) == 2
    assert select_cheapest(cpu, errors, bars, 0.25) == 0
    assert select_cheapest(cpu, errors, bars, 0.005) is None
    # The cheapest, not the first in ladder order: a costlier coarse setting loses.
    assert select_cheapest([9.0, 2.0, 4.0], [0.01, 0.02, 0.001], [0.0, 0.0, 0.0], 0.05) == 1


def test_target_on_a_ladder_with_a_known_limit():
    # f = 1 + 0.5 h^2 with cost 1/h: relative errors against the limit are 0.5 h^2, so the
    # cheapest setting below 5 % is h = 0.2 (2 %; h = 0.4 gives 8 %).
    h = np.array([0.8, 0.4, 0.2, 0.1, 0.05])
    values = 1.0 + 0.5 * h**2
    result = analyse_ladder(h, np.ones(5), values, np.full(5, 1e-6), 1.0 / h, (0.1, 0.05, 0.01))
    assert result["fit"].regular
    assert result["basis"] == "the Richardson limit"
    assert result["choice"] == {0.1: 1, 0.05: 2, 0.01: 3}
    np.testing.assert_allclose(result["richardson_errors"], 0.5 * h**2, rtol=1e-3)


def test_richardson_fit_recovers_a_known_order_and_limit():
    rng = np.random.default_rng(11)
    h = 0.8 / 2.0 ** np.arange(6)
    sigma = 2e-4
    values = 2.0 + 0.3 * h**1.5 + rng.normal(0.0, sigma, h.size)
    fit = fit_convergence(h, values, np.full(h.size, sigma))
    assert fit.regular, fit.reason
    # The truth within 3 standard errors, and the errors small enough to mean something.
    assert abs(fit.order - 1.5) < 3 * fit.order_stderr
    assert fit.order_stderr < 0.2
    assert abs(fit.limit - 2.0) < 3 * fit.limit_stderr
    assert fit.limit_stderr < 5 * sigma


def test_a_ladder_of_noise_has_no_order():
    rng = np.random.default_rng(3)
    h = 0.8 / 2.0 ** np.arange(5)
    values = 1.0 + rng.normal(0.0, 0.01, h.size)
    fit = fit_convergence(h, values, np.full(h.size, 0.01))
    assert not fit.regular
    assert fit.reason
    assert not fit_convergence(h[:3], values[:3], np.full(3, 0.01)).regular


def test_floor_is_where_the_error_reaches_its_error_bars():
    # Errors fall by 3x per setting until they reach the 0.5 % noise: the floor is setting 3.
    errors = [0.3, 0.1, 0.03, 0.004, 0.002, math.nan]
    bars = [0.005] * 5 + [math.nan]
    assert statistical_floor(errors, bars) == 3
    assert falls_monotonically(errors, bars)
    assert not falls_monotonically([0.1, 0.01, 0.2, math.nan], [0.01, 0.01, 0.01, math.nan])
    assert statistical_floor([0.3, 0.1, 0.05], [0.001] * 3) is None


def test_relative_errors_add_the_reference_error_in_quadrature():
    errors, bars = relative_errors([1.1, 0.9], [0.03, 0.04], 1.0, 0.04)
    np.testing.assert_allclose(errors, [0.1, 0.1])
    np.testing.assert_allclose(bars, [0.05, math.hypot(0.04, 0.04)])


# --------------------------------------------------------------------------- knobs and refusals


def test_every_knob_is_an_accuracy_or_statistics_key():
    for name in KNOBS:
        key = "foam.nx" if name == "foam.box" else name
        assert _role(key) in ("accuracy", "statistics"), name
        assert len(KNOBS[name].ladder) >= 4
    # The physics keys the issue names are not knobs and foam keys says they are physics.
    assert _role("effects.t1.epsilon") == "physics"
    assert _role("potts.temperature") == "physics"
    assert "potts.pixels_per_bubble" in knobs_for("potts")
    assert "vertex.time_step_safety" not in knobs_for("potts")


@pytest.mark.parametrize(
    "knob, named",
    [
        ("effects.t1.epsilon", "physics"),
        ("potts.pixels_per_bubble", "potts model"),
        ("no.such_knob", "no such knob"),
        ("vertex.time_step_safety=0.8,0.4,0.2", "at least 4 settings"),
        ("vertex.time_step_safety=0.8,0.4,0.2,2.0", "setting 2 is not allowed"),
        ("vertex.time_step_safety=0.8,a,0.2,0.1", "numbers"),
    ],
)
def test_bad_knobs_are_refused_naming_the_knob(knob, named):
    scene = load_scene("quick")
    with pytest.raises(SceneError, match=named) as caught:
        parse_knob(knob, "vertex", scene)
    assert knob.partition("=")[0] in str(caught.value)


def test_bad_knob_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "acc"
    argv = ["accuracy", "quick", "--model", "vertex", "--out", str(out), "--no-cache"]
    assert main([*argv, "--knob", "effects.t1.epsilon"]) == 2
    assert "effects.t1.epsilon" in capsys.readouterr().err
    assert main([*argv, "--knob", "vertex.time_step_safety=0.8,0.4,0.2,1.5"]) == 2
    assert "vertex.time_step_safety" in capsys.readouterr().err
    assert main([*argv, "--target", "1.5"]) == 2
    assert list(tmp_path.iterdir()) == []


def test_threshold_observable_reads_each_setting_through_the_threshold_protocol(monkeypatch):
    # A stand-in for the threshold search: v_th = 0.05 (1 + safety^2) with a 95 % interval of
    # +-10 % in ln v_th and two runs of 1.5 s each. The ladder must carry the value, its standard
    # error v_th * log_sigma, the summed seconds and the run count of every setting.
    from types import SimpleNamespace

    import compare.experiments as experiments
    from compare.accuracy import Ladder, _threshold_ladder

    def fake_threshold(scene, model, options):
        v_th = 0.05 * (1.0 + scene["vertex.time_step_safety"] ** 2)
        runs = [SimpleNamespace(details={"wall_seconds": 1.5})] * 2
        return SimpleNamespace(v_threshold=v_th, log_sigma=0.1 / 1.96, measured=True, runs=runs)

    monkeypatch.setattr(experiments, "model_threshold", fake_threshold)
    knob = KNOBS["vertex.time_step_safety"]
    settings = [0.8, 0.4, 0.2, 0.1]
    ladder = Ladder(knob, settings, np.array(settings), np.ones(4))
    data = _threshold_ladder(load_scene("quick"), "vertex", ladder, None)
    expected = 0.05 * (1.0 + np.array(settings) ** 2)
    np.testing.assert_allclose(data["value"], expected)
    np.testing.assert_allclose(data["stderr"], expected * 0.1 / 1.96)
    np.testing.assert_allclose(data["cpu_seconds"], 3.0)
    assert list(data["runs"]) == [2, 2, 2, 2]
    # f = 0.05 + 0.05 h^2: the fit finds order 2 and the limit 0.05.
    result = analyse_ladder(
        ladder.resolution,
        ladder.sizes,
        data["value"],
        data["stderr"] * 1e-3,
        data["cpu_seconds"],
        (0.05,),
    )
    assert result["fit"].regular
    assert abs(result["fit"].order - 2.0) < 0.05 and abs(result["fit"].limit - 0.05) < 1e-4


# --------------------------------------------------------------------------- the real models

# The quick scene as it is (12 x 8 honeycomb, LB of 7, 10 flow lengths); v0 = 2 v_th with v_th
# from the first bracket (--quick). One process, no cache: the CPU seconds are this run's.
OPTIONS = SweepOptions(workers=1, cache_dir=None, progress=False)


def _study(model: str, knob: str, settings: list[float], seeds: int | None = None):
    scene = load_scene("quick")
    return accuracy_study(
        scene,
        model,
        [parse_knob(f"{knob}={','.join(map(str, settings))}", model, scene)],
        OPTIONS,
        quick=True,
        seeds=seeds,
    )


@pytest.mark.validate
def test_vertex_time_step_ladder_converges_with_a_fitted_order():
    # The driven line L used to change with the time step (its walk broke exact ties of the
    # relaxed honeycomb by round-off): the LB velocity then jumped between 0.0437 and 0.0474 m/s
    # along the ladder. With the line fixed the ladder converges. One seed (one foam) keeps the
    # test cheap; the vertex model has no noise, so the fit's errors come from its residuals.
    study = _study("vertex", "vertex.time_step_safety", [0.8, 0.4, 0.2, 0.1, 0.05], seeds=1)
    (ladder,) = study.ladders
    lb = ladder.analysis["lb_relative_velocity"]
    assert lb["fit"].regular, lb["fit"].reason
    assert math.isfinite(lb["fit"].order_stderr) and lb["fit"].order > 0
    assert lb["monotone"]
    errors = lb["errors"][:-1]
    # Each halving of the step shrinks the error (as values, not only within error bars), and
    # with the refractory T1 rule even the coarsest step is within 1 % of the finest.
    assert np.all(np.diff(errors) < 0)
    assert errors[0] < 0.01
    # The mean foam velocity converges at the order of the explicit step, 1 (vertex/integrate.py),
    # within 3 standard errors.
    foam = ladder.analysis["mean_foam_velocity"]["fit"]
    assert foam.regular, foam.reason
    assert abs(foam.order - 1.0) < 3 * foam.order_stderr


@pytest.mark.validate
def test_potts_resolution_ladder_finds_its_floor_and_cost_exponent():
    # At least 3 seeds per setting (the quick scene asks for 4): the error bars are their scatter.
    settings = [16, 25, 49, 100, 196]
    study = _study("potts", "potts.pixels_per_bubble", settings)
    (ladder,) = study.ladders
    assert len(ladder.settings) >= 4 and study.seeds >= 3
    lb = ladder.analysis["lb_relative_velocity"]
    # Where the error stops falling: from there on every error is within 2 error bars of zero;
    # at 16 sites a bubble is 4 pixels across and the error is above its bars.
    assert lb["floor"] is not None and lb["floor"] > 0
    # Cost against lattice size: per MCS the sweep tries each boundary site once (~ bubbles x
    # sqrt(pixels)); a run is 500 relaxation MCS plus 10 flow lengths of sqrt(pixels) / v0 MCS
    # each; so CPU ~ sites^0.5 .. sites^1 at a fixed number of bubbles.
    cost = lb["cost_exponent"]
    assert cost is not None and math.isfinite(cost.exponent_stderr)
    assert 0.5 - 2 * cost.exponent_stderr < cost.exponent < 1.0 + 2 * cost.exponent_stderr


@pytest.mark.validate
@pytest.mark.parametrize("model, seeds", [("vertex", "1"), ("potts", "3")])
def test_quick_accuracy_map_is_written_within_three_minutes(model, seeds, tmp_path):
    # The budget: foam accuracy quick --model M --quick under 3 minutes on 2 cores
    # (docs/accuracy/README.md has the measurements with the scene's 4 seeds). One process
    # here and fewer seeds, to keep the suite short: the outputs are the same files.
    import time

    import pandas as pd

    out = tmp_path / "map"
    start = time.perf_counter()
    argv = ["accuracy", "quick", "--model", model, "--quick", "--workers", "1", "--no-cache"]
    argv += ["--seeds", seeds]
    assert main([*argv, "--quiet", "--out", str(out)]) == 0
    assert time.perf_counter() - start < 180.0
    table = pd.read_csv(out / "accuracy.csv")
    assert list(table.columns[:8]) == [
        "model",
        "knob",
        "setting",
        "observable",
        "value",
        "stderr",
        "error",
        "cpu_seconds",
    ]
    knobs = set(table["knob"])
    assert knobs == {
        "foam.box",
        "vertex.time_step_safety" if model == "vertex" else "potts.pixels_per_bubble",
    }
    for knob in knobs:
        assert (out / f"knob-{knob}.png").stat().st_size > 1000
        assert table[table["knob"] == knob]["setting"].nunique() >= 4
    page = (out / "index.html").read_text()
    # Self-contained: the figures embedded, no address (":" is not a base64 character).
    assert "data:image/png;base64," in page and "http:" not in page and "https:" not in page
