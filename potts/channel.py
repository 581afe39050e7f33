"""Channel mode: walls along the flow, bubbles nucleated at the inlet and removed at the outlet.

Geometry and labels
-------------------
Rows ``0 .. t-1`` and ``ny-t .. ny-1`` are the side walls, columns ``0 .. 2`` the back wall (the
inlet end); :class:`~potts.terms.WallEnergy` keeps every wall site frozen. The channel width is
W = ny - 2 t. Walls at least as thick as the reach of the energy stencil (3 at order 5-6, hence
``2 t > 3`` across the y seam and 3 back-wall columns across the x seam) mean that no stencil pair
joins two sites across a wall: the lattice is not periodic for the foam. Labels: bubble slots
``0 .. n-1`` (some free: absent from the lattice, area 0), the wall ``n``, the medium ``n + 1``.

The medium is the outlet reservoir, x >= x_out = nx - outlet_width at the start: no area
constraint (zero pressure), the boundary energy J with the bubbles, no force. It exchanges sites
with the bubbles by ordinary copies.

Inlet, outlet, drive (Sanyal & Glazier's set-up: the flux is driven by injection)
-------------------------------------------------------------------------------
* Inlet: every ``nucleation_period`` MCS a bubble is nucleated against the back wall: a seed of
  ``seed_area`` sites, grown best-first from the back wall at a random row, is taken from the
  bubbles there and given a free slot, a new ``bubble_id`` and the target area
  ``nucleation_area``. Its pressure ``2 lambda (A_n - a)`` inflates it, which pushes the foam
  down the channel: the injection is the drive. A seed that would split a donor bubble or take
  more than half of one is refused; the nucleation then waits for the next MCS (``deferred``).
* Outlet: a bubble (not the LB) whose centroid reaches x_out is removed: its sites become medium
  and its slot is freed.
* v0: the default period is ``nucleation_area / (v0 W)``, so the injected *target* area flux
  is v0 W. The foam is compressed by the pressure that pushes it out (P ~ 10 J/pixel at
  lambda = 1, v0 = 0.05 on 64-pixel bubbles: a / A_n = 0.91 mid-channel), and the bubbles grow
  as the pressure falls downstream, so the velocity in the middle is v0 a / A_n, below v0
  (measured 0.047 for 0.05; tests/potts/test_channel.py). The foam first has to build that
  pressure: a transient of ~ N P / (2 lambda v0 W) MCS. Above v0 ~ 0.05 (60-pixel bubbles,
  lambda = 1) the seeds inflate too slowly and the injection saturates (``deferred``); lambda = 5
  runs v0 = 0.08. No centre-of-mass drive and no feedback in this mode.

Bookkeeping (integers, exact): ``sum(bubble areas) + medium area + wall area = N`` at all times.
A nucleation moves sites between bubbles, so the bubble area changes only by whole-bubble
removals (``removed_area``) and by the net sites the bubbles give the medium by copies
(``drained_area``, negative while the foam advances into it, measured as the medium's area change
over each sweep): ``change of bubble area = -(removed_area + drained_area)``, exactly. The
injected target area (``injected_area``, A_n per nucleation) is what the foam takes from the
outlet reservoir on average: ``-drained_area`` follows it within the foam's compression.

Observables: bubble identities (``bubble_id``) make slot reuse harmless; the mean foam velocity
uses the displacements, MCS by MCS, of the bubbles present at both ends of the step and inside
:data:`MEASURE_REGION`; neighbour changes are recorded only between bubbles whose centroids lie
between the inlet zone and x_out (others update the neighbour set silently: a nucleation or a
removal is not a T1).
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from scipy import ndimage

from .copy import apply_copy
from .lattice import Lattice
from .state import PottsState

# Back-wall columns at the inlet: the reach of the order-6 stencil.
BACK_WALL = 3

# Bubbles in this slice of the channel (fractions of nx) are the ones the mean foam velocity is
# measured on: away from the inlet and the outlet.
MEASURE_REGION = (0.3, 0.7)


@dataclass(frozen=True)
class ChannelParameters:
    """The channel's geometry, wall coupling and inlet.

    Parameters
    ----------
    wall_thickness : int
        t, wall rows at each side [pixel]; >= 2 (so that 2 t > 3, the largest stencil reach).
    wall_energy : float
        J_w [J] per bubble-wall neighbour pair, on top of J (see :mod:`potts.terms.wall`).
    nucleation_area : float or None
        Sites of a nucleated bubble, also its target area [pixel]; None: the median target
        area of the initial bubbles.
    nucleation_period : float or None
        MCS between nucleations; None: ``nucleation_area / (v0 W)`` (no nucleation without v0).
    seed_area : int or None
        Sites a nucleated bubble starts with [pixel]; None: ``nucleation_area / 8`` (>= 4).
    inlet_width, outlet_width : int or None
        Length of the inlet zone (no neighbour changes recorded there) and of the outlet
        reservoir [pixel]; None: ``2 sqrt(A_n)`` and ``2 sqrt(A_n)`` rounded up.
    spare_slots : int
        Free bubble slots beyond the initial bubbles (nucleations wait if none is free).
    """

    wall_thickness: int = 2
    wall_energy: float = 0.0
    nucleation_area: float | None = None
    nucleation_period: float | None = None
    seed_area: int | None = None
    inlet_width: int | None = None
    outlet_width: int | None = None
    spare_slots: int = 16

    def __post_init__(self) -> None:
        t = self.wall_thickness
        if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or t < 2:
            raise ValueError(f"wall_thickness = {t!r} is not allowed: expected an int >= 2")
        if not np.isfinite(self.wall_energy):
            raise ValueError(
                f"wall_energy = {self.wall_energy!r} is not allowed: expected a finite number"
            )
        names = ("nucleation_area", "nucleation_period", "seed_area", "inlet_width", "outlet_width")
        for name in names:
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r} is not allowed: expected > 0 or None")
        if self.spare_slots < 1:
            raise ValueError(f"spare_slots = {self.spare_slots!r} is not allowed: expected >= 1")


def wall_mask(shape: tuple[int, int], wall_thickness: int) -> np.ndarray:
    """Boolean mask of the walls (side rows and back-wall columns), shape ``shape`` = (ny, nx)."""
    mask = np.zeros(shape, dtype=bool)
    mask[:wall_thickness] = True
    mask[shape[0] - wall_thickness :] = True
    mask[:, :BACK_WALL] = True
    return mask


def add_walls(
    labels: np.ndarray, wall_thickness: int, smallest_piece: float = 0.25
) -> tuple[np.ndarray, np.ndarray]:
    """Cut a periodic foam to a channel: wall rows added below and above.

    The foam's periodic y seam becomes the walls, so a bubble that crossed it is clipped into two
    pieces, each its own bubble. A piece smaller than ``smallest_piece`` times the median piece
    is merged into the neighbour it shares most edges with: slivers of a few pixels would sit at
    the wall unable to move (a one-pixel bubble cannot lose its site) and bias the mean foam
    velocity.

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
        Bubbles ``0 .. n-1`` (4-connected, x periodic), the wall n.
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
                parent[_root(parent, a)] = _root(parent, b)
        roots = sorted({_root(parent, i) for i in range(1, n_pieces + 1)})
        for root in roots:
            members = [i for i in range(1, n_pieces + 1) if _root(parent, i) == root]
            inner[np.isin(pieces, members)] = len(origin)
            origin.append(label)
    origin_array = np.asarray(origin, dtype=np.int64)
    inner[:] = _merge_small_pieces(inner, smallest_piece)
    kept, inverse = np.unique(inner, return_inverse=True)
    inner[:] = inverse.reshape(inner.shape)
    out[out < 0] = kept.size
    return out, origin_array[kept]


