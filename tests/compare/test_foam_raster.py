"""Rasterising a foam network onto a periodic square lattice."""

import numpy as np
import pytest

from compare.foam import component_counts, hexagonal, merge_large_bubble, rasterise, voronoi

NETWORKS = {
    "honeycomb": lambda: hexagonal(12, 8),
    "voronoi": lambda: voronoi(10, 6, 1, 2),
    "merged LB wider than half the box": lambda: merge_large_bubble(hexagonal(6, 4), 8, (0.5, 0.5)),
}


def _perimeters(net):
    return np.array(
        [np.sum(np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)) for p in net.bubble_polygons()]
    )


@pytest.mark.parametrize("name", sorted(NETWORKS))
@pytest.mark.parametrize("pixels_per_bubble", [30, 120])
def test_pixel_counts_match_polygon_areas(name, pixels_per_bubble):
    net = NETWORKS[name]()
    labels, meta = rasterise(net, pixels_per_bubble)
    scale = np.array(meta["scale"])
    assert labels.dtype == np.int32 and labels.shape == tuple(meta["shape"])
    assert np.all(labels >= 0), "every site is labelled"
    # The box maps to a whole number of sites, with scales within rounding of sqrt(ppb).
    np.testing.assert_allclose(np.array(labels.shape[::-1]) / scale, net.box, rtol=1e-12)
    np.testing.assert_allclose(scale, np.sqrt(pixels_per_bubble), rtol=0.6 / labels.shape[0])
    counts = np.bincount(labels.ravel(), minlength=net.n_bubbles)
    expected = net.areas() * scale.prod()
    # Sites along a film go either way: the error is of the order of the perimeter in sites
    # (measured up to 0.34 of it in these foams).
    perimeter_sites = _perimeters(net) * np.sqrt(scale.prod())
    assert np.all(np.abs(counts - expected) <= 0.5 * perimeter_sites)
    assert counts.sum() == labels.size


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
