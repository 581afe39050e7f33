"""Never a wrong headline: runs that are no evidence of plug flow or migration say ``invalid``.

Cheap versions of the examples of issue 12, on the built-in ``quick`` scene (seconds each), and
the flux rule on synthetic trajectories with known answers.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import compare
from compare.analysis import measure_window
from compare.api import FLUX_HARD_LIMIT, FLUX_TOLERANCE, RELAXED_ENOUGH, validity
from compare.result import ModelRun, empty_t1_table


def _synthetic(foam_velocity: np.ndarray, v0: float, lb_x: np.ndarray) -> ModelRun:
    time = np.arange(foam_velocity.size, dtype=float)
    trajectory = pd.DataFrame(
        {
            "time": time,
            "lb_x": lb_x,
            "lb_y": np.zeros_like(time),
            "lb_area": 7.0 + 0.01 * np.sin(time),
            "mean_foam_vx": foam_velocity,
            "mean_foam_vy": np.zeros_like(time),
            "lb_sides": np.full(time.shape, 8),
            "t1_total": np.zeros(time.shape, int),
            "t1_lb": np.zeros(time.shape, int),
        }
    )
    units = {"length": "m", "time": "s", "velocity": "m/s"}
    return ModelRun("vertex", trajectory, empty_t1_table(), v0, units, 1.0, steps=time.size)


def _verdict(run: ModelRun) -> tuple[str, str]:
    return validity(run, measure_window(run, transient=10.0))


@pytest.mark.parametrize(
    ("ratio", "valid"),
    [(1.0, True), (1.0 - 0.5 * FLUX_TOLERANCE, True), (1.0 - 2 * FLUX_TOLERANCE, False)],
)
def test_a_foam_slower_than_v0_beyond_the_tolerance_is_invalid(ratio, valid):
    # Noise-free foam velocity: the tolerance is FLUX_TOLERANCE v0 exactly.
    v0 = 0.1
    time = np.arange(200.0)
    run = _synthetic(np.full(200, ratio * v0), v0, lb_x=v0 * time)
    verdict, reason = _verdict(run)
    assert (verdict == "") == valid
    assert valid or "imposed flux not reached" in reason


def test_the_noise_of_the_foam_velocity_widens_the_tolerance():
    # A mean 15 % off v0 with block-to-block scatter of 50 % of v0 is not a significant miss.
    v0 = 0.1
    rng = np.random.default_rng(3)
    blocks = np.repeat(0.5 * v0 * rng.standard_normal(8), 25)
    # shifted so that the window's mean (after the transient of 10) is 15 % off, below
    # FLUX_HARD_LIMIT, whatever the draw
    blocks += 0.85 * v0 - blocks[10:].mean()
    time = np.arange(200.0)
    assert _verdict(_synthetic(blocks, v0, lb_x=v0 * time))[0] == ""


def test_no_noise_excuses_a_foam_a_quarter_slower_than_v0():
    """The same scatter with the mean 25 % off (the default scene at P0 = 100 Pa, 0.3 m/s, moved
    at 0.75 v0 and passed the noise rule): beyond FLUX_HARD_LIMIT the run is invalid."""
    v0 = 0.1
    rng = np.random.default_rng(3)
    blocks = np.repeat(0.5 * v0 * rng.standard_normal(8), 25)
    blocks += (1.0 - FLUX_HARD_LIMIT - 0.05) * v0 - blocks[10:].mean()
    time = np.arange(200.0)
    verdict, reason = _verdict(_synthetic(blocks, v0, lb_x=v0 * time))
    assert verdict == "invalid" and "imposed flux not reached" in reason


def test_a_large_bubble_frozen_while_the_foam_flows_is_invalid():
    v0 = 0.1
    run = _synthetic(np.full(200, v0), v0, lb_x=np.full(200, 3.0))
    run.trajectory["lb_area"] = 7.0
    verdict, reason = _verdict(run)
    assert verdict == "invalid" and "never moved" in reason


@pytest.mark.parametrize(
    ("residual", "valid"),
    [(0.25, False), (1e-3, False), (5e-9, True), (0.5 * RELAXED_ENOUGH, True)],
)
def test_a_foam_that_did_not_relax_is_invalid_unless_its_residual_is_negligible(residual, valid):
    """A relaxation that ran out of steps: at 0.25 gamma h (a jittered foam that did not relax,
    physics-findings item 16) the run is no evidence; at 5e-9 gamma h (the round-off floor of
    the 48 x 28 box, 5 orders below the flow's friction forces) it is."""
    v0 = 0.1
    run = _synthetic(np.full(200, v0), v0, lb_x=v0 * np.arange(200.0))
    run.summary_extra["relax"] = {"converged": False, "residual_force_gamma_h": residual}
    verdict, reason = _verdict(run)
    assert (verdict != "invalid") == valid
    assert valid or "did not relax" in reason


def test_a_vertex_network_that_broke_is_invalid_not_plug_flow():
    # 2.5 m/s is about 75x the quick foam's threshold: films cross within the run.
    result = compare.run("quick", "vertex", ["effects.flow.velocity=2.5"])
    s = result.summary
    assert s["network_invalid_at"] is not None
    assert s["verdict"] == "invalid" and not s["migrating"]
    assert "network_invalid_at" in s["invalid_reason"] and "cross" in s["invalid_reason"]


def test_a_potts_flux_not_reached_is_invalid():
    # The Potts drive saturates: at 1 pixel/MCS the foam reaches about 0.4 pixel/MCS.
    result = compare.run("quick", "potts", ["effects.flow.velocity=1.0", "run.duration=6"])
    s = result.summary
    assert abs(s["mean_foam_velocity"] - 1.0) > FLUX_TOLERANCE
    assert s["verdict"] == "invalid" and "imposed flux not reached" in s["invalid_reason"]


def test_the_same_scenes_at_their_own_velocity_are_valid():
    for model in ("vertex", "potts"):
        s = compare.run("quick", model, ["run.duration=6"]).summary
        assert s["verdict"] in ("plug", "migrating") and s["invalid_reason"] == ""
        assert s["migrating"] == (s["verdict"] == "migrating")


def test_the_cli_prints_the_verdict_of_a_frozen_large_bubble(tmp_path):
    # lambda = 100: a pixel copy into or out of the LB costs ~100 J at T = 1, never accepted.
    out = tmp_path / "frozen"
    command = [sys.executable, "-m", "compare", "run", "quick", "--model", "potts", "--quiet"]
    command += ["--set", "potts.area_stiffness=100", "--set", "run.duration=6", "--out", str(out)]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "INVALID" in done.stdout and "never moved" in done.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["verdict"] == "invalid" and summary["migrating"] is False