def channel_layout(
    labels: np.ndarray,
    wall_thickness: int,
    outlet_width: int,
    spare_slots: int = 16,
    keep: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Turn walled labels (from :func:`add_walls`) into the channel's label layout.

    The back-wall columns ``x < BACK_WALL`` become wall; bubbles whose centroid lies past
    x_out = nx - outlet_width become medium (except ``keep``, the LB), and so do the sites of
    the others past x_out (they wrapped around the seam); slivers left at the back wall are
    merged into a neighbour. The bubbles are renumbered ``0 .. k-1``; ``spare_slots`` free
    slots follow; then the wall ``k + spare_slots`` and the medium ``k + spare_slots + 1``.

    Returns
    -------
    labels : ndarray of int32, same shape
    kept : ndarray of int64, shape (k,)
        The input label of each bubble slot in use.
    """
    labels = np.asarray(labels)
    nx = labels.shape[1]
    wall = int(labels.max())
    outlet_x = nx - outlet_width
    centre_x = _circular_mean_x(labels, wall)
    leaving = centre_x >= outlet_x
    if keep is not None:
        leaving[keep] = False
    medium = -1
    work = labels.astype(np.int64)
    work[np.isin(work, np.flatnonzero(leaving))] = medium
    columns = np.broadcast_to(np.arange(nx), labels.shape)
    work[(columns >= outlet_x) & (work != wall) & (work >= 0)] = medium
    work[(columns < BACK_WALL) & (work != wall)] = wall
    bubbles = (work >= 0) & (work != wall)
    merged = _merge_small_pieces(np.where(bubbles, work + 1, 0), 0.25, background=0) - 1
    work[bubbles] = merged[bubbles]
    kept = np.unique(work[bubbles])
    new_label = np.full(wall + 1, -1, dtype=np.int64)
    new_label[kept] = np.arange(kept.size)
    out = np.empty(labels.shape, dtype=np.int32)
    out[bubbles] = new_label[work[bubbles]]
    out[work == wall] = kept.size + spare_slots
    out[work == medium] = kept.size + spare_slots + 1
    return out, kept.astype(np.int64)


def _circular_mean_x(labels: np.ndarray, n: int) -> np.ndarray:
    nx = labels.shape[1]
    angle = 2 * np.pi * np.broadcast_to(np.arange(nx), labels.shape).ravel() / nx
    flat = labels.ravel()
    cos = np.bincount(flat, np.cos(angle), n + 1)[:n]
    sin = np.bincount(flat, np.sin(angle), n + 1)[:n]
    return (np.arctan2(sin, cos) % (2 * np.pi)) * nx / (2 * np.pi)


def _root(parent: list[int], i: int) -> int:
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


def _merge_small_pieces(
    pieces: np.ndarray, smallest_piece: float, background: int | None = None
) -> np.ndarray:
    """Give each piece below ``smallest_piece`` x the median area to its main 4-neighbour.

    ``background`` (if given) is not a piece: never merged, never merged into.
    """
    pieces = pieces.copy()
    area = np.bincount(pieces.ravel())
    if background is not None:
        area[background] = 0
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
        if background is not None:
            candidates = candidates[candidates != background]
        if candidates.size:
            pieces[mask] = np.bincount(candidates).argmax()
    return pieces


@njit(cache=True)
def relabel_sites(arrays, tables, sites_y, sites_x, new):
    """Give the sites ``(sites_y[k], sites_x[k])`` label ``new``, one exact copy at a time.

    Each site goes through :func:`~potts.copy.apply_copy`, so every cache stays what a rebuild
    gives. A free slot (area 0) has no centroid: its first site is placed against a phantom
    copy of itself, removed right after (integer sums, exact).
    """
    labels, _, area, _, sum_x, sum_y = arrays[:6]
    for k in range(sites_y.size):
        y = sites_y[k]
        x = sites_x[k]
        old = labels[y, x]
        if old == new:
            continue
        phantom = area[new] == 0
        if phantom:
            area[new] = 1
            sum_x[new] = x
            sum_y[new] = y
        apply_copy(arrays, tables, y, x, old, new)
        if phantom:
            area[new] -= 1
            sum_x[new] -= x
            sum_y[new] -= y


def relabel(state: PottsState, lattice: Lattice, sites: np.ndarray, new: int) -> None:
    """Set ``sites`` (shape (k, 2), ``(y, x)``) to label ``new``, caches updated exactly."""
    sites = np.asarray(sites, dtype=np.int64).reshape(-1, 2)
    relabel_sites(
        state.kernel_arrays(),
        lattice.tables(),
        sites[:, 0].copy(),
        sites[:, 1].copy(),
        np.int32(new),  # the labels' own type, as in the sweep
    )


def nucleation_seed(
    labels: np.ndarray, wall: int, medium: int, count: int, row: int
) -> np.ndarray | None:
    """``count`` bubble sites against the back wall at ``row`` for a new bubble, or None.

    Grown best-first (4-neighbours) from the first bubble site of ``row`` downstream of the back
    wall, nearest first to the centre of a half-disc of area ``count`` on the wall: a compact
    seed. Refused (None) when it would take more than half of a donor bubble or split one
    (checked in the seed's neighbourhood: the donor must stay one 4-connected piece there and
    that piece must be the donor's only one).

    Returns
    -------
    ndarray of int64, shape (count, 2), ``(y, x)``; or None.
    """
    ny, nx = labels.shape
    x0 = BACK_WALL
    if labels[row, x0] in (wall, medium):
        return None
    chosen: list[tuple[int, int]] = []
    seen = {(row, x0)}
    heap = [(0.0, row, x0)]
    while heap and len(chosen) < count:
        _, y, x = heapq.heappop(heap)
        chosen.append((y, x))
        for dy, dx in ((0, 1), (1, 0), (0, -1), (-1, 0)):
            y2, x2 = y + dy, x + dx
            if 0 <= y2 < ny and 0 <= x2 < nx // 2 and (y2, x2) not in seen:
                seen.add((y2, x2))
                if labels[y2, x2] not in (wall, medium):
                    heapq.heappush(heap, ((y2 - row) ** 2 + (x2 - x0) ** 2, y2, x2))
    if len(chosen) < count:
        return None
    sites = np.asarray(chosen, dtype=np.int64)
    donors, taken = np.unique(labels[sites[:, 0], sites[:, 1]], return_counts=True)
    trial = labels.copy()
    trial[sites[:, 0], sites[:, 1]] = -1
    for donor, n_taken in zip(donors, taken, strict=True):
        mask = trial == donor
        if 2 * n_taken > np.count_nonzero(labels == donor):
            return None
        # The walls cut every wrap, so plain 4-connected labelling is exact here.
        if ndimage.label(mask)[1] != 1:
            return None
    return sites


def new_ledger(state: PottsState, bubbles: np.ndarray, first_nucleation: float) -> dict[str, Any]:
    """Channel bookkeeping at the start (kept in ``state.channel``, saved with the state)."""
    n = state.n_bubbles
    centroids = state.centroids()
    return {
        "bubble_id": np.where(state.area > 0, np.arange(n), -1).astype(np.int64),
        "next_id": int(n),
        "initial_bubble_area": int(state.area[bubbles].sum()),
        "injected_area": 0,
        "removed_area": 0,
        "drained_area": 0,
        "nucleations": 0,
        "removals": 0,
        "deferred": 0,
        "next_nucleation": float(first_nucleation),
        "lb_exit_time": float("nan"),
        "tracked_x": 0.0,
        "tracked_y": 0.0,
        "previous_x": centroids[:, 0].copy(),
        "previous_y": centroids[:, 1].copy(),
        "previous_id": np.where(state.area > 0, np.arange(n), -1).astype(np.int64),
    }


def in_measure_region(centroid_x: np.ndarray, period_x: int) -> np.ndarray:
    """True for centroids [pixel] inside :data:`MEASURE_REGION` of the channel."""
    position = np.asarray(centroid_x) / period_x
    return (position >= MEASURE_REGION[0]) & (position < MEASURE_REGION[1])
