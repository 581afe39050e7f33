"""build_foam: a scene's foam section and large bubble turned into a network."""

import numpy as np
import pytest

from compare.foam import build_foam, check_network, hexagonal, merge_large_bubble, voronoi
from compare.scene import resolve


def test_hexagonal_scene_with_inflated_large_bubble():
    scene = resolve(
        {
            "foam": {"kind": "hexagonal", "nx": 12, "ny": 8},
            "large_bubble": {"area_ratio": 20.0, "method": "inflate", "position": [0.3, 0.5]},
        }
    )
    net = build_foam(scene)
    check_network(net)
    assert net.n_bubbles == 96
    np.testing.assert_allclose(net.areas(), 1.0, atol=1e-12)
    assert net.target_area[net.large_bubble] == pytest.approx(20.0, rel=1e-14)
    assert net.meta["large_bubble"]["method"] == "inflate"


def test_voronoi_scene_with_merged_large_bubble_equals_the_direct_calls():
    scene = resolve(
        {
            "foam": {"kind": "voronoi", "nx": 10, "ny": 6, "seed": 9, "lloyd_iterations": 3},
            "large_bubble": {"area_ratio": 7.0, "method": "merge", "position": [0.6, 0.2]},
        }
    )
    net = build_foam(scene)
    direct = merge_large_bubble(voronoi(10, 6, 9, 3), 7.0, (0.6, 0.2))
    np.testing.assert_array_equal(net.positions, direct.positions)
    np.testing.assert_array_equal(net.half_edge_next, direct.half_edge_next)
    assert net.large_bubble == direct.large_bubble
    assert net.seed == 9


def test_scene_without_large_bubble_and_polydisperse_honeycomb():
    scene = resolve({"foam": {"kind": "hexagonal", "nx": 6, "ny": 4, "polydispersity": 0.2}})
    net = build_foam(scene)
    assert net.large_bubble == -1
    assert net.target_area.mean() == pytest.approx(1.0, abs=1e-12)
    assert net.target_area.std() > 0.05
    np.testing.assert_array_equal(net.edge_vertices, hexagonal(6, 4).edge_vertices)
