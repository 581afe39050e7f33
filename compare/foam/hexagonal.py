"""The periodic honeycomb: every bubble a regular hexagon of area 1.

Orientation
-----------
Hexagons are "pointy-top": one edge family is parallel to ``y`` (across the flow), the other
two at +-30 deg from ``y``. Bubble centres form a triangular lattice with a close-packed row
along ``x``, so the flow runs along a crystalline (nearest-neighbour) direction; the paper's
Fig. "migra" shows the LB migrating along such directions. Rows are staggered by half a
spacing, which is why a periodic rectangular box needs an even number of rows ``ny``.

With edge ``L`` (area ``3 sqrt(3) L^2 / 2 = 1``, so ``L = sqrt(2 / (3 sqrt 3)) = 0.62040``) the
centre spacing along ``x`` is ``sqrt(3) L = 1.07457`` and the row spacing ``1.5 L = 0.93060``, so
``box = (nx sqrt(3) L, ny 1.5 L)`` and ``Lx Ly = nx ny`` exactly.
"""

from __future__ import annotations

import numpy as np

from .network import FoamNetwork

__all__ = ["EDGE_LENGTH", "hexagonal", "hexagonal_box", "lognormal_target_areas"]

EDGE_LENGTH = float(np.sqrt(2.0 / (3.0 * np.sqrt(3.0))))
"""Edge of a regular hexagon of unit area [sqrt(A)]."""


def hexagonal_box(nx: int, ny: int) -> np.ndarray:
    """Box lengths ``(nx sqrt(3) L, ny 1.5 L)`` of an nx-by-ny honeycomb, shape (2,) [sqrt(A)]."""
    return np.array([nx * np.sqrt(3.0) * EDGE_LENGTH, ny * 1.5 * EDGE_LENGTH])


def _check_size(nx: int, ny: int) -> None:
    for name, value in (("nx", nx), ("ny", ny)):
        if not isinstance(value, int | np.integer) or value < 2:
            raise ValueError(f"{name} = {value!r} is not allowed: expected an integer >= 2")


def lognormal_target_areas(
    areas: np.ndarray, polydispersity: float, rng: np.random.Generator
) -> np.ndarray:
    """Lognormal reference areas of mean 1 and relative std ``polydispersity``.

    The drawn values are handed out by rank: the largest target goes to the currently largest
    bubble. The distribution is the requested one; the permutation only makes the foam start
    closer to its equilibrium, which spares the models a violent first relaxation.

    Parameters
    ----------
    areas : ndarray, shape (F,)
        Current bubble areas [A], used only for their ranks.
    polydispersity : float
        Relative standard deviation of the lognormal law, in [0, 0.5).
    rng : numpy.random.Generator
        The source of randomness.

    Returns
    -------
    ndarray, shape (F,)
        Target areas, normalised to mean exactly 1 [A].
    """
    if not 0.0 <= polydispersity < 0.5:
        raise ValueError(
            f"polydispersity = {polydispersity!r} is not allowed: expected a relative std in "
            "[0, 0.5)"
        )
    sigma = np.sqrt(np.log1p(polydispersity**2))
    drawn = np.sort(rng.lognormal(-0.5 * sigma**2, sigma, size=areas.shape[0]))
    drawn /= drawn.mean()
    out = np.empty_like(drawn)
    out[np.argsort(areas, kind="stable")] = drawn
    return out


def hexagonal(nx: int, ny: int, seed: int = 0, polydispersity: float = 0.0) -> FoamNetwork:
    """A periodic honeycomb of ``nx`` bubbles along the flow and ``ny`` across.

    Parameters
    ----------
    nx : int
        Bubbles per row, along ``x`` (the flow), >= 2.
    ny : int
        Rows, along ``y``; even and >= 2 (rows are staggered, see the module docstring).
    seed : int
        Seed of the only random choice: the target areas when ``polydispersity > 0``.
    polydispersity : float
        Relative std of lognormal target areas (see :func:`lognormal_target_areas`); 0 gives
        target area 1 for every bubble, the honeycomb's own area, so it starts at equilibrium.

    Returns
    -------
    FoamNetwork
        ``2 nx ny`` vertices, ``3 nx ny`` edges of length :data:`EDGE_LENGTH`, ``nx ny`` bubbles
        numbered ``k = row * nx + column``. No vertex lies on the box boundary.
    """
    _check_size(nx, ny)
    if ny % 2:
        raise ValueError(
            f"ny = {ny} is not allowed: a periodic hexagonal foam needs an even ny (rows are "
            "staggered by half a spacing)"
        )
    edge = EDGE_LENGTH
    spacing = np.sqrt(3.0) * edge
    box = hexagonal_box(nx, ny)
    # Corners counter-clockwise from 30 deg; the sides between 330 and 30 deg, and 150 and
    # 210 deg, are the edges parallel to y.
    corner_offsets = np.array(
        [
            [0.5 * spacing, 0.5 * edge],
            [0.0, edge],
            [-0.5 * spacing, 0.5 * edge],
            [-0.5 * spacing, -0.5 * edge],
            [0.0, -edge],
            [0.5 * spacing, -0.5 * edge],
        ]
    )
    # Vertex coordinates are multiples of spacing/2 in x and edge/2 in y; these offsets keep
    # every vertex a quarter of that away from the box boundary.
    origin = np.array([0.25 * spacing, 1.25 * edge])
    polygons = []
    for row in range(ny):
        for column in range(nx):
            centre = origin + np.array([(column + 0.5 * (row % 2)) * spacing, row * 1.5 * edge])
            polygons.append(centre + corner_offsets)
    n_bubbles = nx * ny
    target_area = np.ones(n_bubbles)
    if polydispersity > 0.0:
        rng = np.random.default_rng(seed)
        target_area = lognormal_target_areas(target_area, polydispersity, rng)
    elif polydispersity < 0.0:
        raise ValueError(
            f"polydispersity = {polydispersity!r} is not allowed: expected a relative std in "
            "[0, 0.5)"
        )
    meta = {
        "kind": "hexagonal",
        "nx": nx,
        "ny": ny,
        "orientation": "edges parallel to y; close-packed rows along x (the flow)",
        "edge_length": edge,
        "polydispersity": polydispersity,
    }
    return FoamNetwork.from_polygons(box, polygons, target_area, seed=seed, meta=meta)
