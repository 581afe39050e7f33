"""Periodic Voronoi foams: random seeds, optional Lloyd relaxation, lognormal target areas.

The tessellation of the torus is computed by ``scipy.spatial.Voronoi`` on the seeds plus their
8 periodic images; the cells of the original seeds are then turned into a network by
:meth:`FoamNetwork.from_polygons`, which reads each edge's image offset from the corners'
images (no nearest-image rule).

Degeneracies
------------
A generic tessellation is trivalent, but four nearly co-circular seeds give a vertex of degree 4
or an edge shorter than 1e-9 (floating-point noise); qhull may even resolve such a point
differently in two periodic images, so that the cells do not tile the torus. In any of these
cases every seed is moved by a Gaussian jitter of 1e-6 (times the bubble size), drawn from
``default_rng([seed, attempt])`` so it is reproducible, and the tessellation is rebuilt;
``meta["degeneracy_jitters"]`` counts how often.
Edges between 1e-9 and 1e-3 are legitimate (nearly degenerate but trivalent) and are kept.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import Voronoi

from .hexagonal import hexagonal_box, lognormal_target_areas
from .network import FoamNetwork, polygon_centroid

__all__ = ["MIN_EDGE_LENGTH", "periodic_voronoi", "periodic_voronoi_cells", "voronoi"]

MIN_EDGE_LENGTH = 1e-9
"""Edges shorter than this [sqrt(A)] count as a degeneracy and trigger a jitter."""

_JITTER = 1e-6
_MAX_JITTERS = 8
_IMAGES = np.array([(0, 0)] + [(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1) if (i, j) != (0, 0)])


def periodic_voronoi_cells(seeds: np.ndarray, box: np.ndarray) -> list[np.ndarray]:
    """Voronoi cell of each seed on the torus, unwrapped around the seed.

    Parameters
    ----------
    seeds : ndarray, shape (N, 2)
        Seed positions inside the box [sqrt(A)].
    box : ndarray, shape (2,)
        Box lengths [sqrt(A)].

    Returns
    -------
    list of ndarray, each shape (n_k, 2)
        Cell corners counter-clockwise; cell ``k`` contains ``seeds[k]``.
    """
    n_seeds = seeds.shape[0]
    points = (seeds[None, :, :] + _IMAGES[:, None, :] * box).reshape(-1, 2)
    diagram = Voronoi(points)
    cells = []
    for k in range(n_seeds):
        region = diagram.regions[diagram.point_region[k]]
        if -1 in region or len(region) < 3:
            raise ValueError(
                f"the Voronoi cell of seed {k} is unbounded even with 8 periodic images: "
                f"{n_seeds} seeds are too few for this box"
            )
        corners = diagram.vertices[region]
        # A Voronoi cell is convex and contains its seed: sort corners by angle around it.
        angle = np.arctan2(corners[:, 1] - seeds[k, 1], corners[:, 0] - seeds[k, 0])
        cells.append(corners[np.argsort(angle)])
    return cells


def _wrap(points: np.ndarray, box: np.ndarray) -> np.ndarray:
    out = points - np.floor(points / box) * box
    out[out >= box] = 0.0
    return out


def _degeneracy(net: FoamNetwork) -> str:
    degree = np.bincount(net.half_edge_tail(), minlength=net.n_vertices)
    if np.any(degree != 3):
        return f"vertex degrees {sorted(set(degree.tolist()))}"
    shortest = float(net.edge_lengths().min())
    if shortest < MIN_EDGE_LENGTH:
        return f"an edge of length {shortest:.3g}"
    return ""


def periodic_voronoi(
    seeds: np.ndarray,
    box: np.ndarray,
    seed: int = 0,
    target_area: np.ndarray | None = None,
    meta: dict | None = None,
) -> FoamNetwork:
    """The trivalent network of the periodic Voronoi tessellation of given seeds.

    Parameters
    ----------
    seeds : ndarray, shape (N, 2)
        Seed positions [sqrt(A)]; wrapped into the box first.
    box : array_like, shape (2,)
        Box lengths [sqrt(A)].
    seed : int
        Used for the degeneracy jitter (see the module docstring) and stored on the network.
    target_area : ndarray, shape (N,), optional
        Reference areas [A]; default the cells' own areas.
    meta : dict, optional
        Stored on the network, with ``degeneracy_jitters`` added.

    Returns
    -------
    FoamNetwork
        Bubble ``k`` is the cell of ``seeds[k]``.
    """
    box = np.asarray(box, dtype=float)
    points = _wrap(np.asarray(seeds, dtype=float), box)
    scale = float(np.sqrt(box.prod() / points.shape[0]))
    for attempt in range(_MAX_JITTERS + 1):
        cells = periodic_voronoi_cells(points, box)
        areas = np.array([_area(c) for c in cells])
        targets = areas if target_area is None else np.asarray(target_area, dtype=float)
        try:
            net = FoamNetwork.from_polygons(
                box, cells, targets, seed=seed, meta=meta, tolerance=MIN_EDGE_LENGTH * scale
            )
            problem = _degeneracy(net)
        except ValueError as error:  # images resolved a degenerate vertex differently
            problem = str(error)
        if not problem:
            net.meta["degeneracy_jitters"] = attempt
            return net
        jitter = np.random.default_rng([seed, attempt]).normal(0.0, _JITTER * scale, points.shape)
        points = _wrap(points + jitter, box)
    raise ValueError(
        f"the Voronoi tessellation stayed degenerate ({problem}) after {_MAX_JITTERS} jitters of "
        f"{_JITTER:g}: the seeds are too regular (e.g. a square lattice); perturb them more"
    )


def _area(polygon: np.ndarray) -> float:
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def voronoi(
    nx: int,
    ny: int,
    seed: int,
    lloyd_iterations: int = 2,
    polydispersity: float = 0.0,
) -> FoamNetwork:
    """A periodic Voronoi foam of ``nx * ny`` bubbles of mean area 1.

    Parameters
    ----------
    nx, ny : int
        Bubbles along and across the flow (>= 2 each). The box is the hexagonal one,
        ``(nx sqrt(3) L, ny 1.5 L)`` with ``L = 0.62040``, so its area is ``nx ny`` and both kinds
        of foam have the same aspect ratio; ``ny`` need not be even here.
    seed : int
        Seed of ``numpy.random.default_rng``: seed positions (uniform in the box), then target
        areas, in that order.
    lloyd_iterations : int
        Lloyd steps: every seed moves to the centroid of its (periodic) cell. Each step makes the
        cells more equal and rounder.
    polydispersity : float
        Relative std of lognormal target areas (mean 1, handed out by area rank, see
        :func:`~compare.foam.hexagonal.lognormal_target_areas`). With 0 the target area of each
        bubble is its actual area after Lloyd, so the foam starts with every bubble at its
        reference area (tension still moves the vertices).

    Returns
    -------
    FoamNetwork
        ``meta`` holds kind, nx, ny, lloyd_iterations, polydispersity and the relative area std
        before and after Lloyd.
    """
    for name, value in (("nx", nx), ("ny", ny)):
        if not isinstance(value, int | np.integer) or value < 2:
            raise ValueError(f"{name} = {value!r} is not allowed: expected an integer >= 2")
    if not isinstance(lloyd_iterations, int | np.integer) or lloyd_iterations < 0:
        raise ValueError(
            f"lloyd_iterations = {lloyd_iterations!r} is not allowed: expected an integer >= 0"
        )
    if not 0.0 <= polydispersity < 0.5:
        raise ValueError(
            f"polydispersity = {polydispersity!r} is not allowed: expected a relative std in "
            "[0, 0.5)"
        )
    box = hexagonal_box(nx, ny)
    rng = np.random.default_rng(seed)
    seeds = rng.random((nx * ny, 2)) * box
    area_std = []
    for _ in range(lloyd_iterations):
        cells = periodic_voronoi_cells(seeds, box)
        area_std.append(float(np.std([_area(c) for c in cells])))
        seeds = _wrap(np.array([polygon_centroid(c) for c in cells]), box)
    meta = {
        "kind": "voronoi",
        "nx": nx,
        "ny": ny,
        "lloyd_iterations": lloyd_iterations,
        "polydispersity": polydispersity,
    }
    net = periodic_voronoi(seeds, box, seed=seed, meta=meta)
    areas = net.areas()
    area_std.append(float(np.std(areas)))
    net.meta["area_std_per_lloyd_step"] = area_std
    if polydispersity > 0.0:
        net.target_area = lognormal_target_areas(areas, polydispersity, rng)
    return net
