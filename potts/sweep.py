"""The one Metropolis copy-attempt kernel, built from the active Hamiltonian terms only.

One attempt
-----------
1. Target site i: uniform over the boundary set (``sampling="boundary"``) or over all N sites
   (``sampling="random"``, the textbook CPM, kept for the equivalence test). Time advances by
   ``1/B`` MCS (B = boundary sites before the attempt) or ``1/N``.
2. Source: one of the 8 nearest sites of i, uniformly; its label s' is copied into i (label s).
   The copy neighbourhood is the 8 nearest sites whatever the energy stencil: copies stay local
   moves of a boundary, and the set of sites that can change (``unlike_count > 0`` over these 8)
   is the thin band the boundary set holds. Nothing happens if s' = s.
3. A copy that would delete bubble s (``area[s] == 1``) is refused: labels stay ``0..n-1``.
4. dH = sum of the active terms' delta kernels; accept with ``min(1, exp(-dH/T))``. At T = 0 this
   is the limit of the rule: accept iff dH <= 0 (zero-cost moves are accepted, so boundaries
   still diffuse along degenerate directions).
5. With the connectivity constraint, an accepted copy is still refused when it could split s or
   attach i to s' by a corner only (:func:`keeps_bubbles_connected`).
6. The copy updates labels, areas, perimeters, unwrapped centroid sums, the per-site unlike
   counts and the boundary set in O(stencil) work.

Why boundary sampling is the textbook CPM in disguise: a random-site attempt hits a boundary site
with probability B/N and does nothing otherwise. Conditioned on a hit the target is uniform over
the boundary set, so the sequence of states is the same Markov chain, and the mean number of
random-site attempts per boundary attempt is N/B, i.e. 1/B MCS (tests/potts/test_sweep.py).

What makes an attempt cheap
---------------------------
* Labels are read from the padded copy (:mod:`potts.lattice`): a neighbour is one load at a fixed
  offset.
* One random number per attempt (:mod:`potts.draws`): target, source and acceptance number are
  disjoint bit fields of it, so an attempt costs one draw whether or not it needs the Metropolis
  test, and draw i always belongs to attempt i.
* Attempts are independent of the future draws, so the kernel reads them ahead: at attempt i it
  hints the boundary-set entry of attempt i + 16 and, on lattices larger than the core's cache,
  the label rows around the site of attempt i + 8. The cache misses of several attempts then
  overlap instead of queueing (2.2x at 4096^2). A hint is not a load; the states are what they
  would be without it.

Building only what is listed
----------------------------
The kernel receives one parameter tuple per slot of :data:`potts.terms.compose.SLOTS`, ``None``
for a term the scene does not list, and ``None`` for the connectivity test when it is off. numba
compiles one specialisation per pattern of Nones with those branches pruned, so what is not listed
is not compiled in; each specialisation is cached on disk.
"""

from __future__ import annotations

import math
import types
from collections.abc import Callable, Sequence

import numpy as np
from numba import njit

from .draws import stream_key, stream_uniform
from .lattice import HALO, Lattice
from .prefetch import prefetch
from .state import PottsState
from .terms.base import HamiltonianTerm
from .terms.compose import SLOTS, composed_delta

SAMPLING = ("boundary", "random")
# MCS of a tile visit on a tiled lattice, unless the scene says otherwise.
DEFAULT_VISIT_DURATION = 0.25


