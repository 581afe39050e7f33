"""Rasterise a foam network onto a periodic square lattice (the Potts model's initial state).

The box maps to ``nx_px x ny_px`` sites with ``nx_px = round(Lx sqrt(pixels_per_bubble))`` and
likewise for ``y``; rounding makes the two scales differ slightly (a mild anisotropic rescale,
below 1/(2 nx_px) relative), and ``meta`` reports both. Site ``(row, col)`` has its centre at
``((col + 1/2) / scale_x, (row + 1/2) / scale_y)`` in foam units and takes the label of the bubble
whose polygon, in whichever periodic image, contains that centre. A centre exactly on a film
(possible in a honeycomb whose vertices fall on the lattice) gets the label of a 4-neighbour.
"""

from __future__ import annotations

import numpy as np
from matplotlib.path import Path
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .network import FoamNetwork

__all__ = ["component_counts", "rasterise"]


def rasterise(net: FoamNetwork, pixels_per_bubble: float) -> tuple[np.ndarray, dict]:
    """Label every lattice site with the bubble that covers it.

    Parameters
    ----------
    net : FoamNetwork
        A valid network; lengths in units of the small-bubble size.
    pixels_per_bubble : float
        Sites covered by a bubble of area 1 (before rounding the box), >= 4.

    Returns
    -------
    labels : ndarray of int32, shape (ny_px, nx_px)
        ``labels[row, col]`` is the bubble index at ``y = row``, ``x = col``; periodic.
    meta : dict
        ``scale`` (sites per unit length in x and y), ``shape`` (ny_px, nx_px),
        ``pixels_per_bubble`` (the actual ``scale_x * scale_y``), ``sites_on_films`` (centres
        covered by no polygon or by two, resolved from a neighbour).
    """
    if not pixels_per_bubble >= 4.0:
        raise ValueError(
            f"pixels_per_bubble = {pixels_per_bubble!r} is not allowed: expected >= 4 sites per "
            "bubble (a bubble must be at least 2 sites across)"
        )
    target_scale = np.sqrt(float(pixels_per_bubble))
    n_cols, n_rows = np.maximum(1, np.rint(net.box * target_scale)).astype(int)
    scale = np.array([n_cols, n_rows]) / net.box
    labels = np.full((n_rows, n_cols), -1, dtype=np.int32)
    hits = np.zeros((n_rows, n_cols), dtype=np.int32)
    for k, polygon in enumerate(net.bubble_polygons()):
        # Integer site indices (unwrapped) whose centres fall in the polygon's bounding box.
        low = np.ceil(polygon.min(axis=0) * scale - 0.5).astype(int)
        high = np.floor(polygon.max(axis=0) * scale - 0.5).astype(int)
        cols = np.arange(low[0], high[0] + 1)
        rows = np.arange(low[1], high[1] + 1)
        col_grid, row_grid = np.meshgrid(cols, rows)
        centres = np.column_stack(
            [(col_grid.ravel() + 0.5) / scale[0], (row_grid.ravel() + 0.5) / scale[1]]
        )
        inside = Path(polygon).contains_points(centres)
        r = np.mod(row_grid.ravel()[inside], n_rows)
        c = np.mod(col_grid.ravel()[inside], n_cols)
        labels[r, c] = k
        np.add.at(hits, (r, c), 1)
    ambiguous = hits != 1
    labels[ambiguous] = -1
    n_ambiguous = int(ambiguous.sum())
    while np.any(labels < 0):
        for axis, step in ((0, 1), (0, -1), (1, 1), (1, -1)):
            neighbour = np.roll(labels, step, axis=axis)
            fill = (labels < 0) & (neighbour >= 0)
            labels[fill] = neighbour[fill]
    meta = {
        "scale": scale.tolist(),
        "shape": [int(n_rows), int(n_cols)],
        "pixels_per_bubble": float(scale[0] * scale[1]),
        "sites_on_films": n_ambiguous,
    }
    return labels, meta


def component_counts(labels: np.ndarray, n_labels: int | None = None) -> np.ndarray:
    """Number of 4-connected periodic components of each label, shape (n_labels,).

    A bubble in a valid Potts state has exactly one; a label that does not occur has zero.
    """
    n_rows, n_cols = labels.shape
    n_labels = int(labels.max()) + 1 if n_labels is None else n_labels
    site = np.arange(labels.size).reshape(labels.shape)
    sources, targets = [], []
    for axis in (0, 1):
        same = labels == np.roll(labels, -1, axis=axis)
        sources.append(site[same])
        targets.append(np.roll(site, -1, axis=axis)[same])
    source, target = np.concatenate(sources), np.concatenate(targets)
    graph = coo_matrix((np.ones(source.size), (source, target)), shape=(labels.size,) * 2)
    _, component = connected_components(graph, directed=False)
    pairs = np.unique(np.column_stack([labels.ravel(), component]), axis=0)
    return np.bincount(pairs[:, 0], minlength=n_labels)
