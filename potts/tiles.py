"""Tiled sweeps: the tiles of a lattice swept one colour at a time, each in the core's cache.

A tiled lattice (``Lattice(..., tile_size)``) keeps one boundary set per tile. The sweep then
runs each tile for a short time (``visit_duration`` MCS of its own clock) before it moves to
the next: a tile's labels, caches and boundary set stay in the core's cache during its visit,
where the untiled sweep of a large lattice waits on memory at almost every attempt. The
visit length is an accuracy knob: a bubble that straddles a tile edge moves in steps, one side
at a time (tests/potts/test_tiles.py measures the bias on the flow).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .draws import stream_uniform
from .lattice import HALO
from .prefetch import prefetch
from .visit import visit

# Tile colours per direction: tiles of one colour are COLOURS - 1 tiles apart.
COLOURS = 3
# Draws of a tile visit: ``2^VISIT_DRAW_BITS`` counters per (round, tile) of a tiled sweep.
VISIT_DRAW_BITS = 32
# Counter of the first draw that orders the colours of the tiled rounds: beyond every visit's.
ROUND_DRAWS = 1 << 62
# int32 entries per 64-byte cache line.
LINE_INT32 = 16


@njit(cache=True, inline="always")
def _warm_tile(
    padded, boundary_sites, padded_width, capacity, first_y, first_x, height, width, first, count
):
    """Hint every cache line of a tile's padded labels (with their border of HALO sites) and of
    its boundary-set segment, so that they stream in while the first attempts run (15 % at
    4096^2 with 128^2 tiles)."""
    for row in range(first_y, first_y + height + 2 * HALO):
        start = row * padded_width + first_x
        for index in range(start, start + width + 2 * HALO, LINE_INT32):
            prefetch(padded, index)
    for index in range(first, first + count, LINE_INT32):
        prefetch(boundary_sites, index)


@njit(cache=True)
def tiled_sweep(
    arrays,
    tables,
    time,
    end_time,
    max_attempts,
    temperature,
    key,
    row_hints,
    tiling,
    connectivity,
    params,
):
    """The sweep of a tiled lattice: rounds of ``d = min(visit_duration, end_time - time)`` MCS.

    A round visits every tile once and runs the tile's own boundary sampling for d MCS of its
    clock (random-site sampling restricted to the tile, for d MCS), then adds d to the time.
    The tiles go by *colour*, ``(row % 3, column % 3)`` of their place in the grid: the nine
    colours in an order drawn afresh each round, the tiles of a colour in grid order. Two tiles
    of one colour are two tiles apart, so a copy in one (which changes the boundary set of its
    own tile and of the tiles around it) never touches what a copy in the other touches, as
    long as no bubble reaches across both: the tiles of a colour are independent and may run at
    the same time (:data:`COLOURS`). Attempt i of the visit of tile t in round r uses draw
    ``(r * n_tiles + t) * 2^32 + i``, which does not depend on the order of the visits.
    Should ``max_attempts`` stop a round, the time adds the part of it done, counted in tile
    visits.
    """
    tile_count = arrays[9]
    n_tiles = tile_count.size
    visit_duration, height, width, tiles_y, tiles_x = tiling
    padded_width, capacity = tables[0], tables[9]
    ny, nx = arrays[0].shape
    colours = np.empty(COLOURS * COLOURS, dtype=np.int64)
    attempts = 0
    accepted = 0
    round_number = 0
    while time < end_time and attempts < max_attempts:
        duration = min(visit_duration, end_time - time)
        for colour in range(colours.size):
            colours[colour] = colour
        for colour in range(colours.size - 1, 0, -1):
            draw = stream_uniform(key, ROUND_DRAWS + colours.size * round_number + colour)
            other = int(draw * (colour + 1))
            colours[colour], colours[other] = colours[other], colours[colour]
        visits = 0
        for colour in colours:
            for tile_y in range(colour // COLOURS, tiles_y, COLOURS):
                for tile_x in range(colour % COLOURS, tiles_x, COLOURS):
                    tile = tile_y * tiles_x + tile_x
                    _warm_tile(
                        arrays[1],
                        arrays[7],
                        padded_width,
                        capacity,
                        tile_y * height,
                        tile_x * width,
                        min(height, ny - tile_y * height),
                        min(width, nx - tile_x * width),
                        tile * capacity,
                        tile_count[tile],
                    )
                    clock, made, done = visit(
                        arrays,
                        tables,
                        tile,
                        0.0,
                        duration,
                        (round_number * n_tiles + tile) << VISIT_DRAW_BITS,
                        max_attempts - attempts,
                        temperature,
                        key,
                        row_hints,
                        True,
                        connectivity,
                        params,
                    )
                    attempts += made
                    accepted += done
                    visits += 1
                    if attempts >= max_attempts:
                        part = (visits - 1 + min(clock / duration, 1.0)) / n_tiles
                        return time + duration * part, attempts, accepted
        round_number += 1
        time += duration
    return time, attempts, accepted
