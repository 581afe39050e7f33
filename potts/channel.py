"""Channel mode: walls along the flow, bubbles leaving at the outlet re-enter as new inlet bubbles.

Geometry
--------
Rows ``0 .. t-1`` and ``ny-t .. ny-1`` are wall sites (:class:`~potts.terms.WallEnergy` keeps
them frozen); the channel width is W = ny - 2 t. With ``2 t`` larger than the reach of the energy
stencil (3 at order 5-6), no bubble-bubble pair spans the walls: the lattice is not periodic in y
for the bubbles. Along x the lattice stays periodic and the seam x = nx is both the outlet and
the inlet.

Inlet and outlet: a conveyor
----------------------------
A bubble whose unwrapped centroid passes the outlet ``x = nx`` is removed and a new bubble is
nucleated at the inlet in its place: the same sites (they lie just upstream of the inlet across
the periodic seam) get a new bubble identity (``bubble_id``), and its unwrapped centroid is moved
back by nx (the sums by ``nx * area``, exact in floating point). The label is recycled in place,
so the lattice, the contacts and the neighbour sets do not change at a recycling: it is never a
neighbour change, and the LB (which is never recycled) keeps its label. ``shift_x`` keeps the
distance each label was moved back, so ``centroid + shift_x`` is continuous in time (velocities).

Bookkeeping is exact with integers: the removed area equals the injected area at each event (the
same sites), so at all times ``sum(bubble areas) + wall area = N`` and the bubble area is
constant. The flux is the centre-of-mass drive steered to v0 (as in the periodic mode); the
injected area flux Q = (recycled area) / (elapsed MCS) is measured, and plug flow requires
Q = v0 W (the test). Not built: a medium with injection at a fixed ``nucleation_period`` driving
the foam by injection pressure (Sanyal & Glazier's set-up); with a medium the bubble area would
exchange with the medium by ordinary copies and the balance would need those copies counted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import ndimage

# Bubbles in this slice of the channel (fractions of its length from the inlet) are the ones the
# mean foam velocity is measured on: away from the re-entry at the seam.
MEASURE_REGION = (0.25, 0.75)


@dataclass(frozen=True)
class ChannelParameters:
    """The channel's geometry and wall coupling.

    Parameters
    ----------
    wall_thickness : int
        t, wall rows at each side [pixel]; >= 2 (so that 2 t > 3, the largest stencil reach).
    wall_energy : float
        J_w [J] per bubble-wall neighbour pair, on top of J (see :mod:`potts.terms.wall`).
    """

    wall_thickness: int = 2
    wall_energy: float = 0.0

    def __post_init__(self) -> None:
        t = self.wall_thickness
        if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or t < 2:
            raise ValueError(f"wall_thickness = {t!r} is not allowed: expected an int >= 2")
        if not np.isfinite(self.wall_energy):
            raise ValueError(
                f"wall_energy = {self.wall_energy!r} is not allowed: expected a finite number"
            )


def wall_mask(shape: tuple[int, int], wall_thickness: int) -> np.ndarray:
    """Boolean mask of the wall rows, shape ``shape`` = (ny, nx)."""
    mask = np.zeros(shape, dtype=bool)
    mask[:wall_thickness] = True
    mask[shape[0] - wall_thickness :] = True
    return mask


def add_walls(
    labels: np.ndarray, wall_thickness: int, smallest_piece: float = 0.25
) -> tuple[np.ndarray, np.ndarray]:
    """Cut a periodic foam to a channel: wall rows added below and above.

    The foam's periodic y seam becomes the walls, so a bubble that crossed it is clipped into two
    pieces, each its own bubble. A piece smaller than ``smallest_piece`` times the median piece
    is merged into the neighbour it shares most edges with: slivers of a few pixels would sit at
    the wall unable to move (a one-pixel bubble cannot lose its site) and bias the mean foam
    velocity. Labels are renumbered ``0 .. n-1`` (4-connected pieces, x periodic) and the wall
    gets label n.

    Parameters
    ----------
    labels : array of int, shape (ny, nx)
        Periodic bubble labels ``0 .. m-1``.
    wall_thickness : int
        t >= 2 rows of wall at each side.
    smallest_piece : float
        Pieces below this fraction of the median piece area are merged into a neighbour.

    Returns
    -------
    labels : ndarray of int32, shape (ny + 2 t, nx)
        Bubbles ``0 .. n-1``, the wall n.
    origin : ndarray of int64, shape (n,)
        The input label of each new bubble.
    """
    ChannelParameters(wall_thickness=wall_thickness)
    labels = np.asarray(labels)
    ny, nx = labels.shape
    out = np.full((ny + 2 * wall_thickness, nx), -1, dtype=np.int32)
    inner = out[wall_thickness : wall_thickness + ny]
    origin: list[int] = []
    for label in range(int(labels.max()) + 1):
        pieces, n_pieces = ndimage.label(labels == label)
        if n_pieces == 0:
            continue
        # Pieces touching across the x seam are one bubble (x stays periodic).
        parent = list(range(n_pieces + 1))
        for a, b in zip(pieces[:, 0], pieces[:, -1], strict=True):
            if a and b:
                ra, rb = _root(parent, a), _root(parent, b)
                parent[ra] = rb
        roots = sorted({_root(parent, i) for i in range(1, n_pieces + 1)})
        for root in roots:
            members = [i for i in range(1, n_pieces + 1) if _root(parent, i) == root]
            inner[np.isin(pieces, members)] = len(origin)
            origin.append(label)
    origin_array = np.asarray(origin, dtype=np.int64)
    inner[:] = _merge_small_pieces(inner, smallest_piece)
    kept, inner[:] = np.unique(inner, return_inverse=True)
    out[out < 0] = kept.size
    return out, origin_array[kept]


def _merge_small_pieces(pieces: np.ndarray, smallest_piece: float) -> np.ndarray:
    """Give each piece below ``smallest_piece`` x the median area to its main 4-neighbour."""
    pieces = pieces.copy()
    area = np.bincount(pieces.ravel())
    small = np.flatnonzero((area > 0) & (area < smallest_piece * np.median(area[area > 0])))
    for piece in small:
        mask = pieces == piece
        around = []
        for axis, step in ((0, 1), (0, -1), (1, 1), (1, -1)):
            shifted = np.roll(pieces, step, axis=axis)
            # No neighbours across the walls: rows rolled in from the other side are dropped.
            valid = np.ones_like(mask)
            if axis == 0:
                valid[0 if step == 1 else -1] = False
            around.append(shifted[mask & valid])
        candidates = np.concatenate(around)
        candidates = candidates[(candidates != piece) & ~np.isin(candidates, small)]
        if candidates.size:
            pieces[mask] = np.bincount(candidates).argmax()
    return pieces


def _root(parent: list[int], i: int) -> int:
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


def new_ledger(n_labels: int) -> dict[str, Any]:
    """Channel bookkeeping at the start: every label its own first bubble, nothing recycled."""
    return {
        "bubble_id": np.arange(n_labels, dtype=np.int64),
        "shift_x": np.zeros(n_labels, dtype=np.float64),
        "next_id": int(n_labels),
        "recycled": 0,
        "recycled_area": 0,
        "lb_exit_time": float("nan"),
    }


def copy_ledger(ledger: dict[str, Any] | None) -> dict[str, Any] | None:
    """A deep copy (arrays copied)."""
    if ledger is None:
        return None
    return {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in ledger.items()}


def recycle_at_outlet(
    sum_x: np.ndarray,
    area: np.ndarray,
    ledger: dict[str, Any],
    period_x: int,
    candidates: np.ndarray,
) -> np.ndarray:
    """Remove every candidate bubble past the outlet and nucleate it again at the inlet.

    Parameters
    ----------
    sum_x, area : ndarray, shape (n_labels,)
        The state's unwrapped x sums [pixel] and areas; ``sum_x`` is changed in place.
    ledger : dict
        From :func:`new_ledger`; updated in place.
    period_x : int
        nx [pixel], the channel length.
    candidates : ndarray of int, shape (k,)
        Labels that may be recycled (the small bubbles: not the wall, not the LB).

    Returns
    -------
    ndarray of int64
        The labels recycled.
    """
    centroid_x = sum_x[candidates] / area[candidates]
    leaving = candidates[centroid_x >= period_x]
    for label in leaving:
        # Integer-valued floats: the shift is exact, so the sums still match a rebuild.
        sum_x[label] -= period_x * area[label]
        ledger["shift_x"][label] += period_x
        ledger["bubble_id"][label] = ledger["next_id"]
        ledger["next_id"] += 1
        ledger["recycled"] += 1
        ledger["recycled_area"] += int(area[label])
    return np.asarray(leaving, dtype=np.int64)


def in_measure_region(centroid_x: np.ndarray, period_x: int) -> np.ndarray:
    """True for centroids [pixel] inside :data:`MEASURE_REGION` of the channel (x mod nx)."""
    position = np.mod(centroid_x, period_x) / period_x
    return (position >= MEASURE_REGION[0]) & (position < MEASURE_REGION[1])
