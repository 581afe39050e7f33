"""What a rejected vertex step puts back (:class:`StepSnapshot`, used by the step guard)."""

from __future__ import annotations

import numpy as np
from numba import njit

from .mesh import Mesh

__all__ = ["StepSnapshot"]


@njit(cache=True)
def _patch_half_edges(faces, face_first, half_edge_next, out):
    """Every half-edge on the cycles of ``faces`` and its twin, into ``out``; returns the count
    (-1 if ``out`` is too short)."""
    n = 0
    for k in range(faces.shape[0]):
        start = face_first[faces[k]]
        h = start
        while True:
            if n + 2 > out.shape[0]:
                return -1
            out[n] = h
            out[n + 1] = h ^ 1
            n += 2
            h = half_edge_next[h]
            if h == start:
                break
    return n


class StepSnapshot:
    """What a rejected step puts back, taken lazily, at the first point of a try that changes a
    part of the state and may be rejected (:meth:`vertex.integrate.Stepper._try_step`): a step
    the budget vouches for, with no T1 candidate, copies nothing.

    - :meth:`take`: all positions and velocities (V, 2) (into buffers kept between steps),
      before a checked move;
    - :meth:`take_rows`: some rows of one array: the candidates' ends' velocities before the
      refractory hold (it and a refused T1 change only those), the line's positions before it
      moves in a T1 step;
    - :meth:`take_t1`: before one T1, the rows it can change: positions of the edge's ends and
      the connectivity of its four bubbles (``half_edge_next`` and ``half_edge_face`` of their
      cycles, ``edge_vertices`` and ``edge_shift`` of those films, ``vertex_half_edges`` of
      their ends, ``face_first`` of those bubbles). Copying the whole connectivity instead cost
      1.7 ms a T1 step on 1e5 bubbles (a tenth of a step).

    :meth:`put_back` restores them in reverse order of taking, so every row ends with its value
    from before the try. The refractory memory needs nothing: its release is idempotent at a
    fixed state, and it is only advanced when a step is kept.
    """

    def __init__(self) -> None:
        self.positions = np.empty((0, 2))
        self.velocity = np.empty((0, 2))
        self.held = False  # all positions and velocities of this try are in the buffers
        # (array name, rows or None for all, values), in order of taking
        self.entries: list[tuple[str, np.ndarray | None, np.ndarray]] = []
        self._half_edges = np.empty(256, dtype=np.int64)  # four bubbles' cycles and twins

    def clear(self) -> None:
        """A new try: nothing of it is held yet."""
        self.held = False
        self.entries = []

    def take(self, mesh: Mesh, velocity: np.ndarray) -> None:
        """Keep all positions (V, 2) and velocities (V, 2) [U], once a try."""
        if self.held:
            return
        if self.positions.shape != mesh.positions.shape:
            self.positions = np.empty_like(mesh.positions)
            self.velocity = np.empty_like(velocity)
        np.copyto(self.positions, mesh.positions)
        np.copyto(self.velocity, velocity)
        self.held = True
        self.entries += [("positions", None, self.positions), ("velocity", None, self.velocity)]

    def take_rows(self, name: str, array: np.ndarray, rows: np.ndarray) -> None:
        """Keep ``array[rows]``; ``name`` is the array's (a mesh attribute, ``velocity`` or
        ``face_first``)."""
        rows = np.array(rows, dtype=np.int64)  # a copy: ``rows`` may be a view of a buffer
        self.entries.append((name, rows, array[rows]))

    def take_t1(self, mesh: Mesh, face_first: np.ndarray, edge: int) -> None:
        """Keep what a T1 on ``edge`` can change (class docstring)."""
        ends = mesh.edge_vertices[edge]
        faces = np.unique(mesh.half_edge_face[mesh.vertex_half_edges[ends].ravel()])
        count = _patch_half_edges(faces, face_first, mesh.half_edge_next, self._half_edges)
        while count < 0:  # grown as needed, up to every cycle once with the twins (4E)
            if self._half_edges.shape[0] >= 4 * mesh.n_edges:
                raise RuntimeError("the bubbles' cycles hold more than all half-edges")
            size = min(4 * mesh.n_edges, 2 * self._half_edges.shape[0])
            self._half_edges = np.empty(size, dtype=np.int64)
            count = _patch_half_edges(faces, face_first, mesh.half_edge_next, self._half_edges)
        half_edges = self._half_edges[:count]
        films = half_edges >> 1
        self.take_rows("positions", mesh.positions, ends)
        self.take_rows("half_edge_next", mesh.half_edge_next, half_edges)
        self.take_rows("half_edge_face", mesh.half_edge_face, half_edges)
        self.take_rows("edge_vertices", mesh.edge_vertices, films)
        self.take_rows("edge_shift", mesh.edge_shift, films)
        self.take_rows("vertex_half_edges", mesh.vertex_half_edges, mesh.edge_vertices[films])
        self.take_rows("face_first", face_first, mesh.half_edge_face[half_edges])

    def put_back(self, mesh: Mesh, face_first: np.ndarray, velocity: np.ndarray) -> None:
        """Undo the rejected try in place."""
        special = {"velocity": velocity, "face_first": face_first}
        for name, rows, values in reversed(self.entries):
            target = special[name] if name in special else getattr(mesh, name)
            if rows is None:
                np.copyto(target, values)
            else:
                target[rows] = values
        self.clear()  # the state is the step's start again: a retry takes its own copies
