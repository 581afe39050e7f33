"""Rasterising a foam network onto a periodic square lattice."""

import dataclasses

import numpy as np
import pytest

from compare.foam import component_counts, hexagonal, merge_large_bubble, rasterise, voronoi

NETWORKS = {
    "honeycomb": lambda: hexagonal(12, 8),
    "voronoi": lambda: voronoi(10, 6, 1, 2),
    "merged LB wider than half the box": lambda: merge_large_bubble(hexagonal(6, 4), 8, (0.5, 0.5)),
}


def _sites_the_boundary_can_cut(net, scale):
    """Per bubble, an upper bound on the sites its boundary passes through.

    A straight film spanning dx x dy sites passes through at most |dx| + |dy| + 1 of them; only
    those sites can be counted wrongly, each by at most one.
    """
    return np.array(
        [np.sum(np.abs(np.roll(p, -1, axis=0) - p) * scale) + len(p) for p in net.bubble_polygons()]
    )


@pytest.mark.parametrize("name", sorted(NETWORKS))
@pytest.mark.parametrize("pixels_per_bubble", [30, 120])
def test_pixel_counts_match_polygon_areas(name, pixels_per_bubble):
    """Site counts are the polygon areas: exactly on average over placements, and per placement
    within the sites the boundary cuts.

    A site is a bubble's when its centre is inside the polygon. For a foam translated by a
    uniform random fraction of a site, the expected count of each bubble is exactly its area in
    sites (the integral of the indicator over one cell of translations). Over 31 seeded
    translations the mean count must equal the area within 4.5 of its standard errors (from
    the counts' own scatter; about 300 bubbles are tested, so a false alarm has probability
    ~ 2e-3); a wrong scale or a lost row would bias every count. One placement may err by the
    commensurability of straight films with the lattice (up to 0.28 of the bound measured at
    480 sites per bubble on the merged LB): never more than the cut sites.
    """
    net = NETWORKS[name]()
    labels, meta = rasterise(net, pixels_per_bubble)
    scale = np.array(meta["scale"])
    assert labels.dtype == np.int32 and labels.shape == tuple(meta["shape"])
    assert np.all(labels >= 0), "every site is labelled"
    # The box maps to a whole number of sites, with scales within rounding of sqrt(ppb).
    np.testing.assert_allclose(np.array(labels.shape[::-1]) / scale, net.box, rtol=1e-12)
    np.testing.assert_allclose(scale, np.sqrt(pixels_per_bubble), rtol=0.6 / labels.shape[0])
    expected = net.areas() * scale.prod()
    bound = _sites_the_boundary_can_cut(net, scale)
    rng = np.random.default_rng(7)
    placements = 32
    counts = np.empty((placements, net.n_bubbles))
    for p in range(placements):
        shift = rng.random(2) / scale if p else np.zeros(2)
        moved = dataclasses.replace(net, positions=net.positions + shift)
        shifted, _ = rasterise(moved, pixels_per_bubble)
        counts[p] = np.bincount(shifted.ravel(), minlength=net.n_bubbles)
        assert counts[p].sum() == labels.size
        assert np.all(np.abs(counts[p] - expected) <= bound)
    np.testing.assert_array_equal(counts[0], np.bincount(labels.ravel(), minlength=net.n_bubbles))
    stderr = counts[1:].std(axis=0, ddof=1) / np.sqrt(placements - 1)
    deviation = np.abs(counts[1:].mean(axis=0) - expected)
    assert np.all(deviation <= 4.5 * np.maximum(stderr, 1e-9)), np.max(deviation / stderr)


@pytest.mark.parametrize("name", sorted(NETWORKS))
def test_each_bubble_is_one_periodic_component(name):
    net = NETWORKS[name]()
    labels, _ = rasterise(net, 50)
    np.testing.assert_array_equal(component_counts(labels, net.n_bubbles), 1)


def test_component_counts_sees_periodic_connections_and_splits():
    labels = np.zeros((6, 8), dtype=np.int32)
    labels[:, 3:5] = 1  # label 0 is one component across the periodic x boundary
    np.testing.assert_array_equal(component_counts(labels), [1, 1])
    labels[2, :] = 2  # one cut: label 1 stays joined through the periodic y boundary
    assert component_counts(labels).tolist() == [1, 1, 1]
    labels[5, :] = 2  # two cuts split labels 0 and 1, and label 2 is two separate rows
    assert component_counts(labels).tolist() == [2, 2, 2]


def test_labels_follow_rows_y_and_columns_x():
    net = hexagonal(12, 8)
    labels, meta = rasterise(net, 100)
    centroids = net.centroids()
    scale = np.array(meta["scale"])
    for k in (0, 17, 50):
        col, row = (centroids[k] * scale).astype(int)
        assert labels[row, col] == k


def test_too_few_pixels_are_refused():
    with pytest.raises(ValueError, match="pixels_per_bubble = 2"):
        rasterise(hexagonal(4, 4), 2)
