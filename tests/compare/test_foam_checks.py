"""The network checks: each invariant is proven able to fail, and the fast paths agree with
plain reference implementations."""

import numpy as np
import pytest

from compare.foam import (
    check_network,
    crossing_pairs,
    hexagonal,
    merge_large_bubble,
    network_invariants,
    voronoi,
)
from compare.foam.checks import (
    _face_cycles_kernel,
    _face_cycles_reference,
    _half_edge_arrays,
    _segments_cross,
)


def _raw(net):
    return (
        net.box,
        net.positions,
        net.edge_vertices,
        net.edge_shift,
        net.half_edge_face,
        net.half_edge_next,
        net.n_bubbles,
    )


def _brute_force_crossings(box, positions, edge_vertices, edge_shift):
    """All pairs and all nearby images: O(E^2), the reference for the binned test."""
    tail = positions[edge_vertices[:, 0]]
    head = positions[edge_vertices[:, 1]] + edge_shift * box
    found = set()
    images = np.array([(i, j) for i in range(-2, 3) for j in range(-2, 3)]) * box
    for a in range(len(edge_vertices)):
        for b in range(a + 1, len(edge_vertices)):
            if set(edge_vertices[a]) & set(edge_vertices[b]):
                continue
            hit = _segments_cross(
                np.repeat(tail[a : a + 1], len(images), 0),
                np.repeat(head[a : a + 1], len(images), 0),
                tail[b] + images,
                head[b] + images,
            )
            if hit.any():
                found.add((a, b))
    return sorted(found)


def test_valid_networks_have_no_violation():
    for net in (
        hexagonal(4, 4),
        voronoi(10, 6, 1, 2),
        merge_large_bubble(hexagonal(6, 4), 8, (0.5, 0.5)),
    ):
        assert network_invariants(*_raw(net)) == []


def test_cycle_kernel_agrees_with_reference():
    net = merge_large_bubble(voronoi(10, 6, 2, 1), 6, (0.5, 0.5))
    _, _, tail_position, vector, shift = _half_edge_arrays(
        net.box, net.positions, net.edge_vertices, net.edge_shift
    )
    fast = _face_cycles_kernel(tail_position, vector, shift, net.half_edge_next, net.half_edge_face)
    slow = _face_cycles_reference(
        tail_position, vector, shift, net.half_edge_next, net.half_edge_face
    )
    np.testing.assert_array_equal(fast[0], slow[0])
    np.testing.assert_array_equal(fast[1], slow[1])
    np.testing.assert_allclose(fast[2], slow[2], rtol=1e-12)
    np.testing.assert_array_equal(fast[3], slow[3])
    # And both give the bubbles' areas.
    np.testing.assert_allclose(np.sort(fast[2]), np.sort(net.areas()), rtol=1e-12)


@pytest.mark.parametrize("move", [(0.0, 1.2), (-1.3, 0.4), (0.9, -0.8), (2.0, 2.0)])
def test_crossing_check_detects_a_moved_vertex_like_brute_force(move):
    net = hexagonal(4, 4)
    positions = net.positions.copy()
    positions[5] += move
    expected = _brute_force_crossings(net.box, positions, net.edge_vertices, net.edge_shift)
    found = crossing_pairs(net.box, positions, net.edge_vertices, net.edge_shift)
    assert [tuple(p) for p in found.tolist()] == expected
    assert len(expected) > 0


def test_crossing_in_a_large_network_is_found_and_reported():
    net = voronoi(40, 24, 0, 2)
    assert len(crossing_pairs(net.box, net.positions, net.edge_vertices, net.edge_shift)) == 0
    broken = net.positions.copy()
    broken[100] += 1.5  # across at least one neighbouring bubble
    problems = network_invariants(
        net.box, broken, net.edge_vertices, net.edge_shift, net.half_edge_face, net.half_edge_next
    )
    assert any("pairs of edges cross" in p for p in problems)


def test_crossing_across_the_periodic_boundary_is_found():
    net = hexagonal(4, 4)
    positions = net.positions.copy()
    lowest = int(np.argmin(positions[:, 1]))
    positions[lowest, 1] -= 0.9  # pushed through the bottom edge, seen at the top
    expected = _brute_force_crossings(net.box, positions, net.edge_vertices, net.edge_shift)
    found = crossing_pairs(net.box, positions, net.edge_vertices, net.edge_shift)
    assert [tuple(p) for p in found.tolist()] == expected and expected


def test_each_invariant_can_fail():
    net = hexagonal(4, 4)
    box, pos, ev, es, face, nxt, n_faces = _raw(net)

    shifted = es.copy()
    shifted[0] += (1, 0)
    assert any(
        "do not sum to zero" in p for p in network_invariants(box, pos, ev, shifted, face, nxt)
    )

    swapped = nxt.copy()
    swapped[[0, 2]] = swapped[[2, 0]]
    problems = network_invariants(box, pos, ev, es, face, swapped)
    assert any("does not start at their head" in p for p in problems)

    relabelled = face.copy()
    relabelled[0] = (face[0] + 1) % n_faces
    problems = network_invariants(box, pos, ev, es, relabelled, nxt, n_faces)
    assert any("in another bubble" in p for p in problems)

    problems = network_invariants(box, pos, ev, es, face, nxt, n_faces + 1)
    assert any("V - E + F" in p for p in problems)
    assert any("not exactly one face cycle" in p for p in problems)

    rewired = ev.copy()
    rewired[0, 0] = ev[1, 1] if ev[1, 1] != ev[0, 0] else ev[2, 1]
    assert any("degree 3" in p for p in network_invariants(box, pos, rewired, es, face, nxt))

    # Mirror the foam: every bubble becomes clockwise, with negative area.
    mirrored = pos * np.array([-1.0, 1.0]) + np.array([box[0], 0.0])
    flipped = es * np.array([-1, 1])
    problems = network_invariants(box, mirrored, ev, flipped, face, nxt, check_crossings=False)
    assert any("area <= 0" in p for p in problems)
    # Once every cycle closes, the areas add up to the box area whatever the positions (the
    # cells tile the torus); the sum check catches what the others let through, here -box.
    assert any("sum to" in p and "box area" in p for p in problems)


def test_check_network_raises_with_the_messages():
    net = hexagonal(4, 4)
    net.positions[5] += (0.0, 1.2)
    with pytest.raises(ValueError, match="invalid foam network: .*pairs of edges cross"):
        check_network(net)
