"""One copy, and the local test that decides whether it may split a bubble.

:func:`apply_copy` moves a site from one bubble to another and updates every incremental cache
of :class:`~potts.state.PottsState` in O(stencil) work: labels and their padded copy, areas,
perimeters, unwrapped centroid sums, the per-site unlike counts and the tiled boundary set.
:func:`keeps_bubbles_connected` is the connectivity constraint's test, made before a copy.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .lattice import HALO
from .prefetch import prefetch


def ring_run_rule(same_as_old: int) -> bool:
    """The losing bubble's half of :func:`keeps_bubbles_connected` for one ring pattern.

    Bit k of ``same_as_old`` is set when ring site k holds the losing label. True when at most
    one run of such sites (cyclically consecutive set bits) contains an edge neighbour (even k).
    Plain Python: it builds :data:`RING_KEEPS_CONNECTED` and is the reference the table is
    checked against.
    """
    in_old = [bool(same_as_old >> k & 1) for k in range(8)]
    runs_touching_edge = 0
    for start in range(8):
        if in_old[start] and not in_old[(start + 7) % 8]:
            touches_edge = False
            k = start
            while in_old[k % 8] and k < start + 8:
                if k % 2 == 0:
                    touches_edge = True
                k += 1
            if touches_edge:
                runs_touching_edge += 1
    return runs_touching_edge <= 1


# The run rule for all 256 ring patterns: one table load per test instead of a run count (and
# no scratch array, whose allocation per attempt cost more than the count itself).
RING_KEEPS_CONNECTED = np.array([ring_run_rule(pattern) for pattern in range(256)], dtype=np.bool_)


@njit(cache=True, inline="always")
def keeps_bubbles_connected(padded, ring_offsets, centre, old, new):
    """Local test that copying ``new`` into the site at padded index ``centre`` (holding ``old``)
    keeps both bubbles 4-connected.

    Losing bubble: walk the ring of the 8 nearest sites (consecutive ring sites are 4-adjacent)
    and count the runs of ``old`` sites that contain an edge neighbour of i; if there is at most
    one, every edge neighbour stays linked through the ring, so any path through i can be rerouted
    and the bubble cannot split (the count is tabulated: :func:`ring_run_rule`). Gaining bubble:
    i must share an edge with ``new``.

    Limits: the test is sufficient, not necessary. It refuses copies whose two runs are joined
    far away (a bubble wrapped around a hole or around the periodic box), which freezes such
    configurations locally but never lets one split.
    """
    gains_by_edge = False
    same_as_old = 0
    for k in range(8):
        label = padded[centre + ring_offsets[k]]
        if label == old:
            same_as_old |= 1 << k
        if k % 2 == 0 and label == new:
            gains_by_edge = True
    return gains_by_edge and RING_KEEPS_CONNECTED[same_as_old]


@njit(cache=True, inline="always")
def _write_label(padded, padded_width, ny, nx, y, x, new):
    """Set site (y, x) to ``new`` in the padded labels, at every image inside the border."""
    for image_y in (y, y + ny, y - ny):
        if -HALO <= image_y < ny + HALO:
            for image_x in (x, x + nx, x - nx):
                if -HALO <= image_x < nx + HALO:
                    padded[(image_y + HALO) * padded_width + image_x + HALO] = new


@njit(cache=True, inline="always")
def _set_membership(boundary_sites, position_in_set, tile_count, capacity, site, tile, was, now):
    """Insert ``site`` into or remove it from its tile's segment of the boundary set (a removal
    swaps the tile's last member into the freed slot): O(1)."""
    if now and not was:
        slot = tile * capacity + tile_count[tile]
        boundary_sites[slot] = site
        position_in_set[site] = slot
        tile_count[tile] += 1
    elif was and not now:
        slot = position_in_set[site]
        last = boundary_sites[tile * capacity + tile_count[tile] - 1]
        boundary_sites[slot] = last
        position_in_set[last] = slot
        position_in_set[site] = -1
        tile_count[tile] -= 1


