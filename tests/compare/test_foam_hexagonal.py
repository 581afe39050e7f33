"""The periodic honeycomb: exact geometry of a regular hexagonal foam of unit bubble area."""

import numpy as np
import pytest

from compare.foam import EDGE_LENGTH, check_network, hexagonal


@pytest.fixture(scope="module")
def honeycomb():
    return hexagonal(8, 6)


def test_edge_length_is_that_of_a_unit_area_hexagon(honeycomb):
    # physics-notes 4: L = sqrt(2 A / (3 sqrt 3)) = 0.62040 sqrt(A).
    assert EDGE_LENGTH == pytest.approx(0.62040, abs=5e-6)
    np.testing.assert_allclose(honeycomb.edge_lengths(), EDGE_LENGTH, rtol=0, atol=1e-12)


def test_every_bubble_is_a_hexagon_of_area_one(honeycomb):
    np.testing.assert_allclose(honeycomb.areas(), 1.0, rtol=0, atol=1e-12)
    assert np.all(honeycomb.sides() == 6)
    np.testing.assert_array_equal(honeycomb.target_area, 1.0)
    # Film length per bubble 3 L = 1.86121 (physics-notes 4).
    total = honeycomb.edge_lengths().sum() / honeycomb.n_bubbles
    assert total == pytest.approx(1.86121, abs=5e-6)


def test_films_meet_at_120_degrees(honeycomb):
    vectors = honeycomb.half_edge_vector()
    tails = honeycomb.half_edge_tail()
    for vertex in range(honeycomb.n_vertices):
        out = vectors[tails == vertex]
        unit = out / np.linalg.norm(out, axis=1, keepdims=True)
        cosines = [unit[i] @ unit[j] for i, j in ((0, 1), (1, 2), (0, 2))]
        np.testing.assert_allclose(cosines, -0.5, atol=1e-12)


def test_counts_box_and_orientation(honeycomb):
    nx, ny = 8, 6
    assert (honeycomb.n_vertices, honeycomb.n_edges, honeycomb.n_bubbles) == (
        2 * nx * ny,
        3 * nx * ny,
        nx * ny,
    )
    assert honeycomb.box.prod() == pytest.approx(nx * ny, rel=1e-14)
    np.testing.assert_allclose(
        honeycomb.box, [nx * np.sqrt(3) * EDGE_LENGTH, ny * 1.5 * EDGE_LENGTH], rtol=1e-15
    )
    # The documented orientation: one edge family parallel to y, none parallel to x.
    vectors = honeycomb.half_edge_vector()[0::2]
    parallel_to_y = np.abs(vectors[:, 0]) < 1e-12
    assert parallel_to_y.sum() == nx * ny
    assert not np.any(np.abs(vectors[:, 1]) < 1e-12)
    assert np.all((honeycomb.positions >= 0) & (honeycomb.positions < honeycomb.box))


def test_network_invariants_hold():
    for nx, ny in ((2, 2), (3, 4), (24, 14)):
        check_network(hexagonal(nx, ny))


def test_odd_ny_is_refused_naming_ny():
    with pytest.raises(ValueError, match="ny = 5"):
        hexagonal(6, 5)
    with pytest.raises(ValueError, match="nx = 1"):
        hexagonal(1, 4)


def test_polydisperse_targets_are_lognormal_of_mean_one():
    net = hexagonal(40, 24, seed=4, polydispersity=0.2)
    assert net.target_area.mean() == pytest.approx(1.0, abs=1e-12)
    # Relative std 0.2 on 960 draws: its sampling error is ~0.2/sqrt(2*960) = 0.005.
    assert net.target_area.std() == pytest.approx(0.2, abs=0.025)
    assert np.std(np.log(net.target_area)) == pytest.approx(np.sqrt(np.log(1.04)), abs=0.025)
    np.testing.assert_array_equal(
        net.target_area, hexagonal(40, 24, seed=4, polydispersity=0.2).target_area
    )
