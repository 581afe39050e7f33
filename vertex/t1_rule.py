r"""The T1 rule that does not chatter (``T1Settings.rule = "refractory"``).

Why the paper's rule chatters
-----------------------------
The paper performs a T1 "if the vertex displacements result in the formation of too small
edges", turning the edge and giving it the length epsilon' > epsilon. That T1 swings the long
films of the two moved vertices, so bubbles a and b (which lose the edge) lose an area of first
order in epsilon, ``l (sqrt(3) epsilon / 2 + epsilon') / 2``, 3.7 % of a bubble at epsilon = 0.05
(docs/physics-findings.md, item 3). Their pressure rises by P0 times that fraction: 4.7
gamma/sqrt(A) at P0 = 1000 Pa, a force of several line tensions on the two ends of the new
edge, which both bound a and b. The new edge, which lies between them, is pushed shorter, drops
below epsilon within microseconds to a millisecond, and flips back; then again. The stiffer the
gas, the worse (P0 = 4000 Pa, v0 = 0.03 m/s: 4462 flip-backs in 4809 T1s, 3607 flips of one
edge).

The rule
--------
1. A T1 only for an edge that is *shrinking*: its predicted length after the move v dt is below
   epsilon **and** below its present length. This is the paper's sentence read literally (the
   displacements *form* the too small edge); an edge already below epsilon that is growing is
   left to grow.
2. A new edge (made by a T1) may not flip again until it has grown past its new length epsilon'
   (past 2 epsilon' - epsilon, see :meth:`NewEdges.release`) or ``refractory_time`` has passed
   since its T1 (reduced time units sqrt(A) / U). While it is
   protected and would shrink below epsilon, the part of its ends' relative velocity that
   shortens it is removed for that step (shared between its two ends, all of it on the free end
   when the other is driven by the line L): the film stops at about epsilon and is carried with
   the foam while the gas pressures of a and b relax.

The default refractory time, 0.1 reduced time units, is twice the longest undo delay measured
with the paper's rule on the default scene at P0 = 1000 and 2000 Pa (0.05, i.e. 1.1 ms;
docs/t1-flip-backs.md), and 2 % to 7 % of a flow length at v0 = 0.03 to 0.1 m/s: the flow itself
changes a film by epsilon only over one to several refractory times, so a genuine reversal (the
flow undoing a T1) still happens. Longer squeezes (at P0 = 4000 Pa) are stopped by the hold
below, which lasts until the edge grows or the refractory time ends.

Everything here is plain NumPy on the few short or protected edges of a step; the numba step and
the NumPy reference step (:mod:`vertex.reference`) both call it, so they stay in agreement.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["NewEdges"]


@dataclass
class NewEdges:
    """Edges made by recent T1s that may not flip yet, and the rule's clock (plain arrays).

    Attributes
    ----------
    edges : ndarray of int64, shape (K,)
        Protected edge ids.
    born : ndarray of float, shape (K,)
        Clock reading at each one's T1 [reduced time].
    clock : float
        Time advanced by the steps taken with this rule [reduced time].
    """

    edges: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    born: np.ndarray = field(default_factory=lambda: np.zeros(0))
    clock: float = 0.0

    def release(
        self, edge_lengths: np.ndarray, epsilon: float, new_length: float, refractory_time: float
    ) -> None:
        """Drop the edges that grew past ``new_length`` [sqrt(A)] or outlived the refractory
        time [reduced time]. ``edge_lengths`` (E,) are the present lengths.

        "Grew past" means longer than ``2 new_length - epsilon`` (its margin above epsilon
        doubled): a new edge is born at ``new_length`` up to rounding, and one that grows a
        little at first may still be squeezed back by the pressure of a and b.
        """
        if not self.edges.size:
            return
        keep = (edge_lengths[self.edges] <= 2.0 * new_length - epsilon) & (
            self.clock - self.born < refractory_time
        )
        self.edges, self.born = self.edges[keep], self.born[keep]

    def eligible(
        self, found: np.ndarray, predicted: np.ndarray, edge_lengths: np.ndarray
    ) -> np.ndarray:
        """Which short candidates may flip: shrinking and not protected, bool shape (K,).

        ``found`` (K,) edge ids whose ``predicted`` (K,) length after the move is below epsilon;
        ``edge_lengths`` (E,) the present lengths [sqrt(A)].
        """
        shrinking = predicted < edge_lengths[found]
        return shrinking & ~np.isin(found, self.edges)

    def hold(
        self,
        found: np.ndarray,
        edge_vectors: np.ndarray,
        edge_vertices: np.ndarray,
        velocity: np.ndarray,
        driven: np.ndarray,
    ) -> None:
        """Stop the protected edges among ``found`` from shortening this step (in place).

        For a protected edge with unit vector t (tail to head) and relative velocity
        dv = v_head - v_tail, a shortening rate s = dv . t < 0 is removed: v_tail += s t / 2,
        v_head -= s t / 2, or all of it on the free end when the other is ``driven`` (bool (V,)).
        Its length then changes only at second order (rotation) during the step.
        """
        for e in found[np.isin(found, self.edges)]:
            tail, head = edge_vertices[e]
            unit = edge_vectors[e] / np.hypot(edge_vectors[e, 0], edge_vectors[e, 1])
            rate = float(np.dot(velocity[head] - velocity[tail], unit))
            if rate >= 0.0 or (driven[tail] and driven[head]):
                continue
            share_tail = 0.0 if driven[tail] else (1.0 if driven[head] else 0.5)
            velocity[tail] += share_tail * rate * unit
            velocity[head] -= (1.0 - share_tail) * rate * unit

    def screen(
        self,
        found: np.ndarray,
        predicted: np.ndarray,
        edge_vectors: np.ndarray,
        edge_lengths: np.ndarray,
        edge_vertices: np.ndarray,
        velocity: np.ndarray,
        line_vertices: np.ndarray,
        epsilon: float,
        new_length: float,
        refractory_time: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One step of the rule: release, hold the protected short edges, keep the eligible.

        Returns the candidates that may flip this step (ids, predicted lengths), in input order.
        ``velocity`` (V, 2) is changed in place by :meth:`hold`.
        """
        self.release(edge_lengths, epsilon, new_length, refractory_time)
        if not found.size:
            return found, predicted
        if self.edges.size:
            driven = np.zeros(velocity.shape[0], dtype=bool)
            driven[line_vertices] = True
            self.hold(found, edge_vectors, edge_vertices, velocity, driven)
        keep = self.eligible(found, predicted, edge_lengths)
        return found[keep], predicted[keep]

    def protect(self, edges: list[int]) -> None:
        """Start the refractory time of the edges just made by T1s."""
        if not edges:
            return
        fresh = np.asarray(edges, dtype=np.int64)
        keep = ~np.isin(self.edges, fresh)
        self.edges = np.concatenate([self.edges[keep], fresh])
        self.born = np.concatenate([self.born[keep], np.full(fresh.size, self.clock)])
