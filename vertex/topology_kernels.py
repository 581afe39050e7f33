"""Numba kernels behind :mod:`vertex.topology`: edge lengths, the short-edge scan, face walks,
the neighbour-exclusion pass and the binned edge-crossing search.

Every kernel takes plain arrays and scalars (the :class:`vertex.mesh.Mesh` conventions: tail
``edge_vertices[e, 0]``, head seen at ``positions[head] + edge_shift[e] * box``, half-edge ``2e``
tail -> head and ``2e + 1`` back). Its plain-NumPy reference lives in :mod:`vertex.topology` and a
test checks that the two agree.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _edge_length(positions, edge_vertices, edge_shift, box, e):
    tail = edge_vertices[e, 0]
    head = edge_vertices[e, 1]
    # Same operation order as the NumPy reference, so both round identically.
    dx = (positions[head, 0] + edge_shift[e, 0] * box[0]) - positions[tail, 0]
    dy = (positions[head, 1] + edge_shift[e, 1] * box[1]) - positions[tail, 1]
    return np.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def edge_lengths_kernel(positions, edge_vertices, edge_shift, box):
    """Length of every edge, shape (E,) [length]."""
    n_edges = edge_vertices.shape[0]
    out = np.empty(n_edges)
    for e in range(n_edges):
        out[e] = _edge_length(positions, edge_vertices, edge_shift, box, e)
    return out


@njit(cache=True)
def short_edges_kernel(positions, edge_vertices, edge_shift, box, epsilon):
    """Ids of the edges shorter than ``epsilon``, shortest first (ties by id), int64.

    Two passes (count, then fill) so that nothing of size E is allocated: the scan runs every
    step and the answer is almost always empty.
    """
    n_edges = edge_vertices.shape[0]
    count = 0
    for e in range(n_edges):
        if _edge_length(positions, edge_vertices, edge_shift, box, e) < epsilon:
            count += 1
    ids = np.empty(count, dtype=np.int64)
    lengths = np.empty(count)
    k = 0
    for e in range(n_edges):
        if k == count:
            break
        length = _edge_length(positions, edge_vertices, edge_shift, box, e)
        if length < epsilon:
            ids[k] = e
            lengths[k] = length
            k += 1
    order = np.argsort(lengths, kind="mergesort")
    return ids[order]


@njit(cache=True)
def non_adjacent_kernel(edges, edge_vertices, vertex_half_edges):
    """Greedy subset of ``edges`` (in their order) whose ends are pairwise neither equal nor
    joined by an edge, int64."""
    blocked = np.zeros(vertex_half_edges.shape[0], dtype=np.bool_)
    keep = np.zeros(edges.shape[0], dtype=np.bool_)
    for i in range(edges.shape[0]):
        e = edges[i]
        if blocked[edge_vertices[e, 0]] or blocked[edge_vertices[e, 1]]:
            continue
        keep[i] = True
        for end in range(2):
            vertex = edge_vertices[e, end]
            blocked[vertex] = True
            for k in range(3):
                h = vertex_half_edges[vertex, k]
                blocked[edge_vertices[h >> 1, 1 - (h & 1)]] = True
    return edges[keep]


@njit(cache=True)
def face_walk_kernel(positions, edge_vertices, edge_shift, half_edge_next, half_edge_face, box):
    """Walk every cycle of ``half_edge_next``.

    Assumes ``half_edge_next`` is a permutation whose ``next(h)`` starts at the head of ``h``
    (checked before). Returns, per bubble (F = ``n_faces``): signed area [length^2] (shoelace in
    the cycle's unwrapped frame), number of sides, number of cycles carrying its label, and the
    summed image offsets of its cycle(s) (F, 2); plus the first half-edge whose label differs from
    its cycle's start, or -1.
    """
    n_faces = 0
    for h in range(half_edge_face.shape[0]):
        n_faces = max(n_faces, half_edge_face[h] + 1)
    n_half = half_edge_next.shape[0]
    visited = np.zeros(n_half, dtype=np.bool_)
    area = np.zeros(n_faces)
    sides = np.zeros(n_faces, dtype=np.int64)
    cycles = np.zeros(n_faces, dtype=np.int64)
    offsets = np.zeros((n_faces, 2), dtype=np.int64)
    mixed = -1
    for start in range(n_half):
        if visited[start]:
            continue
        face = half_edge_face[start]
        cycles[face] += 1
        start_tail = edge_vertices[start >> 1, start & 1]
        x0 = positions[start_tail, 0]
        y0 = positions[start_tail, 1]
        ix = 0
        iy = 0
        twice_area = 0.0
        h = start
        while True:
            visited[h] = True
            if half_edge_face[h] != face and mixed < 0:
                mixed = h
            e = h >> 1
            sign = 1 - 2 * (h & 1)
            tail = edge_vertices[e, h & 1]
            head = edge_vertices[e, 1 - (h & 1)]
            # Coordinates relative to the cycle's first vertex, computed from the stored positions
            # and the accumulated image, so a head and the next tail are the same floats.
            tx = positions[tail, 0] + ix * box[0] - x0
            ty = positions[tail, 1] + iy * box[1] - y0
            ix += sign * edge_shift[e, 0]
            iy += sign * edge_shift[e, 1]
            hx = positions[head, 0] + ix * box[0] - x0
            hy = positions[head, 1] + iy * box[1] - y0
            twice_area += tx * hy - hx * ty
            sides[face] += 1
            h = half_edge_next[h]
            if h == start:
                break
        area[face] += 0.5 * twice_area
        offsets[face, 0] += ix
        offsets[face, 1] += iy
    return area, sides, cycles, offsets, mixed


@njit(cache=True)
def _orientation(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(cache=True)
def _on_segment(ax, ay, bx, by, px, py):
    return min(ax, bx) <= px <= max(ax, bx) and min(ay, by) <= py <= max(ay, by)


@njit(cache=True)
def segments_intersect(ax, ay, bx, by, cx, cy, dx, dy):
    """Whether the closed segments [a, b] and [c, d] meet (crossing, touching or overlapping)."""
    d1 = _orientation(cx, cy, dx, dy, ax, ay)
    d2 = _orientation(cx, cy, dx, dy, bx, by)
    d3 = _orientation(ax, ay, bx, by, cx, cy)
    d4 = _orientation(ax, ay, bx, by, dx, dy)
    if ((d1 > 0.0 and d2 < 0.0) or (d1 < 0.0 and d2 > 0.0)) and (
        (d3 > 0.0 and d4 < 0.0) or (d3 < 0.0 and d4 > 0.0)
    ):
        return True
    if d1 == 0.0 and _on_segment(cx, cy, dx, dy, ax, ay):
        return True
    if d2 == 0.0 and _on_segment(cx, cy, dx, dy, bx, by):
        return True
    if d3 == 0.0 and _on_segment(ax, ay, bx, by, cx, cy):
        return True
    if d4 == 0.0 and _on_segment(ax, ay, bx, by, dx, dy):
        return True
    return False


@njit(cache=True)
def wrapped_segments(positions, edge_vertices, edge_shift, box):
    """Every edge as a segment whose tail is wrapped into the box.

    Returns the end points (E, 4) = (tail x, tail y, head x, head y) [length] and the integer image
    of each end relative to its vertex's wrapped position (E, 4) = (tail ix, iy, head ix, iy); the
    tail's image is always 0, so two ends are the same point exactly when vertex and image agree.
    """
    n_vertices = positions.shape[0]
    cell = np.empty((n_vertices, 2), dtype=np.int64)
    wrapped = np.empty((n_vertices, 2))
    for v in range(n_vertices):
        for k in range(2):
            cell[v, k] = int(np.floor(positions[v, k] / box[k]))
            wrapped[v, k] = positions[v, k] - cell[v, k] * box[k]
    n_edges = edge_vertices.shape[0]
    points = np.empty((n_edges, 4))
    images = np.zeros((n_edges, 4), dtype=np.int64)
    for e in range(n_edges):
        tail = edge_vertices[e, 0]
        head = edge_vertices[e, 1]
        for k in range(2):
            image = edge_shift[e, k] + cell[head, k] - cell[tail, k]
            points[e, k] = wrapped[tail, k]
            points[e, 2 + k] = wrapped[head, k] + image * box[k]
            images[e, 2 + k] = image
    return points, images


@njit(cache=True)
def _share_end(edge_vertices, images, i, j, kx, ky):
    for a in range(2):
        for b in range(2):
            if (
                edge_vertices[i, a] == edge_vertices[j, b]
                and images[i, 2 * a] == images[j, 2 * b] + kx
                and images[i, 2 * a + 1] == images[j, 2 * b + 1] + ky
            ):
                return True
    return False


@njit(cache=True)
def _pair_crossing(points, images, edge_vertices, box, i, j):
    """(kx, ky, True) for an image of edge j that meets edge i away from a shared end, else
    (0, 0, False). The candidate images are those whose bounding boxes overlap edge i's, widened
    by a rounding margin."""
    xmin_i = min(points[i, 0], points[i, 2])
    xmax_i = max(points[i, 0], points[i, 2])
    ymin_i = min(points[i, 1], points[i, 3])
    ymax_i = max(points[i, 1], points[i, 3])
    xmin_j = min(points[j, 0], points[j, 2])
    xmax_j = max(points[j, 0], points[j, 2])
    ymin_j = min(points[j, 1], points[j, 3])
    ymax_j = max(points[j, 1], points[j, 3])
    margin = 1e-9
    for kx in range(
        int(np.ceil((xmin_i - xmax_j) / box[0] - margin)),
        int(np.floor((xmax_i - xmin_j) / box[0] + margin)) + 1,
    ):
        for ky in range(
            int(np.ceil((ymin_i - ymax_j) / box[1] - margin)),
            int(np.floor((ymax_i - ymin_j) / box[1] + margin)) + 1,
        ):
            if _share_end(edge_vertices, images, i, j, kx, ky):
                continue
            sx = kx * box[0]
            sy = ky * box[1]
            if segments_intersect(
                points[i, 0],
                points[i, 1],
                points[i, 2],
                points[i, 3],
                points[j, 0] + sx,
                points[j, 1] + sy,
                points[j, 2] + sx,
                points[j, 3] + sy,
            ):
                return kx, ky, True
    return 0, 0, False


@njit(cache=True)
def first_crossing_kernel(positions, edge_vertices, edge_shift, box):
    """A pair of edges (i, j) that meet anywhere but at a shared end, or (-1, -1).

    Edges are binned on a periodic grid of cells about two mean edge lengths wide; each edge goes
    into every cell its bounding box touches, so two edges that meet share a cell. Cost O(E) for
    a foam of bounded edge density. Not detected: a film longer than the box meeting its own
    periodic image.
    """
    n_edges = edge_vertices.shape[0]
    points, images = wrapped_segments(positions, edge_vertices, edge_shift, box)
    mean_length = 0.0
    for e in range(n_edges):
        mean_length += np.hypot(points[e, 2] - points[e, 0], points[e, 3] - points[e, 1])
    mean_length = max(mean_length / max(n_edges, 1), 1e-12 * max(box[0], box[1]))
    n_cells = np.empty(2, dtype=np.int64)
    for k in range(2):
        n_cells[k] = max(1, min(int(box[k] / (2.0 * mean_length)), 4 * n_edges + 1))
    width = box / n_cells
    margin = 1e-9 * max(box[0], box[1])
    lo = np.empty((n_edges, 2), dtype=np.int64)
    span = np.empty((n_edges, 2), dtype=np.int64)
    counts = np.zeros(n_cells[0] * n_cells[1] + 1, dtype=np.int64)
    for e in range(n_edges):
        for k in range(2):
            first = int(np.floor((min(points[e, k], points[e, 2 + k]) - margin) / width[k]))
            last = int(np.floor((max(points[e, k], points[e, 2 + k]) + margin) / width[k]))
            lo[e, k] = first
            span[e, k] = min(last - first + 1, n_cells[k])
        for a in range(span[e, 0]):
            for b in range(span[e, 1]):
                cx = (lo[e, 0] + a) % n_cells[0]
                cy = (lo[e, 1] + b) % n_cells[1]
                counts[cx * n_cells[1] + cy + 1] += 1
    starts = np.cumsum(counts)
    fill = starts[:-1].copy()
    members = np.empty(starts[-1], dtype=np.int64)
    for e in range(n_edges):
        for a in range(span[e, 0]):
            for b in range(span[e, 1]):
                cx = (lo[e, 0] + a) % n_cells[0]
                cy = (lo[e, 1] + b) % n_cells[1]
                c = cx * n_cells[1] + cy
                members[fill[c]] = e
                fill[c] += 1
    for c in range(n_cells[0] * n_cells[1]):
        for a in range(starts[c], starts[c + 1]):
            for b in range(a + 1, starts[c + 1]):
                i = members[a]
                j = members[b]
                if i == j:
                    continue
                _, _, hit = _pair_crossing(points, images, edge_vertices, box, i, j)
                if hit:
                    return min(i, j), max(i, j)
    return -1, -1


# T1 outcome codes shared by :func:`t1_kernel` and the reference in :mod:`vertex.topology`.
T1_DONE = 0
T1_LOOP = 1
T1_SAME_SIDES = 2
T1_SAME_ENDS = 3
T1_NOT_DISTINCT = 4
T1_FILMS_NOT_DISTINCT = 5
T1_SIDES = 6
T1_ZERO_LENGTH = 7
T1_AREA = 8
T1_CROSSING = 9


@njit(cache=True)
def _cycle_sides(half_edge_next, h):
    sides = 1
    k = half_edge_next[h]
    while k != h:
        sides += 1
        k = half_edge_next[k]
    return sides


@njit(cache=True)
def t1_kernel(
    positions,
    edge_vertices,
    edge_shift,
    half_edge_next,
    half_edge_face,
    vertex_half_edges,
    box,
    edge,
    new_length,
):
    """The T1 of :func:`vertex.topology.apply_t1` in place, or a refusal leaving arrays unchanged.

    Returns (code, a, b, c, d, info_0, info_1, value): a ``T1_*`` code, the four bubbles, and the
    code's details (loop vertex; bubble and side count; bubble and its area [length^2]; the two
    films that would meet).
    """
    nxt = half_edge_next
    face = half_edge_face
    h = 2 * edge
    t = h + 1
    u = edge_vertices[edge, 0]
    w = edge_vertices[edge, 1]
    n = nxt[h]
    m = nxt[t]
    p = nxt[m ^ 1] ^ 1
    q = nxt[n ^ 1] ^ 1
    a = face[h]
    b = face[t]
    c = face[m ^ 1]
    d = face[n ^ 1]
    fx = edge_shift[edge, 0]
    fy = edge_shift[edge, 1]
    vx = positions[w, 0] + fx * box[0] - positions[u, 0]
    vy = positions[w, 1] + fy * box[1] - positions[u, 1]
    length = np.hypot(vx, vy)
    if u == w:
        return T1_LOOP, a, b, c, d, u, 0, 0.0
    if a == b:
        return T1_SAME_SIDES, a, b, c, d, a, 0, 0.0
    if c == d:
        return T1_SAME_ENDS, a, b, c, d, c, 0, 0.0
    if a == c or a == d or b == c or b == d:
        return T1_NOT_DISTINCT, a, b, c, d, 0, 0, 0.0
    films = np.array([edge, p >> 1, n >> 1, m >> 1, q >> 1])
    for i in range(5):
        for j in range(i + 1, 5):
            if films[i] == films[j]:
                return T1_FILMS_NOT_DISTINCT, a, b, c, d, 0, 0, 0.0
    sides_a = _cycle_sides(nxt, h)
    sides_b = _cycle_sides(nxt, t)
    if sides_a <= 3:
        return T1_SIDES, a, b, c, d, a, sides_a, 0.0
    if sides_b <= 3:
        return T1_SIDES, a, b, c, d, b, sides_b, 0.0
    if length == 0.0:
        return T1_ZERO_LENGTH, a, b, c, d, 0, 0, 0.0

    saved_positions = positions[np.array([u, w])].copy()
    touched = np.array([n >> 1, m >> 1])
    saved_vertices = edge_vertices[touched].copy()
    saved_shift = edge_shift[touched].copy()
    links = np.array([p, q, m ^ 1, t, n ^ 1, h])
    saved_next = nxt[links].copy()
    saved_rows = vertex_half_edges[np.array([u, w])].copy()

    # Same operation order as the reference, so both give the same floats.
    nx_ = -vy / length
    ny_ = vx / length
    mx = positions[u, 0] + 0.5 * vx
    my = positions[u, 1] + 0.5 * vy
    half = 0.5 * new_length
    positions[u, 0] = mx + half * nx_
    positions[u, 1] = my + half * ny_
    positions[w, 0] = (mx - half * nx_) - fx * box[0]
    positions[w, 1] = (my - half * ny_) - fy * box[1]
    sign_n = 1 - 2 * (n & 1)
    sign_m = 1 - 2 * (m & 1)
    edge_vertices[n >> 1, n & 1] = u
    edge_shift[n >> 1, 0] += fx * sign_n
    edge_shift[n >> 1, 1] += fy * sign_n
    edge_vertices[m >> 1, m & 1] = w
    edge_shift[m >> 1, 0] -= fx * sign_m
    edge_shift[m >> 1, 1] -= fy * sign_m
    nxt[p] = n
    nxt[q] = m
    nxt[m ^ 1] = t
    nxt[t] = p ^ 1
    nxt[n ^ 1] = h
    nxt[h] = q ^ 1
    face[h] = d
    face[t] = c
    for k in range(3):
        if vertex_half_edges[u, k] == m:
            vertex_half_edges[u, k] = n
        if vertex_half_edges[w, k] == n:
            vertex_half_edges[w, k] = m

    code, info_0, info_1, value = _t1_patch_problem(
        positions,
        edge_vertices,
        edge_shift,
        nxt,
        face,
        box,
        films,
        np.array([n, m, p ^ 1, h]),
        u,
        w,
        fx,
        fy,
    )
    if code != T1_DONE:
        positions[u] = saved_positions[0]
        positions[w] = saved_positions[1]
        edge_vertices[touched] = saved_vertices
        edge_shift[touched] = saved_shift
        nxt[links] = saved_next
        face[h] = a
        face[t] = b
        vertex_half_edges[u] = saved_rows[0]
        vertex_half_edges[w] = saved_rows[1]
    return code, a, b, c, d, info_0, info_1, value


@njit(cache=True)
def _t1_patch_problem(
    positions, edge_vertices, edge_shift, nxt, face, box, films, starts, u, w, fx, fy
):
    """Check the four bubbles around a performed T1 (see ``_local_geometry_problem`` in
    :mod:`vertex.topology` for why that suffices). Returns (code, info_0, info_1, value)."""
    total = 0
    for s in range(4):
        total += _cycle_sides(nxt, starts[s])
    seg_edge = np.empty(total, dtype=np.int64)
    seg_ends = np.empty((total, 2), dtype=np.int64)
    seg_points = np.empty((total, 4))
    seen = np.zeros(total, dtype=np.bool_)  # first occurrence of each film
    row = 0
    for s in range(4):
        start = starts[s]
        if s == 1:  # b's walk starts at w, seen in u's frame
            ox = positions[w, 0] + fx * box[0]
            oy = positions[w, 1] + fy * box[1]
        else:
            ox = positions[u, 0]
            oy = positions[u, 1]
        px = ox
        py = oy
        twice_area = 0.0
        k = start
        while True:
            e = k >> 1
            tail = edge_vertices[e, k & 1]
            head = edge_vertices[e, 1 - (k & 1)]
            sign = 1 - 2 * (k & 1)
            hx = ((positions[head, 0] + sign * edge_shift[e, 0] * box[0]) - positions[tail, 0]) + px
            hy = ((positions[head, 1] + sign * edge_shift[e, 1] * box[1]) - positions[tail, 1]) + py
            seg_edge[row] = e
            seg_ends[row, 0] = tail
            seg_ends[row, 1] = head
            seg_points[row, 0] = px
            seg_points[row, 1] = py
            seg_points[row, 2] = hx
            seg_points[row, 3] = hy
            first = True
            for r in range(row):
                if seg_edge[r] == e:
                    first = False
                    break
            seen[row] = first
            row += 1
            twice_area += (px - ox) * (hy - oy) - (hx - ox) * (py - oy)
            px = hx
            py = hy
            k = nxt[k]
            if k == start:
                break
        area = 0.5 * twice_area
        if not area > 0.0:
            return T1_AREA, face[start], 0, area
    tolerance = 1e-9 * max(box[0], box[1])
    for f in range(5):
        mine = -1
        for r in range(total):
            if seen[r] and seg_edge[r] == films[f]:
                mine = r
                break
        for r in range(total):
            if not seen[r] or seg_edge[r] == films[f]:
                continue
            shared = False
            for x in range(2):
                for y in range(2):
                    if (
                        seg_ends[mine, x] == seg_ends[r, y]
                        and abs(seg_points[mine, 2 * x] - seg_points[r, 2 * y]) < tolerance
                        and abs(seg_points[mine, 2 * x + 1] - seg_points[r, 2 * y + 1]) < tolerance
                    ):
                        shared = True
            if shared:
                continue
            if segments_intersect(
                seg_points[mine, 0],
                seg_points[mine, 1],
                seg_points[mine, 2],
                seg_points[mine, 3],
                seg_points[r, 0],
                seg_points[r, 1],
                seg_points[r, 2],
                seg_points[r, 3],
            ):
                return T1_CROSSING, films[f], seg_edge[r], 0.0
    return T1_DONE, 0, 0, 0.0
