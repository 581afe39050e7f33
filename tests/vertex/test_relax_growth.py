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
