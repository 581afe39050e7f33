"""Force terms of the vertex model: line tension and ideal-gas pressure.

Each term is its own object with the same interface:

- ``energy(mesh, geom)``: its energy, plain NumPy [gamma h sqrt(A)];
- ``gradient(mesh, geom)``: dE/dr, plain NumPy, shape (V, 2) [gamma h] (force = -gradient);
- ``stiffness(mesh, geom)``: Gershgorin bound of its Hessian's block rows, shape (V,)
  [gamma h / sqrt(A)], used by the time-step rule (see :mod:`vertex.integrate`);
- ``accumulate(mesh, face_first, work)``: the numba hot path, adding its force and stiffness
  into the workspace.

The integrator only ever calls the terms it was given, so an effect absent from the scene is never
evaluated. Units are reduced (length sqrt(A), force gamma h): see :mod:`vertex.units`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from . import kernels
from .geometry import Geometry, Workspace
from .mesh import Mesh

__all__ = ["ForceTerm", "LineTension", "GasPressure", "total_energy", "total_force"]


class ForceTerm(Protocol):
    """What the integrator needs from a force term."""

    def energy(self, mesh: Mesh, geom: Geometry) -> float: ...

    def gradient(self, mesh: Mesh, geom: Geometry) -> np.ndarray: ...

    def stiffness(self, mesh: Mesh, geom: Geometry) -> np.ndarray: ...

    def accumulate(self, mesh: Mesh, work: Workspace) -> None: ...


def _scatter(mesh: Mesh, tail_term: np.ndarray, head_term: np.ndarray) -> np.ndarray:
    out = np.zeros((mesh.n_vertices,) + tail_term.shape[1:])
    np.add.at(out, mesh.edge_vertices[:, 0], tail_term)
    np.add.at(out, mesh.edge_vertices[:, 1], head_term)
    return out


@dataclass(frozen=True)
class LineTension:
    """Film line tension: E = line_tension * total film length.

    The force on vertex i is ``-line_tension * sum_j r_ij / |r_ij|`` (r_ij = r_i - r_j): it pulls
    i towards its neighbours (eq Ft read with that sign). The paper's coefficient is gamma h (not
    2 gamma h), which is the force unit, so ``line_tension = 1`` reproduces the paper.

    Parameters
    ----------
    line_tension : float
        [gamma h], > 0.
    """

    line_tension: float = 1.0

    def __post_init__(self) -> None:
        if not self.line_tension > 0:
            raise ValueError(f"line_tension = {self.line_tension!r} is not allowed: must be > 0")

    def energy(self, mesh: Mesh, geom: Geometry) -> float:
        return float(self.line_tension * geom.edge_lengths.sum())

    def gradient(self, mesh: Mesh, geom: Geometry) -> np.ndarray:
        unit = geom.edge_vectors / geom.edge_lengths[:, None]
        return _scatter(mesh, -self.line_tension * unit, self.line_tension * unit)

    def stiffness(self, mesh: Mesh, geom: Geometry) -> np.ndarray:
        bound = 2.0 * self.line_tension / geom.edge_lengths
        return _scatter(mesh, bound, bound)

    def accumulate(self, mesh: Mesh, work: Workspace) -> None:
        kernels.tension(
            work.edge_vectors,
            work.edge_lengths,
            mesh.edge_vertices,
            self.line_tension,
            work.force,
            work.stiffness,
        )


@dataclass(frozen=True)
class GasPressure:
    """Ideal-gas bubbles: E = -gas_modulus * sum_k A_k0 ln A_k, pressure P_k = gas_modulus A_k0/A_k.

    ``gas_modulus`` is h P0 sqrt(A) / (gamma h) = P0 sqrt(A) / gamma: the reference pressure in
    units of gamma / sqrt(A). The force on a vertex is sum_k P_k dA_k/dr (eqs Fp, PdeV): each
    half-edge a -> b of bubble k adds 0.5 P_k (d_y, -d_x) to both a and b.

    Parameters
    ----------
    gas_modulus : float
        Reduced reference pressure [gamma / sqrt(A)], > 0.
    """

    gas_modulus: float

    def __post_init__(self) -> None:
        if not self.gas_modulus > 0:
            raise ValueError(f"gas_modulus = {self.gas_modulus!r} is not allowed: must be > 0")

    def pressures(self, mesh: Mesh, geom: Geometry) -> np.ndarray:
        """Bubble pressures P_k, shape (F,) [gamma / sqrt(A)]."""
        return self.gas_modulus * mesh.target_area / geom.areas

    def energy(self, mesh: Mesh, geom: Geometry) -> float:
        if np.any(geom.areas <= 0):
            raise ValueError("a bubble has non-positive area: the gas energy is undefined")
        return float(-self.gas_modulus * np.sum(mesh.target_area * np.log(geom.areas)))

    def _jump_and_perp(self, mesh: Mesh, geom: Geometry) -> tuple[np.ndarray, np.ndarray]:
        pressure = self.pressures(mesh, geom)
        jump = pressure[mesh.half_edge_face[0::2]] - pressure[mesh.half_edge_face[1::2]]
        perp = np.column_stack([geom.edge_vectors[:, 1], -geom.edge_vectors[:, 0]])
        return jump, perp

    def gradient(self, mesh: Mesh, geom: Geometry) -> np.ndarray:
        jump, perp = self._jump_and_perp(mesh, geom)
        force_each = 0.5 * jump[:, None] * perp
        return -_scatter(mesh, force_each, force_each)

    def stiffness(self, mesh: Mesh, geom: Geometry) -> np.ndarray:
        jump, _ = self._jump_and_perp(mesh, geom)
        coupling = 0.5 * np.abs(jump)
        out = _scatter(mesh, coupling, coupling)
        half = np.empty((2 * mesh.n_edges, 2))
        half[0::2] = geom.edge_vectors
        half[1::2] = -geom.edge_vectors
        grad = 0.5 * np.linalg.norm(half + half[mesh.half_edge_next], axis=1)
        face = mesh.half_edge_face
        face_sum = np.bincount(face, weights=grad, minlength=mesh.n_bubbles)
        pressure = self.pressures(mesh, geom)
        heads = np.empty(2 * mesh.n_edges, dtype=np.int64)
        heads[0::2] = mesh.edge_vertices[:, 1]
        heads[1::2] = mesh.edge_vertices[:, 0]
        rank_one = pressure[face] / geom.areas[face] * grad * face_sum[face]
        return out + np.bincount(heads, weights=rank_one, minlength=mesh.n_vertices)

    def accumulate(self, mesh: Mesh, work: Workspace) -> None:
        kernels.gas_pressure(
            work.edge_vectors,
            mesh.edge_vertices,
            mesh.half_edge_face,
            mesh.half_edge_next,
            work.areas,
            mesh.target_area,
            self.gas_modulus,
            work.pressure,
            work.face_gradient,
            work.half_edge_gradient,
            work.force,
            work.stiffness,
        )


def total_energy(terms: tuple[ForceTerm, ...], mesh: Mesh, geom: Geometry | None = None) -> float:
    """Sum of the terms' energies [gamma h sqrt(A)]."""
    geom = Geometry.from_mesh(mesh) if geom is None else geom
    return float(sum(term.energy(mesh, geom) for term in terms))


def total_force(
    terms: tuple[ForceTerm, ...], mesh: Mesh, geom: Geometry | None = None
) -> np.ndarray:
    """Minus the summed gradient of the terms, shape (V, 2) [gamma h] (plain NumPy)."""
    geom = Geometry.from_mesh(mesh) if geom is None else geom
    out = np.zeros((mesh.n_vertices, 2))
    for term in terms:
        out -= term.gradient(mesh, geom)
    return out
