"""Geometry of a periodic vertex mesh in plain NumPy: edge vectors, areas, polygons, angles.

These are the readable reference versions; the step uses :func:`vertex.kernels.geometry`, and a
test checks they agree. Bubble polygons are unwrapped by walking each bubble's half-edge cycle and
adding the edges' image offsets (never a nearest-image rule), so a bubble wider than half the box
is handled exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mesh import Mesh

__all__ = [
    "Geometry",
    "face_first_half_edges",
    "half_edge_vectors",
    "face_areas",
    "bubble_polygons",
    "polygon_centroids",
    "bubble_sides",
    "vertex_angles",
    "total_film_length",
]


def edge_vectors(mesh: Mesh) -> np.ndarray:
    """Vector from tail to head of every edge, shape (E, 2) [length]."""
    tail = mesh.positions[mesh.edge_vertices[:, 0]]
    head = mesh.positions[mesh.edge_vertices[:, 1]] + mesh.edge_shift * mesh.box
    return head - tail


def half_edge_vectors(mesh: Mesh) -> np.ndarray:
    """Vector from tail to head of every half-edge, shape (2E, 2) [length]."""
    vec = edge_vectors(mesh)
    out = np.empty((2 * mesh.n_edges, 2))
    out[0::2] = vec
    out[1::2] = -vec
    return out


def face_first_half_edges(mesh: Mesh) -> np.ndarray:
    """One half-edge of each bubble (the lowest-numbered), shape (F,), int64.

    Raises
    ------
    ValueError
        When a bubble has no half-edge (it disappeared).
    """
    first = np.full(mesh.n_bubbles, -1, dtype=np.int64)
    order = np.arange(2 * mesh.n_edges - 1, -1, -1)
    first[mesh.half_edge_face[order]] = order  # later writes (lower h) win
    if np.any(first < 0):
        bad = int(np.flatnonzero(first < 0)[0])
        raise ValueError(f"bubble {bad} has no half-edge")
    return first


def _cycle_matrix(mesh: Mesh, face_first: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half-edges of each bubble in cycle order, padded with -1: shape (F, max_sides)."""
    sides = bubble_sides(mesh)
    width = int(sides.max())
    cycle = np.full((mesh.n_bubbles, width), -1, dtype=np.int64)
    current = face_first.copy()
    for k in range(width):
        active = k < sides
        cycle[active, k] = current[active]
        current[active] = mesh.half_edge_next[current[active]]
    return cycle, sides


def face_areas(mesh: Mesh, face_first: np.ndarray | None = None) -> np.ndarray:
    """Signed area of every bubble by the shoelace formula on its unwrapped cycle, shape (F,)."""
    return Geometry.from_mesh(mesh, face_first).areas


@dataclass(frozen=True)
class Geometry:
    """Derived geometry shared by all force terms, computed once per step.

    Attributes
    ----------
    edge_vectors : ndarray, shape (E, 2)
        Tail-to-head vectors [length].
    edge_lengths : ndarray, shape (E,)
        Edge lengths [length].
    areas : ndarray, shape (F,)
        Bubble areas, counter-clockwise positive [length^2].
    """

    edge_vectors: np.ndarray
    edge_lengths: np.ndarray
    areas: np.ndarray

    @classmethod
    def from_mesh(cls, mesh: Mesh, face_first: np.ndarray | None = None) -> Geometry:
        """Plain-NumPy geometry of ``mesh`` (the reference for the kernel)."""
        if face_first is None:
            face_first = face_first_half_edges(mesh)
        vec = edge_vectors(mesh)
        half = np.empty((2 * mesh.n_edges, 2))
        half[0::2] = vec
        half[1::2] = -vec
        cycle, _ = _cycle_matrix(mesh, face_first)
        valid = cycle >= 0
        d = np.where(valid[..., None], half[np.maximum(cycle, 0)], 0.0)
        # running unwrapped position of each tail relative to the cycle's first tail
        anchor = np.cumsum(d, axis=1) - d
        twice = anchor[..., 0] * d[..., 1] - anchor[..., 1] * d[..., 0]
        areas = 0.5 * twice.sum(axis=1)
        return cls(vec, np.hypot(vec[:, 0], vec[:, 1]), areas)


def bubble_sides(mesh: Mesh) -> np.ndarray:
    """Number of sides of every bubble, shape (F,)."""
    return np.bincount(mesh.half_edge_face, minlength=mesh.n_bubbles)


