"""The LB relative velocity above threshold against the paper's laws, and the two models' curves.

The paper (Fig vdev0fit) fits <v - v0> = c v0 (D/d) f(v_th/v0) to its vertex simulations at
D/d = 3 with c = 0.2 for eq anal_approx and c = 0.25 for eq anal_exact. These tests assert,
against the cases of ``tests/data/velocity_laws.json``:

- the vertex prefactor agrees with the paper's (0.221 in foamflow's reading of D/d,
  docs/physics-findings.md item 8) within three of its standard errors;
- the paper's approximate law with no free parameter (its prefactor, v_th from an independent
  bracket) fits the vertex points, and the exact law at its own paper prefactor fits them
  clearly worse: the test tells the two laws apart;
- the fitted v_th agrees with the bracketed threshold;
- on the quick scene the Potts and vertex reduced curves (v - v0)/(v0 D/d) against v_th/v0
  agree within a stated chi-square.

The vertex model is deterministic and its errors are block errors of one run; each Potts point
is the mean of five seeds with their scatter as error. They run the models (about 30 runs, a
minute or two of CPU), so they carry the ``validate`` marker; ``FOAMFLOW_VALIDATE=full`` adds
velocities.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from compare.experiments import SweepOptions, classify, size_ratio, velocity_curve
from compare.fitting import (
    fit_velocity_law_approx,
    reduced_relative_velocity,
)
from compare.scene import load_scene
from compare.theory import relative_velocity_approx, relative_velocity_exact

pytestmark = pytest.mark.validate

FULL = os.environ.get("FOAMFLOW_VALIDATE") == "full"
CASES = json.loads((Path(__file__).parent.parent / "data" / "velocity_laws.json").read_text())
PAPER = CASES["paper"]


def _paper_prefactor(name: str, ratio: float) -> float:
    """The paper's prefactor read at foamflow's D/d: c scales as 1/(D/d) for the same data."""
    return PAPER[name] * PAPER["size_ratio"] / ratio


@pytest.fixture(scope="module")
def options(tmp_path_factory):
    cache = tmp_path_factory.mktemp("velocity-cache")
    return SweepOptions(workers=2, cache_dir=str(cache), progress=False)


def _curve(name: str, model: str, options: SweepOptions):
    """The case's scene, D/d, its threshold bracket and the measured curve (migrating runs)."""
    case = CASES[name]
    scene = load_scene(case["scene"], case["overrides"])
    velocities = case.get("full_velocities", case["velocities"]) if FULL else case["velocities"]
    curve = velocity_curve(scene, model, velocities, options)
    return scene, size_ratio(scene), case["threshold_bracket"], curve


def _law(name: str, ratio: float):
    if name == "anal_approx":
        return relative_velocity_approx
    return lambda x: relative_velocity_exact(x, ratio)


def fixed_threshold_prefactor(curve, ratio, v_threshold, law):
    """c and its standard error from weighted least squares with v_th held fixed, and chi2.

    With v_th fixed the model c v0 (D/d) f(v_th/v0) is linear in c: c = sum(g d)/sum(g g) with
    g = v0 (D/d) f / sigma, d = data / sigma, and var(c) = 1 / sum(g g).
    """
    v0 = curve["v0"].to_numpy(float)
    sigma = curve["stderr"].to_numpy(float)
    g = v0 * ratio * _law(law, ratio)(v_threshold / v0) / sigma
    d = curve["lb_relative_velocity"].to_numpy(float) / sigma
    weight = float(g @ g)
    prefactor = float(g @ d) / weight
    return prefactor, 1.0 / math.sqrt(weight), float(np.sum((d - prefactor * g) ** 2))


def paper_chi2(curve, ratio, v_threshold, prefactor, law) -> float:
    """chi2 of the points against the law with no free parameter."""
    v0 = curve["v0"].to_numpy(float)
    model = prefactor * v0 * ratio * _law(law, ratio)(v_threshold / v0)
    residual = (curve["lb_relative_velocity"].to_numpy(float) - model) / curve["stderr"]
    return float(np.sum(residual.to_numpy(float) ** 2))


