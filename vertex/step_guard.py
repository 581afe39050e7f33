r"""The step guard: a vertex step is committed only if it leaves a valid network.

A step that would make a bubble's signed area non-positive, or two films cross, is rejected and
retried with dt halved, at most ``halvings`` times (the floor dt / 2^halvings); only then does the
run stop, at the state before the step, with the invariant, the step and the films or bubble
named (:class:`StepFailure`).

Why the check is cheap (the clearance argument)
-----------------------------------------------
Testing every step with the binned crossing search costs about eight steps (140 ms against 18
ms on 1e5 bubbles, idle machine). Most steps are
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

A step with a T1 does not move the free vertices; it rewires four bubbles and jumps two
vertices (and L moves by v0 dt). It is vouched for without a global search: think of L moving
first (reach 2 |v0| dt, spent from the budget), then of the T1s. The T1s change only the
polygons of the bubbles around their edges' ends; if each of those is simple (no two sides
meet, no vertex on a non-incident side) with positive area (:func:`patch_clearance_kernel`),
every bubble of the network is, and then the network is valid: the map from the cell complex
to the torus that takes each bubble onto its polygon is orientation-preserving on every cell,
has degree (sum of signed areas) / box area = 1 (an integer no T1 or motion changes), so no
point is covered twice and no vertex is a branch point. The new clearance is then at least
min(budget - 2 |v0| dt, the clearance of those bubbles), the new budget. Only if a bubble
fails does the full check run (it names the broken invariant; the patch check only vouches).
The budget is measured before the T1s if it does not cover L's move.

The check decides only whether a step is kept: a run without rejections has the trajectory it
had without the guard, bit for bit. What a rejected try restores is kept lazily, only the rows
it can change (:class:`vertex.step_snapshot.StepSnapshot`): a step the budget vouches for and
without T1 candidates copies nothing, and the guard reuses the time-step rule's max |v|.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .clearance import (  # _point_segment: vertex/film_contact.py imports it from here
    _point_segment,  # noqa: F401
    clearance,
    clearance_kernel,
    clearance_kernel_parallel,
    clearance_reference,
    patch_clearance_kernel,
)
from .mesh import Mesh
from .step_snapshot import StepSnapshot
from .topology_kernels import face_walk_kernel, first_crossing_kernel

__all__ = [
    "StepFailure",
    "StepGuard",
    "StepSnapshot",
    "clearance",
    "clearance_reference",
    "max_speed_of",
    "network_problem",
    "patch_clearance_kernel",
]

DEFAULT_HALVINGS = 6


@njit(cache=True)
def max_speed_of(velocity, rows):
    """max |velocity[rows]| [U] (0 for no rows)."""
    speed2 = 0.0
    for k in range(rows.shape[0]):
        i = rows[k]
        s = velocity[i, 0] ** 2 + velocity[i, 1] ** 2
        if s > speed2:
            speed2 = s
    return np.sqrt(speed2)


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
    patch_checks : int
        T1 steps vouched for by checking only the T1s' bubbles.
    """

    def __init__(self, halvings: int = DEFAULT_HALVINGS, always: bool = False) -> None:
        if isinstance(halvings, bool) or not isinstance(halvings, int | np.integer):
            raise ValueError(f"halvings = {halvings!r} is not allowed: must be an integer >= 0")
        if halvings < 0:
            raise ValueError(f"halvings = {halvings!r} is not allowed: must be >= 0")
        self.halvings = int(halvings)
        self.always = bool(always)
        self.threads = 1  # the clearance is measured on this many threads (set by the Stepper)
        self.budget = 0.0  # clearance left, spent as 2 D per step [sqrt(A)]; 0: measure it
        self.rejected = 0
        self.full_checks = 0
        self.measures = 0
        self.patch_checks = 0
        self._points = np.empty((256, 2))  # one bubble's polygon
        self._patch_points = np.empty((256, 2))  # a longer bubble goes to the full check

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
        v_max: float | None = None,
    ) -> bool:
        """Whether the move ``positions += velocity dt`` is provably safe (and spend the budget).

        ``edge_vectors`` (E, 2) and ``velocity`` (V, 2) [U] belong to the present, valid state.
        ``v_max`` [U], if given, is an upper bound of max |velocity| already known (the time-step
        rule's), which saves a pass over the velocities.
        """
        if self.always:
            return False
        speed = float(_max_speed(velocity)) if v_max is None else float(v_max)
        reach = 2.0 * speed * dt
        if reach < self.budget:
            self.budget -= reach
            return True
        self._measure(mesh, face_first, edge_vectors)
        if reach < self.budget:
            self.budget -= reach
            return True
        return False

    def _measure(self, mesh: Mesh, face_first: np.ndarray, edge_vectors: np.ndarray) -> None:
        self.measures += 1
        c = -1.0
        if self.threads > 1:  # the same value (a minimum), on the step's threads
            import numba

            previous = numba.get_num_threads()
            numba.set_num_threads(min(self.threads, numba.config.NUMBA_NUM_THREADS))
            try:
                c = float(clearance_kernel_parallel(edge_vectors, mesh.half_edge_next, face_first))
            finally:
                numba.set_num_threads(previous)
        if c < 0.0:
            c = float(clearance_kernel(edge_vectors, mesh.half_edge_next, face_first, self._points))
        if c < 0.0:  # a bubble longer than the scratch (255 sides): scratch for any cycle
            self._points = np.empty((2 * mesh.n_edges + 1, 2))
            c = float(clearance_kernel(edge_vectors, mesh.half_edge_next, face_first, self._points))
        self.budget = c

    def before_t1(
        self, mesh: Mesh, face_first: np.ndarray, edge_vectors: np.ndarray, line_reach: float
    ) -> None:
        """T1s are about to be tried on the present, valid state (``edge_vectors`` (E, 2) its
        own): measure c now if the budget does not cover ``line_reach`` [sqrt(A)] (2 |v0| dt,
        the line's move), so that :meth:`vouches_t1` can vouch for the T1 step."""
        if not self.always and not line_reach < self.budget:
            self._measure(mesh, face_first, edge_vectors)

    def vouches_t1(
        self, mesh: Mesh, face_first: np.ndarray, edges: list[int], line_reach: float
    ) -> bool:
        """Whether the state after T1s on ``edges`` and the line's move is provably valid (then
        the budget becomes min(budget - line_reach, clearance of the T1s' bubbles)).

        Only the bubbles around the flipped edges' ends changed shape by the T1s; each must be a
        simple polygon of positive area (module docstring). False: run :meth:`inspect`.
        """
        if self.always or not line_reach < self.budget:
            return False
        ends = mesh.edge_vertices[np.asarray(edges, dtype=np.int64)].ravel()
        faces = np.unique(mesh.half_edge_face[mesh.vertex_half_edges[ends].ravel()])
        c = float(
            patch_clearance_kernel(
                mesh.positions,
                mesh.edge_vertices,
                mesh.edge_shift,
                mesh.box,
                mesh.half_edge_next,
                face_first,
                faces,
                self._patch_points,
            )
        )
        if not c > 0.0:
            return False
        self.patch_checks += 1
        self.budget = min(self.budget - line_reach, c)
        return True

    def inspect(self, mesh: Mesh) -> StepFailure | None:
        """The full check of the proposed state; the budget is measured again on the next step."""
        self.full_checks += 1
        self.budget = 0.0
        return network_problem(mesh)
