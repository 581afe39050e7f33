"""Relaxation to equilibrium: hexagonal (acceptance 1), Voronoi pressures (2), L held fixed."""

import numpy as np

from vertex import GasPressure, LineTension, T1Settings, relax, relax_with_line_fixed
from vertex.flow import walk_line
from vertex.forces import total_force
from vertex.geometry import Geometry, bubble_sides, face_first_half_edges, vertex_angles

from .conftest import honeycomb, perturbed, voronoi_foam

TERMS = (LineTension(1.0), GasPressure(100.0))


def test_relaxed_hexagonal_foam():
    # Acceptance 1, from a randomly perturbed honeycomb (the perfect one is trivially balanced).
    mesh = perturbed(honeycomb(6, 4), 0.05, seed=3)
    report = relax(mesh, face_first_half_edges(mesh), TERMS, tolerance=1e-9)
    assert report.converged
    residual = np.linalg.norm(total_force(TERMS, mesh), axis=1).max()
    assert residual < 1e-8
    pressures = TERMS[1].pressures(mesh, Geometry.from_mesh(mesh))
    assert np.ptp(pressures) < 1e-8 * pressures.mean()
    angles = np.rad2deg(vertex_angles(mesh))
    assert np.max(np.abs(angles - 120.0)) < 1e-6


def test_voronoi_pressure_falls_with_number_of_sides():
    # Acceptance 2. Measured (80 bubbles, seed 7, 15 T1s while relaxing): mean P - <P> per side
    # number is +0.235 (n=5), -0.004 (n=6), -0.230 (n=7), -0.432 (n=8) gamma/sqrt(A).
    # So n < 6 bubbles have the HIGHER pressure, as Laplace's and von Neumann's laws require;
    # the paper's sentence "the pressure inside bubbles with n > 6 is larger" is the wrong way
    # round for this model.
    mesh = voronoi_foam(80, seed=7)
    report = relax(mesh, face_first_half_edges(mesh), TERMS, tolerance=1e-8, t1=T1Settings())
    assert report.converged
    pressures = TERMS[1].pressures(mesh, Geometry.from_mesh(mesh))
    sides = bubble_sides(mesh)
    mean = pressures.mean()
    assert np.all(pressures[sides < 6] > mean)
    assert np.all(pressures[sides > 6] < mean)
    by_sides = [pressures[sides == n].mean() for n in sorted(set(sides))]
    assert np.all(np.diff(by_sides) < 0)


def test_relax_with_line_fixed_keeps_line_and_balances_the_rest():
    mesh = perturbed(honeycomb(8, 4), 0.05, seed=2)
    line = walk_line(mesh, 4.0)
    held = mesh.positions[line].copy()
    report = relax_with_line_fixed(mesh, face_first_half_edges(mesh), TERMS, line, 1e-9)
    assert report.converged
    assert np.array_equal(mesh.positions[line], held)
    free = np.setdiff1d(np.arange(mesh.n_vertices), line)
    force = np.linalg.norm(total_force(TERMS, mesh), axis=1)
    assert force[free].max() < 1e-8
    assert force[line].max() > 1e-4  # L carries the imbalance of the perturbation