def test_vertex_velocities_fit_the_paper_law_at_d_over_d_3(options):
    """The vertex LB follows eq anal_approx with the paper's prefactor, and not eq anal_exact
    with its own (default scene: 24 x 14, LB 20, D/d = 2.711, the paper's "3").

    - Prefactor: with v_th held at the middle of the independent bracket, c from weighted least
      squares, its error from the block errors plus half the spread of c over the bracket
      ends; it must lie within 3 errors of 0.221. Measured (2026-12-16): 0.210 +- 0.026.
    - No free parameter: the paper's law (0.221, v_th the bracket middle) against the n
      points must have chi2 below the 99 % quantile of chi2(n). Measured: 1.72 for n = 5.
    - anal_exact at its paper prefactor (0.277 here) must be worse by more than 9 in chi2 (a
      likelihood ratio of e^4.5 = 90 for the approximate law). Fitting one law to the other's
      noise-free curve leaves 11 % of misfit (item 7): with these 25-30 % block errors only
      the prefactors tell them apart. Measured: 14.3 against 1.72. The exact law's own best
      prefactor here is 0.193 +- 0.024, not 0.277 (reported, not asserted: item 7 already finds
      the paper's pair of prefactors inconsistent with its printed equations).
    - v_th: the free two-parameter fit (weighted by the block errors) must agree with the
      bracket within 3 combined errors (the bracket's half width as its error). Measured:
      0.028 +- 0.040 m/s: the points, 1.8 to 5 times the threshold, pin v_th only loosely.
    - The bracket itself (``FOAMFLOW_VALIDATE=full`` only, two slow runs): plug flow at its
      low end, migration at its high end. Measured: 0.030 plug, 0.035 migrating (weakly).

    Known limit: the law holds on the strong migration branch only. Measured 2026-12-16 on
    this foam: (v - v0)/v0 = 0.08 .. 0.13 at 0.035 .. 0.05 m/s (a mostly pinned LB), 0.37 and
    0.46 at 0.055 and 0.063, plug flow at 0.07 .. 0.10, 0.36 .. 0.56 at 0.11 .. 0.17, and again
    0.06 and 0.03 at 0.2 and 0.25 m/s: several kinds of motion, as the paper says of its
    hexagonal foams, in a box whose driven line is 12 bubbles from the LB.
    """
    scene, ratio, bracket, curve = _curve("vertex_default", "vertex", options)
    assert ratio == pytest.approx(2.711, abs=1e-3)
    # The points lie on the strong branch (the velocities skip the pinned window 0.07-0.10).
    assert curve["migrating"].all(), curve
    low, high = bracket
    middle, half_width = 0.5 * (low + high), 0.5 * (high - low)
    approx_paper = _paper_prefactor("prefactor_approx", ratio)
    exact_paper = _paper_prefactor("prefactor_exact", ratio)

    prefactor, error, _ = fixed_threshold_prefactor(curve, ratio, middle, "anal_approx")
    ends = [fixed_threshold_prefactor(curve, ratio, v, "anal_approx")[0] for v in bracket]
    error = math.hypot(error, 0.5 * abs(ends[1] - ends[0]))
    print(f"vertex anal_approx c = {prefactor:.4f} +- {error:.4f} (paper {approx_paper:.3f})")
    assert abs(prefactor - approx_paper) < 3 * error

    approx = paper_chi2(curve, ratio, middle, approx_paper, "anal_approx")
    exact = paper_chi2(curve, ratio, middle, exact_paper, "anal_exact")
    own_exact = fixed_threshold_prefactor(curve, ratio, middle, "anal_exact")
    print(
        f"chi2 with the paper's prefactors: anal_approx {approx:.2f}, anal_exact {exact:.2f} "
        f"(n = {len(curve)}); anal_exact's own c = {own_exact[0]:.4f} +- {own_exact[1]:.4f}"
    )
    assert approx < stats.chi2.ppf(0.99, len(curve))
    assert exact - approx > 9.0

    fit = fit_velocity_law_approx(
        curve["v0"], curve["lb_relative_velocity"], curve["stderr"], ratio
    )
    print(f"fitted v_th = {fit.v_threshold:.4g} +- {fit.v_threshold_stderr:.3g} m/s")
    assert abs(fit.v_threshold - middle) < 3 * math.hypot(fit.v_threshold_stderr, half_width)

    if FULL:
        ends = classify(scene, "vertex", list(bracket), options)
        assert [run.migrating for run in ends] == [False, True], ends


@pytest.fixture(scope="module")
def quick_curves(options):
    """The quick scene's vertex and Potts curves, D/d and brackets (shared by two tests)."""
    return {
        "vertex": _curve("vertex_quick", "vertex", options),
        "potts": _curve("potts_quick", "potts", options),
    }


def _potts_fit(quick_curves):
    _, ratio, bracket, curve = quick_curves["potts"]
    assert curve["migrating"].all(), curve
    fit = fit_velocity_law_approx(
        curve["v0"], curve["lb_relative_velocity"], curve["stderr"], ratio
    )
    middle, half_width = 0.5 * (bracket[0] + bracket[1]), 0.5 * (bracket[1] - bracket[0])
    return curve, ratio, fit, middle, half_width


