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

from .lattice import RING, Lattice
from .prefetch import prefetch
from .state import PottsState
from .terms.base import HamiltonianTerm
from .terms.compose import SLOTS, composed_delta

SAMPLING = ("boundary", "random")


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
def keeps_bubbles_connected(labels, wrap_y, wrap_x, ring_dy, ring_dx, y, x, old, new):
    """Local test that copying ``new`` into (y, x) keeps both bubbles 4-connected.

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
        label = labels[wrap_y[y + ring_dy[k] + 3], wrap_x[x + ring_dx[k] + 3]]
        if label == old:
            same_as_old |= 1 << k
        if k % 2 == 0 and label == new:
            gains_by_edge = True
    return gains_by_edge and RING_KEEPS_CONNECTED[same_as_old]


@njit(cache=True, inline="always")
def apply_copy(
    labels,
    area,
    perimeter,
    sum_x,
    sum_y,
    unlike_count,
    boundary_sites,
    position_in_set,
    n_boundary,
    stencil_dy,
    stencil_dx,
    wrap_y,
    wrap_x,
    ring_dy,
    ring_dx,
    y,
    x,
    old,
    new,
):
    """Copy ``new`` into site (y, x) (holding ``old``) and update every cache; returns B."""
    ny, nx = labels.shape
    # Each bubble receives or loses the site at the image nearest to its own centroid.
    for bubble, sign in ((old, -1.0), (new, 1.0)):
        centroid_x = sum_x[bubble] / area[bubble]
        centroid_y = sum_y[bubble] / area[bubble]
        sum_x[bubble] += sign * (x + nx * math.floor((centroid_x - x) / nx + 0.5))
        sum_y[bubble] += sign * (y + ny * math.floor((centroid_y - y) / ny + 0.5))
    area[old] -= 1
    area[new] += 1
    for k in range(stencil_dy.size):
        label = labels[wrap_y[y + stencil_dy[k] + 3], wrap_x[x + stencil_dx[k] + 3]]
        if label != old:
            perimeter[old] -= 1
            perimeter[label] -= 1
        if label != new:
            perimeter[new] += 1
            perimeter[label] += 1
    labels[y, x] = new
    site = y * nx + x
    count_here = 0
    for k in range(8):
        ry = wrap_y[y + ring_dy[k] + 3]
        rx = wrap_x[x + ring_dx[k] + 3]
        label = labels[ry, rx]
        count_here += int(label != new)
        change = int(label != new) - int(label != old)
        if change != 0:
            neighbour = ry * nx + rx
            before = unlike_count[ry, rx]
            unlike_count[ry, rx] = before + change
            if before == 0:
                boundary_sites[n_boundary] = neighbour
                position_in_set[neighbour] = n_boundary
                n_boundary += 1
            elif before + change == 0:
                slot = position_in_set[neighbour]
                last = boundary_sites[n_boundary - 1]
                boundary_sites[slot] = last
                position_in_set[last] = slot
                position_in_set[neighbour] = -1
                n_boundary -= 1
    before = unlike_count[y, x]
    unlike_count[y, x] = count_here
    if before == 0 and count_here > 0:
        boundary_sites[n_boundary] = site
        position_in_set[site] = n_boundary
        n_boundary += 1
    elif before > 0 and count_here == 0:
        slot = position_in_set[site]
        last = boundary_sites[n_boundary - 1]
        boundary_sites[slot] = last
        position_in_set[last] = slot
        position_in_set[site] = -1
        n_boundary -= 1
    return n_boundary


@njit(cache=True)
def metropolis_sweep(
    labels,
    area,
    perimeter,
    sum_x,
    sum_y,
    unlike_count,
    boundary_sites,
    position_in_set,
    n_boundary,
    time,
    end_time,
    max_attempts,
    temperature,
    stencil_dy,
    stencil_dx,
    wrap_y,
    wrap_x,
    ring_dy,
    ring_dx,
    rng,
    boundary_sampling,
    connectivity,
    params,
):
    """Copy attempts until ``time >= end_time`` or ``max_attempts``; arrays updated in place.

    ``params`` holds one parameter tuple (or None) per slot of ``SLOTS``; ``connectivity`` is
    True or None; ``boundary_sampling`` is a bool. Returns ``(n_boundary, time, attempts,
    accepted)``.
    """
    ny, nx = labels.shape
    n_sites = ny * nx
    attempts = 0
    accepted = 0
    # The stream is read one number ahead: the draw after the target is made as soon as the
    # target is known, so that its latency (and the cache miss of the boundary-set entry it
    # picks, hinted) overlaps the current attempt: +7-11 % at 256^2-4096^2. It is the acceptance
    # number if this attempt needs one and the next target otherwise, so the numbers are used in
    # the same order as drawing each when needed, and none is drawn unless an attempt follows
    # (B > 0 stays so once it is: two labels always meet somewhere). Same draws, same states.
    another_attempt = (
        time < end_time and attempts < max_attempts and (n_boundary > 0 or not boundary_sampling)
    )
    ahead = rng.random() if another_attempt else 0.0
    while time < end_time and attempts < max_attempts:
        # One uniform draw picks both the target (integer part) and the source among the
        # 8 nearest (the next 3 bits of the fraction: with N < 2^31, >= 22 bits remain).
        if boundary_sampling:
            if n_boundary == 0:
                break
            draw = ahead * n_boundary
            index = int(draw)
            site = boundary_sites[index]
            time += 1.0 / n_boundary
            another_attempt = time < end_time and attempts + 1 < max_attempts
            if another_attempt:
                ahead = rng.random()
                prefetch(boundary_sites, int(ahead * n_boundary))
        else:
            draw = ahead * n_sites
            index = int(draw)
            site = index
            time += 1.0 / n_sites
            another_attempt = time < end_time and attempts + 1 < max_attempts
            if another_attempt:
                ahead = rng.random()
                prefetch(labels, int(ahead * n_sites))
        k = int((draw - index) * 8.0)
        attempts += 1
        y = site // nx
        x = site - y * nx
        new = labels[wrap_y[y + ring_dy[k] + 3], wrap_x[x + ring_dx[k] + 3]]
        old = labels[y, x]
        if new == old or area[old] == 1:
            continue
        energy_change = composed_delta(
            labels,
            area,
            sum_x,
            sum_y,
            wrap_y,
            wrap_x,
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
            if another_attempt:
                uniform = ahead
                ahead = rng.random()
            else:
                uniform = rng.random()
            if uniform >= math.exp(-energy_change / temperature):
                continue
        if connectivity is not None and not keeps_bubbles_connected(
            labels, wrap_y, wrap_x, ring_dy, ring_dx, y, x, old, new
        ):
            continue
        n_boundary = apply_copy(
            labels,
            area,
            perimeter,
            sum_x,
            sum_y,
            unlike_count,
            boundary_sites,
            position_in_set,
            n_boundary,
            stencil_dy,
            stencil_dx,
            wrap_y,
            wrap_x,
            ring_dy,
            ring_dx,
            y,
            x,
            old,
            new,
        )
        accepted += 1
    return n_boundary, time, attempts, accepted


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
        Target-site sampling (see the module docstring).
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
        self._ring_dy = RING[:, 0].copy()
        self._ring_dx = RING[:, 1].copy()
        self._stencil_dy = lattice.stencil[:, 0].copy()
        self._stencil_dx = lattice.stencil[:, 1].copy()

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
        n_boundary, time, attempts, accepted = self._loop(
            state.labels,
            state.area,
            state.perimeter,
            state.sum_x,
            state.sum_y,
            state.unlike_count,
            state.boundary_sites,
            state.position_in_set,
            state.n_boundary,
            state.time,
            state.time + duration,
            max_attempts,
            self.temperature,
            self._stencil_dy,
            self._stencil_dx,
            self.lattice.wrap_y,
            self.lattice.wrap_x,
            self._ring_dy,
            self._ring_dx,
            rng,
            self.sampling == "boundary",
            True if self.connectivity else None,
            tuple(slots),
        )
        state.n_boundary = int(n_boundary)
        state.time = float(time)
        return int(attempts), int(accepted)

    def total_energy(self, state: PottsState) -> float:
        """Sum of the active terms' NumPy reference energies [J]."""
        return float(sum(term.energy(state, self.lattice) for term in self.terms))
