"""Bubble-wall energy of a channel, and the hard constraint that keeps the walls frozen.

.. math:: H_w = J_w \\, n_{bw} + \\infty \\cdot [\\text{a wall site changed}]

with n_bw the bubble-wall neighbour pairs over the energy stencil (each unordered pair once).
The walls are the sites of one reserved label (``wall_label``): a copy that would overwrite a wall
site or copy the wall label into a bubble costs +inf, so Metropolis refuses it at every
temperature (``exp(-inf) = 0``) and the wall sites never change.

The boundary term already counts a bubble-wall pair as an unlike pair (cost J), so a bubble-wall
contact costs J + J_w and a medium-wall contact J: J_w is the wetting contrast between the foam
and the outlet medium. n_bw changes only in copies between a bubble and the medium (a copy
between two bubbles keeps both sites bubbles), so the kernel loops over the stencil only then.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit

from ..lattice import Lattice
from ..state import PottsState
from .base import HamiltonianTerm


@njit(cache=True, inline="always")
def wall_delta(padded, centre, area, sum_x, sum_y, y, x, old, new, params):
    """+inf for a copy that involves the wall label; otherwise J_w * (change of n_bw)."""
    wall_label, medium_label, coupling, stencil_offsets = params
    if old == wall_label or new == wall_label:
        return np.inf
    if old != medium_label and new != medium_label:
        return 0.0  # bubble to bubble: every wall neighbour stays a bubble-wall pair
    walls = 0
    for k in range(stencil_offsets.size):
        if padded[centre + stencil_offsets[k]] == wall_label:
            walls += 1
    # The site turns from medium into bubble (+1 per wall neighbour) or back (-1).
    sign = 1.0 if old == medium_label else -1.0
    return coupling * sign * walls


class WallEnergy(HamiltonianTerm):
    """Frozen walls with an energy J_w per bubble-wall neighbour pair.

    Parameters
    ----------
    wall_mask : ndarray of bool, shape (ny, nx)
        The wall sites; their label is ``wall_label`` and stays so.
    wall_label : int
        The reserved label of the walls.
    medium_label : int
        The channel's medium (not a bubble: no J_w with the wall).
    coupling : float
        J_w [J] per bubble-wall pair, added to the boundary term's J; any finite value.
    lattice : Lattice
        Its stencil defines the pairs.
    """

    name = "wall"

    def __init__(
        self,
        wall_mask: np.ndarray,
        wall_label: int,
        medium_label: int,
        coupling: float,
        lattice: Lattice,
    ) -> None:
        if not np.isfinite(coupling):
            raise ValueError(f"wall_energy = {coupling!r} is not allowed: expected a finite number")
        self.wall_mask = np.asarray(wall_mask, dtype=bool).copy()
        self.wall_label = int(wall_label)
        self.medium_label = int(medium_label)
        self.coupling = float(coupling)
        self.lattice = lattice

    def energy(self, state: PottsState, lattice: Lattice) -> float:
        labels = state.labels
        is_wall = labels == self.wall_label
        if not np.array_equal(is_wall, self.wall_mask):
            return float("inf")
        is_bubble = ~is_wall & (labels != self.medium_label)
        ordered_pairs = 0
        for dy, dx in lattice.stencil:
            shifted = np.roll(is_wall, (-dy, -dx), axis=(0, 1))
            # Ordered pairs (bubble site, wall neighbour); each unordered pair is counted once.
            ordered_pairs += int(np.count_nonzero(is_bubble & shifted))
        return self.coupling * ordered_pairs

    def parameters(self) -> tuple:
        return (self.wall_label, self.medium_label, self.coupling, self.lattice.stencil_offsets)

    def _kernel(self) -> Callable:
        return wall_delta
