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
    start = int(candidates[np.argmin(np.abs(local_x[candidates]))])
    x, y = local_x[start], 0.0
    visited = {start: (0, 0.0)}
    path = [start]
    vertex = start
    for _ in range(mesh.n_vertices + 1):
        best, best_dx = -1, np.inf
        for h in mesh.vertex_half_edges[vertex]:
            dx, dy = vectors[h]
            if dy > 0 and abs(x + dx) < best_dx:
                best, best_dx = int(h), abs(x + dx)
        if best < 0:
            raise LineError(f"vertex {vertex} has no neighbour with larger y")
        x += vectors[best, 0]
        y += vectors[best, 1]
        vertex = int(heads[best])
        if vertex in visited:
            index, y_then = visited[vertex]
            loop = np.array(path[index:], dtype=np.int64)
            wraps = (y - y_then) / box_y
            if abs(wraps - 1.0) > 1e-6:
                raise LineError(
                    f"the walk near x = {x_line!r} closed after {wraps:.3f} box heights"
                )
            return loop
        visited[vertex] = (len(path), y)
        path.append(vertex)
    raise LineError(f"the walk near x = {x_line!r} did not close")


def line_mean_x(mesh: Mesh, line_vertices: np.ndarray) -> float:
    """Circular mean abscissa of the line's vertices, in [0, Lx) [sqrt(A)]."""
    box_x = mesh.box[0]
    phase = 2.0 * np.pi * mesh.positions[line_vertices, 0] / box_x
    angle = np.arctan2(np.sin(phase).mean(), np.cos(phase).mean())
    return float((angle / (2.0 * np.pi) * box_x) % box_x)
