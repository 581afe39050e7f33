"""Validation (issue 10): the Potts/vertex gap in reduced threshold is the lattice resolution.

What is locked in. On the quick foam (T = 1, order 4, LB of 7 areas, shear-wave V*), the study

    foam study prefactor quick --knob potts.pixels_per_bubble=25,49,100,196
        --set compare.first_bracket=scene --set 'compare.potts_bracket=[0.02,0.08]'
        --set 'compare.velocity_factors=[1.6,2.0,2.4,2.8,3.2]'
        --set compare.velocity_calibration=shear_wave

(measured 2026-12-22 together with the temperature and order ladders, ``--workers 2``; a
setting's row does not depend on the other ladders: same scene hash e2db0092...) found, at 25,
49, 100, 196 pixels per bubble:

- v_th [pixel/MCS] = 0.0434 (0.0368 .. 0.0578), 0.0632 (0.0464 .. 0.104), 0.0400 (0.0135 ..
  0.176), 0.0477 (0.0445 .. 0.0548): no resolution dependence in lattice units;
- V* [pixel/MCS] = 0.0283 +- 0.0044, 0.0195 +- 0.0017, 0.0121 +- 0.0012, 0.0109 +- 0.0005:
  the bubble-scale tension over friction falls as pixels^(-1/2) (a per-pixel mobility and
  tension: V* sqrt(A) is one constant, docs/physics-findings.md item 26);
- so u_th = v_th / V* grows from 1.53 (1.09 .. 2.32) to 4.38 (3.89 .. 5.19) (d ln u / d ln
  pixels = 0.44, 95 %: 0.27 .. 0.62), while the vertex model at alpha = 1 has 1.44 (1.32 ..
  1.57): the Potts model has no resolution-converged u_th, and its gap to the vertex model is
  the lattice's.

The test reruns the models through the study's own functions (:func:`setting_scene`,
:func:`measure_setting`), with no cache. The seeds are fixed (``foam.seed = 1``: V* over wave
seeds 1 .. 32, the search's foams 1 .. 4 per velocity and its own generator), so the same code
gives the same numbers: rerun here, V* at 25, 100 and 196 pixels (0.028336170077316158,
0.012126510635437055, 0.010886673272556198) and, in the full configuration, v_th at 25 and 196
(0.04341426073645958, 0.04767074174096546) are the CSV's to the last digit. A failure is a
change of the code (or of the platform's floating point), never chance.

Small configuration (CI): V* at 25 and 100 pixels, the threshold search at 25 started from the
command line's bracket 0.02 .. 0.08 itself: the study scales that bracket by V*(setting) /
V*(scene's own 64 pixels), and that V* costs 13 CPU s more than CI's budget has; the search
then takes other velocities and measured 0.0331 (0.0231 .. 0.0622). Full
(``FOAMFLOW_VALIDATE=full``): the study's searches exactly (bracket scaled), V* and the
threshold at 25 and 196.

What drift would fail it, and what that would mean:

- the log-slope of V*'s interval no longer holding -1/2: the shear wave's rate no longer scales
  as a bubble-scale relaxation with per-pixel tension and mobility (the Potts kernel's
  mobility or stencil normalisation has picked up a resolution dependence); holding 0: V* has
  become a lattice-scale rate, like the jitter calibration's (item 20), and reduced units lose
  their meaning;
- the v_th intervals at 25 and 196 pixels no longer overlapping: the threshold in lattice units
  now depends on the resolution. Were it to follow V* (v_th ~ pixels^(-1/2)), the threshold
  would be set at the bubble scale, u_th would converge (the u_th assertion fails too), and
  the finding "the gap is the resolution" would be void: the comparison with the vertex model
  in reduced units would have to be redone;
- the u_th intervals overlapping, or u_th(196) below u_th(25): the reduced threshold no longer
  grows with the resolution resolvably (or the searches lost precision: their widths come from
  the quick scene's ``compare.relative_precision = 0.15`` and ``compare.max_runs = 24``).

Cost measured 2026-12-22 (CPU s, load average below 1): the scene's own V* at 64 pixels 13;
V* 6 at 25, 21 at 100, 53 at 196; the search 8 at 25 (11 from the unscaled bracket), 26 at
196. The whole file: 42 CPU s small, 110 full.
"""

from __future__ import annotations

import math
import os

import pytest

from compare.experiments import SweepOptions
from compare.matched import calibrated_velocity_scale
from compare.prefactor_study import (
    Z_95,
    base_velocity_scale,
    measure_setting,
    parse_prefactor_knob,
    setting_scene,
)
from compare.scene import load_scene

pytestmark = pytest.mark.validate

