"""Cellular Potts model (CPM) of a 2D foam on a periodic square lattice.

Design
------
``lattice``
    :class:`Lattice`: shape, the boundary-energy stencil of order 1..6 (4, 8, 12, 20, 24, 28
    neighbours; default 4) and wrap tables that replace modulos in the kernels.
``state``
    :class:`PottsState`: plain arrays (labels; per-bubble area, perimeter, unwrapped centroid
    sums; per-site unlike-neighbour counts; the boundary-site set with its index map for O(1)
    insert/remove/sample), the time in MCS and the saved RNG state. ``from_labels`` builds every
    cache; ``consistency_errors`` rebuilds and compares (the tests' check of the incremental
    bookkeeping). The reference image of a bubble is its current centroid.
``terms``
    One file per Hamiltonian term, each a NumPy ``energy(state, lattice)`` (the reference) and an
    ``@njit`` delta kernel for a copy into one site: ``boundary`` (J per unlike pair over the
    stencil: the line tension), ``area`` (lambda (a - A)^2: the compressibility, P = -2 lambda
    (a - A)), ``drive`` (centre-of-mass force f A_s along x: the pressure-gradient analogue).
    ``terms.compose`` gives each term a slot; an empty slot is compiled out.
``sweep``
    :class:`Sweep`, the one Metropolis kernel: target from the boundary set (time += 1/B, so one
    MCS = N random-site attempts), source among the 8 nearest sites, composed dH, min(1,
    exp(-dH/T)) (T = 0: accept iff dH <= 0), the local connectivity test, incremental updates.
    ``compiled=False`` runs the identical loop as plain Python: the reference the tests compare
    bit for bit, and the benchmark's baseline.
``model``
    :class:`PottsModel` drives sweeps MCS by MCS, steers the drive amplitude so that the mean
    small-bubble velocity is v0 (PI feedback), and samples observables named as in the vertex
    model (``lb_x``, ``lb_vx``, ``mean_foam_vx``, ``lb_sides``, neighbour changes, pressures,
    boundary energy, area statistics). ``checkpoint``/``restore`` resume bit-identically.
``observables``
    Contacts between bubbles, periodic-aware connected pieces, bubble shapes.

``channel``, ``inlet``
    The channel mode (``PottsParameters.channel``; Sanyal & Glazier's set-up): side and back
    walls of one frozen label (``terms.wall``: J_w per bubble-wall pair, +inf for any copy that
    would move a wall), an outlet medium without area constraint, bubbles nucleated at the
    back wall every ``nucleation_period`` MCS (the injection drives the flux: A_n / period =
    v0 W) and removed when they reach the outlet; an exact integer ledger of the sites, bubble
    identities for reused label slots, the flow measured in the middle of the channel.

Units: lengths in pixels, time in MCS, energies in units of the boundary energy J (T too).
``potts`` imports neither ``vertex`` nor ``compare``: it takes a labels array and numbers.
"""

from .channel import ChannelParameters, add_walls, channel_layout
from .lattice import Lattice, neighbour_stencil
from .model import NeighbourChange, PottsModel, PottsParameters
from .state import PottsState
from .sweep import Sweep
from .terms import (
    AreaConstraint,
    BoundaryEnergy,
    CentreOfMassDrive,
    HamiltonianTerm,
    WallEnergy,
)

__all__ = [
    "AreaConstraint",
    "BoundaryEnergy",
    "CentreOfMassDrive",
    "ChannelParameters",
    "HamiltonianTerm",
    "Lattice",
    "NeighbourChange",
    "PottsModel",
    "PottsParameters",
    "PottsState",
    "Sweep",
    "WallEnergy",
    "add_walls",
    "channel_layout",
    "neighbour_stencil",
]
