"""Measurements on a labels array: contacts between bubbles, connected pieces, shapes.

Plain NumPy/SciPy, called between sweeps (never in the hot loop).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from .state import PottsState, nearest_image


def contact_counts(labels: np.ndarray) -> dict[tuple[int, int], int]:
    """Edge-sharing (4-neighbour) site pairs between every two touching bubbles.

    Parameters
    ----------
    labels : ndarray of int, shape (ny, nx)
        Periodic labels.

    Returns
    -------
    dict
        ``{(a, b): count}`` with ``a < b``; count ~ the contact length in pixels.
    """
    labels = np.asarray(labels, dtype=np.int64)
    n = int(labels.max()) + 1
    codes = []
    for axis in (0, 1):
        other = np.roll(labels, -1, axis=axis)
        unlike = labels != other
        low = np.minimum(labels[unlike], other[unlike])
        high = np.maximum(labels[unlike], other[unlike])
        codes.append(low * n + high)
    pair_codes, counts = np.unique(np.concatenate(codes), return_counts=True)
    return {(int(c // n), int(c % n)): int(k) for c, k in zip(pair_codes, counts, strict=True)}


def component_count(labels: np.ndarray, label: int) -> int:
    """Number of 4-connected pieces of one bubble on the periodic lattice.

    Pieces that touch across the periodic edges are one piece (union-find over the wrap).
    """
    mask = np.asarray(labels) == label
    pieces, n_pieces = ndimage.label(mask)
    if n_pieces <= 1:
        return n_pieces
    parent = np.arange(n_pieces + 1)

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for first, last in ((pieces[0, :], pieces[-1, :]), (pieces[:, 0], pieces[:, -1])):
        for a, b in zip(first, last, strict=True):
            if a and b:
                parent[root(a)] = root(b)
    return len({root(i) for i in range(1, n_pieces + 1)})


def max_component_count(labels: np.ndarray) -> int:
    """Largest number of connected pieces over all bubbles (1 for a sound foam)."""
    labels = np.asarray(labels)
    return max(component_count(labels, s) for s in range(int(labels.max()) + 1))


def bubble_sites(state: PottsState, label: int) -> np.ndarray:
    """Unwrapped ``(x, y)`` of a bubble's sites, shape (area, 2) [pixel], near its centroid."""
    ys, xs = np.nonzero(state.labels == label)
    ny, nx = state.labels.shape
    centroid_x = state.sum_x[label] / state.area[label]
    centroid_y = state.sum_y[label] / state.area[label]
    return np.stack(
        [nearest_image(xs, centroid_x, nx), nearest_image(ys, centroid_y, ny)], axis=1
    ).astype(float)


def aspect_ratio(state: PottsState, label: int) -> float:
    """sqrt(largest / smallest eigenvalue) of the bubble's second-moment tensor (1 = round)."""
    points = bubble_sites(state, label)
    eigenvalues = np.linalg.eigvalsh(np.cov(points.T))
    return float(np.sqrt(eigenvalues[-1] / eigenvalues[0]))


def pair_t1_events(
    changes: list,
    box: tuple[float, float],
    max_time: float,
    max_distance: float,
) -> list[dict]:
    """Group neighbour changes into T1 events: a lost pair (a, b) and a gained pair (c, d).

    A T1 replaces the film between a and b by one between c and d, the two bubbles at its ends,
    at the same place. A loss is paired with the gain nearest in time among those not yet
    paired, at most ``max_time`` [MCS] apart, of four distinct bubbles, whose locations are at
    most ``max_distance`` [pixel] apart (periodic). What stays unpaired is reported as a half
    event with -1 for the missing pair (e.g. a film that shrank without a new one yet).

    Parameters
    ----------
    changes : list of NeighbourChange
        Time-ordered changes with locations.
    box : (float, float)
        ``(nx, ny)`` [pixel].

    Returns
    -------
    list of dict
        ``time`` (of the later half), ``bubble_a``..``bubble_d``, ``x``, ``y``; time-ordered.
    """
    box_array = np.asarray(box, dtype=float)
    gains = [i for i, c in enumerate(changes) if c.gained]
    used: set[int] = set()
    events = []
    for loss in changes:
        if loss.gained:
            continue
        best, best_gap = None, np.inf
        for index in gains:
            gain = changes[index]
            gap = abs(gain.time - loss.time)
            if index in used or gap > max_time or gap >= best_gap:
                continue
            if {gain.bubble_a, gain.bubble_b} & {loss.bubble_a, loss.bubble_b}:
                continue
            delta = np.array([gain.x - loss.x, gain.y - loss.y])
            delta -= box_array * np.round(delta / box_array)
            if np.hypot(*delta) <= max_distance:
                best, best_gap = index, gap
        partner = changes[best] if best is not None else None
        if best is not None:
            used.add(best)
        events.append(
            {
                "time": max(loss.time, partner.time) if partner else loss.time,
                "bubble_a": loss.bubble_a,
                "bubble_b": loss.bubble_b,
                "bubble_c": partner.bubble_a if partner else -1,
                "bubble_d": partner.bubble_b if partner else -1,
                "x": loss.x,
                "y": loss.y,
            }
        )
    for index in gains:
        if index not in used:
            gain = changes[index]
            events.append(
                {
                    "time": gain.time,
                    "bubble_a": -1,
                    "bubble_b": -1,
                    "bubble_c": gain.bubble_a,
                    "bubble_d": gain.bubble_b,
                    "x": gain.x,
                    "y": gain.y,
                }
            )
    return sorted(events, key=lambda event: event["time"])