def test_potts_velocities_collapse_on_the_law_with_their_own_prefactor(quick_curves):
    """The Potts points fit eq anal_approx within their errors, with a real prefactor.

    Quick scene (12 x 8, LB 7), 5 seeds per v0. Every point within 2 standard errors of its
    own fit (the law's shape holds), and with v_th at the bracket middle the prefactor is
    significantly positive (more than 4 errors) and below the vertex model's bound c <= 1.
    Measured (2026-12-16): free fit c = 0.130 +- 0.027, residuals 0.03 .. 0.52 errors; with
    v_th = 0.0546 pixel/MCS: c = 0.080 +- 0.011 (the vertex model on this foam: 0.114 +- 0.003,
    test below for the curves).
    """
    curve, ratio, fit, middle, _ = _potts_fit(quick_curves)
    normalised = np.abs(fit.residuals) / fit.stderr
    prefactor, error, _ = fixed_threshold_prefactor(curve, ratio, middle, "anal_approx")
    print(
        f"potts anal_approx c = {fit.prefactor:.3f} +- {fit.prefactor_stderr:.3f}, v_th = "
        f"{fit.v_threshold:.4g} +- {fit.v_threshold_stderr:.2g}; residuals / stderr "
        f"{np.round(normalised, 2)}; c at v_th = {middle:.4g}: {prefactor:.4f} +- {error:.4f}"
    )
    assert np.all(normalised < 2.0)
    assert 4 * error < prefactor < 1.0


@pytest.mark.xfail(
    strict=True,
    reason="measured 2026-12-16: the Potts fit puts v_th at 0.076 +- 0.004 pixel/MCS, 3.2 "
    "combined errors above the 5-seed bracket 0.049 .. 0.060 (a documented finding, not a "
    "tolerance to widen)",
)
def test_potts_fitted_threshold_agrees_with_the_bracket(quick_curves):
    """The v_th of the free fit lies within 3 combined errors of the Potts bracket middle.

    Expected to fail, and kept strict so that it is noticed when it passes. The Potts
    transition is a probability of migrating that rises over a factor ~3 in v0
    (docs/physics-findings.md item 12): at 1.5 times the bracket some seeds barely migrate, the
    mean relative velocity there is low, and the law's log-steep onset f -> 0 at v_th then
    pulls the fitted v_th up to just below the lowest point. The bracket and the fit measure
    different things until the threshold is defined as a probability (the lead's threshold
    rewrite); the measured pair is reported here rather than hidden by a wider tolerance.
    """
    _, _, fit, middle, half_width = _potts_fit(quick_curves)
    assert abs(fit.v_threshold - middle) < 3 * math.hypot(fit.v_threshold_stderr, half_width)


def _reduced(curve, ratio, bracket):
    """Reduced points at the bracket middle, and x's relative error from the bracket."""
    middle = 0.5 * (bracket[0] + bracket[1])
    reduced = reduced_relative_velocity(
        curve["v0"], curve["lb_relative_velocity"], curve["stderr"], ratio, middle
    )
    return reduced, 0.5 * (bracket[1] - bracket[0]) / middle


def test_potts_and_vertex_reduced_curves_agree_on_the_quick_scene(quick_curves):
    """The two models' (v - v0)/(v0 D/d) against v_th/v0 agree on one foam within chi2.

    Each model is reduced with its own threshold (the bracket middle). The vertex curve (8 or
    more points, block errors of 5-10 %) is interpolated linearly in x at each Potts point; the
    difference's variance is the Potts error^2 + the interpolated vertex error^2 + (slope of the
    vertex curve x sigma_x)^2, with sigma_x from both brackets' half widths (x = v_th/v0 is
    uncertain by the thresholds). The sum over the Potts points must be below the 99 % quantile
    of chi2(n) (13.3 for n = 4): the two models agree on the reduced law. Measured
    (2026-12-16, 4 Potts points, x = 0.68 .. 0.20): pulls -2.64, -0.37, -0.03, +0.70, chi2 =
    7.58 (p = 0.11); the 1.5 v_th point, where the Potts seeds barely migrate, is the one that
    pulls.
    """
    _, vertex_ratio, vertex_bracket, vertex_curve = quick_curves["vertex"]
    _, potts_ratio, potts_bracket, potts_curve = quick_curves["potts"]
    assert vertex_curve["migrating"].all(), vertex_curve
    vertex, vertex_width = _reduced(vertex_curve, vertex_ratio, vertex_bracket)
    potts, potts_width = _reduced(potts_curve, potts_ratio, potts_bracket)
    order = np.argsort(vertex.x)
    vx, vy, ve = vertex.x[order], vertex.y[order], vertex.y_err[order]
    inside = (potts.x >= vx[0]) & (potts.x <= vx[-1])
    assert inside.all(), f"Potts x {potts.x} outside the vertex range {vx[0]} .. {vx[-1]}"
    y_vertex = np.interp(potts.x, vx, vy)
    e_vertex = np.interp(potts.x, vx, ve)
    slope = np.interp(potts.x, 0.5 * (vx[1:] + vx[:-1]), np.diff(vy) / np.diff(vx))
    sigma_x = potts.x * math.hypot(vertex_width, potts_width)
    variance = potts.y_err**2 + e_vertex**2 + (slope * sigma_x) ** 2
    pulls = (potts.y - y_vertex) / np.sqrt(variance)
    chi2 = float(np.sum(pulls**2))
    print(f"Potts - vertex reduced curves: pulls {np.round(pulls, 2)}, chi2 {chi2:.2f}")
    assert chi2 < stats.chi2.ppf(0.99, pulls.size)
