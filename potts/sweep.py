"""The Metropolis sweep, built from the active Hamiltonian terms only.

The attempt itself is in :mod:`potts.visit` (one copy attempt, its cost, the sampling
equivalence), the copy in :mod:`potts.copy`, the tiled schedule in :mod:`potts.tiles`. This
module puts them together behind :class:`Sweep`.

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
from pathlib import Path

import numpy as np
from numba import njit

from .draws import stream_key
from .lattice import Lattice
from .state import PottsState
from .terms.base import HamiltonianTerm
from .terms.compose import SLOTS
from .tiles import (
    VISIT_DRAW_BITS,
    colour_gap,
    largest_bubble_reach,
    threads_are_safe,
    tiled_sweep,
    tiled_sweep_in_threads,
)
from .visit import visit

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


# MCS between two measures of the bubbles' reach that decide whether threads are safe.
REACH_MCS = 4.0
# Bytes of L2 a tile's site needs: the 13.4 the state holds per site (padded labels 4, unlike
# count 1, boundary set 4, positions in it 4) with room for the rest the sweep touches.
TILE_BYTES_PER_SITE = 16
# The core's L2 when the system does not say [byte]: 2 MiB, the Xeon the threshold was set on.
DEFAULT_L2_BYTES = 2 << 20


def l2_cache_bytes(cache_folder: str = "/sys/devices/system/cpu/cpu0/cache") -> int:
    """Size of the first core's level-2 data (or unified) cache [byte], from Linux's sysfs.

    :data:`DEFAULT_L2_BYTES` when sysfs does not say (another system, a container without it).
    """
    try:
        for index in sorted(Path(cache_folder).glob("index*")):
            level = (index / "level").read_text().strip()
            kind = (index / "type").read_text().strip()
            if level == "2" and kind in ("Unified", "Data"):
                size = (index / "size").read_text().strip().upper()
                scale = {"K": 1 << 10, "M": 1 << 20}.get(size[-1:], 1)
                return int(size.rstrip("KM")) * scale
    except (OSError, ValueError):
        pass
    return DEFAULT_L2_BYTES


# An untiled lattice above this many sites gets the label-row hints: below, its data stay in the
# core's cache and the hints cost more (2 ns per attempt at 256^2) than they save (2 MiB L2; on
# a 512 KiB L2 too: 256^2 order 4 loses 5-7 % with them).
PREFETCH_ROWS_ABOVE = 1 << 17
# A tile of a larger lattice gets them above this many sites, those whose data fill the core's
# L2 (1 << 17 on a 2 MiB L2, as for an untiled lattice). Measured on a 512 KiB L2 (AMD EPYC,
# 1024^2 order 2 in 256^2 tiles): 14-21 % fewer ns per attempt with them. A tile is not a compact
# lattice: each of its rows is a stretch of a longer row (4 KiB apart at 1024^2), so its lines
# come from more pages and L3 once it overflows the L2.
TILE_PREFETCH_ROWS_ABOVE = l2_cache_bytes() // TILE_BYTES_PER_SITE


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
    draw i is attempt i. Several tiles: see :func:`potts.tiles.tiled_sweep`.
    """
    if arrays[9].size == 1:
        time, attempts, accepted = visit(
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
    return tiled_sweep(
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


def row_hints(lattice: Lattice) -> np.ndarray:
    """Padded offsets whose cache lines hold the energy stencil of a site: rows -r..r, columns
    -r and +r (r the stencil's reach); empty when a lattice has at most
    :data:`PREFETCH_ROWS_ABOVE` sites or a tile of a larger one at most
    :data:`TILE_PREFETCH_ROWS_ABOVE` (their data then stay in the core's cache)."""
    above = PREFETCH_ROWS_ABOVE if lattice.n_tiles == 1 else TILE_PREFETCH_ROWS_ABOVE
    if lattice.tile_capacity <= above:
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
        Target-site sampling (:mod:`potts.visit`); "random" needs an untiled lattice.
    visit_duration : float
        On a tiled lattice (``lattice.tile_size > 0``), the MCS each tile runs per visit
        [MCS]; > 0. The accuracy knob of tiled sweeps: the smaller, the closer to the untiled
        chain, and the more often the tiles' data leave the cache (:mod:`potts.tiles`).
    threads : int
        Threads for a tiled lattice: the tiles of a colour run at once (:mod:`potts.tiles`)
        when the tile counts are multiples of 3 and no bubble reaches across two tiles of a
        colour (checked at each :meth:`run`; otherwise one thread). The states are the same
        bit for bit whatever the number. >= 1.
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
        threads: int = 1,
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
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
            raise ValueError(f"threads = {threads!r} is not allowed: expected an int >= 1")
        self.threads = int(threads)
        self.last_run_in_threads = False
        self._reach: tuple[float, float, PottsState | None] = (0.0, 0.0, None)
        height, width = lattice.tile_shape
        self._colour_gap = min(
            colour_gap(np.diff(np.append(np.arange(0, lattice.ny, height), lattice.ny))),
            colour_gap(np.diff(np.append(np.arange(0, lattice.nx, width), lattice.nx))),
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
        in_threads = self._in_threads(state, duration, max_attempts)
        self.last_run_in_threads = in_threads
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
        if in_threads:
            # tiled_sweep's arguments: no max_attempts, no sampling flag (boundary sampling).
            threaded = (*arguments[:4], *arguments[5:8], *arguments[9:])
            time, attempts, accepted = tiled_sweep_in_threads(self.threads, threaded)
        elif self.compiled:
            time, attempts, accepted = self._loop(*arguments)
        else:
            # The stream's uint64 arithmetic wraps by design (potts.draws).
            with np.errstate(over="ignore"):
                time, attempts, accepted = self._loop(*arguments)
        state.time = float(time)
        return int(attempts), int(accepted)

    def _in_threads(self, state: PottsState, duration: float, max_attempts: int) -> bool:
        """Whether this call may run the tiles of a colour on several threads."""
        if not (
            self.threads > 1
            and self.compiled
            and self.lattice.n_tiles > 1
            and max_attempts >= 2**62
            and self._colour_gap > 0
        ):
            return False
        # The reach is measured again every REACH_MCS at most (an O(N) pass); the margin of
        # threads_are_safe covers the time since it was.
        measured_at, reach, of_state = self._reach
        if of_state is not state or not 0 <= state.time - measured_at < REACH_MCS:
            every_label = np.ones(state.n_bubbles, dtype=np.bool_)
            reach = max(
                largest_bubble_reach(
                    state.labels, state.sum_x, state.sum_y, state.area, every_label
                )
            )
            measured_at = state.time
            self._reach = (measured_at, reach, state)
        return threads_are_safe(self._colour_gap, reach, state.time - measured_at + duration)

    def total_energy(self, state: PottsState) -> float:
        """Sum of the active terms' NumPy reference energies [J]."""
        return float(sum(term.energy(state, self.lattice) for term in self.terms))
