"""Periodic square lattice: neighbour stencils and index tables shared by every kernel.

Sites are addressed ``labels[y, x]`` with ``0 <= y < ny`` and ``0 <= x < nx``; both directions are
periodic. A flat site index is ``y * nx + x``.

The kernels read labels from a *padded* copy: the ``(ny + 2 HALO) x (nx + 2 HALO)`` lattice whose
border of width :data:`HALO` repeats the opposite edges (``np.pad(labels, HALO, "wrap")``), kept
flat. A neighbour ``(dy, dx)`` of the site at padded index ``p`` is then ``p + dy * W + dx``
(``W = nx + 2 HALO``) with no wrap look-up: one load per neighbour instead of three, which made
the copy attempt 1.5x faster on lattices that fit in cache.

The lattice may also be cut into *tiles* (``tile_size``), squares of ``tile_size`` sites a side
(the last row and column of tiles shorter when the size does not divide the lattice). Each tile
keeps its own boundary set, so that a sweep can work on one tile at a time, its data in the
core's cache (:mod:`potts.tiles`). ``tile_size = 0`` is one tile: the whole lattice.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MAX_NEIGHBOUR_ORDER = 6

# Smallest tile side: a tile is wider than the reach of any stencil and of the copy ring.
MIN_TILE_SIZE = 8

# Width of the periodic border of the padded labels: the reach of the order-6 stencil.
HALO = 3

# The copy neighbourhood (the 8 nearest sites) as a cyclic ring, E, NE, N, NW, W, SW, S, SE, as
# (dy, dx). Consecutive ring sites are 4-adjacent to each other, which is what makes the local
# connectivity test of ``sweep`` a run count around this ring; even positions are the 4 sites
# sharing an edge with the centre.
RING = np.array(
    [(0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1)], dtype=np.int64
)


def neighbour_stencil(neighbour_order: int) -> np.ndarray:
    """Offsets of the neighbours up to a given order.

    Order k holds every offset whose squared length is among the k smallest distinct squared
    lengths 1, 2, 4, 5, 8, 9, giving 4, 8, 12, 20, 24 and 28 neighbours.

    Parameters
    ----------
    neighbour_order : int
        1 to 6.

    Returns
    -------
    ndarray of int64, shape (n_neighbours, 2)
        ``(dy, dx)`` per neighbour, sorted by squared length then angle; symmetric under
        ``(dy, dx) -> (-dy, -dx)``.
    """
    if isinstance(neighbour_order, bool) or not isinstance(neighbour_order, (int, np.integer)):
        raise ValueError(
            f"neighbour_order = {neighbour_order!r} is not allowed: expected an int 1..6"
        )
    if not 1 <= neighbour_order <= MAX_NEIGHBOUR_ORDER:
        raise ValueError(
            f"neighbour_order = {neighbour_order} is not allowed: expected 1..{MAX_NEIGHBOUR_ORDER}"
        )
    reach = 3
    offsets = [
        (dy, dx)
        for dy in range(-reach, reach + 1)
        for dx in range(-reach, reach + 1)
        if (dy, dx) != (0, 0)
    ]
    distances = sorted({dy * dy + dx * dx for dy, dx in offsets})[:neighbour_order]
    kept = [o for o in offsets if o[0] ** 2 + o[1] ** 2 in distances]
    kept.sort(key=lambda o: (o[0] ** 2 + o[1] ** 2, np.arctan2(o[0], o[1])))
    return np.array(kept, dtype=np.int64)


def pad_labels(labels: np.ndarray) -> np.ndarray:
    """The flat padded copy of ``labels`` (int32), shape ((ny + 2 HALO) * (nx + 2 HALO),)."""
    return np.pad(np.asarray(labels, dtype=np.int32), HALO, mode="wrap").ravel()


def flat_line_tension(neighbour_order: int, angle: float) -> float:
    """Zero-temperature energy per unit length of a straight boundary, in units of J.

    ``gamma(theta) = sum over bond vectors r of |r . n| / 2`` summed over the full stencil
    (each unordered pair once), n the unit normal at ``angle`` [rad] from the x axis.
    """
    stencil = neighbour_stencil(neighbour_order).astype(float)
    normal = np.array([np.cos(angle + np.pi / 2), np.sin(angle + np.pi / 2)])
    return float(np.abs(stencil[:, ::-1] @ normal).sum() / 2)


@dataclass(frozen=True)
class Lattice:
    """A periodic ``ny`` x ``nx`` square lattice with the boundary-energy stencil.

    Parameters
    ----------
    ny, nx : int
        Rows (y, across the flow) and columns (x, along the flow); each at least 8 so that the
        order-6 stencil (reach 3) never wraps onto itself.
    neighbour_order : int
        Order of the boundary-energy stencil, 1..6 (see :func:`neighbour_stencil`).
    tile_size : int
        Side of the tiles that partition the boundary set [pixel]: 0 (one tile, the lattice) or
        at least :data:`MIN_TILE_SIZE`; a side longer than the lattice is clipped to it.

    Attributes
    ----------
    stencil : ndarray of int64, shape (n_neighbours, 2)
        ``(dy, dx)`` of the energy stencil.
    wrap_y, wrap_x : ndarray of int64, shape (ny + 6,), (nx + 6,)
        ``wrap_y[y + dy + 3] == (y + dy) % ny`` for ``|dy| <= 3``: a table look-up instead of a
        modulo where a periodic *site index* is needed (the per-site caches).
    padded_width : int
        W = nx + 2 HALO, the row length of the padded labels.
    stencil_offsets, ring_offsets : ndarray of int64, shape (n_neighbours,), (8,)
        ``dy * W + dx`` of the energy stencil and of :data:`RING` in the padded labels.
    tile_of_row, tile_of_column : ndarray of int64, shape (ny,), (nx,)
        The tile of site (y, x) is ``tile_of_row[y] + tile_of_column[x]`` (row-major tiles).
    tile_capacity : int
        Sites of the largest tile: the length of each tile's segment of the boundary set.
    """

    ny: int
    nx: int
    neighbour_order: int = 4
    tile_size: int = 0
    stencil: np.ndarray = field(init=False, repr=False, compare=False)
    wrap_y: np.ndarray = field(init=False, repr=False, compare=False)
    wrap_x: np.ndarray = field(init=False, repr=False, compare=False)
    stencil_offsets: np.ndarray = field(init=False, repr=False, compare=False)
    ring_offsets: np.ndarray = field(init=False, repr=False, compare=False)
    tile_of_row: np.ndarray = field(init=False, repr=False, compare=False)
    tile_of_column: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name, value in (("ny", self.ny), ("nx", self.nx)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 8:
                raise ValueError(f"{name} = {value!r} is not allowed: expected an int >= 8")
        if self.ny * self.nx >= 2**31:
            raise ValueError(
                f"ny * nx = {self.ny * self.nx} is not allowed: expected < 2**31 sites "
                "(site indices are 32-bit)"
            )
        object.__setattr__(self, "stencil", neighbour_stencil(self.neighbour_order))
        object.__setattr__(self, "wrap_y", np.arange(-3, self.ny + 3, dtype=np.int64) % self.ny)
        object.__setattr__(self, "wrap_x", np.arange(-3, self.nx + 3, dtype=np.int64) % self.nx)
        width = self.padded_width
        offsets = self.stencil[:, 0] * width + self.stencil[:, 1]
        object.__setattr__(self, "stencil_offsets", offsets.astype(np.int64))
        object.__setattr__(self, "ring_offsets", (RING[:, 0] * width + RING[:, 1]).astype(np.int64))
        size = self.tile_size
        if isinstance(size, bool) or not isinstance(size, (int, np.integer)):
            raise ValueError(f"tile_size = {size!r} is not allowed: expected an int")
        if size != 0 and size < MIN_TILE_SIZE:
            raise ValueError(
                f"tile_size = {size} is not allowed: expected 0 (no tiles) or >= {MIN_TILE_SIZE}"
            )
        height, width = self.tile_shape
        object.__setattr__(
            self, "tile_of_row", (np.arange(self.ny) // height * self.tiles_x).astype(np.int64)
        )
        object.__setattr__(self, "tile_of_column", (np.arange(self.nx) // width).astype(np.int64))
        if self.n_tiles * self.tile_capacity >= 2**31:
            raise ValueError(
                f"tile_size = {size} is not allowed on a {self.ny} x {self.nx} lattice: the "
                "tiles' boundary-set segments exceed 2**31 entries; choose a size that divides "
                "the lattice"
            )

    @property
    def padded_width(self) -> int:
        """W = nx + 2 HALO, the row length of the padded labels."""
        return self.nx + 2 * HALO

    @property
    def tile_shape(self) -> tuple[int, int]:
        """``(rows, columns)`` of a full tile: ``tile_size`` clipped to the lattice."""
        if self.tile_size == 0:
            return self.ny, self.nx
        return min(self.tile_size, self.ny), min(self.tile_size, self.nx)

    @property
    def tiles_x(self) -> int:
        """Tiles along x."""
        return -(-self.nx // self.tile_shape[1])

    @property
    def n_tiles(self) -> int:
        """Number of tiles (1 when ``tile_size`` is 0)."""
        return -(-self.ny // self.tile_shape[0]) * self.tiles_x

    @property
    def tile_capacity(self) -> int:
        """Sites of a full tile: the length of each tile's segment of the boundary set."""
        height, width = self.tile_shape
        return height * width

    def tile_of(self, sites: np.ndarray) -> np.ndarray:
        """Tile of each flat site index, same shape as ``sites``."""
        sites = np.asarray(sites)
        return self.tile_of_row[sites // self.nx] + self.tile_of_column[sites % self.nx]

    def padded_index(self, y: int, x: int) -> int:
        """Index of site (y, x) in the flat padded labels."""
        return (y + HALO) * self.padded_width + x + HALO

    def tables(self) -> tuple:
        """The index tables every copy kernel takes, as one tuple (see ``potts.copy.apply_copy``).

        ``(padded_width, stencil_offsets, ring_offsets, wrap_y, wrap_x, ring_dy, ring_dx,
        tile_of_row, tile_of_column, tile_capacity)``.
        """
        return (
            self.padded_width,
            self.stencil_offsets,
            self.ring_offsets,
            self.wrap_y,
            self.wrap_x,
            RING[:, 0].copy(),
            RING[:, 1].copy(),
            self.tile_of_row,
            self.tile_of_column,
            self.tile_capacity,
        )

    @property
    def n_sites(self) -> int:
        """Number of lattice sites N = ny * nx."""
        return self.ny * self.nx

    @property
    def shape(self) -> tuple[int, int]:
        """``(ny, nx)``, the shape of a labels array."""
        return (self.ny, self.nx)
