"""Forces are minus the gradient of E; the numba kernels equal the NumPy terms."""

import numpy as np
import pytest

from vertex import kernels
from vertex.forces import GasPressure, LineTension, total_energy, total_force
from vertex.geometry import Geometry, Workspace, face_first_half_edges
from vertex.integrate import T1Settings, relax

from .conftest import honeycomb, perturbed, voronoi_foam

TERMS = (LineTension(1.0), GasPressure(100.0))


def _finite_difference_force(terms, mesh, step=1e-6):
    out = np.zeros((mesh.n_vertices, 2))
    for i in range(mesh.n_vertices):
        for c in range(2):
            probe = mesh.copy()
            probe.positions[i, c] += step
            plus = total_energy(terms, probe)
            probe.positions[i, c] -= 2 * step
            out[i, c] = -(plus - total_energy(terms, probe)) / (2 * step)
    return out


def test_forces_are_minus_the_energy_gradient():
    # Acceptance 3: E = gamma h L_total - h P0 sum A_k0 ln A_k, disordered foam off equilibrium.
    mesh = perturbed(voronoi_foam(12, seed=3), 0.05, seed=4)
    mesh.target_area[:] = np.linspace(0.8, 1.3, mesh.n_bubbles)
    for terms in (TERMS[:1], TERMS[1:], TERMS):
        force = total_force(terms, mesh)
        reference = _finite_difference_force(terms, mesh)
        assert np.max(np.abs(force - reference)) < 1e-6 * np.max(np.abs(force))


def test_kernels_equal_numpy_terms():
    mesh = perturbed(voronoi_foam(20, seed=5), 0.05, seed=6)
    face_first = face_first_half_edges(mesh)
    work = Workspace.for_mesh(mesh)
    kernels.geometry(
        mesh.positions,
        mesh.edge_vertices,
        mesh.edge_shift,
        mesh.box,
        face_first,
        mesh.half_edge_next,
        work.edge_vectors,
        work.edge_lengths,
        work.areas,
    )
    geom = Geometry.from_mesh(mesh, face_first)
    assert np.max(np.abs(work.areas - geom.areas)) < 1e-13
    for term in TERMS:
        term.accumulate(mesh, work)
    force = total_force(TERMS, mesh, geom)
    stiffness = sum(term.stiffness(mesh, geom) for term in TERMS)
    assert np.max(np.abs(work.force - force)) < 1e-12 * np.max(np.abs(force))
    assert np.max(np.abs(work.stiffness - stiffness)) < 1e-12 * np.max(stiffness)


def test_areas_tile_the_box_with_bubbles_wider_than_half_of_it():
    # A 2 x 2 honeycomb: every bubble spans half the box, so nearest-image unwrapping would fail.
    mesh = perturbed(honeycomb(2, 2), 0.05, seed=1)
    areas = Geometry.from_mesh(mesh).areas
    assert np.all(areas > 0)
    assert abs(areas.sum() - mesh.box.prod()) < 1e-12 * mesh.box.prod()


def _stretched(mesh, factors):
    """A copy with positions and box scaled by ``factors`` (x, y): an affine deformation."""
    out = mesh.copy()
    out.positions = out.positions * np.asarray(factors)
    out.box = out.box * np.asarray(factors)
    return out


def _box_pressures(terms, mesh, step=1e-6):
    """-dE/d|box| under isotropic, x-only and y-only affine stretches (central differences)."""
    area = mesh.box.prod()
    out = []
    for direction in ((1.0, 1.0), (1.0, 0.0), (0.0, 1.0)):
        up = _stretched(mesh, 1.0 + step * np.array(direction))
        down = _stretched(mesh, 1.0 - step * np.array(direction))
        d_area = up.box.prod() - down.box.prod()
        out.append(-(total_energy(terms, up) - total_energy(terms, down)) / d_area)
    assert area > 0
    return np.array(out)


def test_hexagon_edge_and_virial():
    """physics-notes section 4: edge sqrt(2A/(3 sqrt 3)) = 0.62040; the 2D virial relation.

    The virial: sum_k (P_k - P_ext) A_k = L_total / 2 (line tension 1), P_ext the pressure the
    box must exert to hold the foam. P_ext is measured independently of the pressures P_k, as
    -dE/d|box| under an affine dilation (central difference, error ~ step^2 ~ 1e-12 relative;
    rounding of E ~ 1e-16 E / 1e-6 gives 1e-10 of E / |box|, hence the 1e-7 tolerance). At
    mechanical equilibrium the non-affine relaxation adds nothing at first order, so it is the
    box pressure. The honeycomb's hexagonal symmetry also makes its stress isotropic: a stretch
    along x or along y alone costs the same energy per unit of box area.
    """
    mesh = honeycomb(4, 4)
    geom = Geometry.from_mesh(mesh)
    assert np.allclose(geom.edge_lengths, 0.6204032394, atol=1e-9)
    assert abs(geom.edge_lengths.sum() / mesh.n_bubbles - 1.86121) < 1e-5
    relaxed = voronoi_foam(30, seed=2)
    report = relax(relaxed, face_first_half_edges(relaxed), TERMS, 1e-8, t1=T1Settings())
    assert report.converged
    for foam in (mesh, relaxed):
        geom = Geometry.from_mesh(foam)
        pressures = TERMS[1].pressures(foam, geom)
        isotropic, along_x, along_y = _box_pressures(TERMS, foam)
        virial = np.sum((pressures - isotropic) * geom.areas)
        half_length = 0.5 * TERMS[0].line_tension * geom.edge_lengths.sum()
        assert virial == pytest.approx(half_length, rel=1e-7)
    # Honeycomb: isotropic stress, P_ext = P0 - L_total / (2 |box|) exactly (all P_k = P0).
    isotropic, along_x, along_y = _box_pressures(TERMS, mesh)
    assert along_x == pytest.approx(along_y, rel=1e-7)
    expected = TERMS[1].gas_modulus - Geometry.from_mesh(mesh).edge_lengths.sum() / (
        2 * mesh.box.prod()
    )
    assert isotropic == pytest.approx(expected, rel=1e-7)
