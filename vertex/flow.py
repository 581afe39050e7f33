"""The driven line L: the vertices moved at v0 along x to impose the flow (paper, Fig. boundary).

The walk (paper's "y = 0" read as the line x = x_L, since L runs across the flow): start at the
vertex nearest x = x_L that has a neighbour on the other side of it, then repeatedly step to the
neighbour with larger y whose (unwrapped) x is closest to x_L, until the walk closes on itself
after wrapping once across the box in y. Coordinates are unwrapped along the walk with the edges'
image offsets, so the line is a connected loop of edges even where it crosses the box edge.
"""

from __future__ import annotations

import numpy as np

from .geometry import half_edge_vectors
from .mesh import Mesh

__all__ = ["walk_line", "line_mean_x", "periodic_offset", "LineError"]

# Distances to x_L closer than this are equal [sqrt(A)]: far above the round-off of a relaxed
# foam's positions (~1e-9), far below any film length. Without it the line L through a relaxed
# honeycomb changed with vertex.time_step_safety (the relaxation path decided exact ties), and
# with it the driven boundary: the LB velocity then did not converge with dt.
TIE = 1e-6


class LineError(RuntimeError):
    """The walk could not close a line across the box."""


def periodic_offset(x: float, reference: float, length: float) -> float:
    """x - reference brought into [-length/2, length/2)."""
    return float((x - reference + 0.5 * length) % length - 0.5 * length)


def walk_line(mesh: Mesh, x_line: float) -> np.ndarray:
    """Vertices of the line L near x = ``x_line``, in walk order, int64 shape (n,).

    Parameters
    ----------
    x_line : float
        Mean abscissa of the line [sqrt(A)] (any image: it is taken modulo the box).

    Raises
    ------
    LineError
        When the walk cannot close after wrapping once in y.
    """
    box_x, box_y = mesh.box
    vectors = half_edge_vectors(mesh)
    heads = np.empty(2 * mesh.n_edges, dtype=np.int64)
    heads[0::2] = mesh.edge_vertices[:, 1]
    heads[1::2] = mesh.edge_vertices[:, 0]
    local_x = (mesh.positions[:, 0] - x_line + 0.5 * box_x) % box_x - 0.5 * box_x
    out_x = local_x[:, None] + vectors[mesh.vertex_half_edges, 0]
    crosses = np.any(out_x * local_x[:, None] <= 0.0, axis=1)
    if not np.any(crosses):
        raise LineError(f"no edge crosses x = {x_line!r}")
    candidates = np.flatnonzero(crosses)
    # Ties within TIE are ties: in a relaxed honeycomb several vertices sit at the same |x|,
    # and round-off (which depends on the relaxation's time step) must not choose among them.
    closest = np.abs(local_x[candidates])
    order = candidates[
        np.argsort(np.where(closest <= closest.min() + TIE, -1.0, closest), kind="stable")
    ]
    # A disordered foam can hold a vertex whose three neighbours all lie below it; the walk then
    # takes the least downward step to an unvisited vertex, and if it still fails it is retried
    # from the next start vertex (the next closest to x_L).
    failure = ""
    for start in order[:20]:
        loop, failure = _walk_from(mesh, int(start), local_x[start], vectors, heads)
        if loop is not None:
            return loop
    # Strongly disordered foams can defeat the greedy walk from every start: then take the
    # cheapest loop that wraps once in y (Dijkstra on the covering graph, cost = film length +
    # distance from x_L), which is connected and closed by construction.
    for band in (2.0, 4.0, np.inf):
        loop = _cheapest_loop(mesh, int(order[0]), local_x, vectors, heads, band)
        if loop is not None:
            return loop
    raise LineError(f"no line L near x = {x_line!r}: {failure}")


def _cheapest_loop(
    mesh: Mesh,
    start: int,
    local_x: np.ndarray,
    vectors: np.ndarray,
    heads: np.ndarray,
    band: float,
) -> np.ndarray | None:
    import heapq

    shift_y = np.empty(2 * mesh.n_edges, dtype=np.int64)
    shift_y[0::2] = mesh.edge_shift[:, 1]
    shift_y[1::2] = -mesh.edge_shift[:, 1]
    lengths = np.hypot(vectors[:, 0], vectors[:, 1])
    best = {(start, 0): 0.0}
    parent: dict[tuple[int, int], tuple[int, int]] = {}
    queue = [(0.0, start, 0)]
    target = (start, 1)
    while queue:
        cost, vertex, image = heapq.heappop(queue)
        if (vertex, image) == target:
            break
        if cost > best.get((vertex, image), np.inf) or abs(image) > 1:
            continue
        for h in mesh.vertex_half_edges[vertex]:
            other = int(heads[h])
            if abs(local_x[other]) > band:
                continue
            node = (other, image + int(shift_y[h]))
            step = cost + lengths[h] + abs(local_x[other])
            if step < best.get(node, np.inf):
                best[node] = step
                parent[node] = (vertex, image)
                heapq.heappush(queue, (step, node[0], node[1]))
    if target not in parent:
        return None
    path = []
    node = target
    while node != (start, 0):
        path.append(node[0])
        node = parent[node]
    path.reverse()
    return np.array([start] + path[:-1], dtype=np.int64)


def _walk_from(
    mesh: Mesh, start: int, x: float, vectors: np.ndarray, heads: np.ndarray
) -> tuple[np.ndarray | None, str]:
    box_y = mesh.box[1]
    y = 0.0
    visited = {start: (0, 0.0)}
    path = [start]
    vertex = start
    for _ in range(mesh.n_vertices + 1):
        best, best_dx = -1, np.inf
        for h in mesh.vertex_half_edges[vertex]:
            dx, dy = vectors[h]
            # A step must be closer by more than TIE: the first half-edge wins a tie.
            if dy > 0 and abs(x + dx) < best_dx - TIE:
                best, best_dx = int(h), abs(x + dx)
        if best < 0:
            fresh = [int(h) for h in mesh.vertex_half_edges[vertex] if heads[h] not in visited]
            if not fresh:
                return None, f"vertex {vertex} has no neighbour with larger y"
            best = max(fresh, key=lambda h: vectors[h, 1])
        x += vectors[best, 0]
        y += vectors[best, 1]
        vertex = int(heads[best])
        if vertex in visited:
            index, y_then = visited[vertex]
            wraps = (y - y_then) / box_y
            if abs(wraps - 1.0) > 1e-6:
                return None, f"the walk closed after {wraps:.3f} box heights"
            return np.array(path[index:], dtype=np.int64), ""
        visited[vertex] = (len(path), y)
        path.append(vertex)
    return None, "the walk did not close"


def line_mean_x(mesh: Mesh, line_vertices: np.ndarray) -> float:
    """Circular mean abscissa of the line's vertices, in [0, Lx) [sqrt(A)]."""
    box_x = mesh.box[0]
    phase = 2.0 * np.pi * mesh.positions[line_vertices, 0] / box_x
    angle = np.arctan2(np.sin(phase).mean(), np.cos(phase).mean())
    return float((angle / (2.0 * np.pi) * box_x) % box_x)
