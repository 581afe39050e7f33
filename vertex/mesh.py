"""The vertex model's state: a trivalent periodic network stored as plain arrays.

Conventions (the same as the model-neutral foam builder's, restated here because ``vertex`` never
imports ``compare``):

- Edge ``e`` joins tail ``edge_vertices[e, 0]`` to head ``edge_vertices[e, 1]``; the head is seen
  from the tail at ``positions[head] + edge_shift[e] * box`` (integer image offsets, no
  nearest-image rule, so a bubble may span more than half the box).
- Half-edge ``2e`` runs tail -> head, ``2e + 1`` head -> tail; the twin of ``h`` is ``h ^ 1``.
- ``half_edge_face[h]`` is the bubble on the left of ``h``; ``half_edge_next[h]`` is the next
  half-edge counter-clockwise around it, so every bubble has positive signed area.
- ``vertex_half_edges[v]`` lists the three half-edges whose tail is ``v``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Mesh"]


@dataclass
class Mesh:
    """Positions, connectivity and reference areas of a periodic vertex-model foam.

    Attributes
    ----------
    box : ndarray, shape (2,)
        Box lengths [length].
    positions : ndarray, shape (V, 2)
        Vertex positions [length]; not necessarily wrapped into the box.
    edge_vertices : ndarray of int64, shape (E, 2)
        Tail and head of each edge.
    edge_shift : ndarray of int64, shape (E, 2)
        Image offset of the head seen from the tail [box lengths].
    half_edge_face : ndarray of int64, shape (2E,)
        Bubble on the left of each half-edge.
    half_edge_next : ndarray of int64, shape (2E,)
        Next half-edge counter-clockwise around the same bubble.
    target_area : ndarray, shape (F,)
        Reference area A_k0 of each bubble [length^2].
    large_bubble : int
        Index of the large bubble, -1 if none.
    """

    box: np.ndarray
    positions: np.ndarray
    edge_vertices: np.ndarray
    edge_shift: np.ndarray
    half_edge_face: np.ndarray
    half_edge_next: np.ndarray
    target_area: np.ndarray
    large_bubble: int = -1

    def __post_init__(self) -> None:
        self.box = np.asarray(self.box, dtype=np.float64)
        self.positions = np.ascontiguousarray(self.positions, dtype=np.float64)
        self.edge_vertices = np.ascontiguousarray(self.edge_vertices, dtype=np.int64)
        self.edge_shift = np.ascontiguousarray(self.edge_shift, dtype=np.int64)
        self.half_edge_face = np.ascontiguousarray(self.half_edge_face, dtype=np.int64)
        self.half_edge_next = np.ascontiguousarray(self.half_edge_next, dtype=np.int64)
        self.target_area = np.ascontiguousarray(self.target_area, dtype=np.float64)
        self.vertex_half_edges = self._incidence()

    @property
    def n_vertices(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.edge_vertices.shape[0])

    @property
    def n_bubbles(self) -> int:
        return int(self.target_area.shape[0])

    def half_edge_tail(self) -> np.ndarray:
        """Tail vertex of every half-edge, shape (2E,)."""
        out = np.empty(2 * self.n_edges, dtype=np.int64)
        out[0::2] = self.edge_vertices[:, 0]
        out[1::2] = self.edge_vertices[:, 1]
        return out

    def _incidence(self) -> np.ndarray:
        tails = self.half_edge_tail()
        order = np.argsort(tails, kind="stable")
        counts = np.bincount(tails, minlength=self.n_vertices)
        if np.any(counts != 3):
            bad = int(np.flatnonzero(counts != 3)[0])
            raise ValueError(
                f"vertex {bad} has degree {counts[bad]}: the network must be trivalent"
            )
        return order.reshape(self.n_vertices, 3).astype(np.int64)

    def rebuild_incidence(self) -> None:
        """Recompute ``vertex_half_edges`` after a change of connectivity."""
        self.vertex_half_edges = self._incidence()

    def copy(self) -> Mesh:
        """A deep copy (all arrays copied)."""
        return Mesh(
            self.box.copy(),
            self.positions.copy(),
            self.edge_vertices.copy(),
            self.edge_shift.copy(),
            self.half_edge_face.copy(),
            self.half_edge_next.copy(),
            self.target_area.copy(),
            self.large_bubble,
        )
