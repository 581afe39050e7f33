"""Staged growth of an inflated large bubble during the relaxation (vertex.growth)."""

import numpy as np
import pytest

from vertex import LineTension, T1Settings, relax
from vertex.forces import total_force
from vertex.geometry import (
    Geometry,
    bubble_polygons,
    bubble_sides,
    face_first_half_edges,
)
from vertex.growth import growth_stages
from vertex.implicit_gas import gas_term
from vertex.topology import check_topology

from .conftest import honeycomb

GAS_MODULUS = 200.0  # a stiff gas, as in the size study's boxes (P0 = 1580 Pa in quick's units)


def test_stages_grow_geometrically_to_the_target_and_leave_the_rest():
    target = np.array([1.0, 1.0, 100.0, 1.0])
    areas = np.array([1.0, 0.9, 0.93, 1.1])
    stages = growth_stages(target, areas, stage_from=50.0, factor=1.25)
    grown = np.array([s[2] for s in stages])
    # a 1.25^k up to the last power below the target; the final stage (100) is not listed
    assert grown[0] == pytest.approx(0.93 * 1.25)
    assert np.allclose(grown[1:] / grown[:-1], 1.25)
    assert grown[-1] < 100.0 <= grown[-1] * 1.25
    for stage in stages:
        assert np.array_equal(np.delete(stage, 2), np.delete(target, 2))
    # below the ratio: one stage, as before
    assert growth_stages(target, areas, stage_from=200.0, factor=1.25) == []


@pytest.mark.parametrize(
    ("stage_from", "factor", "named"), [(1.0, 1.25, "stage_from"), (50.0, 1.0, "factor")]
)
def test_bad_stage_settings_are_named(stage_from, factor, named):
    with pytest.raises(ValueError, match=named):
        growth_stages(np.ones(3), np.ones(3), stage_from, factor)
    mesh = honeycomb(4, 2)
    with pytest.raises(ValueError, match=named):
        relax(
            mesh,
            face_first_half_edges(mesh),
            (LineTension(1.0),),
            stage_from=stage_from,
            stage_factor=factor,
        )


def _inflated(ratio: float):
    mesh = honeycomb(16, 12)
    centre = np.array([p.mean(axis=0) for p in bubble_polygons(mesh)])
    lb = int(np.argmin(np.linalg.norm(centre - mesh.box / 2, axis=1)))
    mesh.target_area[lb] = ratio
    mesh.large_bubble = lb
    return mesh, lb


def _relaxed(ratio: float, stage_from: float, max_steps: int = 200_000):
    mesh, lb = _inflated(ratio)
    terms = (LineTension(1.0), gas_term(GAS_MODULUS, "implicit"))
    report = relax(
        mesh,
        face_first_half_edges(mesh),
        terms,
        tolerance=1e-9,
        max_steps=max_steps,
        t1=T1Settings(),
        stage_from=stage_from,
        stage_factor=1.25,
    )
    return mesh, lb, terms, report


def _lb_perimeter(mesh, lb: int) -> float:
    polygon = bubble_polygons(mesh)[lb]
    return float(np.linalg.norm(np.roll(polygon, -1, axis=0) - polygon, axis=1).sum())


def test_staged_growth_reaches_the_same_kind_of_equilibrium_as_one_stage():
    # An LB of 25 areas in 16 x 12 (stiff gas) relaxes either way; staged (from a ratio of 2),
    # its T1s take another path, so the two foams are neighbouring minima, not one: what must
    # agree is what the LB's pressure and Laplace law set, its area, sides and perimeter, and
    # the foam's total film length to the share of a few T1s (each changes it by a fraction of
    # a side, 0.62 for a unit hexagon, in 350). Measured: area 1.6e-4 apart, sides 14 = 14, LB
    # perimeter 1.3e-3 apart, total 9e-4. The LB perimeter's bound, 5e-3, was set after that
    # measurement: a third of the LB's excess over the circle of its area (1.44 %), so the two
    # LBs are round alike, not one shape.
    results = {}
    for stage_from in (np.inf, 2.0):
        mesh, lb, terms, report = _relaxed(25.0, stage_from)
        assert report.converged
        stages = growth_stages(mesh.target_area, np.ones(mesh.n_bubbles), stage_from, 1.25)
        assert report.method.startswith(f"{len(stages)} growth stages") == bool(stages)
        check_topology(mesh)  # degree 3, positive areas, no crossing films
        assert np.linalg.norm(total_force(terms, mesh), axis=1).max() < 1e-9
        geometry = Geometry.from_mesh(mesh)
        results[stage_from] = (
            geometry.areas[lb],
            _lb_perimeter(mesh, lb),
            float(geometry.edge_lengths.sum()),
            bubble_sides(mesh)[lb],
        )
    one, staged = results[np.inf], results[2.0]
    assert staged[0] == pytest.approx(one[0], rel=1e-3)  # LB area
    assert staged[1] == pytest.approx(one[1], rel=5e-3)  # LB perimeter
    assert staged[2] == pytest.approx(one[2], abs=3 * 0.62)  # total film length
    assert staged[3] == one[3]  # LB sides