def plain_python(function: Callable) -> Callable:
    """The plain-Python version of an ``@njit`` function and of every jitted function it calls.

    The function's code is rebound to a copy of its globals in which each numba dispatcher is
    replaced, recursively, by its own plain version: no compiled code runs. This is the
    reference sweep of the tests and the baseline of the benchmark.
    """
    python_function = getattr(function, "py_func", function)
    globals_copy = dict(python_function.__globals__)
    for name in python_function.__code__.co_names:
        value = globals_copy.get(name)
        if hasattr(value, "py_func"):
            globals_copy[name] = plain_python(value)
    return types.FunctionType(
        python_function.__code__,
        globals_copy,
        python_function.__name__,
        python_function.__defaults__,
        python_function.__closure__,
    )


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

    ``arrays`` is :meth:`PottsState.kernel_arrays`, ``tables`` :meth:`Lattice.tables`.

    Called, not inlined, from the sweep: it runs for accepted copies only (a few % of the
    attempts), and numba 0.68 miscompiled it when inlined (``inline="always"``) with the two
    tuples as arguments: a site's unlike count came out stale after some copies
    (tests/potts/test_sweep.py checks every cache after long runs).
    """
    (labels, padded, area, perimeter, sum_x, sum_y, unlike_count, boundary_sites, position,
     tile_count) = arrays  # fmt: skip
    (padded_width, stencil_offsets, ring_offsets, wrap_y, wrap_x, ring_dy, ring_dx, tile_of_row,
     tile_of_column, capacity) = tables  # fmt: skip
    ny, nx = labels.shape
    # Each bubble receives or loses the site at the image nearest to its own centroid.
    for bubble, sign in ((old, -1.0), (new, 1.0)):
        centroid_x = sum_x[bubble] / area[bubble]
        centroid_y = sum_y[bubble] / area[bubble]
        sum_x[bubble] += sign * (x + nx * math.floor((centroid_x - x) / nx + 0.5))
        sum_y[bubble] += sign * (y + ny * math.floor((centroid_y - y) / ny + 0.5))
    area[old] -= 1
    area[new] += 1
    centre = (y + HALO) * padded_width + x + HALO
    for j in range(stencil_offsets.size):
        label = padded[centre + stencil_offsets[j]]
        if label != old:
            perimeter[old] -= 1
            perimeter[label] -= 1
        if label != new:
            perimeter[new] += 1
            perimeter[label] += 1
    labels[y, x] = new
    _write_label(padded, padded_width, ny, nx, y, x, new)
    count_here = 0
    for j in range(8):
        label = padded[centre + ring_offsets[j]]
        count_here += int(label != new)
        change = int(label != new) - int(label != old)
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


# Look-ahead of the sweep, in attempts: the boundary-set entry of attempt i + LOOKAHEAD and the
# label rows around the site of attempt i + LOOKAHEAD / 2 are requested at attempt i (a power of
# two: the ring buffer of draws is indexed modulo it).
LOOKAHEAD = 16
# Draws of a tile visit: ``2^VISIT_DRAW_BITS`` counters per (round, tile) of a tiled sweep.
VISIT_DRAW_BITS = 32
# Counter of the first draw that orders the colours of the tiled rounds: beyond every visit's.
ROUND_DRAWS = 1 << 62
# int32 entries per 64-byte cache line.
LINE_INT32 = 16
# Padded lattices above this many sites get the label-row hints: below, the labels stay in the
# core's cache and the hints cost more (2 ns per attempt at 256^2) than they save.
PREFETCH_ROWS_ABOVE = 1 << 17


@njit(cache=True, inline="always")
def site_row(site, inverse_nx):
    """``site // nx`` for a flat index ``0 <= site < ny * nx`` without an integer division.

    ``(site + 1/2) / nx`` lies at least ``1 / (2 nx)`` from an integer, far above the rounding
    error of the product (about ``ny * 2^-52``) whenever ``ny * nx < 2^51``; every lattice has
    fewer than 2^31 sites. Saves a 64-bit division (tens of cycles) per attempt.
    """
    return int((site + 0.5) * inverse_nx)


@njit(cache=True, inline="always")
def padded_centre(site, row, padded_width):
    """Index in the padded labels of flat site ``site`` in row ``row``: (y + HALO) W + x + HALO."""
    return site + row * 2 * HALO + HALO * padded_width + HALO


@njit(cache=True, inline="always")
def _hint_rows(padded, row_hints, centre):
    for k in range(row_hints.size):
        prefetch(padded, centre + row_hints[k])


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
def _visit(
    arrays,
    tables,
    tile,
    clock,
    limit,
    first_draw,
    max_attempts,
    temperature,
    key,
    row_hints,
    boundary_sampling,
    connectivity,
    params,
):
    """Copy attempts on one tile while ``clock < limit`` and fewer than ``max_attempts`` made.

    Boundary sampling: the target is uniform over the tile's boundary set and ``clock`` advances
    by ``1 / B_t`` MCS per attempt (B_t the tile's boundary sites before it). Random-site
    sampling (one tile only): uniform over the N sites, ``1 / N`` per attempt. Attempt ``i`` of
    the visit uses draw ``first_draw + i`` of the stream. Returns ``(clock, attempts,
    accepted)``, the attempts of this visit.
    """
    (labels, padded, area, perimeter, sum_x, sum_y, unlike_count, boundary_sites, position,
     tile_count) = arrays  # fmt: skip
    padded_width, ring_offsets, capacity = tables[0], tables[2], tables[9]
    ny, nx = labels.shape
    n_sites = ny * nx
    inverse_nx = 1.0 / nx
    base = tile * capacity
    mask = LOOKAHEAD - 1
    # The draws of the next LOOKAHEAD attempts, and their data requested (hints only: a hint
    # never changes a result, and the set may change before the attempt comes).
    upcoming = np.empty(LOOKAHEAD)
    for ahead in range(LOOKAHEAD):
        upcoming[ahead] = stream_uniform(key, first_draw + ahead)
    n_boundary = tile_count[tile]
    attempts = 0
    accepted = 0
    while clock < limit and attempts < max_attempts:
        # One draw per attempt: its integer part (times B or N) is the target, the next 3 bits
        # of the fraction the source among the 8 nearest, the rest the acceptance number.
        if boundary_sampling:
            if n_boundary == 0:
                break
            draw = upcoming[attempts & mask] * n_boundary
            index = int(draw)
            site = boundary_sites[base + index]
            clock += 1.0 / n_boundary
            later = stream_uniform(key, first_draw + attempts + LOOKAHEAD)
            upcoming[attempts & mask] = later
            prefetch(boundary_sites, base + int(later * n_boundary))
            if row_hints.size > 0:
                soon = boundary_sites[
                    base + int(upcoming[(attempts + LOOKAHEAD // 2) & mask] * n_boundary)
                ]
                _hint_rows(
                    padded, row_hints, padded_centre(soon, site_row(soon, inverse_nx), padded_width)
                )
        else:
            draw = upcoming[attempts & mask] * n_sites
            index = int(draw)
            site = index
            clock += 1.0 / n_sites
            upcoming[attempts & mask] = stream_uniform(key, first_draw + attempts + LOOKAHEAD)
            if row_hints.size > 0:
                soon = int(upcoming[(attempts + LOOKAHEAD // 2) & mask] * n_sites)
                _hint_rows(
                    padded, row_hints, padded_centre(soon, site_row(soon, inverse_nx), padded_width)
                )
        attempts += 1
        fraction = (draw - index) * 8.0
        k = int(fraction)
        y = site_row(site, inverse_nx)
        x = site - y * nx
        centre = padded_centre(site, y, padded_width)
        new = padded[centre + ring_offsets[k]]
        old = padded[centre]
        if new == old or area[old] == 1:
            continue
        energy_change = composed_delta(
            padded,
            centre,
            area,
            sum_x,
            sum_y,
            y,
            x,
            old,
            new,
            # One argument per slot of SLOTS (numba cannot inline an overload called
            # with *args).
            params[0],
            params[1],
            params[2],
            params[3],
        )
        if energy_change > 0.0:
            if temperature <= 0.0:
                continue
            # The acceptance number: the draw's bits below the target and the source, uniform on
            # a grid of 2^-(50 - log2 B): finer than 1e-7 for any B < 2^26.
            if fraction - k >= math.exp(-energy_change / temperature):
                continue
        if connectivity is not None and not keeps_bubbles_connected(
            padded, ring_offsets, centre, old, new
        ):
            continue
        apply_copy(arrays, tables, y, x, old, new)
        n_boundary = tile_count[tile]
        accepted += 1
    return clock, attempts, accepted


@njit(cache=True)
def metropolis_sweep(
    arrays,
    tables,
    time,
    end_time,
    max_attempts,
    temperature,
    key,
    row_hints,
    boundary_sampling,
    tiling,
    connectivity,
    params,
):
    """Copy attempts until ``time >= end_time`` or ``max_attempts``; arrays updated in place.

    ``arrays`` is :meth:`PottsState.kernel_arrays`, ``tables`` :meth:`Lattice.tables`; ``key``
    the stream of :func:`potts.draws.stream_uniform`; ``row_hints`` the padded offsets to hint
    around an upcoming site (empty: no hints); ``params`` one parameter tuple (or None) per slot
    of ``SLOTS``; ``connectivity`` True or None; ``boundary_sampling`` a bool; ``tiling`` is
    ``(visit_duration, tile_height, tile_width, tiles_y, tiles_x)``. Returns
    ``(time, attempts, accepted)``.

    One tile: the attempts run on the whole lattice, time advancing by 1/B per attempt, and
    draw i is attempt i. Several tiles: see :func:`_tiled_rounds`.
    """
    if arrays[9].size == 1:
        time, attempts, accepted = _visit(
            arrays,
            tables,
            0,
            time,
            end_time,
            0,
            max_attempts,
            temperature,
            key,
            row_hints,
            boundary_sampling,
            connectivity,
            params,
        )
        return time, attempts, accepted
    return _tiled_rounds(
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
    )


@njit(cache=True)
def _tiled_rounds(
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
    The tiles go by *colour*, the parity ``(row % 2, column % 2)`` of their place in the grid:
    the four colours in an order drawn afresh each round, the tiles of a colour in grid order.
    Tiles of one colour share no edge or corner (given even tile counts), so once bubbles are
    smaller than a tile they could be swept at the same time; attempt i of the visit of tile t
    in round r uses draw ``(r * n_tiles + t) * 2^32 + i``, which does not depend on the order of
    the visits. Should ``max_attempts`` stop a round, the time adds the part of it done,
    counted in tile visits.
    """
    tile_count = arrays[9]
    n_tiles = tile_count.size
    visit_duration, height, width, tiles_y, tiles_x = tiling
    padded_width, capacity = tables[0], tables[9]
    ny, nx = arrays[0].shape
    colours = np.empty(4, dtype=np.int64)
    attempts = 0
    accepted = 0
    round_number = 0
    while time < end_time and attempts < max_attempts:
        duration = min(visit_duration, end_time - time)
        for colour in range(4):
            colours[colour] = colour
        for colour in range(3, 0, -1):
            other = int(stream_uniform(key, ROUND_DRAWS + 4 * round_number + colour) * (colour + 1))
            colours[colour], colours[other] = colours[other], colours[colour]
        visits = 0
        for colour in colours:
            for tile_y in range(colour // 2, tiles_y, 2):
                for tile_x in range(colour % 2, tiles_x, 2):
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
                    clock, made, done = _visit(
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


def row_hints(lattice: Lattice) -> np.ndarray:
    """Padded offsets whose cache lines hold the energy stencil of a site: rows -r..r, columns
    -r and +r (r the stencil's reach); empty when a tile has at most
    :data:`PREFETCH_ROWS_ABOVE` sites (its data then stay in the core's cache)."""
    if lattice.tile_capacity <= PREFETCH_ROWS_ABOVE:
        return np.zeros(0, dtype=np.int64)
    reach = int(np.abs(lattice.stencil).max())
    return np.array(
        [
            dy * lattice.padded_width + dx
            for dy in range(-reach, reach + 1)
            for dx in (-reach, reach)
        ],
        dtype=np.int64,
    )


class Sweep:
    """A compiled (or plain-Python reference) Metropolis sweep over a fixed tuple of terms.

    Parameters
    ----------
    lattice : Lattice
        Shape and energy stencil.
    terms : sequence of HamiltonianTerm
        The active terms, and only those.
    temperature : float
        T [J]; >= 0.
    connectivity : bool
        Apply the local connectivity test (default True).
    sampling : {"boundary", "random"}
        Target-site sampling (see the module docstring); "random" needs an untiled lattice.
    visit_duration : float
        On a tiled lattice (``lattice.tile_size > 0``), the MCS each tile runs per visit
        [MCS]; > 0. The accuracy knob of tiled sweeps: the smaller, the closer to the untiled
        chain, and the more often the tiles' data leave the cache (module docstring).
    compiled : bool
        False runs the same loop as plain Python (``py_func`` of every kernel): the reference
        for tests and the benchmark baseline. Same random draws, same result.
    """

    def __init__(
        self,
        lattice: Lattice,
        terms: Sequence[HamiltonianTerm],
        temperature: float,
        connectivity: bool = True,
        sampling: str = "boundary",
        visit_duration: float = DEFAULT_VISIT_DURATION,
        compiled: bool = True,
    ) -> None:
        if not (isinstance(temperature, (int, float)) and math.isfinite(temperature)):
            raise ValueError(
                f"temperature = {temperature!r} is not allowed: expected a number >= 0"
            )
        if temperature < 0:
            raise ValueError(f"temperature = {temperature!r} is not allowed: expected >= 0")
        if sampling not in SAMPLING:
            raise ValueError(f"sampling = {sampling!r} is not allowed: expected one of {SAMPLING}")
        if sampling == "random" and lattice.n_tiles > 1:
            raise ValueError(
                f"sampling = 'random' is not allowed with tile_size = {lattice.tile_size}: "
                "expected tile_size = 0 (random-site sampling is the untiled reference)"
            )
        if not (isinstance(visit_duration, (int, float)) and 0 < visit_duration < math.inf):
            raise ValueError(
                f"visit_duration = {visit_duration!r} is not allowed: expected a number > 0 [MCS]"
            )
        self.lattice = lattice
        self.terms = tuple(terms)
        self.temperature = float(temperature)
        self.connectivity = bool(connectivity)
        self.sampling = sampling
        self.compiled = compiled
        self._slots: list[int] = []
        for term in self.terms:
            if term.name not in SLOTS:
                raise ValueError(f"term {term.name!r} is not allowed: expected one of {SLOTS}")
            if SLOTS.index(term.name) in self._slots:
                raise ValueError(f"term {term.name!r} is listed twice")
            term.delta_kernel()  # the term's entry point: counted, so tests see what is built
            self._slots.append(SLOTS.index(term.name))
        self._loop = metropolis_sweep if compiled else plain_python(metropolis_sweep)
        self._tables = lattice.tables()
        self._row_hints = row_hints(lattice)
        if lattice.n_tiles > 1 and visit_duration * lattice.tile_capacity >= 2 ** (
            VISIT_DRAW_BITS - 2
        ):
            raise ValueError(
                f"visit_duration = {visit_duration!r} is not allowed with {lattice.tile_capacity}"
                f"-site tiles: expected visit_duration * sites per tile < 2**{VISIT_DRAW_BITS - 2}"
            )
        self.visit_duration = float(visit_duration)
        self._tiling = (
            self.visit_duration,
            *lattice.tile_shape,
            lattice.n_tiles // lattice.tiles_x,
            lattice.tiles_x,
        )

    def run(
        self,
        state: PottsState,
        rng: np.random.Generator,
        duration: float,
        max_attempts: int = 2**62,
    ) -> tuple[int, int]:
        """Advance ``state`` in place by ``duration`` MCS (or ``max_attempts`` attempts).

        Returns
        -------
        attempts, accepted : int
            Copy attempts made and copies done.
        """
        slots: list[tuple | None] = [None] * len(SLOTS)
        for slot, term in zip(self._slots, self.terms, strict=True):
            slots[slot] = term.parameters()
        rounds = duration / self.visit_duration if self.lattice.n_tiles > 1 else 0.0
        if (rounds + 1) * self.lattice.n_tiles >= 2 ** (62 - VISIT_DRAW_BITS):
            raise ValueError(
                f"duration = {duration!r} is not allowed: expected fewer than "
                f"2**{62 - VISIT_DRAW_BITS} tile visits per call (run it in parts)"
            )
        if state.tile_count.size != self.lattice.n_tiles:
            raise ValueError(
                f"state with {state.tile_count.size} tile(s) is not allowed: expected the "
                f"lattice's {self.lattice.n_tiles} (build it with this lattice)"
            )
        arguments = (
            state.kernel_arrays(),
            self._tables,
            state.time,
            state.time + duration,
            max_attempts,
            self.temperature,
            stream_key(rng),
            self._row_hints,
            self.sampling == "boundary",
            self._tiling,
            True if self.connectivity else None,
            tuple(slots),
        )
        if self.compiled:
            time, attempts, accepted = self._loop(*arguments)
        else:
            # The stream's uint64 arithmetic wraps by design (potts.draws).
            with np.errstate(over="ignore"):
                time, attempts, accepted = self._loop(*arguments)
        state.time = float(time)
        return int(attempts), int(accepted)

    def total_energy(self, state: PottsState) -> float:
        """Sum of the active terms' NumPy reference energies [J]."""
        return float(sum(term.energy(state, self.lattice) for term in self.terms))
