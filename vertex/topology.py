"""T1 topological changes of the vertex model, the short-edge scan and a topology checker.

The T1 follows Cantat & Delannay (2005), section "Temporal evolution" and their Fig. T1: an edge
shorter than ``epsilon`` is turned perpendicular about its midpoint, given the length
``epsilon'`` (``new_length``), and the four bubbles around it are reconnected.

Naming convention for one T1 on edge ``e`` (tail ``u``, head ``w``, half-edge ``h = 2e`` from
``u`` to ``w`` and its twin ``t = 2e + 1``)::

            p  \\     a     / n            a = bubble left of h   (loses the edge: one side less)
                \\         /               b = bubble left of t   (loses the edge: one side less)
           c     u ---h--> w     d         c = third bubble at u  (gains the new edge)
                /  <--t--  \\              d = third bubble at w  (gains the new edge)
            m  /     b     \\ q

``p`` ends at ``u`` and ``n`` leaves ``w`` around ``a``; ``q`` ends at ``w`` and ``m`` leaves
``u`` around ``b``. After the T1, ``u`` sits on ``a``'s side of the old midpoint and keeps ``p``
and takes ``n``; ``w`` sits on ``b``'s side and keeps ``q`` and takes ``m``. The new edge keeps
the id ``e``, runs from ``u`` to ``w`` (from ``a``'s side to ``b``'s side), and separates ``d``
(left of ``h``) from ``c`` (left of ``t``). Placing ``u`` on ``a``'s side is what keeps the
network planar: ``u``'s two films (``p``, ``n``) both bound ``a``. The same T1 applied again to
``e`` is the inverse T1: it restores the neighbour pairs (``u`` and ``w`` exchange roles).

Area bookkeeping: the T1 moves ``u`` and ``w`` by O(epsilon) but swings their long films, so bubble
areas change at FIRST order, ``|dA| ~ l (sqrt(3) epsilon / 2 + epsilon') / 2`` on a regular
honeycomb of edge ``l`` (a, b lose it, c, d gain it; see the tests), not O(epsilon^2); the gas
pressure restores them afterwards. The total area is conserved exactly.

Planarity guard: after rewiring, :func:`apply_t1` checks the four bubbles' films against the five
films it moved (enough to catch every crossing it could create, see ``_local_geometry_problem``)
and undoes the T1 if any meet or if a bubble's area is not positive. In a relaxed foam with a film
shorter than epsilon this never triggers; T1s forced on long films of an unrelaxed foam can.

The T1 runs as a numba kernel (:func:`vertex.topology_kernels.t1_kernel`, ~10 us);
:func:`t1_reference` is the same algorithm in plain Python, and a test checks they agree bit for
bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mesh import Mesh
from .topology_kernels import (
    T1_AREA,
    T1_CROSSING,
    T1_DONE,
    T1_FILMS_NOT_DISTINCT,
    T1_LOOP,
    T1_NOT_DISTINCT,
    T1_SAME_ENDS,
    T1_SAME_SIDES,
    T1_SIDES,
    T1_ZERO_LENGTH,
    edge_lengths_kernel,
    face_walk_kernel,
    first_crossing_kernel,
    non_adjacent_kernel,
    segments_intersect,
    short_edges_kernel,
    t1_kernel,
    wrapped_segments,
)

__all__ = [
    "T1Record",
    "apply_t1",
    "check_topology",
    "edge_lengths",
    "edge_lengths_reference",
    "face_walk_reference",
    "find_crossings_reference",
    "find_short_edges",
    "find_short_edges_reference",
    "non_adjacent",
    "t1_reference",
    "wrap_vertex",
]


# --------------------------------------------------------------------------- edge scan


def edge_lengths(mesh: Mesh) -> np.ndarray:
    """Length of every edge (numba kernel), shape (E,) [length]."""
    return edge_lengths_kernel(mesh.positions, mesh.edge_vertices, mesh.edge_shift, mesh.box)


def edge_lengths_reference(mesh: Mesh) -> np.ndarray:
    """Plain-NumPy reference of :func:`edge_lengths`, shape (E,) [length]."""
    tail, head = mesh.edge_vertices[:, 0], mesh.edge_vertices[:, 1]
    vec = (mesh.positions[head] + mesh.edge_shift * mesh.box) - mesh.positions[tail]
    return np.sqrt(vec[:, 0] * vec[:, 0] + vec[:, 1] * vec[:, 1])


def _check_epsilon(epsilon: float) -> float:
    epsilon = float(epsilon)
    if not np.isfinite(epsilon) or epsilon <= 0.0:
        raise ValueError(f"epsilon = {epsilon!r}: the T1 length threshold must be finite and > 0")
    return epsilon


def find_short_edges(mesh: Mesh, epsilon: float) -> np.ndarray:
    """Edges shorter than ``epsilon``, shortest first (ties by edge id).

    Parameters
    ----------
    mesh : Mesh
    epsilon : float
        T1 threshold length [length], > 0.

    Returns
    -------
    ndarray of int64, shape (K,)
        O(E) numba scan; allocates only arrays of size K.
    """
    epsilon = _check_epsilon(epsilon)
    return short_edges_kernel(
        mesh.positions, mesh.edge_vertices, mesh.edge_shift, mesh.box, epsilon
    )


def find_short_edges_reference(mesh: Mesh, epsilon: float) -> np.ndarray:
    """Plain-NumPy reference of :func:`find_short_edges`, int64 shape (K,)."""
    epsilon = _check_epsilon(epsilon)
    lengths = edge_lengths_reference(mesh)
    ids = np.flatnonzero(lengths < epsilon)
    return ids[np.argsort(lengths[ids], kind="stable")].astype(np.int64)


def non_adjacent(mesh: Mesh, edges: np.ndarray) -> np.ndarray:
    """A subset of ``edges`` that can all undergo a T1 in the same step.

    Greedy in the given order (pass them shortest first): an edge is kept unless one of its ends
    is an end of, or a neighbour of an end of, an edge already kept. So no two kept edges share a
    vertex or are joined by a film, and the five films each T1 rewires (the edge and its four
    neighbours ``p, n, m, q``) are disjoint between kept edges.

    Parameters
    ----------
    mesh : Mesh
    edges : array_like of int, shape (K,)
        Candidate edge ids.

    Returns
    -------
    ndarray of int64, shape (K',)
        The kept edges, in their input order.
    """
    edges = np.ascontiguousarray(edges, dtype=np.int64).reshape(-1)
    if edges.size and (edges.min() < 0 or edges.max() >= mesh.n_edges):
        bad = edges[(edges < 0) | (edges >= mesh.n_edges)][0]
        raise ValueError(f"edges contains {bad}: edge ids must lie in [0, {mesh.n_edges})")
    return non_adjacent_kernel(edges, mesh.edge_vertices, mesh.vertex_half_edges)


# --------------------------------------------------------------------------- T1


@dataclass
class T1Record:
    """Outcome of one :func:`apply_t1` call.

    Attributes
    ----------
    edge : int
        The edge id (kept by the new edge).
    bubble_a, bubble_b : int
        The bubbles on the left of half-edges ``2 edge`` and ``2 edge + 1`` before the T1; they
        lose their common edge.
    bubble_c, bubble_d : int
        The third bubbles at the edge's tail and head before the T1; they gain a common edge.
    refused : bool
        True when the T1 was not performed (the mesh is then unchanged).
    reason : str
        Why it was refused; empty when performed.
    """

    edge: int
    bubble_a: int
    bubble_b: int
    bubble_c: int
    bubble_d: int
    refused: bool
    reason: str


def _tail(mesh: Mesh, h: int) -> int:
    return int(mesh.edge_vertices[h >> 1, h & 1])


def _shift(mesh: Mesh, h: int) -> np.ndarray:
    """Image offset of the head of half-edge ``h`` seen from its tail, shape (2,)."""
    return mesh.edge_shift[h >> 1] * (1 - 2 * (h & 1))


def _move_tail(mesh: Mesh, h: int, vertex: int, frame_shift: np.ndarray) -> None:
    """Reattach half-edge ``h`` to ``vertex``, whose frame is the old tail's plus ``frame_shift``
    box lengths."""
    mesh.edge_vertices[h >> 1, h & 1] = vertex
    mesh.edge_shift[h >> 1] += frame_shift * (1 - 2 * (h & 1))


def _cycle_sides(mesh: Mesh, h: int) -> int:
    sides, k = 1, int(mesh.half_edge_next[h])
    while k != h:
        sides, k = sides + 1, int(mesh.half_edge_next[k])
    return sides


def _face_segments(mesh: Mesh, start: int, origin: np.ndarray) -> tuple[list, float]:
    """Walk the cycle of half-edge ``start`` whose tail sits at ``origin``.

    Returns its films as (edge, tail vertex, head vertex, tail point, head point) in that frame,
    and its signed area [length^2].
    """
    segments, twice_area = [], 0.0
    point, h = origin, start
    while True:
        tail = _tail(mesh, h)
        head = _tail(mesh, h ^ 1)
        nxt = mesh.positions[head] + _shift(mesh, h) * mesh.box - mesh.positions[tail] + point
        segments.append((h >> 1, tail, head, point, nxt))
        twice_area += (point[0] - origin[0]) * (nxt[1] - origin[1])
        twice_area -= (nxt[0] - origin[0]) * (point[1] - origin[1])
        point, h = nxt, int(mesh.half_edge_next[h])
        if h == start:
            return segments, 0.5 * twice_area


def _local_geometry_problem(
    mesh: Mesh, starts: list[tuple[int, np.ndarray]], moved: tuple[int, ...]
) -> tuple[int, int, int, float]:
    """Whether the four bubbles around a performed T1 form a valid planar patch.

    Only the five moved films can create a crossing, and all five lie inside the union of the four
    bubbles, whose outer boundary did not move (no film of it touches u or w): a moved film that
    met a film outside would first cross that boundary. So testing the moved films against the
    four bubbles' films suffices. Returns (code, info_0, info_1, value) as :func:`t1_kernel`.
    """
    tolerance = 1e-9 * float(np.max(mesh.box))
    films: dict[int, tuple] = {}
    for start, origin in starts:
        segments, area = _face_segments(mesh, start, origin)
        if not area > 0.0:
            return T1_AREA, int(mesh.half_edge_face[start]), 0, area
        for segment in segments:
            films.setdefault(int(segment[0]), segment)
    for e in moved:
        _, t1, h1, a, b = films[e]
        for other, (_, t2, h2, c, d) in films.items():
            if other == e:
                continue
            if any(
                v1 == v2 and np.all(np.abs(p1 - p2) < tolerance)
                for v1, p1 in ((t1, a), (h1, b))
                for v2, p2 in ((t2, c), (h2, d))
            ):
                continue  # films meeting at their common vertex
            if segments_intersect(a[0], a[1], b[0], b[1], c[0], c[1], d[0], d[1]):
                return T1_CROSSING, e, other, 0.0
    return T1_DONE, 0, 0, 0.0


def t1_reference(mesh: Mesh, edge: int, new_length: float) -> tuple:
    """Plain-Python reference of :func:`vertex.topology_kernels.t1_kernel` (same outputs)."""
    nxt, face = mesh.half_edge_next, mesh.half_edge_face
    h, t = 2 * edge, 2 * edge + 1
    u, w = (int(x) for x in mesh.edge_vertices[edge])
    n, m = int(nxt[h]), int(nxt[t])
    p, q = int(nxt[m ^ 1]) ^ 1, int(nxt[n ^ 1]) ^ 1
    a, b, c, d = (int(face[x]) for x in (h, t, m ^ 1, n ^ 1))
    bubbles = (a, b, c, d)
    frame = mesh.edge_shift[edge].copy()  # image of w's frame seen from u's
    vector = mesh.positions[w] + frame * mesh.box - mesh.positions[u]
    length = float(np.hypot(vector[0], vector[1]))
    if u == w:
        return (T1_LOOP, *bubbles, u, 0, 0.0)
    if a == b:
        return (T1_SAME_SIDES, *bubbles, a, 0, 0.0)
    if c == d:
        return (T1_SAME_ENDS, *bubbles, c, 0, 0.0)
    if len(set(bubbles)) < 4:
        return (T1_NOT_DISTINCT, *bubbles, 0, 0, 0.0)
    films = (edge, p >> 1, n >> 1, m >> 1, q >> 1)
    if len(set(films)) < 5:
        return (T1_FILMS_NOT_DISTINCT, *bubbles, 0, 0, 0.0)
    for bubble, half_edge in ((a, h), (b, t)):
        sides = _cycle_sides(mesh, half_edge)
        if sides <= 3:
            return (T1_SIDES, *bubbles, bubble, sides, 0.0)
    if length == 0.0:
        return (T1_ZERO_LENGTH, *bubbles, 0, 0, 0.0)

    touched_edges = [n >> 1, m >> 1]
    saved = (
        mesh.positions[[u, w]].copy(),
        mesh.edge_vertices[touched_edges].copy(),
        mesh.edge_shift[touched_edges].copy(),
        nxt[[p, q, m ^ 1, t, n ^ 1, h]].copy(),
        face[[h, t]].copy(),
        mesh.vertex_half_edges[[u, w]].copy(),
    )
    # The normal to the left of h points into a: u goes there, w to b's side.
    normal = np.array([-vector[1], vector[0]]) / length
    midpoint = mesh.positions[u] + 0.5 * vector
    half = 0.5 * new_length
    mesh.positions[u] = midpoint + half * normal
    mesh.positions[w] = (midpoint - half * normal) - frame * mesh.box
    _move_tail(mesh, n, u, frame)
    _move_tail(mesh, m, w, -frame)
    nxt[p], nxt[q] = n, m  # a and b lose the edge
    nxt[m ^ 1], nxt[t] = t, p ^ 1  # c gains it as t (w -> u)
    nxt[n ^ 1], nxt[h] = h, q ^ 1  # d gains it as h (u -> w)
    face[h], face[t] = d, c
    rows = mesh.vertex_half_edges
    rows[u][rows[u] == m] = n
    rows[w][rows[w] == n] = m

    origin_u = mesh.positions[u].copy()
    origin_w = mesh.positions[w] + frame * mesh.box
    starts = [(n, origin_u), (m, origin_w), (p ^ 1, origin_u), (h, origin_u)]
    code, info_0, info_1, value = _local_geometry_problem(mesh, starts, films)
    if code != T1_DONE:
        mesh.positions[[u, w]] = saved[0]
        mesh.edge_vertices[touched_edges] = saved[1]
        mesh.edge_shift[touched_edges] = saved[2]
        nxt[[p, q, m ^ 1, t, n ^ 1, h]] = saved[3]
        face[[h, t]] = saved[4]
        mesh.vertex_half_edges[[u, w]] = saved[5]
    return (code, *bubbles, info_0, info_1, value)


def _t1_reason(code: int, edge: int, bubbles: tuple, info_0: int, info_1: int, value: float):
    a, b, c, d = bubbles
    reasons = {
        T1_DONE: "",
        T1_LOOP: f"edge {edge} is a loop at vertex {info_0}",
        T1_SAME_SIDES: f"edge {edge} has bubble {a} on both sides (a == b)",
        T1_SAME_ENDS: f"edge {edge} has bubble {c} at both ends (c == d)",
        T1_NOT_DISTINCT: f"edge {edge}: the four bubbles are not distinct (a, b, c, d) = {bubbles}",
        T1_FILMS_NOT_DISTINCT: f"edge {edge}: its four neighbouring films are not distinct",
        T1_SIDES: f"bubble {info_0} has {info_1} sides and would be left with {info_1 - 1}",
        T1_ZERO_LENGTH: f"edge {edge} has zero length: no direction to turn",
        T1_AREA: f"bubble {info_0} would get a non-positive area {value:.3e}",
        T1_CROSSING: f"film {info_0} would cross film {info_1}",
    }
    return reasons[code]


def apply_t1(
    mesh: Mesh, edge: int, new_length: float, *, wrap: bool = False, reference: bool = False
) -> T1Record:
    """Perform the paper's T1 on ``edge`` in place, or refuse it and leave the mesh unchanged.

    The edge is turned by 90 degrees about its midpoint and given length ``new_length``; see the
    module docstring for which films move to which end. Deterministic. Image offsets of the
    moved films are updated so every film keeps its geometric meaning; ``half_edge_face``,
    ``half_edge_next`` and ``vertex_half_edges`` are updated (the other arrays are untouched).

    Refused (``refused=True`` with a reason, never silently) when: the edge is a loop; two of the
    bubbles a, b, c, d are the same bubble (a == b or c == d happens in boxes one or two bubbles
    wide); the five films involved are not distinct; bubble a or b has 3 sides (it would be left
    with 2); the edge has zero length (no direction to turn); or the new patch would not be planar
    (a moved film meeting another film, or one of the four bubbles with area <= 0).

    Parameters
    ----------
    mesh : Mesh
        Mutated in place when the T1 is performed.
    edge : int
        Edge id in [0, E).
    new_length : float
        Length epsilon' of the new edge [length], > 0.
    wrap : bool
        Wrap the two moved vertices back into the box (their films' offsets are updated). Off by
        default, so vertex positions stay continuous in time for anyone unwrapping trajectories.
    reference : bool
        Use the plain-Python reference :func:`t1_reference` instead of the numba kernel.

    Returns
    -------
    T1Record
    """
    if isinstance(edge, bool) or not isinstance(edge, int | np.integer):
        raise ValueError(f"edge = {edge!r}: an edge id must be an integer")
    if not 0 <= int(edge) < mesh.n_edges:
        raise ValueError(f"edge = {edge!r}: edge ids must lie in [0, {mesh.n_edges})")
    new_length = float(new_length)
    if not np.isfinite(new_length) or new_length <= 0.0:
        raise ValueError(f"new_length = {new_length!r}: the new edge length must be finite and > 0")
    edge = int(edge)
    if reference:
        outcome = t1_reference(mesh, edge, new_length)
    else:
        outcome = t1_kernel(
            mesh.positions,
            mesh.edge_vertices,
            mesh.edge_shift,
            mesh.half_edge_next,
            mesh.half_edge_face,
            mesh.vertex_half_edges,
            mesh.box,
            edge,
            new_length,
        )
    code, a, b, c, d, info_0, info_1, value = outcome
    bubbles = (int(a), int(b), int(c), int(d))
    reason = _t1_reason(int(code), edge, bubbles, int(info_0), int(info_1), float(value))
    if code == T1_DONE and wrap:
        for vertex in mesh.edge_vertices[edge]:
            wrap_vertex(mesh, int(vertex))
    return T1Record(edge, *bubbles, refused=code != T1_DONE, reason=reason)


def wrap_vertex(mesh: Mesh, vertex: int) -> None:
    """Move ``vertex`` into the box by whole box lengths, keeping its films' offsets correct."""
    image = np.floor(mesh.positions[vertex] / mesh.box).astype(np.int64)
    if not image.any():
        return
    mesh.positions[vertex] -= image * mesh.box
    for h in mesh.vertex_half_edges[vertex]:
        # The tail moved by -image boxes: its head is one image further away. A loop film is
        # listed twice (both half-edges) and correctly ends up unchanged.
        mesh.edge_shift[h >> 1] -= image * (1 - 2 * (h & 1))


# --------------------------------------------------------------------------- checker


def face_walk_reference(mesh: Mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Plain-Python reference of the face walk: per-bubble signed area [length^2], sides, number
    of cycles and summed image offsets (F, 2)."""
    n_faces = mesh.n_bubbles
    area, sides = np.zeros(n_faces), np.zeros(n_faces, dtype=np.int64)
    cycles, offsets = np.zeros(n_faces, dtype=np.int64), np.zeros((n_faces, 2), dtype=np.int64)
    seen = np.zeros(2 * mesh.n_edges, dtype=bool)
    for start in range(2 * mesh.n_edges):
        if seen[start]:
            continue
        k = int(mesh.half_edge_face[start])
        cycles[k] += 1
        h, image = start, np.zeros(2, dtype=np.int64)
        points = []
        while not seen[h]:
            seen[h] = True
            points.append(mesh.positions[_tail(mesh, h)] + image * mesh.box)
            image = image + _shift(mesh, h)
            sides[k] += 1
            h = int(mesh.half_edge_next[h])
        poly = np.array(points) - points[0]
        x, y = poly[:, 0], poly[:, 1]
        area[k] += 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
        offsets[k] += image
    return area, sides, cycles, offsets


def find_crossings_reference(mesh: Mesh) -> set[tuple[int, int]]:
    """All pairs (i < j) of edges that meet away from a shared end: brute force over all pairs
    and the 5 x 5 nearest images, plain NumPy (for tests on small meshes; assumes every film is
    shorter than the box)."""
    points, images = wrapped_segments(mesh.positions, mesh.edge_vertices, mesh.edge_shift, mesh.box)
    pairs = set()
    n_edges = mesh.n_edges
    i, j = np.triu_indices(n_edges, k=1)
    ends = mesh.edge_vertices

    def orient(ax, ay, bx, by, cx, cy):
        return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)

    for kx in range(-2, 3):
        for ky in range(-2, 3):
            shift = np.array([kx, ky]) * mesh.box
            a, b = points[i, :2], points[i, 2:]
            c, d = points[j, :2] + shift, points[j, 2:] + shift
            d1 = orient(*c.T, *d.T, *a.T)
            d2 = orient(*c.T, *d.T, *b.T)
            d3 = orient(*a.T, *b.T, *c.T)
            d4 = orient(*a.T, *b.T, *d.T)
            proper = (d1 * d2 < 0) & (d3 * d4 < 0)
            touching = np.zeros_like(proper)
            for orientation, (s0, s1, pt) in zip(
                (d1, d2, d3, d4), ((c, d, a), (c, d, b), (a, b, c), (a, b, d)), strict=True
            ):
                inside = np.all((np.minimum(s0, s1) <= pt) & (pt <= np.maximum(s0, s1)), axis=1)
                touching |= (orientation == 0) & inside
            shared = np.zeros_like(proper)
            for end_i in range(2):
                for end_j in range(2):
                    same_image = np.all(
                        images[i, 2 * end_i : 2 * end_i + 2]
                        == images[j, 2 * end_j : 2 * end_j + 2] + np.array([kx, ky]),
                        axis=1,
                    )
                    shared |= (ends[i, end_i] == ends[j, end_j]) & same_image
            hits = (proper | touching) & ~shared
            pairs.update(zip(i[hits].tolist(), j[hits].tolist(), strict=True))
    return pairs


def check_topology(mesh: Mesh) -> None:
    """Raise ValueError naming the first broken invariant of a periodic trivalent network.

    Checked in order: every vertex has degree 3 and ``vertex_half_edges`` lists exactly its
    outgoing half-edges; ``half_edge_next`` is a permutation, ``next(h)`` starts at the head of
    ``h`` and stays in the same bubble; each bubble is one closed cycle whose image offsets sum to
    zero; V - E + F = 0 (torus); every area > 0 and their sum equals the box area within 1e-12
    relative; no two films meet except at a shared vertex (binned numba search, O(E)).
    """
    n_vertices, n_edges, n_faces = mesh.n_vertices, mesh.n_edges, mesh.n_bubbles
    n_half = 2 * n_edges
    tails = mesh.half_edge_tail()
    heads = np.empty_like(tails)
    heads[0::2], heads[1::2] = mesh.edge_vertices[:, 1], mesh.edge_vertices[:, 0]
    if tails.size and (tails.min() < 0 or tails.max() >= n_vertices):
        raise ValueError(f"edge_vertices refers to vertices outside [0, {n_vertices})")
    degree = np.bincount(tails, minlength=n_vertices)
    if np.any(degree != 3):
        v = int(np.flatnonzero(degree != 3)[0])
        raise ValueError(f"vertex {v} has degree {degree[v]}, expected 3")
    rows = mesh.vertex_half_edges
    if rows.shape != (n_vertices, 3):
        raise ValueError(f"vertex_half_edges has shape {rows.shape}, expected ({n_vertices}, 3)")
    listed = np.bincount(rows.reshape(-1), minlength=n_half)
    wrong_tail = tails[rows] != np.arange(n_vertices)[:, None]
    if np.any(wrong_tail) or np.any(listed != 1):
        v = int(np.flatnonzero(wrong_tail.any(axis=1) | (listed[rows] != 1).any(axis=1))[0])
        raise ValueError(f"vertex_half_edges[{v}] = {rows[v]} are not the half-edges leaving {v}")
    nxt, face = mesh.half_edge_next, mesh.half_edge_face
    if nxt.shape != (n_half,) or face.shape != (n_half,):
        raise ValueError("half_edge_next and half_edge_face must have shape (2E,)")
    if nxt.min() < 0 or nxt.max() >= n_half or np.any(np.bincount(nxt, minlength=n_half) != 1):
        raise ValueError("half_edge_next is not a permutation of the half-edges")
    bad = np.flatnonzero(tails[nxt] != heads)
    if bad.size:
        h = int(bad[0])
        raise ValueError(
            f"half_edge_next[{h}] = {nxt[h]} starts at vertex {tails[nxt[h]]}, "
            f"not at the head {heads[h]} of half-edge {h}"
        )
    if face.min() < 0 or face.max() >= n_faces:
        raise ValueError(f"half_edge_face refers to bubbles outside [0, {n_faces})")
    bad = np.flatnonzero(face[nxt] != face)
    if bad.size:
        h = int(bad[0])
        raise ValueError(f"half-edges {h} and next {nxt[h]} lie in different bubbles")
    area, sides, cycles, offsets, _ = face_walk_kernel(
        mesh.positions, mesh.edge_vertices, mesh.edge_shift, nxt, face, mesh.box
    )
    if area.size < n_faces or np.any(cycles[:n_faces] != 1):
        counts = np.zeros(n_faces, dtype=np.int64)
        counts[: cycles.size] = cycles[:n_faces]
        k = int(np.flatnonzero(counts != 1)[0])
        raise ValueError(f"bubble {k} is bounded by {counts[k]} cycles, expected 1")
    bad = np.flatnonzero(np.any(offsets != 0, axis=1))
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"the image offsets around bubble {k} sum to {offsets[k]}, not 0")
    if n_vertices - n_edges + n_faces != 0:
        raise ValueError(
            f"V - E + F = {n_vertices} - {n_edges} + {n_faces} = "
            f"{n_vertices - n_edges + n_faces}, expected 0 on a torus"
        )
    if np.any(area <= 0.0):
        k = int(np.argmin(area))
        raise ValueError(f"bubble {k} has non-positive area {area[k]:.6e}")
    box_area = float(mesh.box[0] * mesh.box[1])
    if abs(area.sum() - box_area) > 1e-12 * box_area:
        raise ValueError(
            f"bubble areas sum to {area.sum():.15g}, box area is {box_area:.15g} "
            f"(relative gap {abs(area.sum() - box_area) / box_area:.2e} > 1e-12)"
        )
    i, j = first_crossing_kernel(mesh.positions, mesh.edge_vertices, mesh.edge_shift, mesh.box)
    if i >= 0:
        raise ValueError(f"films {i} and {j} cross (or touch away from a shared vertex)")
