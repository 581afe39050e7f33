r"""T2: a three-sided bubble squeezed to (near) zero area disappears (``effects.t2``).

The paper's model has no T2 (no coarsening, no film breakage). Far above threshold a
three-sided bubble can be squeezed: T1s on its films are refused (it would keep two sides), its
films are held, and the flow presses it towards zero area until films cross and the run stops.
This optional effect removes it instead, as a real foam does: the triangle's three vertices
merge into one at its centroid, its three films vanish, and the three films that met it now
meet at that vertex (V - 2, E - 3, F - 1, so V - E + F stays 0). Its gas is lost: the area it
had (``area``) and its reference area (``target_area``) are recorded for the summary.

Refused (and recorded as such, nothing changed) when the bubble is the large bubble, has more
than three sides, its vertices or outer films are not distinct, a neighbour has three sides
(it would be left with two), or the merged network would not be valid (a non-positive area or
crossing films: the check of :mod:`vertex.step_guard`).

Arrays are compacted after the removal, keeping the order of what remains; the maps from old to
new ids are returned so that the caller can renumber what it holds (the line L, the refractory
memory, the sampler's per-bubble arrays).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mesh import Mesh
from .step_guard import network_problem

__all__ = ["T2Record", "apply_t2", "t2_candidates"]


@dataclass
class T2Record:
    """Outcome of one :func:`apply_t2`.

    Attributes
    ----------
    bubble : int
        Its id before the removal.
    area, target_area : float
        Its area and reference area at removal [sqrt(A)^2].
    refused : bool
    reason : str
        Why it was refused; empty when done.
    vertex_map, edge_map, bubble_map : ndarray of int64
        Old id -> new id, -1 for a removed one (identity maps when refused).
    merged : int
        The new id of the vertex the triangle collapsed to (-1 when refused).
    """

    bubble: int
    area: float
    target_area: float
    refused: bool
    reason: str
    vertex_map: np.ndarray
    edge_map: np.ndarray
    bubble_map: np.ndarray
    merged: int = -1


def t2_candidates(mesh: Mesh, areas: np.ndarray, max_area: float) -> np.ndarray:
    """Bubbles with at most three sides and an area below ``max_area`` [sqrt(A)^2], int64.

    ``areas`` (F,) are the present areas. Only bubbles below the area are walked for sides, so
    the scan is one comparison per bubble on an ordinary step.
    """
    small = np.flatnonzero(areas < max_area)
    if not small.size:
        return small
    sides = np.bincount(mesh.half_edge_face, minlength=mesh.n_bubbles)
    keep = (sides[small] <= 3) & (small != mesh.large_bubble)
    return small[keep].astype(np.int64)


def _identity(mesh: Mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (
        np.arange(mesh.n_vertices, dtype=np.int64),
        np.arange(mesh.n_edges, dtype=np.int64),
        np.arange(mesh.n_bubbles, dtype=np.int64),
    )


def apply_t2(mesh: Mesh, bubble: int) -> T2Record:
    """Remove three-sided ``bubble`` in place, or refuse and leave the mesh unchanged.

    Returns
    -------
    T2Record
    """
    target = float(mesh.target_area[bubble])
    area = np.nan

    def refuse(reason: str) -> T2Record:
        return T2Record(bubble, area, target, True, reason, *_identity(mesh))

    if bubble == mesh.large_bubble:
        return refuse("the large bubble is never removed")
    cycle = np.flatnonzero(mesh.half_edge_face == bubble)
    if cycle.size != 3:
        return refuse(f"bubble {bubble} has {cycle.size} sides, not 3")
    nxt = mesh.half_edge_next
    h = [int(cycle[0])]
    h.append(int(nxt[h[0]]))
    h.append(int(nxt[h[1]]))
    tails = [int(mesh.edge_vertices[x >> 1, x & 1]) for x in h]
    edges = [x >> 1 for x in h]
    if len(set(tails)) < 3 or len(set(edges)) < 3:
        return refuse(f"bubble {bubble}: its three vertices or films are not distinct")
    # The outward film at each corner: the half-edge leaving x_i that is neither h_i nor the
    # twin of h_(i-1).
    out = []
    for i in range(3):
        rows = mesh.vertex_half_edges[tails[i]]
        other = [int(r) for r in rows if r != h[i] and r != (h[i - 1] ^ 1)]
        if len(other) != 1:
            return refuse(f"bubble {bubble}: corner {tails[i]} has no single outward film")
        out.append(other[0])
    if len({o >> 1 for o in out} | set(edges)) < 6:
        return refuse(f"bubble {bubble}: its outer films are not distinct")
    sides = np.bincount(mesh.half_edge_face, minlength=mesh.n_bubbles)
    for i in range(3):
        neighbour = int(mesh.half_edge_face[h[i] ^ 1])
        if sides[neighbour] <= 3:
            return refuse(f"neighbour {neighbour} has {sides[neighbour]} sides and would keep 2")

    work = mesh.copy()
    # Corner i in corner 0's frame: positions[x_i] + image_i * box, image accumulated along h.
    image = np.zeros((3, 2), dtype=np.int64)
    for i in (1, 2):
        prev = h[i - 1]
        image[i] = image[i - 1] + work.edge_shift[prev >> 1] * (1 - 2 * (prev & 1))
    corners = work.positions[tails] + image * work.box
    (x0, y0), (x1, y1), (x2, y2) = corners - corners[0]
    area = 0.5 * float(x1 * y2 - x2 * y1)
    centre = tails[0]
    work.positions[centre] = corners.mean(axis=0)
    for i in range(3):
        o = out[i]
        # The film keeps its far end where it was; its near end moves from x_i (frame image_i)
        # to the merged vertex (frame 0).
        work.edge_vertices[o >> 1, o & 1] = centre
        work.edge_shift[o >> 1] += image[i] * (1 - 2 * (o & 1))
    for i in range(3):
        # Face across h_i: ... -> out_(i+1)^1 -> h_i^1 -> out_i -> ... loses h_i^1.
        work.half_edge_next[out[(i + 1) % 3] ^ 1] = out[i]

    keep_v = np.ones(work.n_vertices, dtype=bool)
    keep_v[tails[1:]] = False
    keep_e = np.ones(work.n_edges, dtype=bool)
    keep_e[edges] = False
    keep_f = np.ones(work.n_bubbles, dtype=bool)
    keep_f[bubble] = False
    vmap = np.where(keep_v, np.cumsum(keep_v) - 1, -1).astype(np.int64)
    emap = np.where(keep_e, np.cumsum(keep_e) - 1, -1).astype(np.int64)
    fmap = np.where(keep_f, np.cumsum(keep_f) - 1, -1).astype(np.int64)
    keep_h = np.repeat(keep_e, 2)
    halves = np.arange(2 * work.n_edges)
    hmap = np.where(keep_h, 2 * emap[halves >> 1] + (halves & 1), -1)
    merged = Mesh(
        work.box,
        work.positions[keep_v],
        vmap[work.edge_vertices[keep_e]],
        work.edge_shift[keep_e],
        fmap[work.half_edge_face[keep_h]],
        hmap[work.half_edge_next[keep_h]],
        work.target_area[keep_f],
        int(fmap[work.large_bubble]) if work.large_bubble >= 0 else -1,
    )
    problem = network_problem(merged)
    if problem is not None:
        return refuse(f"after merging bubble {bubble}: {problem.message}")
    for name in (
        "positions",
        "edge_vertices",
        "edge_shift",
        "half_edge_face",
        "half_edge_next",
        "target_area",
        "vertex_half_edges",
    ):
        setattr(mesh, name, getattr(merged, name))
    mesh.large_bubble = merged.large_bubble
    return T2Record(bubble, area, target, False, "", vmap, emap, fmap, int(vmap[centre]))