def test_no_bubble_over_the_ratio_gives_the_one_stage_relaxation_bit_for_bit():
    # The default vertex.relax_stage_from (50) must leave every smaller LB's relaxation as it
    # was: the size study's written rows (LB <= 40 areas) are joined to new ones by --extend.
    one = _relaxed(25.0, np.inf, max_steps=200_000)
    default = _relaxed(25.0, 50.0, max_steps=200_000)
    assert default[3].method == one[3].method
    assert default[3].steps == one[3].steps
    assert np.array_equal(default[0].positions, one[0].positions)
    assert np.array_equal(default[0].edge_vertices, one[0].edge_vertices)


def _lb_extent(mesh, lb: int) -> np.ndarray:
    polygon = bubble_polygons(mesh)[lb]
    return polygon.max(axis=0) - polygon.min(axis=0)


def _crowded(stage_from: float, gas: str, gas_modulus: float, max_steps: int):
    # An LB of 30 areas in a 12 x 8 honeycomb (box 12.9 x 7.4): 31 % of the box, as an LB of
    # 100 in the default scene's 24 x 14 box.
    mesh = honeycomb(12, 8)
    centre = np.array([p.mean(axis=0) for p in bubble_polygons(mesh)])
    lb = int(np.argmin(np.linalg.norm(centre - mesh.box / 2, axis=1)))
    mesh.target_area[lb] = 30.0
    mesh.large_bubble = lb
    report = relax(
        mesh,
        face_first_half_edges(mesh),
        (LineTension(1.0), gas_term(gas_modulus, gas)),
        tolerance=1e-9,
        max_steps=max_steps,
        t1=T1Settings(),
        stage_from=stage_from,
        stage_factor=1.25,
    )
    return mesh, lb, report


def test_staged_growth_stretches_a_crowded_lb_across_the_short_side_of_the_box():
    # Grown in stages, an LB filling 31 % of the box yields the thin layer between it and its
    # own periodic image across the box's short side (y, 7.4 long): measured extent y / x 1.19
    # (5.98 / 5.04), against 0.96 (5.41 / 5.62) grown in one stage. In the default 24 x 14 box
    # at an LB of 100 this went on until the LB spanned the box (13.03 of 13.03) and the last
    # film between it and its image could not flip (docs/physics-findings.md, item 22). The
    # bounds 1.1 and 0.1 were set after the measurement, halfway to it.
    staged = _crowded(2.0, "implicit", GAS_MODULUS, 200_000)
    one = _crowded(np.inf, "implicit", GAS_MODULUS, 200_000)
    assert staged[2].converged and one[2].converged
    width, height = _lb_extent(*staged[:2])
    assert height / width > 1.1
    width, height = _lb_extent(*one[:2])
    assert abs(height / width - 1.0) < 0.1


def test_a_staged_growth_that_does_not_converge_falls_back_to_one_stage_bit_for_bit():
    # With the explicit gas (modulus 126.5, the default scene's P0 = 1000 Pa) the crowded LB
    # takes 65 632 steps staged and 21 866 in one stage (measured); with 30 000 steps the staged
    # relaxation stops unconverged and relax must relax the foam as it was in one stage, the
    # same foam as stage_from = inf gives, and say so.
    fallback = _crowded(2.0, "explicit", 126.5, 30_000)
    one = _crowded(np.inf, "explicit", 126.5, 30_000)
    report = fallback[2]
    assert one[2].converged and report.converged
    assert report.abandoned is not None and not report.abandoned.converged
    assert report.abandoned.steps == 30_000
    assert "one stage after 15 growth stages" in report.method
    assert report.steps == one[2].steps
    assert np.array_equal(fallback[0].positions, one[0].positions)
    assert np.array_equal(fallback[0].edge_vertices, one[0].edge_vertices)
    assert np.array_equal(fallback[0].half_edge_next, one[0].half_edge_next)
    check_topology(fallback[0])
