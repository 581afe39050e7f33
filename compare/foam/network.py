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
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

__all__ = ["FoamNetwork", "polygon_centroid", "signed_area"]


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

    def centroids(self) -> np.ndarray:
        """Centre of mass of each bubble, wrapped into the box, shape (F, 2) [sqrt(A)]."""
        out = np.empty((self.n_bubbles, 2))
        for k, poly in enumerate(self.bubble_polygons()):
            out[k] = polygon_centroid(poly)
        return np.mod(out, self.box)

    def edge_lengths(self) -> np.ndarray:
        """Length of every edge, shape (E,) [sqrt(A)]."""
        return np.hypot(*self.half_edge_vector()[0::2].T)

    def with_moved_vertices(self, moved: np.ndarray, meta: dict) -> FoamNetwork:
        """A copy with the vertices at ``moved`` (``(V, 2)``, unwrapped, box units as
        ``positions``), wrapped back into the box with each edge's image offset kept true, and
        ``meta`` merged into the metadata. The caller checks the areas it needs positive."""
        image = np.floor(moved / self.box).astype(np.int64)
        tail, head = self.edge_vertices[:, 0], self.edge_vertices[:, 1]
        return FoamNetwork(
            box=self.box.copy(),
            positions=moved - image * self.box,
            edge_vertices=self.edge_vertices.copy(),
            edge_shift=self.edge_shift + image[head] - image[tail],
            half_edge_face=self.half_edge_face.copy(),
            half_edge_next=self.half_edge_next.copy(),
            target_area=self.target_area.copy(),
            large_bubble=self.large_bubble,
            seed=self.seed,
            meta={**self.meta, **meta},
        )

    def bubble_neighbours(self) -> np.ndarray:
        """The two bubbles on either side of every edge, shape (E, 2): left of 2e, left of 2e+1."""
        return self.half_edge_face.reshape(-1, 2)

    @classmethod
    def from_polygons(
        cls,
        box: np.ndarray,
        polygons: list[np.ndarray],
        target_area: np.ndarray,
        *,
        seed: int = 0,
        meta: dict | None = None,
        tolerance: float = 1e-8,
    ) -> FoamNetwork:
        """Build the network from each bubble's polygon, unwrapped into the plane.

        Corners of different polygons that coincide modulo the box (within ``tolerance``) are
        the same vertex; each polygon side becomes a half-edge, and a side's image offset is read
        from the corners' images, so no nearest-image rule is involved. Consecutive corners that
        are the same vertex in the same image (a zero-length side) are collapsed.

        Parameters
        ----------
        box : array_like, shape (2,)
            Box lengths [sqrt(A)].
        polygons : list of ndarray, each shape (n_k, 2)
            Bubble ``k``'s corners, counter-clockwise, in any periodic image [sqrt(A)].
        target_area : array_like, shape (F,)
            Reference area of each bubble [A].
        seed, meta
            Stored on the network.
        tolerance : float
            Distance below which two corners are one vertex [sqrt(A)].

        Raises
        ------
        ValueError
            If a polygon is clockwise, or a side has no twin side (the polygons do not tile the
            torus edge-to-edge).
        """
        box = np.asarray(box, dtype=float)
        target_area = np.asarray(target_area, dtype=float)
        if len(polygons) != target_area.shape[0]:
            raise ValueError(
                f"target_area has {target_area.shape[0]} entries, expected one per polygon "
                f"({len(polygons)})"
            )
        for k, poly in enumerate(polygons):
            if signed_area(poly) <= 0.0:
                raise ValueError(f"polygon {k} is not counter-clockwise (signed area <= 0)")
        corners = np.concatenate([np.asarray(p, dtype=float) for p in polygons])
        wrapped = corners - np.floor(corners / box) * box
        wrapped[wrapped >= box] = 0.0  # floor() of a tiny negative number lands exactly on box
        pairs = cKDTree(wrapped, boxsize=box).query_pairs(tolerance, output_type="ndarray")
        n_corners = corners.shape[0]
        graph = coo_matrix(
            (np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n_corners, n_corners)
        )
        n_vertices, corner_vertex = connected_components(graph, directed=False)
        _, first_corner = np.unique(corner_vertex, return_index=True)
        positions = wrapped[first_corner]
        image = np.rint((corners - positions[corner_vertex]) / box).astype(np.int64)

        tails, heads, shifts, faces, order = [], [], [], [], []
        start = 0
        for k, poly in enumerate(polygons):
            idx = np.arange(start, start + len(poly))
            start += len(poly)
            same = (corner_vertex[idx] == corner_vertex[np.roll(idx, -1)]) & np.all(
                image[idx] == image[np.roll(idx, -1)], axis=1
            )
            idx = idx[~same]
            nxt = np.roll(idx, -1)
            tails.append(corner_vertex[idx])
            heads.append(corner_vertex[nxt])
            shifts.append(image[nxt] - image[idx])
            faces.append(np.full(len(idx), k))
            order.append(len(idx))
        tail = np.concatenate(tails)
        head = np.concatenate(heads)
        shift = np.concatenate(shifts)
        face = np.concatenate(faces)

        # Canonical direction of a side: lower vertex id first (or positive shift on a loop).
        flip = (tail > head) | (
            (tail == head) & ((shift[:, 0] < 0) | ((shift[:, 0] == 0) & (shift[:, 1] < 0)))
        )
        low = np.where(flip, head, tail)
        high = np.where(flip, tail, head)
        canon_shift = np.where(flip[:, None], -shift, shift)
        keys = np.column_stack([low, high, canon_shift])
        unique, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
        inverse = inverse.ravel()
        half_edge = 2 * inverse + flip
        if np.any(counts != 2) or np.unique(half_edge).size != half_edge.size:
            bad = np.flatnonzero(counts != 2)[:5]
            raise ValueError(
                "the polygons do not tile the torus edge-to-edge: sides "
                f"{unique[bad].tolist()} (tail, head, shift) are used {counts[bad].tolist()} "
                "times instead of twice, once in each direction"
            )
        n_half = half_edge.size
        half_edge_face = np.empty(n_half, dtype=np.int64)
        half_edge_face[half_edge] = face
        half_edge_next = np.empty(n_half, dtype=np.int64)
        start = 0
        for n_sides in order:
            block = half_edge[start : start + n_sides]
            half_edge_next[block] = np.roll(block, -1)
            start += n_sides
        return cls(
            box=box.copy(),
            positions=positions,
            edge_vertices=unique[:, :2].astype(np.int64),
            edge_shift=unique[:, 2:].astype(np.int64),
            half_edge_face=half_edge_face,
            half_edge_next=half_edge_next,
            target_area=target_area.copy(),
            seed=seed,
            meta=dict(meta or {}),
        )


def signed_area(polygon: np.ndarray) -> float:
    """Shoelace area of a closed polygon, counter-clockwise positive [A]; polygon shape (n, 2)."""
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def polygon_centroid(polygon: np.ndarray) -> np.ndarray:
    """Centre of mass of a closed simple polygon, shape (2,) [sqrt(A)]."""
    # Relative to the first corner, so far-unwrapped polygons keep full precision.
    origin = polygon[0]
    x, y = (polygon - origin).T
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    area = 0.5 * np.sum(cross)
    cx = np.sum((x + np.roll(x, -1)) * cross) / (6.0 * area)
    cy = np.sum((y + np.roll(y, -1)) * cross) / (6.0 * area)
    return origin + np.array([cx, cy])
