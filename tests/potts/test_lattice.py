"""Stencils: neighbour counts, symmetry, the flat-boundary tension table, bad orders."""

import numpy as np
import pytest

from potts.lattice import Lattice, flat_line_tension, neighbour_stencil


@pytest.mark.parametrize(("order", "count"), [(1, 4), (2, 8), (3, 12), (4, 20), (5, 24), (6, 28)])
def test_stencil_sizes_and_symmetry(order, count):
    stencil = neighbour_stencil(order)
    assert stencil.shape == (count, 2)
    as_set = {tuple(o) for o in stencil}
    assert as_set == {(-dy, -dx) for dy, dx in as_set}  # j in N(i) <=> i in N(j)


@pytest.mark.parametrize(
    ("order", "along_axis", "diagonal"),
    [
        (1, 1, 1.414),
        (2, 3, 2.828),
        (3, 5, 5.657),
        (4, 11, 11.314),
        (5, 15, 14.142),
        (6, 18, 18.385),
    ],
)
def test_flat_boundary_tension_matches_physics_notes(order, along_axis, diagonal):
    # Diagonal boundary: energy per unit length along the 45 degree line.
    assert flat_line_tension(order, 0.0) == pytest.approx(along_axis, abs=1e-9)
    assert flat_line_tension(order, np.pi / 4) == pytest.approx(diagonal, abs=1e-3)


@pytest.mark.parametrize("order", [0, 7, 2.5, True])
def test_bad_order_names_the_parameter(order):
    with pytest.raises(ValueError, match="neighbour_order"):
        Lattice(16, 16, order)


def test_wrap_tables_are_the_periodic_modulo():
    lattice = Lattice(9, 11, 6)
    for dy in range(-3, 4):
        assert all(lattice.wrap_y[y + dy + 3] == (y + dy) % 9 for y in range(9))
    for dx in range(-3, 4):
        assert all(lattice.wrap_x[x + dx + 3] == (x + dx) % 11 for x in range(11))


def test_lattice_too_small_is_refused():
    with pytest.raises(ValueError, match="nx"):
        Lattice(16, 5)
