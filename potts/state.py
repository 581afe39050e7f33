"""The lattice state and its incrementally updated caches, serialisable for exact resumes."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .lattice import HALO, RING, Lattice, pad_labels


def nearest_image(coordinate: np.ndarray, reference: np.ndarray, period: int) -> np.ndarray:
    """The image ``coordinate + k * period`` closest to ``reference`` (integer k), elementwise.

    Ties round up (``floor(u + 1/2)``), the same rule as the kernels.
    """
    return coordinate + period * np.floor((reference - coordinate) / period + 0.5)


@dataclass
class PottsState:
    """Labels plus the per-bubble and per-site caches the sweep keeps up to date.

    Attributes
    ----------
    labels : ndarray of int32, shape (ny, nx)
        Bubble label of each site, ``0 .. n_bubbles - 1``: a view of the interior of
        ``padded_labels`` (not a separate array: 4 bytes per site saved), so a write to it is a
        write to the padded copy's interior, and its border follows at :meth:`repad`.
    area : ndarray of int64, shape (n_bubbles,)
        Sites per bubble [pixel].
    perimeter : ndarray of int64, shape (n_bubbles,)
        Unlike (site, neighbour) pairs over the energy stencil that involve the bubble; the
        boundary energy is ``J * perimeter.sum() / 2``.
    sum_x, sum_y : ndarray of float64, shape (n_bubbles,)
        Sums of the unwrapped site coordinates [pixel]. Each site enters at its periodic image
        nearest to the bubble's current centroid ``sum_x / area``; the centroid is the reference
        image, so it moves with the bubble and never drifts away from it. Valid while a bubble
        spans less than half the box in each direction.
    unlike_count : ndarray of int8, shape (ny, nx)
        Neighbours among the 8 nearest (the copy neighbourhood) with another label.
    boundary_sites : ndarray of int32, shape (n_tiles * tile_capacity,)
        The boundary set: flat indices of the sites with ``unlike_count > 0``, tile by tile.
        Tile t's members are ``boundary_sites[t * C : t * C + tile_count[t]]`` (C the
        lattice's ``tile_capacity``; one tile, the whole lattice, unless ``tile_size`` is set).
    position_in_set : ndarray of int32, shape (ny * nx,)
        Index of each site in ``boundary_sites``, -1 if absent: O(1) insert and remove.
    tile_count : ndarray of int64, shape (n_tiles,)
        Boundary sites per tile; B = ``n_boundary`` is their sum.
    time : float
        Monte Carlo steps [MCS] done; one MCS is N = ny * nx random-site attempts.
    rng_state : dict or None
        ``bit_generator.state`` of the run's Generator when the state was last saved.
    channel : dict or None
        The channel mode's bookkeeping (:func:`potts.channel.new_ledger`): bubble identities,
        the x shift of each recycled label, recycled count and area, LB exit time. None in the
        periodic mode.
    padded_labels : ndarray of int32, shape ((ny + 6) * (nx + 6),)
        The labels with their periodic border, flat (:func:`potts.lattice.pad_labels`): what the
        kernels read. Built from ``labels`` when not given, kept equal by every copy kernel,
        never saved (rebuilt on load). Code that writes ``labels`` directly must rebuild its
        border (:meth:`repad`).
    """

    labels: np.ndarray
    area: np.ndarray
    perimeter: np.ndarray
    sum_x: np.ndarray
    sum_y: np.ndarray
    unlike_count: np.ndarray
    boundary_sites: np.ndarray
    position_in_set: np.ndarray
    tile_count: np.ndarray
    time: float = 0.0
    rng_state: dict[str, Any] | None = field(default=None, repr=False)
    channel: dict[str, Any] | None = field(default=None, repr=False)
    padded_labels: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.padded_labels is None:
            self.repad()

    def repad(self) -> None:
        """Rebuild ``padded_labels`` from ``labels``, and make ``labels`` its interior view."""
        ny, nx = np.shape(self.labels)
        self.padded_labels = pad_labels(self.labels)
        self.labels = self.padded_labels.reshape(ny + 2 * HALO, nx + 2 * HALO)[
            HALO : HALO + ny, HALO : HALO + nx
        ]

    def memory_bytes(self) -> int:
        """Bytes of every array the state holds, a buffer shared by views counted once [byte].

        Per site: the padded labels (4 (1 + 2 HALO / n)^2: ``labels`` is their view), the
        unlike count (1), the boundary set (4 per slot, n_tiles x tile capacity slots, N when
        the tiles divide the lattice) and the positions in it (4); per bubble: area, perimeter,
        two centroid sums (8 each).
        """
        buffers = {}
        for name in (*_ARRAYS, "padded_labels"):
            array = getattr(self, name)
            base = array if array.base is None else array.base
            buffers[id(base)] = base.nbytes
        return int(sum(buffers.values()))

    def kernel_arrays(self) -> tuple:
        """The arrays every copy kernel updates, as one tuple (see ``potts.copy.apply_copy``).

        ``(labels, padded_labels, area, perimeter, sum_x, sum_y, unlike_count, boundary_sites,
        position_in_set, tile_count)``, the arrays themselves (updated in place), not copies.
        """
        return (
            self.labels,
            self.padded_labels,
            self.area,
            self.perimeter,
            self.sum_x,
            self.sum_y,
            self.unlike_count,
            self.boundary_sites,
            self.position_in_set,
            self.tile_count,
        )

    @property
    def n_boundary(self) -> int:
        """Number of boundary sites B (all tiles)."""
        return int(self.tile_count.sum())

    @classmethod
    def from_labels(
        cls,
        labels: np.ndarray,
        lattice: Lattice,
        reference_x: np.ndarray | None = None,
        reference_y: np.ndarray | None = None,
        n_labels: int | None = None,
    ) -> PottsState:
        """Build every cache from a labels array.

        Parameters
        ----------
        labels : array of int, shape (ny, nx)
            One label per bubble, every label in ``0 .. n - 1`` present.
        lattice : Lattice
            Gives the shape and the energy stencil.
        reference_x, reference_y : ndarray of float, shape (n,), optional
            Unwrapped positions near which each bubble's sites are placed [pixel]; by default the
            circular mean of its sites, which is right for any bubble smaller than half the box.
        n_labels : int, optional
            Labels ``0 .. n_labels - 1``, some of which may be absent (a channel's free bubble
            slots: area 0, sums 0). By default every label up to the largest must be present.
        """
        labels = np.asarray(labels)
        if labels.shape != lattice.shape:
            raise ValueError(
                f"labels shape {labels.shape} is not allowed: expected the lattice shape "
                f"{lattice.shape}"
            )
        if not np.issubdtype(labels.dtype, np.integer):
            raise ValueError(f"labels dtype {labels.dtype} is not allowed: expected integers")
        labels = labels.astype(np.int32)
        n_bubbles = int(labels.max()) + 1 if n_labels is None else int(n_labels)
        area = np.bincount(labels.ravel(), minlength=n_bubbles).astype(np.int64)
        if labels.min() < 0 or area.size > n_bubbles or (n_labels is None and np.any(area == 0)):
            missing = np.flatnonzero(area == 0)[:5].tolist()
            raise ValueError(
                f"labels are not allowed: expected every label 0..{n_bubbles - 1} present and none "
                f"negative (min {labels.min()}, absent {missing})"
            )
        ny, nx = labels.shape
        yy, xx = np.mgrid[0:ny, 0:nx]
        if reference_x is None:
            reference_x = _circular_mean(xx, labels, nx, n_bubbles)
        if reference_y is None:
            reference_y = _circular_mean(yy, labels, ny, n_bubbles)
        sum_x = np.bincount(
            labels.ravel(), nearest_image(xx, reference_x[labels], nx).ravel(), n_bubbles
        )
        sum_y = np.bincount(
            labels.ravel(), nearest_image(yy, reference_y[labels], ny).ravel(), n_bubbles
        )
        perimeter = np.zeros(n_bubbles, dtype=np.int64)
        for dy, dx in lattice.stencil:
            unlike = labels != np.roll(labels, (-dy, -dx), axis=(0, 1))
            perimeter += np.bincount(labels[unlike], minlength=n_bubbles)
        unlike_count = np.zeros((ny, nx), dtype=np.int8)
        for dy, dx in RING:
            unlike_count += labels != np.roll(labels, (-dy, -dx), axis=(0, 1))
        members = np.flatnonzero(unlike_count.ravel() > 0)
        # Members grouped by tile, each tile's in site order.
        tiles = lattice.tile_of(members)
        members = members[np.argsort(tiles, kind="stable")]
        tiles = np.sort(tiles)
        tile_count = np.bincount(tiles, minlength=lattice.n_tiles).astype(np.int64)
        first_of_tile = np.concatenate(([0], np.cumsum(tile_count)[:-1]))
        slots = tiles * lattice.tile_capacity + np.arange(members.size) - first_of_tile[tiles]
        # 32-bit site indices and 8-bit counts: less memory traffic on large lattices.
        boundary_sites = np.full(lattice.n_tiles * lattice.tile_capacity, -1, dtype=np.int32)
        boundary_sites[slots] = members
        position_in_set = np.full(ny * nx, -1, dtype=np.int32)
        position_in_set[members] = slots
        return cls(
            labels=labels,
            area=area,
            perimeter=perimeter,
            sum_x=sum_x,
            sum_y=sum_y,
            unlike_count=unlike_count,
            boundary_sites=boundary_sites,
            position_in_set=position_in_set,
            tile_count=tile_count,
        )

    @property
    def n_bubbles(self) -> int:
        """Number of bubbles n."""
        return int(self.area.size)

    def centroids(self) -> np.ndarray:
        """Unwrapped bubble centroids, shape (n_bubbles, 2), ``(x, y)`` [pixel]; NaN if absent."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.stack([self.sum_x / self.area, self.sum_y / self.area], axis=1)

    def copy(self) -> PottsState:
        """A deep copy (arrays copied, RNG state dict copied)."""
        arrays = {name: getattr(self, name).copy() for name in _ARRAYS}
        rng_state = None if self.rng_state is None else _deep_copy_dict(self.rng_state)
        return PottsState(
            **arrays,
            time=self.time,
            rng_state=rng_state,
            channel=_copy_channel(self.channel),
        )

    def save(self, path: str | Path) -> None:
        """Write the state (arrays, time, RNG state) to one ``.npz`` file."""
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        for key, value in (self.channel or {}).items():
            arrays[_CHANNEL_PREFIX + key] = np.asarray(value)
        np.savez(
            path,
            **arrays,
            time=self.time,
            rng_state=json.dumps(self.rng_state),
        )

    @classmethod
    def load(cls, path: str | Path) -> PottsState:
        """Read a state written by :meth:`save`; restore a Generator with ``rng_state``."""
        with np.load(path) as data:
            # Files written before the tiles hold one tile and its count as n_boundary.
            if "tile_count" not in data.files:
                arrays = {name: data[name] for name in _ARRAYS if name != "tile_count"}
                arrays["tile_count"] = np.array([int(data["n_boundary"])], dtype=np.int64)
            else:
                arrays = {name: data[name] for name in _ARRAYS}
            channel = {
                name[len(_CHANNEL_PREFIX) :]: data[name]
                for name in data.files
                if name.startswith(_CHANNEL_PREFIX)
            }
            for key, value in channel.items():
                if value.ndim == 0:
                    channel[key] = value.item()
            return cls(
                **arrays,
                time=float(data["time"]),
                rng_state=json.loads(str(data["rng_state"])),
                channel=channel or None,
            )

    def consistency_errors(self, lattice: Lattice) -> list[str]:
        """Names of the caches that differ from a rebuild from ``labels`` (empty when all agree).

        The rebuild uses the current centroids as reference images, so the unwrapped sums must
        agree exactly, not only modulo the box.
        """
        centroids = self.centroids()
        fresh = PottsState.from_labels(
            self.labels, lattice, centroids[:, 0], centroids[:, 1], n_labels=self.n_bubbles
        )
        errors = [
            name
            for name in ("padded_labels", "area", "perimeter", "sum_x", "sum_y", "unlike_count")
            if not np.array_equal(getattr(self, name), getattr(fresh, name))
        ]
        if self.tile_count.shape != fresh.tile_count.shape:
            return [*errors, "tile_count", "boundary_sites", "position_in_set"]
        if not np.array_equal(self.tile_count, fresh.tile_count):
            errors.append("tile_count")
        slots = _member_slots(self.tile_count, lattice.tile_capacity)
        members = self.boundary_sites[slots]
        if not np.array_equal(np.sort(members), np.flatnonzero(fresh.unlike_count.ravel() > 0)):
            errors.append("boundary_sites")
        elif not np.array_equal(lattice.tile_of(members), slots // lattice.tile_capacity):
            errors.append("boundary_sites")  # a member filed under another tile
        in_set = self.position_in_set >= 0
        if not (
            np.array_equal(self.position_in_set[members], slots)
            and np.count_nonzero(in_set) == slots.size
        ):
            errors.append("position_in_set")
        return errors


_ARRAYS = (
    "labels",
    "area",
    "perimeter",
    "sum_x",
    "sum_y",
    "unlike_count",
    "boundary_sites",
    "position_in_set",
    "tile_count",
)


_CHANNEL_PREFIX = "channel__"


def _member_slots(tile_count: np.ndarray, capacity: int) -> np.ndarray:
    """The used slots of a tiled boundary set: ``t * capacity + 0 .. tile_count[t] - 1``."""
    return np.concatenate(
        [tile * capacity + np.arange(count) for tile, count in enumerate(tile_count)]
        or [np.zeros(0, dtype=np.int64)]
    ).astype(np.int64)


def _copy_channel(channel: dict[str, Any] | None) -> dict[str, Any] | None:
    if channel is None:
        return None
    return {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in channel.items()}


def _circular_mean(coordinate: np.ndarray, labels: np.ndarray, period: int, n: int) -> np.ndarray:
    angle = 2 * np.pi * coordinate.ravel() / period
    cos = np.bincount(labels.ravel(), np.cos(angle), n)
    sin = np.bincount(labels.ravel(), np.sin(angle), n)
    return (np.arctan2(sin, cos) % (2 * np.pi)) * period / (2 * np.pi)


def _deep_copy_dict(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _deep_copy_dict(v) for k, v in value.items()}
    return value
