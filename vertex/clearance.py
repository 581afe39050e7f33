"""Clearance of a planar vertex network: the distances the step guard's budget rests on.

:func:`clearance_kernel` measures the clearance c of a valid network bubble by bubble (why that
is the global vertex-film distance: :mod:`vertex.step_guard`); :func:`patch_clearance_kernel`
checks a few bubbles from the positions (after a T1 moved their vertices): each must be a
simple polygon of positive area, and their clearance is returned. Units: sqrt(A).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .mesh import Mesh

__all__ = [
    "clearance",
    "clearance_kernel",
    "clearance_kernel_parallel",
    "clearance_reference",
    "patch_clearance_kernel",
]

CHUNK = 4096  # bubbles per chunk of the threaded measurement


@njit(cache=True)
def _point_segment(px, py, ax, ay, bx, by):
    """Distance [sqrt(A)] from point p to the segment a-b (vertex/film_contact.py uses it)."""
    dx = bx - ax
    dy = by - ay
    length2 = dx * dx + dy * dy
    s = 0.0
    if length2 > 0.0:
        s = ((px - ax) * dx + (py - ay) * dy) / length2
        s = min(1.0, max(0.0, s))
    ex = ax + s * dx - px
    ey = ay + s * dy - py
    return np.sqrt(ex * ex + ey * ey)


@njit(cache=True)
def _polygon_clearance2(points, n, best2):
    """min(best2, squared distance from each vertex to each side not incident to it) of the
    closed polygon ``points[:n + 1]`` (side j runs from point j to j + 1; vertex i is
    incident to sides i - 1 and i). Squared, and each side's terms once: a sqrt and a division
    per pair cost more than the rest (the minimum and its sqrt are exact in any order)."""
    for j in range(n):
        ax = points[j, 0]
        ay = points[j, 1]
        dx = points[j + 1, 0] - ax
        dy = points[j + 1, 1] - ay
        length2 = dx * dx + dy * dy
        inverse = 1.0 / length2 if length2 > 0.0 else 0.0
        for i in range(n):
            if i == j or i == j + 1 or (j == n - 1 and i == 0):
                continue
            px = points[i, 0] - ax
            py = points[i, 1] - ay
            s = min(1.0, max(0.0, (px * dx + py * dy) * inverse))
            ex = s * dx - px
            ey = s * dy - py
            d2 = ex * ex + ey * ey
            if d2 < best2:
                best2 = d2
    return best2


@njit(cache=True)
def unwrap_bubble(edge_vectors, half_edge_next, start, points, halves):
    """Walk one bubble's cycle from half-edge ``start`` in its unwrapped frame.

    Writes the corners, the first at the origin, into ``points[:n + 1]`` (``(N, 2)``, sqrt(A);
    row n is the closing point, equal to row 0 up to rounding) and the half-edge leaving each
    corner into ``halves[:n]``. Returns n, or -1 if the cycle outgrows ``points``.
    """
    h = start
    n = 0
    x = 0.0
    y = 0.0
    while True:
        if n + 1 >= points.shape[0]:
            return -1
        points[n, 0] = x
        points[n, 1] = y
        halves[n] = h
        e = h >> 1
        if h & 1:
            x -= edge_vectors[e, 0]
            y -= edge_vectors[e, 1]
        else:
            x += edge_vectors[e, 0]
            y += edge_vectors[e, 1]
        n += 1
        h = half_edge_next[h]
        if h == start:
            break
    points[n, 0] = x
    points[n, 1] = y
    return n


@njit(cache=True)
def _faces_clearance2(edge_vectors, half_edge_next, face_first, points, first, stop):
    """Squared clearance of the bubbles first..stop - 1 (-1 if a cycle outgrows ``points``)."""
    best2 = np.inf
    halves = np.empty(points.shape[0], dtype=np.int64)
    for f in range(first, stop):
        n = unwrap_bubble(edge_vectors, half_edge_next, face_first[f], points, halves)
        if n < 0:
            return -1.0
        best2 = _polygon_clearance2(points, n, best2)
    return best2


@njit(cache=True)
def clearance_kernel(edge_vectors, half_edge_next, face_first, points):
    """Smallest distance from a vertex to a side of one of its bubbles not incident to it.

    Parameters
    ----------
    edge_vectors : ndarray, shape (E, 2)
        Tail-to-head vectors [sqrt(A)] of the present positions.
    half_edge_next, face_first : int64 arrays, shapes (2E,), (F,)
    points : ndarray, shape (N, 2)
        Scratch for one bubble's unwrapped polygon (N = 2E + 1 holds any cycle).

    Returns
    -------
    float
        The clearance c [sqrt(A)] (module docstring); inf for a network without such pairs;
        -1 if a bubble has N sides or more.
    """
    n_faces = face_first.shape[0]
    best2 = _faces_clearance2(edge_vectors, half_edge_next, face_first, points, 0, n_faces)
    return np.sqrt(best2) if best2 >= 0.0 else -1.0


@njit(cache=True, parallel=True)
def clearance_kernel_parallel(edge_vectors, half_edge_next, face_first):
    """:func:`clearance_kernel` on numba's threads: chunks of bubbles, each chunk's minimum,
    then the minimum of those (exact in any order: the serial value bit for bit). -1 if a
    bubble has more than 255 sides (the caller then runs the serial kernel)."""
    n_faces = face_first.shape[0]
    n_chunks = (n_faces + CHUNK - 1) // CHUNK
    minima = np.empty(n_chunks)
    for c in prange(n_chunks):
        points = np.empty((256, 2))
        stop = min(n_faces, (c + 1) * CHUNK)
        minima[c] = _faces_clearance2(
            edge_vectors, half_edge_next, face_first, points, c * CHUNK, stop
        )
    best2 = np.inf
    for c in range(n_chunks):
        if minima[c] < 0.0:
            return -1.0
        if minima[c] < best2:
            best2 = minima[c]
    return np.sqrt(best2)


@njit(cache=True)
def _orientation(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(cache=True)
def patch_clearance_kernel(
    positions, edge_vertices, edge_shift, box, half_edge_next, face_first, faces, points
):
    """Clearance of the listed bubbles, or -1 if one of them is not a simple positive polygon.

    Each bubble is walked from the present positions (not from stored edge vectors: it is
    called after a T1 moved its vertices), unwrapped from its first tail.

    Parameters
    ----------
    positions : ndarray, shape (V, 2)
    edge_vertices, edge_shift : int64 arrays, shape (E, 2)
    box : ndarray, shape (2,)
    half_edge_next, face_first : int64 arrays, shapes (2E,), (F,)
    faces : int64 array, shape (K,)
        The bubbles to check.
    points : ndarray, shape (>= longest cycle + 1, 2)
        Scratch for one bubble's polygon.

    Returns
    -------
    float
        The smallest distance [sqrt(A)] from a vertex of a listed bubble to a side of that
        bubble not incident to it (inf if there is none); -1 if a bubble has signed area <= 0,
        a vertex on a non-incident side, or two sides crossing.
    """
    best2 = np.inf
    for k in range(faces.shape[0]):
        start = face_first[faces[k]]
        h = start
        n = 0
        x = 0.0
        y = 0.0
        twice_area = 0.0
        while True:
            if n + 1 >= points.shape[0]:
                return -1.0  # a cycle longer than the scratch: let the full check decide
            points[n, 0] = x
            points[n, 1] = y
            e = h >> 1
            tail = edge_vertices[e, 0]
            head = edge_vertices[e, 1]
            dx = positions[head, 0] + edge_shift[e, 0] * box[0] - positions[tail, 0]
            dy = positions[head, 1] + edge_shift[e, 1] * box[1] - positions[tail, 1]
            if h & 1:
                dx = -dx
                dy = -dy
            twice_area += x * dy - y * dx
            x += dx
            y += dy
            n += 1
            h = half_edge_next[h]
            if h == start:
                break
        points[n, 0] = x
        points[n, 1] = y
        if not twice_area > 0.0:
            return -1.0
        best2 = _polygon_clearance2(points, n, best2)
        if not best2 > 0.0:
            return -1.0
        # No vertex touches a side, so two sides can only meet by crossing: a proper
        # intersection of non-adjacent sides j < m (a zero orientation counts as one).
        for j in range(n):
            for m in range(j + 2, n):
                if j == 0 and m == n - 1:
                    continue
                ax, ay = points[j, 0], points[j, 1]
                bx, by = points[j + 1, 0], points[j + 1, 1]
                cx, cy = points[m, 0], points[m, 1]
                qx, qy = points[m + 1, 0], points[m + 1, 1]
                if (
                    _orientation(ax, ay, bx, by, cx, cy) * _orientation(ax, ay, bx, by, qx, qy)
                    <= 0.0
                    and _orientation(cx, cy, qx, qy, ax, ay) * _orientation(cx, cy, qx, qy, bx, by)
                    <= 0.0
                ):
                    return -1.0
    return np.sqrt(best2)


def clearance(edge_vectors: np.ndarray, mesh: Mesh, face_first: np.ndarray) -> float:
    """The clearance c [sqrt(A)] of ``mesh`` (numba); ``edge_vectors`` (E, 2) of its positions."""
    points = np.empty((2 * mesh.n_edges + 1, 2))
    return float(clearance_kernel(edge_vectors, mesh.half_edge_next, face_first, points))


def clearance_reference(mesh: Mesh, face_first: np.ndarray) -> float:
    """Plain-NumPy reference of :func:`clearance`: every bubble's polygon, all vertex-side pairs."""
    tail, head = mesh.edge_vertices[:, 0], mesh.edge_vertices[:, 1]
    vectors = mesh.positions[head] + mesh.edge_shift * mesh.box - mesh.positions[tail]
    best = np.inf
    for start in face_first:
        steps, h = [], int(start)
        while True:
            steps.append(vectors[h >> 1] * (1 - 2 * (h & 1)))
            h = int(mesh.half_edge_next[h])
            if h == start:
                break
        n = len(steps)
        points = np.vstack([np.zeros(2), np.cumsum(steps, axis=0)])
        a, b = points[:-1], points[1:]  # side j: a[j] -> b[j]
        for i in range(n):
            sides = np.array([j for j in range(n) if j not in (i, (i - 1) % n)], dtype=int)
            if not sides.size:
                continue
            ab = b[sides] - a[sides]
            length2 = np.sum(ab * ab, axis=1)
            s = np.where(
                length2 > 0,
                np.sum((points[i] - a[sides]) * ab, axis=1) / np.where(length2 > 0, length2, 1),
                0.0,
            )
            near = a[sides] + np.clip(s, 0.0, 1.0)[:, None] * ab
            best = min(best, float(np.min(np.hypot(*(near - points[i]).T))))
    return best
