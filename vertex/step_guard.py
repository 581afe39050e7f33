r"""The step guard: a vertex step is committed only if it leaves a valid network.

A step that would make a bubble's signed area non-positive, or two films cross, is rejected and
retried with dt halved, at most ``halvings`` times (the floor dt / 2^halvings); only then does the
run stop, at the state before the step, with the invariant, the step and the films or bubble
named (:class:`StepFailure`).

Why the check is cheap (the clearance argument)
-----------------------------------------------
Testing every step with the binned crossing search costs about five steps. Most steps are
provably safe without it. Let the *clearance* c of a planar network be the smallest distance
between a vertex and a film not incident to it. During a step every vertex moves on a straight
line by at most D = max |v| dt, so every point of every film moves by at most D, and a
vertex-film distance shrinks by at most 2 D. Two films that did not meet can only come to cross
after a vertex has touched a film (at the first contact of two segments, one of the four end
points lies on the other segment), and a bubble can only reach zero or negative area through
such a contact too (its polygon degenerates first). So if the network was valid and
2 sum(D) < c over the steps since c was measured, it is still valid: the guard keeps that
budget and spends it, and runs the full check (areas and :func:`first_crossing_kernel` over all
films) only for a step that would overdraw it, after measuring c afresh.

c needs no global search: the segment from a vertex to its nearest non-incident film crosses no
other film (that film would be nearer), so it runs inside one of the vertex's three bubbles and
the nearest film bounds that bubble. :func:`clearance_kernel` therefore walks each bubble once
and measures its vertices against its own non-incident sides (O(sum sides^2), in the bubble's
unwrapped frame, so periodic images are exact). A bubble touching itself at a vertex gives
c = 0, which only makes the guard run the full check.

A step with a T1 changes the topology and jumps two vertices: it is always checked in full and
the budget measured again (T1s are rare next to steps). The check decides only whether a step
is kept: a run without rejections has the trajectory it had without the guard, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .mesh import Mesh
from .topology_kernels import face_walk_kernel, first_crossing_kernel

__all__ = [
    "StepFailure",
    "StepGuard",
    "StepSnapshot",
    "clearance",
    "clearance_reference",
    "network_problem",
]

DEFAULT_HALVINGS = 6


@njit(cache=True)
def _point_segment(px, py, ax, ay, bx, by):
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
def clearance_kernel(edge_vectors, half_edge_next, face_first, points):
    """Smallest distance from a vertex to a side of one of its bubbles not incident to it.

    Parameters
    ----------
    edge_vectors : ndarray, shape (E, 2)
        Tail-to-head vectors [sqrt(A)] of the present positions.
    half_edge_next, face_first : int64 arrays, shapes (2E,), (F,)
    points : ndarray, shape (2E + 1, 2)
        Scratch for one bubble's unwrapped polygon.

    Returns
    -------
    float
        The clearance c [sqrt(A)] (module docstring); inf for a network without such pairs.
    """
    best = np.inf
    for f in range(face_first.shape[0]):
        start = face_first[f]
        h = start
        n = 0
        x = 0.0
        y = 0.0
        while True:
            points[n, 0] = x
            points[n, 1] = y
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
        points[n, 0] = x  # the closing point (equal to the first up to rounding)
        points[n, 1] = y
        # Vertex i is incident to sides i - 1 and i (side j runs from point j to j + 1).
        for i in range(n):
            for j in range(n):
                if j == i or j == (i + n - 1) % n:
                    continue
                d = _point_segment(
                    points[i, 0],
                    points[i, 1],
                    points[j, 0],
                    points[j, 1],
                    points[j + 1, 0],
                    points[j + 1, 1],
                )
                if d < best:
                    best = d
    return best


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


@njit(cache=True)
def _max_speed(velocity):
    speed2 = 0.0
    for i in range(velocity.shape[0]):
        s = velocity[i, 0] ** 2 + velocity[i, 1] ** 2
        if s > speed2:
            speed2 = s
    return np.sqrt(speed2)


@dataclass
class StepFailure:
    """Why a step was not committed: the invariant it broke and where.

    Attributes
    ----------
    invariant : str
        ``"positive area"`` or ``"no crossing films"``.
    films : tuple of int
        The two films that cross (empty for an area failure).
    bubbles : tuple of int
        The bubble whose area is not positive, or the bubbles on the two crossing films.
    message : str
        One sentence naming all of it.
    """

    invariant: str
    films: tuple[int, ...]
    bubbles: tuple[int, ...]
    message: str


def network_problem(mesh: Mesh) -> StepFailure | None:
    """The full check of a proposed state: every signed area > 0 and no two films meeting away
    from a shared vertex (the binned numba search of :mod:`vertex.topology_kernels`)."""
    area = face_walk_kernel(
        mesh.positions,
        mesh.edge_vertices,
        mesh.edge_shift,
        mesh.half_edge_next,
        mesh.half_edge_face,
        mesh.box,
    )[0]
    if np.any(area <= 0.0):
        k = int(np.argmin(area))
        return StepFailure(
            "positive area", (), (k,), f"bubble {k} would get signed area {area[k]:.3e}"
        )
    i, j = first_crossing_kernel(mesh.positions, mesh.edge_vertices, mesh.edge_shift, mesh.box)
    if i >= 0:
        faces = mesh.half_edge_face
        bubbles = tuple(sorted({int(faces[2 * e + s]) for e in (i, j) for s in (0, 1)}))
        return StepFailure(
            "no crossing films",
            (int(i), int(j)),
            bubbles,
            f"films {i} and {j} would cross (bubbles {', '.join(map(str, bubbles))})",
        )
    return None


class StepGuard:
    """Decides whether a proposed step may be committed (module docstring).

    Parameters
    ----------
    halvings : int
        How many times a rejected step is retried with dt halved (>= 0): the floor is
        dt / 2^halvings.
    always : bool
        Run the full check on every step, without the clearance budget (for tests: it must
        decide exactly as the budgeted guard does).

    Attributes
    ----------
    rejected : int
        Steps rejected so far (each retry that was needed counts one).
    full_checks : int
        Full checks run (the budget could not vouch for the step).
    measures : int
        Times the clearance was measured (the budget was spent).
    """

    def __init__(self, halvings: int = DEFAULT_HALVINGS, always: bool = False) -> None:
        if isinstance(halvings, bool) or not isinstance(halvings, int | np.integer):
            raise ValueError(f"halvings = {halvings!r} is not allowed: must be an integer >= 0")
        if halvings < 0:
            raise ValueError(f"halvings = {halvings!r} is not allowed: must be >= 0")
        self.halvings = int(halvings)
        self.always = bool(always)
        self.budget = 0.0  # clearance left, spent as 2 D per step [sqrt(A)]; 0: measure it
        self.rejected = 0
        self.full_checks = 0
        self.measures = 0
        self._points = np.empty((0, 2))

    def forget(self) -> None:
        """The topology or the positions changed outside a checked move: measure c again."""
        self.budget = 0.0

    def vouches(
        self,
        mesh: Mesh,
        face_first: np.ndarray,
        edge_vectors: np.ndarray,
        velocity: np.ndarray,
        dt: float,
    ) -> bool:
        """Whether the move ``positions += velocity dt`` is provably safe (and spend the budget).

        ``edge_vectors`` (E, 2) and ``velocity`` (V, 2) [U] belong to the present, valid state.
        """
        if self.always:
            return False
        reach = 2.0 * float(_max_speed(velocity)) * dt
        if reach < self.budget:
            self.budget -= reach
            return True
        if self._points.shape[0] < 2 * mesh.n_edges + 1:
            self._points = np.empty((2 * mesh.n_edges + 1, 2))
        self.measures += 1
        self.budget = float(
            clearance_kernel(edge_vectors, mesh.half_edge_next, face_first, self._points)
        )
        if reach < self.budget:
            self.budget -= reach
            return True
        return False

    def inspect(self, mesh: Mesh) -> StepFailure | None:
        """The full check of the proposed state; the budget is measured again on the next step."""
        self.full_checks += 1
        self.budget = 0.0
        return network_problem(mesh)


class StepSnapshot:
    """What a rejected step puts back: positions and the velocities before the T1 rule touched
    them (into buffers kept between steps) and, only if a T1 is tried, the connectivity (T1s are
    rare next to steps). The refractory memory needs nothing: its release is idempotent at a
    fixed state, and it is only advanced when a step is kept."""

    _TOPOLOGY = ("edge_vertices", "edge_shift", "half_edge_next", "half_edge_face")

    def __init__(self) -> None:
        self.positions = np.empty((0, 2))
        self.velocity = np.empty((0, 2))
        self.topology: tuple[np.ndarray, ...] | None = None

    def take(self, mesh: Mesh, velocity: np.ndarray) -> None:
        """Keep positions (V, 2) and velocities (V, 2) [U] of the evaluated state."""
        if self.positions.shape != mesh.positions.shape:
            self.positions = np.empty_like(mesh.positions)
            self.velocity = np.empty_like(velocity)
        np.copyto(self.positions, mesh.positions)
        np.copyto(self.velocity, velocity)
        self.topology = None

    def take_topology(self, mesh: Mesh, face_first: np.ndarray) -> None:
        """Keep the connectivity too: a T1 is about to be tried."""
        arrays = [getattr(mesh, name) for name in self._TOPOLOGY]
        self.topology = tuple(a.copy() for a in (*arrays, mesh.vertex_half_edges, face_first))

    def put_back(self, mesh: Mesh, face_first: np.ndarray, velocity: np.ndarray) -> None:
        """Undo the rejected try in place."""
        np.copyto(mesh.positions, self.positions)
        np.copyto(velocity, self.velocity)
        if self.topology is not None:
            targets = [getattr(mesh, name) for name in self._TOPOLOGY]
            for target, array in zip(
                (*targets, mesh.vertex_half_edges, face_first), self.topology, strict=True
            ):
                np.copyto(target, array)
