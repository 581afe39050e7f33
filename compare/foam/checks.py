"""Validity checks of a periodic trivalent foam network.

:func:`network_invariants` works on the raw arrays (the vertex model's ``Mesh`` has the same
ones) and returns a list of human-readable violations; :func:`check_network` raises on any.

What is checked: every vertex has degree 3; ``half_edge_next`` is a permutation, the next
half-edge starts where the previous one ends and stays in the same bubble; every bubble is
exactly one face cycle; V - E + F == 0 (a torus); every face cycle's image offsets sum to zero;
every bubble has positive area and the areas add up to the box area; no two edges cross.

The crossing test bins edges on a uniform grid (cell about twice the mean edge length, each
edge entered in every cell its bounding box touches, periodically) and tests only pairs that
share a cell, so it costs O(E) on average. Edges sharing a vertex are not tested.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .network import FoamNetwork

__all__ = ["check_network", "crossing_pairs", "face_cycles", "network_invariants"]

_SHOWN = 5  # how many offending items a message lists


@njit(cache=True)
def _face_cycles_kernel(tail_position, vector, shift, half_edge_next, half_edge_face):
    n_half = half_edge_next.shape[0]
    cycle_of = np.full(n_half, -1, dtype=np.int64)
    cycle_face = np.empty(n_half, dtype=np.int64)
    cycle_area = np.zeros(n_half)
    cycle_shift = np.zeros((n_half, 2), dtype=np.int64)
    n_cycles = 0
    for start in range(n_half):
        if cycle_of[start] >= 0:
            continue
        cycle_face[n_cycles] = half_edge_face[start]
        px = tail_position[start, 0]
        py = tail_position[start, 1]
        h = start
        while cycle_of[h] < 0:
            cycle_of[h] = n_cycles
            # Shoelace on the corners unwrapped along the cycle.
            cycle_area[n_cycles] += 0.5 * (px * vector[h, 1] - py * vector[h, 0])
            px += vector[h, 0]
            py += vector[h, 1]
            cycle_shift[n_cycles, 0] += shift[h, 0]
            cycle_shift[n_cycles, 1] += shift[h, 1]
            h = half_edge_next[h]
        n_cycles += 1
    return cycle_of, cycle_face[:n_cycles], cycle_area[:n_cycles], cycle_shift[:n_cycles]


def _face_cycles_reference(tail_position, vector, shift, half_edge_next, half_edge_face):
    """Plain-Python version of :func:`_face_cycles_kernel`, for testing it."""
    n_half = len(half_edge_next)
    cycle_of = np.full(n_half, -1, dtype=np.int64)
    faces, areas, shifts = [], [], []
    for start in range(n_half):
        if cycle_of[start] >= 0:
            continue
        corners, total, h = [tail_position[start]], np.zeros(2, dtype=np.int64), start
        while cycle_of[h] < 0:
            cycle_of[h] = len(faces)
            corners.append(corners[-1] + vector[h])
            total += shift[h]
            h = half_edge_next[h]
        x, y = np.array(corners[:-1]).T
        areas.append(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
        faces.append(half_edge_face[start])
        shifts.append(total)
    return cycle_of, np.array(faces), np.array(areas), np.array(shifts).reshape(-1, 2)


def _half_edge_arrays(box, positions, edge_vertices, edge_shift):
    """Tail, head, tail position, vector and image shift of every half-edge (2e, 2e+1)."""
    n_edges = edge_vertices.shape[0]
    vec = positions[edge_vertices[:, 1]] + edge_shift * box - positions[edge_vertices[:, 0]]
    tail = np.empty(2 * n_edges, dtype=np.int64)
    tail[0::2], tail[1::2] = edge_vertices[:, 0], edge_vertices[:, 1]
    head = tail.reshape(-1, 2)[:, ::-1].ravel()
    vector = np.empty((2 * n_edges, 2))
    vector[0::2], vector[1::2] = vec, -vec
    shift = np.empty((2 * n_edges, 2), dtype=np.int64)
    shift[0::2], shift[1::2] = edge_shift, -edge_shift
    return tail, head, positions[tail], vector, shift


def face_cycles(box, positions, edge_vertices, edge_shift, half_edge_next, half_edge_face):
    """Decompose the half-edges into face cycles (``half_edge_next`` must be a permutation).

    Returns
    -------
    cycle_of : ndarray of int64, shape (2E,)
        Cycle index of each half-edge.
    cycle_face : ndarray of int64, shape (C,)
        Bubble of the cycle's first half-edge.
    cycle_area : ndarray, shape (C,)
        Signed area enclosed by the unwrapped cycle [A].
    cycle_shift : ndarray of int64, shape (C, 2)
        Sum of the image offsets along the cycle (zero for a closed bubble) [box lengths].
    """
    _, _, tail_position, vector, shift = _half_edge_arrays(
        np.asarray(box, dtype=float), positions, edge_vertices, edge_shift
    )
    return _face_cycles_kernel(
        tail_position,
        vector,
        shift,
        np.ascontiguousarray(half_edge_next, dtype=np.int64),
        np.ascontiguousarray(half_edge_face, dtype=np.int64),
    )


def _segments_cross(p1, p2, q1, q2):
    """Vectorised test of segments p1p2 and q1q2 (arrays of shape (n, 2)) touching or crossing."""

    def orient(a, b, c):
        return np.sign(
            (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        )

    o1, o2 = orient(p1, p2, q1), orient(p1, p2, q2)
    o3, o4 = orient(q1, q2, p1), orient(q1, q2, p2)
    # Bounding boxes must overlap too, or collinear disjoint segments would count.
    overlap = np.all(
        (np.minimum(p1, p2) <= np.maximum(q1, q2)) & (np.minimum(q1, q2) <= np.maximum(p1, p2)),
        axis=1,
    )
    return (o1 * o2 <= 0) & (o3 * o4 <= 0) & overlap


def crossing_pairs(box, positions, edge_vertices, edge_shift) -> np.ndarray:
    """Pairs of edges that cross or touch, not counting edges that share a vertex.

    Parameters
    ----------
    box : array_like, shape (2,)
        Box lengths [length].
    positions : ndarray, shape (V, 2)
        Vertex positions, wrapped or not [length].
    edge_vertices, edge_shift : ndarray of int64, shape (E, 2)
        Tail/head vertices and head image offsets.

    Returns
    -------
    ndarray of int64, shape (P, 2)
        Each crossing pair once, lower edge index first.
    """
    box = np.asarray(box, dtype=float)
    n_edges = edge_vertices.shape[0]
    if n_edges < 2:
        return np.empty((0, 2), dtype=np.int64)
    tail = positions[edge_vertices[:, 0]]
    tail = tail - np.floor(tail / box) * box
    head = tail + (
        positions[edge_vertices[:, 1]] + edge_shift * box - positions[edge_vertices[:, 0]]
    )
    mean_length = np.mean(np.hypot(*(head - tail).T))
    n_cells = np.maximum(1, np.floor(box / max(2.0 * mean_length, 1e-12))).astype(np.int64)
    n_cells = np.minimum(n_cells, 4096)
    cell = box / n_cells
    low = np.floor(np.minimum(tail, head) / cell).astype(np.int64)
    high = np.floor(np.maximum(tail, head) / cell).astype(np.int64)
    span = high - low + 1
    # Each edge goes into every cell of its bounding box: expand (edge, cx, cy) rows.
    count = span[:, 0] * span[:, 1]
    edge = np.repeat(np.arange(n_edges), count)
    local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    cx = low[edge, 0] + local % span[edge, 0]
    cy = low[edge, 1] + local // span[edge, 0]
    wrap = np.column_stack([np.floor_divide(cx, n_cells[0]), np.floor_divide(cy, n_cells[1])])
    cell_id = np.mod(cx, n_cells[0]) + n_cells[0] * np.mod(cy, n_cells[1])
    order = np.argsort(cell_id, kind="stable")
    edge, wrap, cell_id = edge[order], wrap[order], cell_id[order]
    first, second, relative = [], [], []
    for gap in range(1, len(edge)):
        same = cell_id[gap:] == cell_id[:-gap]
        if not same.any():
            break
        i = np.flatnonzero(same)
        first.append(edge[i])
        second.append(edge[i + gap])
        relative.append(wrap[i + gap] - wrap[i])
    if not first:
        return np.empty((0, 2), dtype=np.int64)
    a, b = np.concatenate(first), np.concatenate(second)
    rel = np.concatenate(relative)
    # Orient pairs (a < b) and drop duplicates found in several cells.
    swap = a > b
    a, b = np.where(swap, b, a), np.where(swap, a, b)
    rel = np.where(swap[:, None], -rel, rel)
    keep = a != b
    candidates = np.unique(np.column_stack([a, b, rel])[keep], axis=0)
    a, b, rel = candidates[:, 0], candidates[:, 1], candidates[:, 2:]
    ends_a, ends_b = edge_vertices[a], edge_vertices[b]
    shares = (
        (ends_a[:, :1] == ends_b[:, :1])
        | (ends_a[:, :1] == ends_b[:, 1:])
        | (ends_a[:, 1:] == ends_b[:, :1])
        | (ends_a[:, 1:] == ends_b[:, 1:])
    ).ravel()
    a, b, rel = a[~shares], b[~shares], rel[~shares]
    offset = -rel * box  # b's segment seen in a's image
    hit = _segments_cross(tail[a], head[a], tail[b] + offset, head[b] + offset)
    return np.unique(np.column_stack([a[hit], b[hit]]), axis=0).astype(np.int64)


def network_invariants(
    box: np.ndarray,
    positions: np.ndarray,
    edge_vertices: np.ndarray,
    edge_shift: np.ndarray,
    half_edge_face: np.ndarray,
    half_edge_next: np.ndarray,
    n_bubbles: int | None = None,
    *,
    area_tolerance: float = 1e-12,
    check_crossings: bool = True,
) -> list[str]:
    """Every violated invariant of a periodic trivalent network, as messages.

    Parameters
    ----------
    box : array_like, shape (2,)
        Box lengths [length].
    positions : ndarray, shape (V, 2)
        Vertex positions [length].
    edge_vertices, edge_shift : ndarray of int64, shape (E, 2)
        Tail/head vertices and head image offsets [box lengths].
    half_edge_face, half_edge_next : ndarray of int64, shape (2E,)
        Bubble on the left and next half-edge counter-clockwise.
    n_bubbles : int, optional
        Number of bubbles F; default ``max(half_edge_face) + 1``.
    area_tolerance : float
        Allowed relative difference between the summed areas and the box area.
    check_crossings : bool
        Whether to run the (O(E)) edge-crossing test.

    Returns
    -------
    list of str
        Empty when the network is valid.
    """
    box = np.asarray(box, dtype=float)
    positions = np.asarray(positions, dtype=float)
    edge_vertices = np.asarray(edge_vertices, dtype=np.int64)
    edge_shift = np.asarray(edge_shift, dtype=np.int64)
    face = np.asarray(half_edge_face, dtype=np.int64)
    nxt = np.asarray(half_edge_next, dtype=np.int64)
    n_vertices, n_edges = positions.shape[0], edge_vertices.shape[0]
    n_half = 2 * n_edges
    if face.shape != (n_half,) or nxt.shape != (n_half,) or edge_shift.shape != (n_edges, 2):
        return [
            f"array shapes disagree: E = {n_edges} edges need half_edge_face and half_edge_next "
            f"of shape ({n_half},) and edge_shift of shape ({n_edges}, 2), got {face.shape}, "
            f"{nxt.shape} and {edge_shift.shape}"
        ]
    n_faces = int(face.max()) + 1 if n_bubbles is None else int(n_bubbles)
    if edge_vertices.min() < 0 or edge_vertices.max() >= n_vertices:
        return [f"edge_vertices refer to vertices outside 0..{n_vertices - 1}"]
    if nxt.min() < 0 or nxt.max() >= n_half or face.min() < 0 or face.max() >= n_faces:
        return ["half_edge_next or half_edge_face hold out-of-range indices"]

    problems = []
    tail, head, _, _, _ = _half_edge_arrays(box, positions, edge_vertices, edge_shift)
    degree = np.bincount(tail, minlength=n_vertices)
    bad = np.flatnonzero(degree != 3)
    if bad.size:
        problems.append(
            f"{bad.size} vertices do not have degree 3, e.g. vertices {bad[:_SHOWN].tolist()} "
            f"have degrees {degree[bad[:_SHOWN]].tolist()}"
        )
    is_permutation = bool(np.all(np.bincount(nxt, minlength=n_half) == 1))
    if not is_permutation:
        problems.append("half_edge_next is not a permutation: some half-edge has two previous")
    bad = np.flatnonzero(tail[nxt] != head)
    if bad.size:
        problems.append(
            f"{bad.size} half-edges are followed by one that does not start at their head, "
            f"e.g. {bad[:_SHOWN].tolist()}"
        )
    bad = np.flatnonzero(face[nxt] != face)
    if bad.size:
        problems.append(
            f"{bad.size} half-edges are followed by one in another bubble, "
            f"e.g. {bad[:_SHOWN].tolist()}"
        )
    euler = n_vertices - n_edges + n_faces
    if euler != 0:
        problems.append(
            f"V - E + F = {n_vertices} - {n_edges} + {n_faces} = {euler}, a torus needs 0"
        )
    if not is_permutation:
        return problems

    _, cycle_face, cycle_area, cycle_shift = face_cycles(
        box, positions, edge_vertices, edge_shift, nxt, face
    )
    cycles_per_face = np.bincount(cycle_face, minlength=n_faces)
    bad = np.flatnonzero(cycles_per_face != 1)
    if bad.size:
        problems.append(
            f"{bad.size} bubbles are not exactly one face cycle, e.g. bubbles "
            f"{bad[:_SHOWN].tolist()} have {cycles_per_face[bad[:_SHOWN]].tolist()} cycles"
        )
    bad = np.flatnonzero(np.any(cycle_shift != 0, axis=1))
    if bad.size:
        problems.append(
            f"{bad.size} face cycles have image offsets that do not sum to zero, e.g. bubbles "
            f"{cycle_face[bad[:_SHOWN]].tolist()} with {cycle_shift[bad[:_SHOWN]].tolist()}"
        )
    bad = np.flatnonzero(cycle_area <= 0.0)
    if bad.size:
        problems.append(
            f"{bad.size} bubbles have area <= 0, e.g. bubbles {cycle_face[bad[:_SHOWN]].tolist()} "
            f"with areas {cycle_area[bad[:_SHOWN]].tolist()}"
        )
    box_area = float(box[0] * box[1])
    relative = abs(cycle_area.sum() - box_area) / box_area
    if relative > area_tolerance:
        problems.append(
            f"bubble areas sum to {cycle_area.sum()!r}, box area is {box_area!r}: relative "
            f"difference {relative:.3g} > {area_tolerance:g}"
        )
    if check_crossings:
        pairs = crossing_pairs(box, positions, edge_vertices, edge_shift)
        if len(pairs):
            problems.append(
                f"{len(pairs)} pairs of edges cross, e.g. edges {pairs[:_SHOWN].tolist()}"
            )
    return problems


def check_network(net: FoamNetwork) -> None:
    """Raise ValueError listing every violated invariant of ``net`` (see the module docstring)."""
    problems = network_invariants(
        net.box,
        net.positions,
        net.edge_vertices,
        net.edge_shift,
        net.half_edge_face,
        net.half_edge_next,
        net.n_bubbles,
    )
    if problems:
        raise ValueError("invalid foam network: " + "; ".join(problems))
