"""Stencils, the padded layout and its offsets, the flat-boundary tension table, bad orders."""

import numpy as np
import pytest

from potts.lattice import HALO, RING, Lattice, flat_line_tension, neighbour_stencil, pad_labels
from potts.visit import site_row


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


@pytest.mark.parametrize("order", [1, 4, 6])
def test_padded_offsets_reach_the_periodic_neighbours(order):
    # Every neighbour read through the padded labels is the periodic neighbour, at every site
    # (corners and edges included, where the border holds images of the opposite side).
    lattice = Lattice(9, 11, order)
    labels = np.arange(99, dtype=np.int32).reshape(9, 11)  # every site its own label
    padded = pad_labels(labels)
    assert padded.size == (9 + 2 * HALO) * lattice.padded_width
    for y in range(9):
        for x in range(11):
            centre = lattice.padded_index(y, x)
            assert padded[centre] == labels[y, x]
            for (dy, dx), offset in zip(lattice.stencil, lattice.stencil_offsets, strict=True):
                assert padded[centre + offset] == labels[(y + dy) % 9, (x + dx) % 11]
            for (dy, dx), offset in zip(RING, lattice.ring_offsets, strict=True):
                assert padded[centre + offset] == labels[(y + dy) % 9, (x + dx) % 11]


@pytest.mark.parametrize(
    ("ny", "nx"), [(8, 8), (9, 11), (130, 258), (4096, 4096), (8, 2**28 - 1), (2**27 + 1, 15)]
)
def test_site_row_is_the_integer_division(ny, nx):
    # The sweep's division-free row; checked on every site of small lattices and on the sites
    # next to each row start (where a rounding error would show) of the largest allowed ones.
    inverse_nx = 1.0 / nx
    row = site_row.py_func
    if ny * nx <= 40_000:
        sites = np.arange(ny * nx)
    else:
        starts = np.linspace(0, ny - 1, 2000).astype(np.int64) * nx
        sites = np.concatenate([starts, starts + 1, starts + nx - 1, [ny * nx - 1]])
    expected = sites // nx
    assert all(
        row(int(site), inverse_nx) == value for site, value in zip(sites, expected, strict=True)
    )
    compiled = np.array([site_row(int(site), inverse_nx) for site in sites[:50]])
    assert np.array_equal(compiled, expected[:50])
