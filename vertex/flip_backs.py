"""Flip-backs: T1s that undo an earlier T1 within a short time.

A T1 makes bubbles ``a, b`` lose their contact and ``c, d`` gain one (:mod:`vertex.topology`).
Event ``j`` *undoes* an earlier event ``i`` when

- ``i`` is the latest T1 that made the contact ``j`` breaks: ``{a_j, b_j} == {c_i, d_i}``;
- ``j`` restores the contact ``i`` broke: ``{c_j, d_j} == {a_i, b_i}`` (the same four bubbles,
  back to their neighbour pairs before ``i``; the edge id is then the same too, since a T1 keeps
  its edge's id);
- ``t_j - t_i <= window``, with ``window`` = :data:`FLIP_BACK_WINDOW` = 0.1 reduced time units
  (sqrt(A) / U, the time a vertex pulled by one line tension takes to travel one bubble size;
  2.2 ms on the default scene, 2 % to 7 % of a flow length at v0 = 0.03 to 0.1 m/s).

The window is a definition, not a knob: with the paper's rule the undo delays measured on the
default scene at P0 = 1000 and 2000 Pa were at most 0.05 reduced (1.1 ms; median 0.0006 to
0.002), far shorter than the time the flow takes to change a film by epsilon (0.07 to 0.23
reduced at v0 = 0.1 to 0.03 m/s). At P0 = 4000 Pa some chatter cycles are longer: 4462 of its
4809 T1s undo the one before within the window, 4797 with no window at all (longest 0.66).

A chain A, B, C (each undoing the one before) has two flip-backs (B and C), but only A - B
cancel: C re-makes A's change, so one net topological change remains (``compare.analysis.net_t1s``
counts them so).
"""

from __future__ import annotations

import numpy as np

__all__ = ["FLIP_BACK_WINDOW", "find_flip_backs", "most_flips_of_one_edge"]

FLIP_BACK_WINDOW = 0.1


def find_flip_backs(
    time: np.ndarray,
    bubble_a: np.ndarray,
    bubble_b: np.ndarray,
    bubble_c: np.ndarray,
    bubble_d: np.ndarray,
    window: float = FLIP_BACK_WINDOW,
) -> np.ndarray:
    """For each performed T1, the position of the earlier T1 it undoes, or -1.

    Parameters
    ----------
    time : array_like, shape (N,)
        T1 times in increasing order [any time unit; the same as ``window``].
    bubble_a, bubble_b, bubble_c, bubble_d : array_like of int, shape (N,)
        The bubbles that lose (a, b) and gain (c, d) a contact in each T1.
    window : float
        Largest delay of an undo [unit of ``time``], >= 0.

    Returns
    -------
    ndarray of int64, shape (N,)
        ``undoes[j] = i`` when event ``j`` undoes event ``i`` (module docstring), else -1.
    """
    time = np.asarray(time, dtype=float)
    if not window >= 0:
        raise ValueError(f"window = {window!r} is not allowed: must be >= 0")
    if np.any(np.diff(time) < 0):
        raise ValueError("time must be in increasing order (one row per T1, as performed)")
    lost = list(zip(np.asarray(bubble_a).tolist(), np.asarray(bubble_b).tolist(), strict=True))
    gained = list(zip(np.asarray(bubble_c).tolist(), np.asarray(bubble_d).tolist(), strict=True))
    undoes = np.full(time.size, -1, dtype=np.int64)
    maker: dict[frozenset, int] = {}  # contact -> latest T1 that made it
    for j in range(time.size):
        broken, made = frozenset(lost[j]), frozenset(gained[j])
        i = maker.get(broken)
        if i is not None and frozenset(lost[i]) == made and time[j] - time[i] <= window:
            undoes[j] = i
        maker[made] = j
    return undoes


def most_flips_of_one_edge(edges: np.ndarray) -> int:
    """The largest number of T1s on any one edge id (0 without T1s)."""
    edges = np.asarray(edges, dtype=np.int64)
    return int(np.bincount(edges[edges >= 0]).max()) if np.any(edges >= 0) else 0