@njit(cache=True)
def apply_copy(arrays, tables, y, x, old, new):
    """Copy ``new`` into site (y, x) (holding ``old``) and update every cache, in place.

    ``arrays`` is :meth:`PottsState.kernel_arrays`, ``tables`` :meth:`Lattice.tables`: the
    entry point for code that makes a few copies (the channel's inlet). The sweep calls
    :func:`copy_site` with the arrays it has already taken out of the tuples.
    """
    (labels, padded, area, perimeter, sum_x, sum_y, unlike_count, boundary_sites, position,
     tile_count) = arrays  # fmt: skip
    (padded_width, stencil_offsets, ring_offsets, wrap_y, wrap_x, ring_dy, ring_dx, tile_of_row,
     tile_of_column, capacity) = tables  # fmt: skip
    copy_site(
        labels, padded, area, perimeter, sum_x, sum_y, unlike_count, boundary_sites, position,
        tile_count, padded_width, stencil_offsets, ring_offsets, wrap_y, wrap_x, ring_dy,
        ring_dx, tile_of_row, tile_of_column, capacity, y, x, old, new,
    )  # fmt: skip


@njit(cache=True, _nrt=False)
def copy_site(
    labels, padded, area, perimeter, sum_x, sum_y, unlike_count, boundary_sites, position,
    tile_count, padded_width, stencil_offsets, ring_offsets, wrap_y, wrap_x, ring_dy, ring_dx,
    tile_of_row, tile_of_column, capacity, y, x, old, new,
):  # fmt: skip
    """:func:`apply_copy` on the arrays themselves (the fields of its two tuples, in order).

    Called, not inlined, from the sweep: it runs for accepted copies only (a few % of the
    attempts), and numba 0.68 miscompiled the copy when inlined (``inline="always"``) with the
    two tuples as arguments: a site's unlike count came out stale after some copies
    (tests/potts/test_sweep.py checks every cache after long runs). It takes the arrays one by
    one because a function that unpacks a tuple of arrays takes a reference to each (an atomic
    increment and decrement of its refcount, ~40 for the two tuples): that made a copy cost
    ~600 ns, several times its own work (issue 13).
    """
    ny, nx = labels.shape
    # The unlike counts and set positions of the 3 x 3 block around the site are read below:
    # hinted first, their waits overlap the centroid updates (hints only: no result changes;
    # 1024^2 order 2 in 256^2 tiles on a 512 KiB L2: 7-8 % fewer ns per attempt).
    for dy in (-1, 0, 1):
        row_start = wrap_y[y + dy + HALO] * nx
        prefetch(unlike_count, row_start + x)
        prefetch(position, row_start + x)
    # Each bubble receives or loses the site at the image nearest to its own centroid.
    for bubble, sign in ((old, -1.0), (new, 1.0)):
        centroid_x = sum_x[bubble] / area[bubble]
        centroid_y = sum_y[bubble] / area[bubble]
        sum_x[bubble] += sign * (x + nx * math.floor((centroid_x - x) / nx + 0.5))
        sum_y[bubble] += sign * (y + ny * math.floor((centroid_y - y) / ny + 0.5))
    area[old] -= 1
    area[new] += 1
    centre = (y + HALO) * padded_width + x + HALO
    # A neighbour holding old or new changes the perimeters of old and new only: with c_old and
    # c_new such neighbours among n, old's unlike pairs go from n - c_old to c_old (its own
    # pairs and theirs) and new's from c_new to n - c_new. Counting in registers replaces 4n
    # read-modify-writes of the perimeters, a chain of store-to-load waits (~50 ns at order 4).
    same_as_old = 0
    same_as_new = 0
    for j in range(stencil_offsets.size):
        label = padded[centre + stencil_offsets[j]]
        same_as_old += label == old
        same_as_new += label == new
    n_neighbours = stencil_offsets.size
    perimeter[old] += 2 * same_as_old - n_neighbours
    perimeter[new] += n_neighbours - 2 * same_as_new
    labels[y, x] = new
    _write_label(padded, padded_width, ny, nx, y, x, new)
    count_here = 0
    for j in range(8):
        label = padded[centre + ring_offsets[j]]
        count_here += int(label != new)
        # Only a ring neighbour holding old (now one more unlike neighbour) or new (one fewer)
        # changes its count.
        change = int(label == old) - int(label == new)
        if change != 0:
            ring_y = wrap_y[y + ring_dy[j] + HALO]
            ring_x = wrap_x[x + ring_dx[j] + HALO]
            before = unlike_count[ring_y, ring_x]
            unlike_count[ring_y, ring_x] = before + change
            _set_membership(
                boundary_sites,
                position,
                tile_count,
                capacity,
                ring_y * nx + ring_x,
                tile_of_row[ring_y] + tile_of_column[ring_x],
                before > 0,
                before + change > 0,
            )
    before = unlike_count[y, x]
    unlike_count[y, x] = count_here
    _set_membership(
        boundary_sites,
        position,
        tile_count,
        capacity,
        y * nx + x,
        tile_of_row[y] + tile_of_column[x],
        before > 0,
        count_here > 0,
    )