FULL = os.environ.get("FOAMFLOW_VALIDATE") == "full"
# The study's command line (module docstring): its --set overrides and its ladder.
OVERRIDES = [
    "compare.first_bracket=scene",
    "compare.potts_bracket=[0.02,0.08]",
    "compare.velocity_factors=[1.6,2.0,2.4,2.8,3.2]",
    "compare.velocity_calibration=shear_wave",
]
LADDER = "potts.pixels_per_bubble=25,49,100,196"
COARSE = 25  # the ladder's coarsest setting: the cheapest threshold search (9 CPU s)
# Small: 100, the finest setting whose V* fits CI's budget (21 CPU s against 54 at 196); over
# ln(100 / 25) = 1.39 the V* errors (15 % and 10 %) give the log-slope a 95 % half-width of
# about 0.26, which can tell -1/2 from 0. Full: 196, the study's reference (finest) setting.
FINE = 196 if FULL else 100
THRESHOLDS = (COARSE, FINE) if FULL else (COARSE,)
# V* keeps the study's 32 wave seeds: calibrated_velocity_scale (the study's API) takes no seed
# count, and at 25 pixels V* is already only known to 15 %.


@pytest.fixture(scope="module")
def settings():
    """Each setting measured as the study measures it (no velocity curve: no prefactor)."""
    scene = load_scene("quick", OVERRIDES)
    knob, ladder = parse_prefactor_knob(LADDER, scene)
    assert COARSE in ladder and FINE in ladder
    base = math.nan  # small: no bracket scaling (module docstring), 13 CPU s saved
    if FULL:  # the scene's own V*, which the study scales each setting's bracket from
        own = base_velocity_scale(scene)
        assert own is not None and own.velocity > 0
        base = own.velocity
    options = SweepOptions(workers=1, cache_dir=None, progress=False)
    rows = {}
    for pixels in (COARSE, FINE):
        sized = setting_scene(scene, knob, pixels)
        if pixels in THRESHOLDS:
            rows[pixels] = measure_setting(sized, options, base, curve=False)
        else:
            scale = calibrated_velocity_scale(sized, "potts")
            rows[pixels] = {"v_star": scale.velocity, "v_star_stderr": scale.stderr}
        print(f"{pixels} pixels per bubble: {rows[pixels]}")
    return rows


def test_the_bubble_scale_velocity_falls_as_one_over_sqrt_pixels(settings):
    """d ln V* / d ln pixels between COARSE and FINE, its 95 % interval from the two standard
    errors in ln V* (independent seeds' jackknifes): holds -1/2 and excludes 0. Today: -0.61
    (-0.87 .. -0.35) from 25 to 100, -0.46 (-0.62 .. -0.31) from 25 to 196."""
    coarse, fine = settings[COARSE], settings[FINE]
    span = math.log(FINE / COARSE)
    slope = math.log(fine["v_star"] / coarse["v_star"]) / span
    sigma = math.hypot(
        coarse["v_star_stderr"] / coarse["v_star"], fine["v_star_stderr"] / fine["v_star"]
    )
    half = Z_95 * sigma / span
    low, high = slope - half, slope + half
    where = f"slope {slope:.3f} (95 %: {low:.3f} .. {high:.3f}), {COARSE} -> {FINE} pixels"
    assert low <= -0.5 <= high, where
    assert high < 0.0, where


def test_the_threshold_search_measures_at_the_coarsest_resolution(settings):
    row = settings[COARSE]
    assert math.isfinite(row["v_threshold"]), row["notes"]
    assert row["interval_low"] < row["v_threshold"] < row["interval_high"]
    assert row["u_low"] < row["u_threshold"] < row["u_high"]


@pytest.mark.skipif(not FULL, reason="two threshold searches (FOAMFLOW_VALIDATE=full)")
def test_the_lattice_threshold_is_resolution_free_and_the_reduced_one_grows(settings):
    """v_th's 95 % intervals at 25 and 196 pixels overlap (no resolution dependence resolved in
    pixel/MCS) and u_th's do not, u_th(196) above: the reduced threshold grows with the
    resolution. Today: v_th 0.0368 .. 0.0578 and 0.0445 .. 0.0548; u_th 1.09 .. 2.32 and
    3.89 .. 5.19."""
    coarse, fine = settings[COARSE], settings[FINE]
    for row in (coarse, fine):
        assert math.isfinite(row["v_threshold"]), row["notes"]
    v = [(r["interval_low"], r["interval_high"]) for r in (coarse, fine)]
    assert max(v[0][0], v[1][0]) <= min(v[0][1], v[1][1]), f"v_th intervals {v} do not overlap"
    u = [(r["u_low"], r["u_high"]) for r in (coarse, fine)]
    assert fine["u_low"] > coarse["u_high"], f"u_th intervals {u}: no growth resolved"
