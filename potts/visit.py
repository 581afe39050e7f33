"""The attempt loop: Metropolis copy attempts on one tile (or the whole lattice).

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
   attach i to s' by a corner only (:func:`potts.copy.keeps_bubbles_connected`).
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
* The Metropolis exp runs only when a cubic bound cannot decide (:func:`rejected_without_exp`):
  for dH / T >= 1 most rejections are decided without it, bit for bit as the exp would.
* The loop and the copy it calls run without numba's reference counting (``_nrt=False``):
  otherwise every array taken out of the state's tuples costs two atomic operations per copy
  and per attempt (1.8-2.2x, the same states; ARCHITECTURE.md).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .copy import copy_site, keeps_bubbles_connected
from .draws import stream_uniform
from .lattice import HALO
from .prefetch import prefetch
from .terms.compose import composed_delta

# Look-ahead of the sweep, in attempts: the boundary-set entry of attempt i + LOOKAHEAD and the
# label rows around the site of attempt i + LOOKAHEAD / 2 are requested at attempt i (a power of
# two: the ring buffer of draws is indexed modulo it).
LOOKAHEAD = 16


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


# Relative margin of :func:`rejected_without_exp` over the rounding of its polynomial, of
# ``dH / T`` against ``dH * (1 / T)`` and of ``math.exp`` (a few ulp, 2^-52 each).
EXP_BOUND_MARGIN = 1e-12


@njit(cache=True, inline="always")
def rejected_without_exp(number, reduced_change):
    """True when ``number >= exp(-x)`` is certain without computing the exp (``x >= 0``).

    ``exp(x) >= 1 + x + x^2/2 + x^3/6`` for x >= 0, so ``number * (1 + x + x^2/2 + x^3/6) >=
    1 + margin`` implies ``number >= exp(-x)`` with a relative margin (:data:`EXP_BOUND_MARGIN`)
    far above the rounding errors: the Metropolis decision is the one of the exp, bit for bit,
    and the exp runs only when the bound cannot decide. At x = 1 (2) the bound leaves 0.375
    (0.158) of the numbers to the exp, against its own 0.368 (0.135): the exp is computed for
    the accepted copies and a few % of the rejected ones. ``x = inf`` (a wall): rejected here
    for any number > 0 (``0 * inf`` is NaN, left to the exp, which rejects too).
    """
    x = reduced_change
    return number * (1.0 + x * (1.0 + x * (0.5 + x * (1.0 / 6.0)))) >= 1.0 + EXP_BOUND_MARGIN


@njit(cache=True)
def visit(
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
    # The draws of the next LOOKAHEAD attempts (allocated here: the attempt loop runs without
    # the runtime's reference counts, which cannot allocate).
    upcoming = np.empty(LOOKAHEAD)
    return attempt_loop(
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
        upcoming,
    )


@njit(cache=True, _nrt=False)
def attempt_loop(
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
    upcoming,
):
    """The attempts of :func:`visit`; ``upcoming`` its scratch ring of LOOKAHEAD draws.

    Compiled without numba's reference counting (``_nrt=False``): it only reads and writes
    arrays it is given, and every array taken out of a tuple otherwise costs an atomic
    increment and decrement of its count, in the loop too (issue 13: 1.6x with the copy).
    """
    (labels, padded, area, perimeter, sum_x, sum_y, unlike_count, boundary_sites, position,
     tile_count) = arrays  # fmt: skip
    (padded_width, stencil_offsets, ring_offsets, wrap_y, wrap_x, ring_dy, ring_dx, tile_of_row,
     tile_of_column, capacity) = tables  # fmt: skip
    ny, nx = labels.shape
    n_sites = ny * nx
    inverse_nx = 1.0 / nx
    base = tile * capacity
    mask = LOOKAHEAD - 1
    # The draws of the next LOOKAHEAD attempts, and their data requested (hints only: a hint
    # never changes a result, and the set may change before the attempt comes).
    for ahead in range(LOOKAHEAD):
        upcoming[ahead] = stream_uniform(key, first_draw + ahead)
    n_boundary = tile_count[tile]
    # 1 / B, recomputed when a copy changes B: the same value as a division per attempt.
    clock_step = 1.0 / n_boundary if n_boundary > 0 else 0.0
    inverse_temperature = 1.0 / temperature if temperature > 0.0 else 0.0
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
            clock += clock_step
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
            number = fraction - k
            if rejected_without_exp(number, energy_change * inverse_temperature):
                continue
            if number >= math.exp(-energy_change / temperature):
                continue
        if connectivity is not None and not keeps_bubbles_connected(
            padded, ring_offsets, centre, old, new
        ):
            continue
        copy_site(
            labels, padded, area, perimeter, sum_x, sum_y, unlike_count, boundary_sites,
            position, tile_count, padded_width, stencil_offsets, ring_offsets, wrap_y, wrap_x,
            ring_dy, ring_dx, tile_of_row, tile_of_column, capacity, y, x, old, new,
        )  # fmt: skip
        n_boundary = tile_count[tile]
        if n_boundary > 0:
            clock_step = 1.0 / n_boundary
        accepted += 1
    return clock, attempts, accepted
