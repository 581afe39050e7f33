"""The model-neutral periodic foam: a planar trivalent network on a torus.

Periodicity is stored as integer image offsets per edge, never by a nearest-image rule, so a
bubble may be wider than half the box (the large bubble often is).

Conventions
-----------
- Lengths are in units of the small-bubble size ``sqrt(A)``, ``A`` the mean small-bubble area
  (so a small bubble has area ~1). Models rescale to their own units.
- Edge ``e`` joins ``edge_vertices[e, 0]`` (its tail) to ``edge_vertices[e, 1]`` (its head); the
  head is seen from the tail at ``positions[head] + edge_shift[e] * box``.
- Half-edge ``2e`` runs tail -> head, half-edge ``2e + 1`` runs head -> tail: the twin of
  half-edge ``h`` is ``h ^ 1``. ``half_edge_face[h]`` is the bubble on the left of ``h``;
  ``half_edge_next[h]`` is the next half-edge counter-clockwise around that bubble. Every
  bubble's boundary therefore runs counter-clockwise and has positive signed area.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["FoamNetwork"]


@dataclass
class FoamNetwork:
    """A periodic 2D foam.

    Attributes
    ----------
    box : ndarray, shape (2,)
        Box lengths (Lx along the flow, Ly across) [sqrt(A)].
    positions : ndarray, shape (V, 2)
        Vertex positions, wrapped into ``[0, Lx) x [0, Ly)`` [sqrt(A)].
    edge_vertices : ndarray of int64, shape (E, 2)
        Tail and head vertex of each edge.
    edge_shift : ndarray of int64, shape (E, 2)
        Image offset of the head as seen from the tail, in box lengths.
    half_edge_face : ndarray of int64, shape (2E,)
        Bubble on the left of each half-edge.
    half_edge_next : ndarray of int64, shape (2E,)
        Next half-edge counter-clockwise around the same bubble.
    target_area : ndarray, shape (F,)
        Reference (target) area of each bubble [A].
    large_bubble : int
        Index of the large bubble, or -1 when there is none.
    seed : int
        The seed the network was built from (recorded in every output).
    meta : dict
        How it was built (kind, nx, ny, Lloyd steps, LB method, merged bubbles, ...).
    """

    box: np.ndarray
    positions: np.ndarray
    edge_vertices: np.ndarray
    edge_shift: np.ndarray
    half_edge_face: np.ndarray
    half_edge_next: np.ndarray
    target_area: np.ndarray
    large_bubble: int = -1
    seed: int = 0
    meta: dict = field(default_factory=dict)

    @property
    def n_vertices(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.edge_vertices.shape[0])

    @property
    def n_bubbles(self) -> int:
        return int(self.target_area.shape[0])

    def half_edge_vector(self) -> np.ndarray:
        """Vector from tail to head of every half-edge, shape (2E, 2) [sqrt(A)]."""
        tail = self.positions[self.edge_vertices[:, 0]]
        head = self.positions[self.edge_vertices[:, 1]] + self.edge_shift * self.box
        vec = head - tail
        out = np.empty((2 * self.n_edges, 2))
        out[0::2] = vec
        out[1::2] = -vec
        return out

    def half_edge_tail(self) -> np.ndarray:
        """Tail vertex of every half-edge, shape (2E,)."""
        out = np.empty(2 * self.n_edges, dtype=np.int64)
        out[0::2] = self.edge_vertices[:, 0]
        out[1::2] = self.edge_vertices[:, 1]
        return out

    def bubble_polygons(self) -> list[np.ndarray]:
        """Each bubble's boundary unwrapped into one plane, counter-clockwise, shape (n_k, 2).

        The first vertex lies inside the box; later ones follow the edges' image offsets.
        """
        vectors = self.half_edge_vector()
        tails = self.half_edge_tail()
        first = np.full(self.n_bubbles, -1, dtype=np.int64)
        for h in range(2 * self.n_edges):
            if first[self.half_edge_face[h]] < 0:
                first[self.half_edge_face[h]] = h
        polygons = []
        for start in first:
            points = [self.positions[tails[start]]]
            h = int(self.half_edge_next[start])
            point = points[0] + vectors[start]
            while h != start:
                points.append(point)
                point = point + vectors[h]
                h = int(self.half_edge_next[h])
            polygons.append(np.array(points))
        return polygons

    def areas(self) -> np.ndarray:
        """Signed (counter-clockwise positive) area of each bubble, shape (F,) [A]."""
        out = np.empty(self.n_bubbles)
        for k, poly in enumerate(self.bubble_polygons()):
            x, y = poly[:, 0], poly[:, 1]
            out[k] = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
        return out

    def sides(self) -> np.ndarray:
        """Number of sides of each bubble, shape (F,)."""
        return np.bincount(self.half_edge_face, minlength=self.n_bubbles)
