"""Acceptance 1: each term's delta kernel equals the change of its NumPy total energy."""

import numpy as np
import pytest
from numba import njit

from potts.lattice import RING, Lattice
from potts.state import PottsState
from potts.sweep import Sweep
from potts.terms import AreaConstraint, BoundaryEnergy, CentreOfMassDrive
from potts.terms.compose import SLOTS, composed_delta

from .foams import apply_copy_to_state


@njit(cache=True)
def compiled_delta(padded, centre, area, sum_x, sum_y, y, x, old, new, slots):
    """The composition exactly as the sweep compiles it (one specialisation per None pattern)."""
    return composed_delta(
        padded,
        centre,
        area,
        sum_x,
        sum_y,
        y,
        x,
        old,
        new,
        slots[0],
        slots[1],
        slots[2],
        slots[3],
    )


def _terms(lattice, state):
    target = state.area * 1.1 + 3.0  # away from the current areas: the area term is not flat
    return {
        "boundary": BoundaryEnergy(lattice, 1.3),
        "area": AreaConstraint(target, 0.7),
        "drive": CentreOfMassDrive(target, 0.37, lattice.nx),
    }


def _random_copies(state, lattice, rng, count):
    """Yield (y, x, old, new) for random boundary sites and unlike ring neighbours.

    A generator: each copy is drawn from the state as it is after the previous one was applied.
    """
    made = 0
    while made < count:
        site = state.boundary_sites[rng.integers(state.n_boundary)]
        y, x = divmod(int(site), lattice.nx)
        dy, dx = RING[rng.integers(8)]
        old = int(state.labels[y, x])
        new = int(state.labels[(y + dy) % lattice.ny, (x + dx) % lattice.nx])
        if new != old and state.area[old] > 1:
            made += 1
            yield y, x, old, new


@pytest.mark.parametrize(
    "names", [("boundary",), ("area",), ("drive",), ("boundary", "area", "drive")]
)
@pytest.mark.parametrize("order", [2, 4])
def test_kernel_delta_equals_energy_difference(random_foam, names, order):
    lattice = Lattice(*random_foam.shape, order)
    state = PottsState.from_labels(random_foam, lattice)
    # Roughen the boundaries first (hot, all terms) so that copies of every kind occur.
    warm = Sweep(lattice, list(_terms(lattice, state).values()), temperature=4.0)
    warm.run(state, np.random.default_rng(1), duration=20.0)
    terms = [_terms(lattice, state)[name] for name in names]
    rng = np.random.default_rng(2)
    worst = 0.0
    for y, x, old, new in _random_copies(state, lattice, rng, 300):
        slots = tuple(
            next((t.parameters() for t in terms if t.name == slot), None) for slot in SLOTS
        )
        centre = lattice.padded_index(y, x)
        args = (state.padded_labels, centre, state.area, state.sum_x, state.sum_y)
        kernel = compiled_delta(*args, y, x, old, new, slots)
        reference = composed_delta(*args, y, x, old, new, *slots)  # the plain-Python twin
        assert kernel == pytest.approx(reference, rel=1e-12, abs=1e-12)
        before = sum(term.energy(state, lattice) for term in terms)
        apply_copy_to_state(state, lattice, y, x, old, new)
        after = sum(term.energy(state, lattice) for term in terms)
        worst = max(worst, abs(kernel - (after - before)) / (1.0 + abs(after - before)))
    assert worst < 1e-9
    assert state.consistency_errors(lattice) == []


def test_area_delta_matches_pressure_rule(random_foam):
    # dH for moving one pixel from s to s' is P_s - P_s' + 2 lambda to first order.
    lattice = Lattice(*random_foam.shape, 4)
    state = PottsState.from_labels(random_foam, lattice)
    term = AreaConstraint(state.area + 5.0, 2.0)
    pressure = term.pressures(state)
    kernel = term.delta_kernel()
    value = kernel(
        state.padded_labels,
        lattice.padded_index(0, 0),
        state.area,
        state.sum_x,
        state.sum_y,
        0,
        0,
        1,
        2,
        term.parameters(),
    )
    assert value == pytest.approx(pressure[1] - pressure[2] + 2 * 2.0)
