"""Plate friction: the velocity of a vertex from the net force on it (eqs Fv and eq_num).

The system S_i (vertex i plus the halves of its three edges) moves rigidly at v_i = |v_i| u along
the force, u = F_i / |F_i|. The films drag on the plates over the length they sweep,
S = sum_j |0.5 r_ij x u|, with a force k S |v|^exponent, so the force balance gives

.. math:: |v_i| = \\left( \\frac{|F_i|}{k\\, S_{\\mathrm{eff}}} \\right)^{1/\\beta},
          \\qquad S_{\\mathrm{eff}} = \\max(S, \\ell_{\\min})

(beta = 2/3 gives the paper's v = F |F|^2 (k S)^(-3/2); beta = 1 is linear friction, computed by a
separate kernel that never evaluates a power).

Regularisation of S -> 0: when all three edges are parallel to F they sweep no plate area and the
formula would give an infinite velocity. Physically the vertex is itself a Plateau border of width
~epsilon touching the plates, which sweeps the plates whatever its direction, so the dissipating
length never falls below ~epsilon: ``min_length`` (``effects.friction.min_length``, default 0.05
sqrt(A), the default epsilon) is that floor. A regular vertex (S ~ 0.5 sqrt(A)) is unaffected.

The mobility returned with the velocity is the friction law's local slope along F,
mu = d|v|/d|F| = (1/beta) |v| / |F| (= 1 / (k S) when linear): the time-step rule needs it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .geometry import Workspace
from .mesh import Mesh

__all__ = ["PlateFriction", "friction_length"]


def friction_length(
    force: np.ndarray, half_edge_vectors: np.ndarray, vertex_half_edges: np.ndarray
) -> np.ndarray:
    """S = sum_j |0.5 r_ij x u| for every vertex, u = F / |F|, shape (V,) [length].

    Vertices with zero force get the length swept along x.
    """
    norm = np.linalg.norm(force, axis=1)
    unit = np.where(norm[:, None] > 0, force / np.where(norm > 0, norm, 1.0)[:, None], [1.0, 0.0])
    edges = half_edge_vectors[vertex_half_edges]  # (V, 3, 2)
    cross = edges[..., 0] * unit[:, None, 1] - edges[..., 1] * unit[:, None, 0]
    return 0.5 * np.abs(cross).sum(axis=1)


@dataclass(frozen=True)
class PlateFriction:
    """Friction of the films on the plates, force k S |v|^exponent.

    Parameters
    ----------
    exponent : float
        beta in (0, 1]: 2/3 in the paper (Landau-Levich), 1 for linear friction.
    coefficient : float
        k in reduced units (1 when the velocity unit is built from k, see :mod:`vertex.units`).
    min_length : float
        Floor of S [sqrt(A)], > 0.
    """

    exponent: float = 2.0 / 3.0
    coefficient: float = 1.0
    min_length: float = 0.05

    def __post_init__(self) -> None:
        if not 0 < self.exponent <= 1:
            raise ValueError(f"exponent = {self.exponent!r} is not allowed: must be in (0, 1]")
        if not self.coefficient > 0:
            raise ValueError(f"coefficient = {self.coefficient!r} is not allowed: must be > 0")
        if not self.min_length > 0:
            raise ValueError(f"min_length = {self.min_length!r} is not allowed: must be > 0")

    @property
    def is_linear(self) -> bool:
        return self.exponent == 1.0

    def velocity(
        self, force: np.ndarray, half_edge_vectors: np.ndarray, vertex_half_edges: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Plain-NumPy velocities (V, 2) [U] and mobilities (V,) [U / (gamma h)]."""
        length = np.maximum(
            friction_length(force, half_edge_vectors, vertex_half_edges), self.min_length
        )
        norm = np.linalg.norm(force, axis=1)
        if self.is_linear:
            mobility = 1.0 / (self.coefficient * length)
            return force * mobility[:, None], mobility
        speed = (norm / (self.coefficient * length)) ** (1.0 / self.exponent)
        safe = np.where(norm > 0, norm, 1.0)
        velocity = force * (speed / safe)[:, None]
        mobility = np.where(norm > 0, speed / (self.exponent * safe), 0.0)
        return velocity, mobility

    def apply(self, mesh: Mesh, work: Workspace) -> None:
        """Fill ``work.velocity`` and ``work.mobility`` from ``work.force`` (numba)."""
        if self.is_linear:
            kernels.linear_friction(
                work.force,
                work.edge_vectors,
                mesh.vertex_half_edges,
                self.coefficient,
                self.min_length,
                work.velocity,
                work.mobility,
            )
        else:
            kernels.power_friction(
                work.force,
                work.edge_vectors,
                mesh.vertex_half_edges,
                self.coefficient,
                self.exponent,
                self.min_length,
                work.velocity,
                work.mobility,
            )