def bubble_polygons(mesh: Mesh, face_first: np.ndarray | None = None) -> list[np.ndarray]:
    """Each bubble's boundary unwrapped from its first tail's stored position, (n_k, 2) each."""
    if face_first is None:
        face_first = face_first_half_edges(mesh)
    half = half_edge_vectors(mesh)
    tails = mesh.half_edge_tail()
    cycle, sides = _cycle_matrix(mesh, face_first)
    polygons = []
    for f in range(mesh.n_bubbles):
        steps = half[cycle[f, : sides[f]]]
        start = mesh.positions[tails[face_first[f]]]
        polygons.append(start + np.cumsum(steps, axis=0) - steps)
    return polygons


def polygon_centroids(polygons: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Area-weighted centroids (F, 2) and signed areas (F,) of closed polygons."""
    centroids = np.empty((len(polygons), 2))
    areas = np.empty(len(polygons))
    for k, poly in enumerate(polygons):
        x, y = poly[:, 0], poly[:, 1]
        xn, yn = np.roll(x, -1), np.roll(y, -1)
        cross = x * yn - xn * y
        area = 0.5 * cross.sum()
        areas[k] = area
        centroids[k, 0] = ((x + xn) * cross).sum() / (6.0 * area)
        centroids[k, 1] = ((y + yn) * cross).sum() / (6.0 * area)
    return centroids, areas


def vertex_angles(mesh: Mesh) -> np.ndarray:
    """The three angles between consecutive edges at every vertex, shape (V, 3) [rad].

    Each row sums to 2 pi for a planar trivalent vertex.
    """
    half = half_edge_vectors(mesh)
    out = np.empty((mesh.n_vertices, 3))
    directions = np.arctan2(half[:, 1], half[:, 0])
    around = np.sort(directions[mesh.vertex_half_edges], axis=1)
    out[:, 0] = around[:, 1] - around[:, 0]
    out[:, 1] = around[:, 2] - around[:, 1]
    out[:, 2] = 2.0 * np.pi - (around[:, 2] - around[:, 0])
    return out


def total_film_length(mesh: Mesh) -> float:
    """Sum of all edge lengths [length]."""
    vec = edge_vectors(mesh)
    return float(np.hypot(vec[:, 0], vec[:, 1]).sum())


@dataclass
class Workspace:
    """Preallocated per-step arrays, so the hot path allocates nothing.

    Attributes
    ----------
    edge_vectors : ndarray, shape (E, 2)
    edge_lengths : ndarray, shape (E,)
    areas, pressure, face_gradient : ndarray, shape (F,)
        Bubble areas, pressures [gamma/sqrt(A)] and a scratch buffer of the gas term.
    half_edge_gradient : ndarray, shape (2E,)
        Scratch buffer of the gas term (|dA/dr| at each half-edge's head).
    force, velocity : ndarray, shape (V, 2)
    stiffness, mobility : ndarray, shape (V,)
        Gershgorin bound of the energy Hessian row and friction slope dv/dF at each vertex.
    found : ndarray of int64, shape (E,); predicted : ndarray, shape (E,)
        Output buffers of the short-edge scan.
    """

    edge_vectors: np.ndarray
    edge_lengths: np.ndarray
    areas: np.ndarray
    pressure: np.ndarray
    face_gradient: np.ndarray
    half_edge_gradient: np.ndarray
    force: np.ndarray
    velocity: np.ndarray
    stiffness: np.ndarray
    mobility: np.ndarray
    found: np.ndarray
    predicted: np.ndarray

    @classmethod
    def for_mesh(cls, mesh: Mesh) -> Workspace:
        """Arrays sized for ``mesh`` (pressures default to zero when no gas term runs)."""
        n_v, n_e, n_f = mesh.n_vertices, mesh.n_edges, mesh.n_bubbles
        return cls(
            np.zeros((n_e, 2)),
            np.zeros(n_e),
            np.zeros(n_f),
            np.zeros(n_f),
            np.zeros(n_f),
            np.zeros(2 * n_e),
            np.zeros((n_v, 2)),
            np.zeros((n_v, 2)),
            np.zeros(n_v),
            np.zeros(n_v),
            np.zeros(n_e, dtype=np.int64),
            np.zeros(n_e),
        )

    def nbytes(self) -> int:
        """Memory held [bytes]."""
        return sum(a.nbytes for a in vars(self).values())
