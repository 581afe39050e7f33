"""Tiled sweeps: the tiles of a lattice swept one colour at a time, each in the core's cache.

A tiled lattice (``Lattice(..., tile_size)``) keeps one boundary set per tile. The sweep then
runs each tile for a short time (``visit_duration`` MCS of its own clock) before it moves to
the next: a tile's labels, caches and boundary set stay in the core's cache during its visit,
where the untiled sweep of a large lattice waits on memory at almost every attempt. The
visit length is an accuracy knob: a bubble that straddles a tile edge moves in steps, one side
at a time (tests/potts/test_tiles.py measures the bias on the flow).

The tiles of one colour are independent while no bubble reaches across two of them, so they
may also run on several threads at once (``Sweep(..., threads=2)``): each visit draws from its
own part of the stream, and the states are the same bit for bit whatever the number of threads.
:func:`threads_are_safe` checks the condition before each call and the sweep runs on one thread
when it fails.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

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
def visit_tile(
    arrays,
    tables,
    tiling,
    tile,
    round_number,
    duration,
    max_attempts,
    temperature,
    key,
    row_hints,
    connectivity,
    params,
):
    """One visit of ``tile`` in round ``round_number``: ``duration`` MCS of the tile's clock.

    Attempt i of the visit uses draw ``(round_number * n_tiles + tile) * 2^32 + i``. Returns
    ``(clock, attempts, accepted)``.
    """
    tile_count = arrays[9]
    height, width, tiles_x = tiling[1], tiling[2], tiling[4]
    ny, nx = arrays[0].shape
    tile_y, tile_x = tile // tiles_x, tile % tiles_x
    _warm_tile(
        arrays[1],
        arrays[7],
        tables[0],
        tables[9],
        tile_y * height,
        tile_x * width,
        min(height, ny - tile_y * height),
        min(width, nx - tile_x * width),
        tile * tables[9],
        tile_count[tile],
    )
    return visit(
        arrays,
        tables,
        tile,
        0.0,
        duration,
        (round_number * tile_count.size + tile) << VISIT_DRAW_BITS,
        max_attempts,
        temperature,
        key,
        row_hints,
        True,
        connectivity,
        params,
    )


@njit(cache=True, inline="always")
def tiles_of_colour(colour, tiles_y, tiles_x):
    """The tiles of one colour, in grid order."""
    rows = np.arange(colour // COLOURS, tiles_y, COLOURS)
    columns = np.arange(colour % COLOURS, tiles_x, COLOURS)
    tiles = np.empty(rows.size * columns.size, dtype=np.int64)
    for k in range(tiles.size):
        tiles[k] = rows[k // columns.size] * tiles_x + columns[k % columns.size]
    return tiles


@njit(cache=True, inline="always")
def colour_order(key, round_number):
    """The nine colours in the order of round ``round_number`` (a Fisher-Yates shuffle on
    draws beyond every visit's)."""
    colours = np.arange(COLOURS * COLOURS)
    for colour in range(colours.size - 1, 0, -1):
        draw = stream_uniform(key, ROUND_DRAWS + colours.size * round_number + colour)
        other = int(draw * (colour + 1))
        colours[colour], colours[other] = colours[other], colours[colour]
    return colours


@njit(cache=True, nogil=True)
def visit_tiles(
    arrays,
    tables,
    tiling,
    tiles,
    round_number,
    duration,
    temperature,
    key,
    row_hints,
    connectivity,
    params,
):
    """Visit ``tiles`` in turn, without the interpreter lock: one thread's share of a colour.
    Returns ``(attempts, accepted)``."""
    attempts = 0
    accepted = 0
    for tile in tiles:
        _, made, done = visit_tile(
            arrays,
            tables,
            tiling,
            tile,
            round_number,
            duration,
            1 << VISIT_DRAW_BITS,
            temperature,
            key,
            row_hints,
            connectivity,
            params,
        )
        attempts += made
        accepted += done
    return attempts, accepted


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
    colours in an order drawn afresh each round (:func:`colour_order`), the tiles of a colour
    in grid order (:func:`tiled_sweep_in_threads` runs them at once). Two tiles of one colour
    are two tiles apart, so a copy in one (which changes the boundary set of its own tile and
    of the tiles around it) never touches what a copy in the other touches, as long as no
    bubble reaches across both: the tiles of a colour are then independent and the order of
    their visits does not matter (:func:`threads_are_safe`). Should ``max_attempts`` stop a
    round (one thread only), the time adds the part of it done, counted in tile visits.
    """
    n_tiles = arrays[9].size
    tiles_y, tiles_x = tiling[3], tiling[4]
    attempts = 0
    accepted = 0
    round_number = 0
    while time < end_time and attempts < max_attempts:
        duration = min(tiling[0], end_time - time)
        visits = 0
        for colour in colour_order(key, round_number):
            for tile in tiles_of_colour(colour, tiles_y, tiles_x):
                clock, made, done = visit_tile(
                    arrays,
                    tables,
                    tiling,
                    tile,
                    round_number,
                    duration,
                    max_attempts - attempts,
                    temperature,
                    key,
                    row_hints,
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


@njit(cache=True)
def largest_bubble_reach(labels, sum_x, sum_y, area, counted):
    """Largest distance along x and along y from a site to its bubble's centroid (nearest
    image) over the bubbles with ``counted[label]`` [pixel]: ``(reach_x, reach_y)``.

    A bubble spans at most twice its reach in each direction. The nearest-image distance never
    exceeds half the box: a reach close to it means the bubble's unwrapped centroid is about to
    become ambiguous (``PottsModel`` stops the run there).
    """
    ny, nx = labels.shape
    centre_x = np.zeros(area.size)
    centre_y = np.zeros(area.size)
    for bubble in range(area.size):
        if area[bubble] > 0:
            centre_x[bubble] = sum_x[bubble] / area[bubble]
            centre_y[bubble] = sum_y[bubble] / area[bubble]
    # One thread on purpose: numba's parallel workers keep spinning after a parallel loop and
    # doubled the CPU time of every sampled run (the model calls this at each sample).
    reach_x = 0.0
    reach_y = 0.0
    for y in range(ny):
        for x in range(nx):
            bubble = labels[y, x]
            if counted[bubble]:
                dx = x - centre_x[bubble]
                dy = y - centre_y[bubble]
                reach_x = max(reach_x, abs(dx - nx * math.floor(dx / nx + 0.5)))
                reach_y = max(reach_y, abs(dy - ny * math.floor(dy / ny + 0.5)))
    return reach_x, reach_y


def tiled_sweep_in_threads(threads: int, arguments: tuple) -> tuple[float, int, int]:
    """:func:`tiled_sweep` with the tiles of each colour shared among ``threads`` threads (the
    kernel runs without the interpreter lock); the same states, draw for draw.

    ``arguments`` are those of :func:`tiled_sweep` without ``max_attempts`` (it runs to the end
    time). Returns ``(time, attempts, accepted)``.
    """
    arrays, tables, time, end_time, temperature, key, row_hints, tiling, connectivity, params = (
        arguments
    )
    attempts = accepted = 0
    round_number = 0
    with ThreadPoolExecutor(max_workers=threads) as pool:
        while time < end_time:
            duration = min(tiling[0], end_time - time)
            for colour in colour_order(key, round_number):
                tiles = tiles_of_colour(colour, tiling[3], tiling[4])
                shares = [
                    pool.submit(
                        visit_tiles,
                        arrays,
                        tables,
                        tiling,
                        part,
                        round_number,
                        duration,
                        temperature,
                        key,
                        row_hints,
                        connectivity,
                        params,
                    )
                    for part in np.array_split(tiles, threads)
                    if part.size
                ]
                for share in shares:
                    made, done = share.result()
                    attempts += made
                    accepted += done
            round_number += 1
            time += duration
    return time, attempts, accepted


def colour_gap(tile_sizes: np.ndarray) -> float:
    """Smallest gap [pixel] between two tiles of one colour along one direction of the periodic
    grid (the two tiles between them), ``inf`` when no two tiles there share a colour, 0 when
    the tile count is not a multiple of COLOURS (the colouring does not close around the box)."""
    count = tile_sizes.size
    if count % COLOURS != 0:
        return 0.0
    if count == COLOURS:
        return math.inf
    return float(
        min(
            sum(tile_sizes[(start + k) % count] for k in range(1, COLOURS))
            for start in range(count)
        )
    )


def threads_are_safe(gap: float, reach: float, duration: float) -> bool:
    """Whether the tiles of a colour stay independent for ``duration`` MCS after ``reach`` was
    measured.

    A copy writes the caches of the bubbles within the stencil's reach (HALO) of its site. Two
    tiles ``gap`` pixels apart therefore share no bubble if every bubble spans less than
    ``gap - 2 HALO``; a bubble spans at most twice its ``reach`` (:func:`largest_bubble_reach`),
    which may grow meanwhile: by a margin of 4 + 4 pixels per MCS, far above what a boundary
    moves (a fraction of a pixel per MCS in a flowing foam).
    """
    margin = 4.0 + 4.0 * duration
    return 2.0 * (reach + margin) < gap - 2 * HALO
