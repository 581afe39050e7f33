"""The vertex jitter (compare.foam.jitter): a seeded displacement that keeps the network valid."""

import numpy as np
import pytest

from compare.foam.checks import check_network
from compare.foam.hexagonal import hexagonal
from compare.foam.jitter import jitter_vertices


def edge_vectors(net):
    tail, head = net.edge_vertices[:, 0], net.edge_vertices[:, 1]
    return net.positions[head] + net.edge_shift * net.box - net.positions[tail]


def test_every_vertex_moves_within_the_disc_and_the_network_stays_valid():
    """Each edge vector changes by at most 2 x amplitude (its two ends each move <= amplitude)
    even for vertices wrapped across the box edge (their image offsets are corrected), the
    areas still tile the box, and every invariant of the network holds. The honeycomb's lowest
    row sits 0.155 sqrt(A) above y = 0, so at the largest allowed amplitude (0.2) some of the
    20 seeds push a vertex across it."""
    net = hexagonal(12, 8)
    wrapped = 0
    for seed in range(20):
        moved = jitter_vertices(net, 0.2, seed=seed)
        check_network(moved)
        change = np.linalg.norm(edge_vectors(moved) - edge_vectors(net), axis=1)
        assert change.max() <= 0.4 + 1e-12
        assert moved.areas().sum() == pytest.approx(net.box.prod(), rel=1e-12)
        assert np.all((moved.positions >= 0) & (moved.positions < moved.box))
        wrapped += bool(np.any(np.abs(moved.positions - net.positions) > 0.5 * net.box.min()))
    assert wrapped > 0


def test_the_seed_decides_the_jitter_and_zero_is_no_jitter():
    net = hexagonal(12, 8)
    a, b = jitter_vertices(net, 0.05, 1), jitter_vertices(net, 0.05, 1)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert not np.allclose(jitter_vertices(net, 0.05, 2).positions, a.positions)
    assert jitter_vertices(net, 0.0, 1) is net


@pytest.mark.parametrize("amplitude", [-0.1, float("nan")])
def test_bad_amplitude_is_refused(amplitude):
    with pytest.raises(ValueError, match="foam.jitter"):
        jitter_vertices(hexagonal(12, 8), amplitude, 1)
