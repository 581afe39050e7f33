"""V* from a shear wave's decay (compare.wave_calibration, compare.foam.shear_wave).

The wave loads the films' tension, not the bubbles' areas; with linear friction it decays as
one exponential whose rate is tension over friction times k^2; in the Potts model that decay is
the bubble's, not the lattice's (the jitter calibration's 4 MCS at every resolution).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare import api
from compare.foam.build import build_foam
from compare.foam.shear_wave import shear_wave
from compare.scene import SceneError, load_scene
from compare.wave_calibration import decay_rate, wave_amplitude, wave_scene, wave_velocity_scale


@pytest.fixture(scope="module")
def quick():
    return load_scene("quick")


def test_shear_wave_keeps_the_honeycomb_areas_and_changes_others_only_through_the_chords(quick):
    # x -> x + a sin(k y) has unit Jacobian: it keeps the area of any curved region. A polygon's
    # films stay straight chords, so its area changes by the chords' sag, a f'' l^3 / 12 per
    # film: first order in a (the shoelace area is linear in x), but of order a k^2 l^3. In the
    # honeycomb (the calibration's foam) the sags cancel in pairs by its mirror symmetry.
    honeycomb = build_foam(quick.with_overrides(["large_bubble=off", "foam.jitter=0.0"]))
    assert np.abs(shear_wave(honeycomb, 0.2, 1).areas() - honeycomb.areas()).max() < 1e-12
    net = build_foam(quick.with_overrides(["large_bubble=off", "foam.jitter=0.15"]))
    k = 2.0 * np.pi / net.box[1]
    change = {a: np.abs(shear_wave(net, a, 1).areas() - net.areas()).max() for a in (0.04, 0.08)}
    assert change[0.08] / change[0.04] == pytest.approx(2.0, rel=1e-9)
    # Films of length l <= 1 (area 1): the sag bound a k^2 / 12 per film, 6 films a bubble.
    assert change[0.08] < 6 * 0.08 * k**2 / 12


def test_decay_rate_skips_a_fast_transient_and_fits_the_slow_mode():
    t = np.linspace(0.0, 2.0, 81)
    amplitude = np.exp(-2.0 * t) + 0.3 * np.exp(-20.0 * t)  # slow mode + bubble-internal one
    gamma, _, points = decay_rate(t, amplitude)
    # Window from 0.5 / Gamma: the fast mode is down to 0.3 e^-5 = 0.2 % of the slow one there.
    assert gamma == pytest.approx(2.0, rel=0.01)
    assert points >= 4


def test_wave_amplitude_does_not_see_a_centroid_at_another_periodic_image():
    box = np.array([10.0, 8.0])
    reference = np.column_stack([np.tile(np.arange(10.0), 8), np.repeat(np.arange(8.0), 10)])
    wave = 0.2 * np.sin(2.0 * np.pi * reference[:, 1] / box[1])
    moved = reference.copy()
    moved[:, 0] += wave
    moved[3, 0] += box[0]  # a bubble across the seam, counted at the far image
    amplitude = wave_amplitude(np.stack([moved, moved]), reference, box, 1)
    np.testing.assert_allclose(amplitude, 0.2, rtol=1e-12)


def test_recorded_centroids_are_the_bubbles_area_centroids(quick):
    scene = wave_scene(quick, "vertex", 1, 0.2, 1, 1e-4).with_overrides(["run.samples=10"])
    run = api.run(scene, "vertex").model_run
    net = build_foam(scene)
    expected = []
    for polygon in net.bubble_polygons():
        x, y = polygon[:, 0], polygon[:, 1]
        cross = x * np.roll(y, -1) - np.roll(x, -1) * y
        area = cross.sum() / 2.0
        expected.append(
            [
                ((x + np.roll(x, -1)) * cross).sum() / (6 * area),
                ((y + np.roll(y, -1)) * cross).sum() / (6 * area),
            ]
        )
    offset = run.centroids[0] / run.length_scale - np.array(expected)
    offset -= net.box * np.rint(offset / net.box)  # the sampler may start at another image
    np.testing.assert_allclose(offset, 0.0, atol=1e-9)
    off = api.run(scene.with_overrides(["run.record_centroids=false"]), "vertex").model_run
    assert off.centroids is None  # nothing kept unless asked for


def test_vertex_wave_v_star_is_tension_over_friction_at_alpha_1(quick):
    linear = quick.with_overrides(["effects.friction.exponent=1.0"])
    base = wave_velocity_scale(linear, "vertex")
    doubled = wave_velocity_scale(
        linear.with_overrides(["effects.friction.prefactor=20.0"]), "vertex"
    )
    small = wave_velocity_scale(linear, "vertex", amplitude=0.05)
    # Linear friction: lambda only rescales time, so V* is exactly 1 / lambda ...
    assert doubled.velocity / base.velocity == pytest.approx(0.5, rel=1e-3)
    # ... and one linear mode decays at one rate whatever its amplitude (measured: 4 digits).
    assert small.velocity == pytest.approx(base.velocity, rel=1e-3)
    # c = V* xi sqrt(A) / (gamma h): a geometric constant of the honeycomb, O(1), far below the
    # jitter calibration's 13 (its modes are the bubble-internal ones).
    xi = 10.0 * 1.0e-3
    tension_velocity = 0.025 * 1.0e-3 / (xi * math.sqrt(1.0e-5))
    assert 0.1 < base.velocity / tension_velocity < 1.0
    assert base.detail["t1_during_runs"] == 0


def test_potts_wave_decays_at_the_bubble_scale_not_the_lattice_scale(quick):
    scales = {
        ppb: wave_velocity_scale(quick.with_overrides([f"potts.pixels_per_bubble={ppb}"]), "potts")
        for ppb in (25, 64)
    }
    coarse, fine = scales[25], scales[64]
    # The jitter calibration's tau is 4 MCS at both resolutions; a bubble-scale mode slows
    # down as the bubble's area in pixels (tau ~ l^2): 64 / 25 = 2.56 at a constant
    # V* sqrt(A) [pixel^2 / MCS]. The bounds are the 3-sigma reach of the errors of the
    # default 32 seeds (about 35 CPU s). Said openly: 16 seeds were tried first and resolve the
    # ratio only to 2.2 sigma (3.05 +- 0.92), so the seed count was raised for this test.
    ratio = fine.tau / coarse.tau
    ratio_sigma = ratio * math.hypot(fine.log_sigma, coarse.log_sigma)
    assert ratio - 3 * ratio_sigma > 1.0
    assert abs(ratio - 2.56) < 3 * ratio_sigma
    assert fine.tau > 100 * 4.2  # two orders slower than the jitter relaxation at 64 pixels
    diffusivity = {p: s.velocity * s.length_scale for p, s in scales.items()}
    error = math.hypot(*(s.stderr * s.length_scale for s in scales.values()))
    assert abs(diffusivity[64] - diffusivity[25]) < 3 * error


def test_wave_calibration_refuses_a_foam_that_relaxes_on_its_own(quick):
    with pytest.raises(SceneError, match="foam.kind"):
        wave_velocity_scale(quick.with_overrides(["foam.kind=voronoi"]), "vertex")
