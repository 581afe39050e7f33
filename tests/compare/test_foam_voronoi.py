"""Periodic Voronoi foams: validity, Lloyd relaxation, reproducibility, target areas."""

import numpy as np
import pytest
from matplotlib.path import Path

from compare.foam import check_network, hexagonal_box, periodic_voronoi, voronoi
from compare.foam.voronoi import MIN_EDGE_LENGTH


@pytest.mark.parametrize(
    ("nx", "ny", "seed", "lloyd"),
    [(10, 6, 0, 0), (10, 6, 1, 2), (10, 6, 7, 5), (40, 24, 3, 2), (7, 5, 2, 1), (2, 2, 0, 0)],
)
def test_invariants_for_several_seeds_and_sizes(nx, ny, seed, lloyd):
    net = voronoi(nx, ny, seed, lloyd)
    check_network(net)
    assert net.n_bubbles == nx * ny
    # Euler on a torus with degree 3: V = 2F, E = 3F.
    assert (net.n_vertices, net.n_edges) == (2 * nx * ny, 3 * nx * ny)
    np.testing.assert_allclose(net.box, hexagonal_box(nx, ny))
    assert net.areas().sum() == pytest.approx(nx * ny, rel=1e-12)
    assert net.edge_lengths().min() >= MIN_EDGE_LENGTH
    assert np.all(net.positions >= 0) and np.all(net.positions < net.box)


def test_lloyd_reduces_the_area_spread_at_every_step():
    net = voronoi(20, 12, seed=5, lloyd_iterations=6)
    spread = np.array(net.meta["area_std_per_lloyd_step"])
    # Poisson-Voronoi cells have a relative area std of about 0.53; Lloyd steps lower it.
    assert spread[0] == pytest.approx(0.53, abs=0.08)
    assert np.all(np.diff(spread) < 0)
    assert spread[-1] < 0.5 * spread[0]
    assert spread[-1] == pytest.approx(net.areas().std(), rel=1e-12)


def test_same_seed_same_arrays_and_different_seed_differs():
    first, again, other = voronoi(10, 6, 11, 2), voronoi(10, 6, 11, 2), voronoi(10, 6, 12, 2)
    for name in ("positions", "edge_vertices", "edge_shift", "half_edge_face", "half_edge_next"):
        np.testing.assert_array_equal(getattr(first, name), getattr(again, name))
    assert first.positions.shape == other.positions.shape
    assert np.abs(first.positions - other.positions).max() > 0.1


def test_monodisperse_targets_are_the_cell_areas():
    net = voronoi(10, 6, 3, 2)
    np.testing.assert_allclose(net.target_area, net.areas(), rtol=1e-12)
    assert net.target_area.mean() == pytest.approx(1.0, rel=1e-12)


def test_polydisperse_targets_have_mean_one_and_the_requested_spread():
    net = voronoi(40, 24, 8, 2, polydispersity=0.3)
    assert net.target_area.mean() == pytest.approx(1.0, abs=1e-12)
    # 960 lognormal draws: sampling error of the relative std is ~0.3/sqrt(1920) ~ 0.007.
    assert net.target_area.std() == pytest.approx(0.3, abs=0.035)
    # Handed out by rank: the largest target goes to the largest cell.
    assert np.argmax(net.target_area) == np.argmax(net.areas())


def test_bubble_k_is_the_cell_of_seed_k():
    box = hexagonal_box(6, 4)
    seeds = np.random.default_rng(2).random((24, 2)) * box
    net = periodic_voronoi(seeds, box)
    for k, polygon in enumerate(net.bubble_polygons()):
        images = seeds[k] + np.array([(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)]) * box
        assert Path(polygon).contains_points(images).sum() == 1


def test_square_lattice_degeneracy_is_resolved_into_trivalent_vertices():
    # Every vertex of the square-lattice tessellation has degree 4; the jitter splits each into
    # two trivalent vertices joined by a short edge.
    side = 6
    grid = np.stack(np.meshgrid(np.arange(side) + 0.5, np.arange(side) + 0.5), -1).reshape(-1, 2)
    net = periodic_voronoi(grid, np.array([side, side], dtype=float), seed=3)
    check_network(net)
    assert net.meta["degeneracy_jitters"] >= 1
    lengths = np.sort(net.edge_lengths())
    assert lengths[0] >= MIN_EDGE_LENGTH
    # side^2 short edges (one per former 4-fold vertex), the rest close to the unit spacing.
    assert lengths[side**2 - 1] < 1e-4
    np.testing.assert_allclose(lengths[side**2 :], 1.0, atol=1e-4)


def test_bad_parameters_are_refused_by_name():
    with pytest.raises(ValueError, match="lloyd_iterations = -1"):
        voronoi(4, 4, 0, -1)
    with pytest.raises(ValueError, match="polydispersity = 0.7"):
        voronoi(4, 4, 0, 0, polydispersity=0.7)
    with pytest.raises(ValueError, match="ny = 1"):
        voronoi(4, 1, 0)
