"""Small lattice foams for the Potts tests (the tests do not depend on the compare builder)."""

from __future__ import annotations

import numpy as np


def periodic_voronoi(shape: tuple[int, int], seeds_xy: np.ndarray) -> np.ndarray:
    """Label every site with its nearest seed on the periodic lattice, shape ``shape``."""
    ny, nx = shape
    yy, xx = np.mgrid[0:ny, 0:nx]
    best = np.full(shape, np.inf)
    labels = np.zeros(shape, dtype=np.int32)
    for label, (sx, sy) in enumerate(seeds_xy):
        dx = np.abs(xx + 0.5 - sx)
        dy = np.abs(yy + 0.5 - sy)
        distance = np.minimum(dx, nx - dx) ** 2 + np.minimum(dy, ny - dy) ** 2
        closer = distance < best
        best[closer] = distance[closer]
        labels[closer] = label
    return labels


def hexagonal_foam(columns: int, rows: int, pixels_per_bubble: float) -> np.ndarray:
    """Periodic hexagonal foam of ``columns * rows`` bubbles (rows even), x along the rows.

    The box is rounded to whole pixels, so cells are hexagons stretched by < 1 pixel.
    """
    spacing = np.sqrt(2 * pixels_per_bubble / np.sqrt(3))
    nx = round(columns * spacing)
    ny = round(rows * spacing * np.sqrt(3) / 2)
    seeds = [
        ((c + 0.5 * (r % 2) + 0.25) * nx / columns, (r + 0.5) * ny / rows)
        for r in range(rows)
        for c in range(columns)
    ]
    return periodic_voronoi((ny, nx), np.array(seeds))


def merge_bubbles(labels: np.ndarray, centre_xy: tuple[float, float], count: int):
    """Merge the ``count`` bubbles whose centroids are nearest ``centre_xy`` into one.

    Returns
    -------
    labels : ndarray of int32
        Relabelled ``0..n-1``; the merged bubble is label 0.
    """
    ny, nx = labels.shape
    n = int(labels.max()) + 1
    yy, xx = np.mgrid[0:ny, 0:nx]
    # Circular means: a bubble straddling the seam opposite the centre must not average to it.
    angle_x = 2 * np.pi * xx.ravel() / nx
    angle_y = 2 * np.pi * yy.ravel() / ny
    flat = labels.ravel()
    centre_x = np.angle(
        np.bincount(flat, np.cos(angle_x), n) + 1j * np.bincount(flat, np.sin(angle_x), n)
    )
    centre_y = np.angle(
        np.bincount(flat, np.cos(angle_y), n) + 1j * np.bincount(flat, np.sin(angle_y), n)
    )
    mean_dx = (centre_x * nx / (2 * np.pi) - centre_xy[0] + nx / 2) % nx - nx / 2
    mean_dy = (centre_y * ny / (2 * np.pi) - centre_xy[1] + ny / 2) % ny - ny / 2
    chosen = np.argsort(mean_dx**2 + mean_dy**2)[:count]
    new_label = np.empty(n, dtype=np.int32)
    others = np.setdiff1d(np.arange(n), chosen)
    new_label[chosen] = 0
    new_label[others] = np.arange(1, others.size + 1)
    return new_label[labels]


def disc(shape: tuple[int, int], radius: float, angle: float = 0.0, aspect: float = 1.0):
    """Two-bubble lattice: an ellipse (label 1) of mean radius ``radius`` in a medium (label 0).

    ``aspect`` is the axis ratio, ``angle`` [rad] the orientation of the long axis.
    """
    ny, nx = shape
    yy, xx = np.mgrid[0:ny, 0:nx]
    u = xx + 0.5 - nx / 2
    v = yy + 0.5 - ny / 2
    along = u * np.cos(angle) + v * np.sin(angle)
    across = -u * np.sin(angle) + v * np.cos(angle)
    semi_major = radius * np.sqrt(aspect)
    semi_minor = radius / np.sqrt(aspect)
    inside = (along / semi_major) ** 2 + (across / semi_minor) ** 2 <= 1
    return inside.astype(np.int32)


def apply_copy_to_state(state, lattice, y: int, x: int, old: int, new: int) -> None:
    """Copy ``new`` into site (y, x) with the kernel's plain-Python body, caches updated."""
    from potts.copy import apply_copy
    from potts.sweep import plain_python

    plain_python(apply_copy)(state.kernel_arrays(), lattice.tables(), y, x, old, new)
