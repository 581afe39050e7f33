"""The state layout of issue 13: the same chain as before, in fewer bytes per site."""

import hashlib

import numpy as np
import pytest

from potts.lattice import HALO, Lattice
from potts.state import PottsState
from potts.sweep import Sweep
from potts.terms import AreaConstraint, BoundaryEnergy, CentreOfMassDrive


def _brick_foam(ny, nx, side=10):
    """ny x nx labels of side x side bricks, alternate rows shifted by half a brick."""
    yy, xx = np.mgrid[0:ny, 0:nx]
    row = yy // side
    column = ((xx + (row % 2) * (side // 2)) // side) % (nx // side)
    return (row * (nx // side) + column).astype(np.int32)


# Fingerprints of the chain of commit ec7f731 (before the labels became a view of their padded
# copy and the copy counted perimeters in registers), 60 x 90 brick foam, boundary + area + drive,
# T = 1, seed 7, 50 MCS: (order, tile_size) -> (attempts, copies, first 16 hex digits of the
# sha256 of every cache). The same stream must give the same states bit for bit.
CHAIN_OF_EC7F731 = {
    (4, 0): (111507, 3941, "ec993eb22e97a963"),
    (2, 0): (119224, 6703, "15e13bafb9637ca3"),
    (2, 30): (119678, 6710, "06f298845a0c7ec5"),
}


@pytest.mark.parametrize(("order", "tile_size"), sorted(CHAIN_OF_EC7F731))
def test_the_chain_is_bit_identical_to_the_one_before_the_layout_change(order, tile_size):
    lattice = Lattice(60, 90, order, tile_size)
    state = PottsState.from_labels(_brick_foam(60, 90), lattice)
    target = state.area.astype(float)
    terms = [
        BoundaryEnergy(lattice, 1.0),
        AreaConstraint(target, 1.0),
        CentreOfMassDrive(target, 0.05, 90),
    ]
    counts = Sweep(lattice, terms, 1.0).run(state, np.random.default_rng(7), 50.0)
    digest = hashlib.sha256()
    for name in ("labels", "area", "perimeter", "sum_x", "sum_y", "unlike_count",
                 "boundary_sites", "position_in_set", "tile_count"):  # fmt: skip
        digest.update(np.ascontiguousarray(getattr(state, name)).tobytes())
    assert (*counts, digest.hexdigest()[:16]) == CHAIN_OF_EC7F731[(order, tile_size)]
    assert state.consistency_errors(lattice) == []


def test_labels_are_the_interior_of_the_padded_copy_and_follow_every_copy():
    lattice = Lattice(40, 50, 2)
    state = PottsState.from_labels(_brick_foam(40, 50), lattice)
    assert np.shares_memory(state.labels, state.padded_labels)
    padded = state.padded_labels.reshape(40 + 2 * HALO, 50 + 2 * HALO)
    target = state.area.astype(float)
    sweep = Sweep(lattice, [BoundaryEnergy(lattice), AreaConstraint(target)], 1.0)
    _, copies = sweep.run(state, np.random.default_rng(3), 5.0)
    assert copies > 100
    assert np.array_equal(state.labels, padded[HALO:-HALO, HALO:-HALO])
    assert np.array_equal(state.padded_labels, np.pad(state.labels, HALO, "wrap").ravel())
    # A copy of the state and a rebuild from its labels have their own buffers, same layout.
    twin = state.copy()
    assert not np.shares_memory(twin.labels, state.labels)
    assert np.shares_memory(twin.labels, twin.padded_labels)


@pytest.mark.parametrize("tile_size", [0, 64])
def test_the_state_holds_fewer_than_16_bytes_per_site(tile_size):
    # Issue 13: padded labels 4 (1 + 6/256)^2, unlike count 1, boundary set 4, positions 4,
    # per-bubble caches 4 x 8 bytes per 100-pixel bubble: 13.6 bytes per site at 256^2.
    lattice = Lattice(256, 256, 4, tile_size)
    state = PottsState.from_labels(_brick_foam(256, 256), lattice)
    per_site = state.memory_bytes() / lattice.n_sites
    expected = 4 * (1 + 2 * HALO / 256) ** 2 + 1 + 4 + 4 + 4 * 8 * state.n_bubbles / 256**2
    assert per_site == pytest.approx(expected, rel=1e-3)
    assert per_site < 16
