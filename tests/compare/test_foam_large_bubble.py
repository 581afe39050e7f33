"""The large bubble: merged from small bubbles (films removed) or inflated (the paper's way)."""

import numpy as np
import pytest

from compare.foam import check_network, hexagonal, inflate_large_bubble, merge_large_bubble, voronoi
from compare.foam.large_bubble import periodic_distance


def _outside_neighbours(net, merged):
    pairs = net.bubble_neighbours()
    touching = pairs[np.isin(pairs, merged).any(axis=1)]
    return set(touching.ravel().tolist()) - set(merged)


@pytest.fixture(scope="module")
def paper_like():
    net = hexagonal(24, 14)
    return net, merge_large_bubble(net, 20, (0.3, 0.5))


def test_merged_large_bubble_is_valid_and_recorded(paper_like):
    net, merged = paper_like
    check_network(merged)
    record = merged.meta["large_bubble"]
    assert record["method"] == "merge"
    assert len(record["merged_bubbles"]) == 20 == len(set(record["merged_bubbles"]))
    assert merged.n_bubbles == net.n_bubbles - 19
    assert merged.n_vertices == merged.n_bubbles * 2 and merged.n_edges == merged.n_bubbles * 3


def test_target_area_is_the_sum_of_the_merged_ones(paper_like):
    net, merged = paper_like
    lb = merged.large_bubble
    assert merged.target_area[lb] == pytest.approx(
        net.target_area[merged.meta["large_bubble"]["merged_bubbles"]].sum(), abs=1e-12
    )
    assert merged.target_area.sum() == pytest.approx(net.target_area.sum(), abs=1e-12)


def test_area_gained_by_straightening_is_lost_by_the_outside_bubbles(paper_like):
    # Joining the two films at a removed vertex cuts the corner of the outside bubble: the LB's
    # area exceeds the merged area by exactly what the neighbours lose. In a honeycomb one cut
    # corner is a triangle of area L^2 sin(120 deg) / 2 = 1/6, two consecutive ones a half hexagon.
    net, merged = paper_like
    record = merged.meta["large_bubble"]
    index_map = np.array(record["bubble_index_map"])
    kept = np.flatnonzero(index_map >= 0)
    kept = kept[index_map[kept] != merged.large_bubble]
    loss = net.areas()[kept] - merged.areas()[index_map[kept]]
    gain = merged.areas()[merged.large_bubble] - net.areas()[record["merged_bubbles"]].sum()
    assert gain == pytest.approx(loss.sum(), abs=1e-12)
    assert merged.areas().sum() == pytest.approx(net.box.prod(), rel=1e-12)
    changed = loss[np.abs(loss) > 1e-12]
    assert set(np.round(6 * changed, 9).tolist()) <= {1.0, 3.0}
    # Corner triangles + half hexagons: (1/6) per cut corner, (1/2) per pair of consecutive ones.
    singles, doubles = np.sum(np.isclose(changed, 1 / 6)), np.sum(np.isclose(changed, 0.5))
    assert singles + 2 * doubles == record["straightened_vertices"]
    assert gain == pytest.approx(singles / 6 + doubles / 2, abs=1e-12)


def test_sides_equal_the_number_of_outside_neighbours(paper_like):
    # In a box much larger than the LB every outside neighbour touches it along one stretch of
    # films, which becomes one edge.
    net, merged = paper_like
    neighbours = _outside_neighbours(net, merged.meta["large_bubble"]["merged_bubbles"])
    assert merged.sides()[merged.large_bubble] == len(neighbours) == 19


def test_cluster_is_connected_and_grown_from_the_bubble_under_the_point(paper_like):
    net, merged = paper_like
    cluster = merged.meta["large_bubble"]["merged_bubbles"]
    point = np.array([0.3, 0.5]) * net.box
    assert cluster[0] == np.argmin(periodic_distance(net.centroids(), point, net.box))
    pairs = net.bubble_neighbours()
    for k in range(1, len(cluster)):
        touching = np.isin(pairs[:, 0], cluster[:k]) & (pairs[:, 1] == cluster[k])
        touching |= np.isin(pairs[:, 1], cluster[:k]) & (pairs[:, 0] == cluster[k])
        assert touching.any()


