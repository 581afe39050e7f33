"""Boundary energy: J per unlike neighbour pair over the lattice stencil (the foam line tension).

.. math:: H_b = J \\sum_{\\langle i j \\rangle} (1 - \\delta_{s_i s_j})

summed over unordered pairs with ``j - i`` in the stencil of :class:`~potts.lattice.Lattice`.
A straight boundary at angle theta costs ``J * flat_line_tension(order, theta)`` per pixel of
length at T = 0 (11 J at order 4); finite T lowers the effective tension.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit

from ..lattice import Lattice
from ..state import PottsState
from .base import HamiltonianTerm


@njit(cache=True, inline="always")
def boundary_delta(padded, centre, area, sum_x, sum_y, y, x, old, new, params):
    """J * (unlike pairs after - unlike pairs before) around the site at padded index ``centre``."""
    stencil_offsets, coupling = params
    change = 0
    for j in range(stencil_offsets.size):
        neighbour = padded[centre + stencil_offsets[j]]
        change += int(neighbour != new) - int(neighbour != old)
    return coupling * change


class BoundaryEnergy(HamiltonianTerm):
    """Line tension of the films as a lattice boundary energy.

    Parameters
    ----------
    lattice : Lattice
        Its stencil (``neighbour_order``) defines the pairs.
    coupling : float
        J, energy per unlike pair [energy unit; T is measured in the same unit]; > 0.
    """

    name = "boundary"

    def __init__(self, lattice: Lattice, coupling: float = 1.0) -> None:
        if not coupling > 0:
            raise ValueError(f"boundary_energy = {coupling!r} is not allowed: expected > 0")
        self.lattice = lattice
        self.coupling = float(coupling)

    def energy(self, state: PottsState, lattice: Lattice) -> float:
        labels = state.labels
        ordered_pairs = sum(
            int(np.count_nonzero(labels != np.roll(labels, (-dy, -dx), axis=(0, 1))))
            for dy, dx in lattice.stencil
        )
        return self.coupling * ordered_pairs / 2

    def parameters(self) -> tuple:
        return (self.lattice.stencil_offsets, self.coupling)

    def _kernel(self) -> Callable:
        return boundary_delta
