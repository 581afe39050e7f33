"""foam accuracy: the ladder numerics on synthetic ladders with known answers, the refusals of
the command, and (marked validate) the vertex time-step and Potts resolution ladders."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.accuracy import KNOBS, knobs_for, parse_knob
from compare.cli import main
from compare.convergence import (
    analyse_ladder,
    falls_monotonically,
    fit_convergence,
    relative_errors,
    select_cheapest,
    statistical_floor,
)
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