def test_large_bubble_wider_than_half_the_box_stays_valid():
    # This is why image offsets exist: a nearest-image rule would fold this LB onto itself.
    net = hexagonal(6, 4)
    merged = merge_large_bubble(net, 8, (0.5, 0.5))
    check_network(merged)
    polygon = merged.bubble_polygons()[merged.large_bubble]
    extent = np.ptp(polygon, axis=0) / merged.box
    assert extent[1] > 0.5
    assert merged.areas()[merged.large_bubble] > 8.0
    assert merged.target_area[merged.large_bubble] == pytest.approx(8.0, abs=1e-12)


def test_cluster_that_wraps_around_the_box_is_refused():
    with pytest.raises(ValueError, match="wraps around the box"):
        merge_large_bubble(hexagonal(6, 4), 12, (0.1, 0.05))


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_merge_in_voronoi_foams(seed):
    net = voronoi(12, 8, seed, 2)
    merged = merge_large_bubble(net, 10, (0.4, 0.6))
    check_network(merged)
    record = merged.meta["large_bubble"]
    assert merged.target_area[merged.large_bubble] == pytest.approx(
        net.target_area[record["merged_bubbles"]].sum(), abs=1e-12
    )
    assert merged.areas().sum() == pytest.approx(net.box.prod(), rel=1e-12)


def test_merging_one_bubble_changes_nothing_but_the_label():
    net = hexagonal(6, 4)
    merged = merge_large_bubble(net, 1, (0.5, 0.5))
    np.testing.assert_array_equal(merged.edge_vertices, net.edge_vertices)
    np.testing.assert_array_equal(merged.half_edge_next, net.half_edge_next)
    assert merged.sides()[merged.large_bubble] == 6


def test_inflate_sets_one_target_area_and_nothing_else():
    net = voronoi(10, 6, 4, 2)
    inflated = inflate_large_bubble(net, 20, (0.3, 0.5))
    lb = inflated.large_bubble
    point = np.array([0.3, 0.5]) * net.box
    assert lb == np.argmin(periodic_distance(net.centroids(), point, net.box))
    assert inflated.target_area[lb] == pytest.approx(20 * net.target_area.mean(), rel=1e-14)
    others = np.arange(net.n_bubbles) != lb
    np.testing.assert_array_equal(inflated.target_area[others], net.target_area[others])
    np.testing.assert_array_equal(inflated.positions, net.positions)
    assert inflated.meta["large_bubble"]["bubble"] == lb
    check_network(inflated)


def test_bad_inputs_are_refused_by_name():
    net = hexagonal(6, 4)
    with pytest.raises(ValueError, match="position"):
        merge_large_bubble(net, 4, (1.2, 0.5))
    with pytest.raises(ValueError, match="area_ratio = 0.5"):
        inflate_large_bubble(net, 0.5, (0.5, 0.5))
    with pytest.raises(ValueError, match="area_ratio = 30"):
        merge_large_bubble(net, 30, (0.5, 0.5))
    with pytest.raises(ValueError, match="already has a large bubble"):
        inflate_large_bubble(inflate_large_bubble(net, 4, (0.5, 0.5)), 4, (0.5, 0.5))


def test_bubble_that_would_become_a_2_gon_is_merged_too():
    # Found in a 200-case scan: growing 50 bubbles here leaves one outside bubble with only two
    # corners (a flat 2-gon of area 0). It is forced into the cluster; the count stays 50.
    net = voronoi(24, 14, 0, 0)
    merged = merge_large_bubble(net, 50, (0.6060291399914127, 0.7287670644230144))
    check_network(merged)
    record = merged.meta["large_bubble"]
    assert record["forced_bubbles"] and set(record["forced_bubbles"]) <= set(
        record["merged_bubbles"]
    )
    assert len(record["merged_bubbles"]) == 50
    assert merged.sides().min() >= 3
