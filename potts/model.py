"""PottsModel: the driver that runs sweeps, steers the flux and records the observables.

Order of one MCS: (1) the sweep advances the lattice by one MCS with the drive amplitude held
fixed; (2) in the channel mode, outlet removals, the inlet nucleation when due and the tracked
foam displacement (:class:`~potts.inlet.ChannelFlow`); (3) the flux feedback updates the
amplitude from the small bubbles' displacement (periodic mode); (4) every ``sample_every`` MCS
the observables are measured and neighbour changes detected.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import channel as channel_mode
from .channel import ChannelParameters
from .inlet import ChannelFlow
from .lattice import Lattice
from .observables import contact_counts
from .state import PottsState
from .sweep import DEFAULT_VISIT_DURATION, SAMPLING, Sweep
from .terms import AreaConstraint, BoundaryEnergy, CentreOfMassDrive, HamiltonianTerm, WallEnergy
from .tiles import largest_bubble_reach


@dataclass(frozen=True)
class PottsParameters:
    """The knobs of a Potts run. A coefficient set to None removes its term from the kernel.

    Parameters
    ----------
    neighbour_order : int
        Boundary-energy stencil order, 1..6 (4 = 20 neighbours).
    temperature : float
        T [J]; >= 0.
    boundary_energy : float or None
        J per unlike neighbour pair [J]; None: no boundary term.
    area_stiffness : float or None
        lambda [J / pixel^2]; None: no area term.
    target_area : array of float, shape (n_bubbles,), or None
        A_s [pixel]; default the initial areas. Also the areas the drive force is proportional to.
    flow_velocity : float or None
        v0 [pixel / MCS]: the drive amplitude is steered so that the mean small-bubble velocity
        along x is v0. None: no flux feedback. In the channel mode v0 sets the nucleation period
        instead (the injection drives the flux; no drive term unless ``drive_force``).
    drive_force : float or None
        f [J / pixel^3] held fixed (no feedback) when ``flow_velocity`` is None; the initial f of
        the feedback otherwise. None with ``flow_velocity`` None: no drive term at all.
    feedback_time : float
        Response time tau of the flux feedback [MCS]; > 0.
    mobility_estimate : float
        Guess of the small-bubble velocity per unit f [pixel / MCS / (J / pixel^3)]; sets the
        feedback gains (proportional 2 / (mu tau), integral 1 / (mu tau^2): critically damped if
        the guess is right). A wrong guess changes the response time, not the steady flux.
    connectivity : bool
        Local connectivity constraint (no bubble ever splits).
    sampling : {"boundary", "random"}
        Target-site sampling of the sweep.
    tile_size : int
        0: the sweep draws targets from the whole lattice (the exact chain). Otherwise the side
        of the square tiles [pixel] that the sweep visits one at a time, in a fresh random order
        each round, so that a tile's data stay in the core's cache (:mod:`potts.tiles`); >= 8.
    visit_duration : float
        MCS each tile runs per visit when ``tile_size > 0`` [MCS]; > 0. The smaller, the closer
        to the untiled chain and the slower.
    threads : int
        Threads of a tiled sweep (:class:`~potts.sweep.Sweep`); the result does not depend on it.
    large_bubble : int or None
        Label of the large bubble (LB); None: the bubble of largest target area if it exceeds
        twice the median, else no LB.
    contact_to_gain : int
        Edge-sharing site pairs two bubbles need to become neighbours; they stop being
        neighbours when the contact vanishes. The hysteresis keeps thermal flicker at a
        four-fold vertex from counting as neighbour changes.
    channel : ChannelParameters or None
        None: the periodic mode. Otherwise the channel mode (:mod:`potts.channel`): labels as
        :func:`potts.channel.channel_layout` makes them (bubble slots, wall, medium), and
        ``target_area`` has one entry per bubble slot.
    """

    neighbour_order: int = 4
    temperature: float = 0.5
    boundary_energy: float | None = 1.0
    area_stiffness: float | None = 1.0
    target_area: np.ndarray | None = None
    flow_velocity: float | None = None
    drive_force: float | None = None
    feedback_time: float = 50.0
    mobility_estimate: float = 1.0
    connectivity: bool = True
    sampling: str = "boundary"
    tile_size: int = 0
    visit_duration: float = DEFAULT_VISIT_DURATION
    threads: int = 1
    large_bubble: int | None = None
    contact_to_gain: int = 3
    channel: ChannelParameters | None = None

    def __post_init__(self) -> None:
        checks = [
            ("temperature", self.temperature, self.temperature >= 0, ">= 0"),
            ("feedback_time", self.feedback_time, self.feedback_time > 0, "> 0"),
            ("mobility_estimate", self.mobility_estimate, self.mobility_estimate > 0, "> 0"),
            ("contact_to_gain", self.contact_to_gain, self.contact_to_gain >= 1, ">= 1"),
            ("visit_duration", self.visit_duration, self.visit_duration > 0, "> 0"),
        ]
        for name in ("boundary_energy", "area_stiffness"):
            value = getattr(self, name)
            if value is not None:
                checks.append((name, value, value > 0, "> 0 or None"))
        if self.flow_velocity is not None:
            checks.append(("flow_velocity", self.flow_velocity, self.flow_velocity >= 0, ">= 0"))
        for name, value, ok, allowed in checks:
            if not (ok and math.isfinite(value)):
                raise ValueError(f"{name} = {value!r} is not allowed: expected {allowed}")
        if self.sampling not in SAMPLING:
            raise ValueError(
                f"sampling = {self.sampling!r} is not allowed: expected one of {SAMPLING}"
            )


# Pixels short of half the box at which a bubble's reach from its centroid ends the run, and
# MCS between two such checks of a driven run that takes no samples.
CENTROID_MARGIN = 3
CHECK_EVERY = 10


@dataclass
class NeighbourChange:
    """A neighbour pair gained or lost (the CPM's T1 half-events).

    ``x, y`` [pixel] locate it: the midpoint of the two centroids (nearest images), wrapped
    into the box; NaN when not known.
    """

    time: float
    bubble_a: int
    bubble_b: int
    gained: bool
    x: float = float("nan")
    y: float = float("nan")


@dataclass
class _Feedback:
    """Memory of the flux controller, saved with the state."""

    start_time: float = 0.0
    start_position: float = 0.0
    integral: float = 0.0
    base_force: float = 0.0


class PottsModel:
    """Cellular Potts foam on a periodic lattice, or in a channel (``parameters.channel``).

    Parameters
    ----------
    labels : array of int, shape (ny, nx)
        One label per bubble, ``0 .. n - 1``, ``labels[y, x]``; x is the flow direction.
    parameters : PottsParameters
        Coefficients; a None coefficient removes its term.
    seed : int or numpy.random.Generator
        The seed of the run's one Generator (PCG64), or the Generator itself.
    compiled : bool
        False runs the plain-Python reference sweep (small lattices only).
    """

    def __init__(
        self,
        labels: np.ndarray,
        parameters: PottsParameters | None = None,
        seed: int | np.random.Generator = 0,
        compiled: bool = True,
    ) -> None:
        self.parameters = parameters or PottsParameters()
        labels = np.asarray(labels)
        if labels.ndim != 2:
            raise ValueError(f"labels shape {labels.shape} is not allowed: expected (ny, nx)")
        self.lattice = Lattice(
            labels.shape[0],
            labels.shape[1],
            self.parameters.neighbour_order,
            self.parameters.tile_size,
        )
        # The channel's free bubble slots are absent labels.
        n_labels = int(labels.max()) + 1 if self.parameters.channel is not None else None
        self.state = PottsState.from_labels(labels, self.lattice, n_labels=n_labels)
        self.wall_label, self.medium_label = self._check_walls()
        # The bubbles present: every label but the wall's and the medium's, if not a free slot.
        self.bubbles = np.flatnonzero(self.state.area[: self.wall_label] > 0)
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.target_area = self._target_area()
        self.large_bubble = self._large_bubble()
        self.terms = self._build_terms()
        self.sweep = Sweep(
            self.lattice,
            self.terms,
            self.parameters.temperature,
            connectivity=self.parameters.connectivity,
            sampling=self.parameters.sampling,
            visit_duration=self.parameters.visit_duration,
            threads=self.parameters.threads,
            compiled=compiled,
        )
        self.small_bubbles = self.bubbles[self.bubbles != self.large_bubble]
        self.channel_flow = ChannelFlow(self) if self.wall_label is not None else None
        self.feedback = _Feedback(
            start_position=self._mean_small_x(), base_force=self._initial_force()
        )
        self.neighbour_changes: list[NeighbourChange] = []
        self._neighbours = self._initial_neighbours()
        self._last_sample: dict[str, Any] | None = None
        # The run ends, and says why, when a bubble's unwrapped centroid becomes ambiguous.
        self.invalid_time: float | None = None
        self.invalid_reason = ""
        self.stopped_at: float | None = None  # MCS a caller's stop rule ended the run
        self._tracked = np.ones(self.state.n_bubbles, dtype=np.bool_)
        if self.wall_label is not None:
            self._tracked[self.wall_label :] = False  # the wall and the medium span the box

    # construction ------------------------------------------------------------------------
    def _check_walls(self) -> tuple[int | None, int | None]:
        """Wall and medium labels (the two largest) in the channel mode, after checks."""
        channel = self.parameters.channel
        if channel is None:
            return None, None
        label = self.state.n_bubbles - 2
        if label < 1 or not np.any(self.state.labels == label + 1):
            raise ValueError(
                "labels are not allowed in the channel mode: expected bubble slots, the wall and "
                "the medium (largest label, present) as potts.channel.channel_layout makes them"
            )
        expected = channel_mode.wall_mask(self.lattice.shape, channel.wall_thickness)
        if not np.array_equal(self.state.labels == label, expected):
            raise ValueError(
                f"labels are not allowed in the channel mode: expected the wall label {label} "
                f"on exactly the {channel.wall_thickness} wall rows at each side and the back-wall "
                "columns (see potts.channel.channel_layout)"
            )
        if self.lattice.ny - 2 * channel.wall_thickness < 4:
            raise ValueError(
                f"wall_thickness = {channel.wall_thickness} is not allowed: it leaves a channel "
                f"of {self.lattice.ny - 2 * channel.wall_thickness} rows, expected >= 4"
            )
        return label, label + 1

    def _target_area(self) -> np.ndarray:
        target = self.parameters.target_area
        n_bubbles = self.state.n_bubbles - 2 * (self.wall_label is not None)
        if target is None:
            # A free slot's target is set when a bubble is nucleated in it.
            target = np.maximum(self.state.area[:n_bubbles], 1).astype(np.float64)
        target = np.asarray(target, dtype=np.float64)
        if target.shape != (n_bubbles,):
            raise ValueError(
                f"target_area shape {target.shape} is not allowed: expected "
                f"({n_bubbles},), one per bubble"
            )
        if self.wall_label is not None:
            # The wall's own target is its area: its area term is 0 and never changes. The
            # medium's entry is unused (no constraint).
            wall_area = float(self.state.area[self.wall_label])
            target = np.append(target, [wall_area, 1.0])
        return target

    def _large_bubble(self) -> int | None:
        chosen = self.parameters.large_bubble
        if chosen is not None:
            if not 0 <= chosen < self.state.n_bubbles:
                raise ValueError(
                    f"large_bubble = {chosen!r} is not allowed: expected a label 0.."
                    f"{self.state.n_bubbles - 1}"
                )
            return int(chosen)
        bubble_target = self.target_area[self.bubbles]
        largest = int(np.argmax(bubble_target))
        if bubble_target[largest] > 2 * np.median(bubble_target):
            return largest
        return None

    def _build_terms(self) -> tuple[HamiltonianTerm, ...]:
        p = self.parameters
        terms: list[HamiltonianTerm] = []
        if p.boundary_energy is not None:
            terms.append(BoundaryEnergy(self.lattice, p.boundary_energy))
        if p.area_stiffness is not None:
            terms.append(AreaConstraint(self.target_area, p.area_stiffness, self.medium_label))
        # In the channel the injection drives the flux (v0 sets the nucleation period): the
        # centre-of-mass drive only when a fixed force is asked for.
        wants_drive = p.drive_force is not None or (
            p.flow_velocity is not None and p.channel is None
        )
        if wants_drive:
            force_area = self.target_area.copy()
            if self.wall_label is not None:
                # The medium, the wall and free slots feel no force.
                force_area[self.state.area == 0] = 0.0
                force_area[[self.wall_label, self.medium_label]] = 0.0
            terms.append(CentreOfMassDrive(force_area, self._initial_force(), self.lattice.nx))
        if self.wall_label is not None:
            mask = self.state.labels == self.wall_label
            terms.append(
                WallEnergy(
                    mask, self.wall_label, self.medium_label, p.channel.wall_energy, self.lattice
                )
            )
        return tuple(terms)

    def _initial_force(self) -> float:
        """f at the start: the fixed force, or the feed-forward guess v0 / mobility_estimate."""
        p = self.parameters
        if p.drive_force is not None:
            return p.drive_force
        if p.flow_velocity is not None:
            return p.flow_velocity / p.mobility_estimate
        return 0.0

    def term(self, name: str) -> HamiltonianTerm | None:
        """The active term called ``name`` ("boundary", "area", "drive", "wall"), or None."""
        return next((t for t in self.terms if t.name == name), None)

    # running -----------------------------------------------------------------------------
    def run(
        self,
        n_mcs: int,
        sample_every: int | None = 1,
        on_sample: Callable[[dict[str, Any]], None] | None = None,
        stop: Callable[[], bool] | None = None,
    ) -> list[dict[str, Any]]:
        """Advance by ``n_mcs`` Monte Carlo steps.

        Parameters
        ----------
        n_mcs : int
            MCS to run; >= 0.
        sample_every : int or None
            Measure every this many MCS; >= 1. None: no samples (the cheapest way to advance).
        on_sample : callable, optional
            Called with each sample dict (see :meth:`sample`).
        stop : callable, optional
            ``stop() -> bool`` after each sample: True ends the run there (``stopped_at``
            [MCS]). The caller's rule decides (compare's settled-verdict rule).

        Returns
        -------
        list of dict
            The samples taken.
        """
        if isinstance(n_mcs, bool) or not isinstance(n_mcs, (int, np.integer)) or n_mcs < 0:
            raise ValueError(f"n_mcs = {n_mcs!r} is not allowed: expected an int >= 0")
        if sample_every is not None and (
            not isinstance(sample_every, (int, np.integer)) or sample_every < 1
        ):
            raise ValueError(f"sample_every = {sample_every!r} is not allowed: expected >= 1")
        # Centroids matter to the samples and to the drive: then they are watched.
        drive = self.term("drive")
        watch_every = sample_every or (CHECK_EVERY if drive is not None else None)
        if watch_every is not None and (self.invalid_time is not None or self._stop_if_ambiguous()):
            return []
        if self._last_sample is None and sample_every is not None:
            self._last_sample = self.sample()
        samples = []
        channel = self.channel_flow is not None
        for step in range(1, n_mcs + 1):
            # Sweep to the next whole MCS so that feedback and samples fall on integer times.
            end = math.floor(self.state.time + 1e-9) + 1
            if self.channel_flow is not None:
                medium_before = int(self.state.area[self.medium_label])
            self.sweep.run(self.state, self.rng, end - self.state.time)
            if self.channel_flow is not None:
                self.channel_flow.after_sweep(medium_before)
            if drive is not None and self.parameters.flow_velocity is not None and not channel:
                self._steer(drive)
            if watch_every is not None and step % watch_every == 0 and self._stop_if_ambiguous():
                break
            if sample_every is not None and step % sample_every == 0:
                sample = self.sample()
                samples.append(sample)
                if on_sample is not None:
                    on_sample(sample)
                if stop is not None and stop():
                    self.stopped_at = self.state.time
                    break
        return samples

    def _stop_if_ambiguous(self) -> bool:
        """End the run (``invalid_time``, ``invalid_reason``) if a bubble reaches within
        :data:`CENTROID_MARGIN` pixels of half the box from its centroid.

        Each site enters a bubble's unwrapped sums at its image nearest to the centroid
        (:class:`~potts.state.PottsState`); a site half a box away has two such images, and the
        centroid, the velocities and the drive would then be silently wrong. The nearest-image
        reach cannot exceed half the box, so it is caught on the way there: a boundary moves
        far less than the margin between two samples. Never silently wrong: the samples stop
        at the last valid one.
        """
        state = self.state
        reach_x, reach_y = largest_bubble_reach(
            state.labels, state.sum_x, state.sum_y, state.area, self._tracked
        )
        ny, nx = state.labels.shape
        for axis, reach, half in (("x", reach_x, nx / 2), ("y", reach_y, ny / 2)):
            if reach >= half - CENTROID_MARGIN:
                self.invalid_time = state.time
                self.invalid_reason = (
                    f"a bubble reaches {reach:.1f} pixels along {axis} from its centroid, within "
                    f"{CENTROID_MARGIN} of half the box ({half:g}): its unwrapped centroid would "
                    "be ambiguous (a larger box, or the connectivity constraint if bubbles "
                    "fragment)"
                )
                return True
        return False

    def _mean_small_x(self) -> float:
        if self.channel_flow is not None:
            # Bubbles come and go: the mean displacement of those present, MCS by MCS.
            return float(self.state.channel["tracked_x"])
        s = self.small_bubbles
        return float(np.mean(self.state.sum_x[s] / self.state.area[s]))

    # channel hooks (potts.inlet) ------------------------------------------------------------
    def refresh_bubbles(self) -> None:
        """Recompute the present bubbles after a nucleation or a removal."""
        self.bubbles = np.flatnonzero(self.state.area[: self.wall_label] > 0)
        self.small_bubbles = self.bubbles[self.bubbles != self.large_bubble]

    def forget_bubble(self, label: int) -> None:
        """Drop a removed bubble's neighbour pairs without recording changes."""
        self._neighbours = {pair for pair in self._neighbours if label not in pair}

    def set_target_area(self, label: int, area: float) -> None:
        """Target (and drive) area of a newly nucleated bubble [pixel]."""
        self.target_area[label] = area
        drive = self.term("drive")
        if drive is not None:
            drive.force_area[label] = area

    def _steer(self, drive: CentreOfMassDrive) -> None:
        """PI control of f on the small bubbles' mean displacement error (pixels)."""
        p = self.parameters
        fb = self.feedback
        elapsed = self.state.time - fb.start_time
        error = p.flow_velocity * elapsed - (self._mean_small_x() - fb.start_position)
        fb.integral += error  # one MCS per call
        mobility, tau = p.mobility_estimate, p.feedback_time
        drive.amplitude = (
            fb.base_force + 2.0 * error / (mobility * tau) + fb.integral / (mobility * tau**2)
        )

    # observables -------------------------------------------------------------------------
    def _initial_neighbours(self) -> set[tuple[int, int]]:
        threshold = self.parameters.contact_to_gain
        return {pair for pair, n in self._contacts().items() if n >= threshold}

    def _contacts(self) -> dict[tuple[int, int], int]:
        """Bubble-bubble contacts (bubble-wall contacts are not neighbours)."""
        contacts = contact_counts(self.state.labels)
        if self.wall_label is not None:
            reserved = (self.wall_label, self.medium_label)
            contacts = {
                pair: n
                for pair, n in contacts.items()
                if pair[0] not in reserved and pair[1] not in reserved
            }
        return contacts

    def _update_neighbours(self) -> None:
        contacts = self._contacts()
        threshold = self.parameters.contact_to_gain
        now = self.state.time
        flow = self.channel_flow
        centroids = self.state.centroids() if flow is not None else None
        for pair in sorted(self._neighbours - contacts.keys()):
            self._neighbours.discard(pair)
            if flow is None or flow.records(pair, centroids):
                change = NeighbourChange(now, *pair, False, *self._midpoint(pair))
                self.neighbour_changes.append(change)
        for pair, count in sorted(contacts.items()):
            if count >= threshold and pair not in self._neighbours:
                self._neighbours.add(pair)
                if flow is None or flow.records(pair, centroids):
                    change = NeighbourChange(now, *pair, True, *self._midpoint(pair))
                    self.neighbour_changes.append(change)

    def _midpoint(self, pair: tuple[int, int]) -> tuple[float, float]:
        centroids = self.state.centroids()
        box = np.array([self.lattice.nx, self.lattice.ny], dtype=float)
        first, second = centroids[pair[0]], centroids[pair[1]]
        second = second - box * np.round((second - first) / box)
        middle = ((first + second) / 2) % box
        return float(middle[0]), float(middle[1])

    def confirmed_changes(self, flicker_time: float = 200.0) -> list[NeighbourChange]:
        """Neighbour changes without the reverted ones.

        At T ~ 1 a short film can vanish and re-form between the same two bubbles (a T1 and its
        reverse, seen at rest too: loss then regain within ~100 MCS). A loss and a gain of the
        same pair less than ``flicker_time`` MCS apart are dropped together; what remains are
        the changes that stuck.
        """
        keep = [True] * len(self.neighbour_changes)
        last: dict[tuple[int, int], int] = {}
        for index, change in enumerate(self.neighbour_changes):
            pair = (change.bubble_a, change.bubble_b)
            before = last.pop(pair, None)
            if before is not None:
                previous = self.neighbour_changes[before]
                if previous.gained != change.gained and change.time - previous.time <= flicker_time:
                    keep[before] = keep[index] = False
                    continue
            last[pair] = index
        return [c for c, kept in zip(self.neighbour_changes, keep, strict=True) if kept]

    def neighbours_of(self, label: int) -> list[int]:
        """Current neighbours of a bubble (with the hysteresis of ``contact_to_gain``)."""
        return sorted({b if a == label else a for a, b in self._neighbours if label in (a, b)})

    def pressures(self) -> np.ndarray:
        """Pressures ``-2 lambda (a - A)`` [J / pixel] per label, zeros without the area term.

        In the channel the medium's is 0 and the wall's 0 (its target is its area).
        """
        area_term = self.term("area")
        if area_term is None:
            return np.zeros(self.state.n_bubbles)
        return area_term.pressures(self.state)

    def boundary_energy(self) -> float:
        """Total boundary energy ``J * perimeter.sum() / 2`` [J] (J = 1 without the term)."""
        coupling = self.parameters.boundary_energy or 1.0
        return float(coupling * self.state.perimeter.sum() / 2)

    def sample(self) -> dict[str, Any]:
        """Measure the observables now (names as in the vertex model, lengths in pixels).

        Velocities are displacements since the previous sample divided by the elapsed MCS.
        Neighbour changes are detected here, by comparing contacts with the previous sample:
        a pair lost and regained between two samples is not seen, so sample often enough
        (every 10 MCS resolves the T1s of the tests' foams).
        """
        self._update_neighbours()
        state = self.state
        centroids = state.centroids()
        small = self.small_bubbles
        pressure = self.pressures()
        lb = self.large_bubble
        drive = self.term("drive")
        if self.channel_flow is None:
            mean_foam = (np.mean(centroids[small, 0]), np.mean(centroids[small, 1]))
        else:
            mean_foam = (state.channel["tracked_x"], state.channel["tracked_y"])
        out: dict[str, Any] = {
            "time": state.time,
            "mean_foam_x": float(mean_foam[0]),
            "mean_foam_y": float(mean_foam[1]),
            "mean_pressure": float(np.mean(pressure[self.bubbles])),
            "pressure_std": float(np.std(pressure[self.bubbles])),
            "boundary_energy": self.boundary_energy(),
            "area_mean": float(np.mean(state.area[small])),
            "area_std": float(np.std(state.area[small])),
            "driving_force": drive.amplitude if drive is not None else 0.0,
            "neighbour_changes_total": len(self.neighbour_changes),
            "boundary_sites": state.n_boundary,
        }
        if lb is not None:
            out.update(
                lb_x=float(centroids[lb, 0]),
                lb_y=float(centroids[lb, 1]),
                lb_area=int(state.area[lb]),
                lb_pressure=float(pressure[lb]),
                lb_sides=len(self.neighbours_of(lb)),
                neighbour_changes_lb=sum(
                    1 for c in self.neighbour_changes if lb in (c.bubble_a, c.bubble_b)
                ),
            )
        previous = self._last_sample
        elapsed = state.time - previous["time"] if previous else 0.0
        for key, position in (("mean_foam_v", "mean_foam_"), ("lb_v", "lb_")):
            for axis in ("x", "y"):
                name = position + axis
                if name in out and previous is not None and elapsed > 0:
                    out[key + axis] = (out[name] - previous[name]) / elapsed
                elif name in out:
                    out[key + axis] = 0.0
        if self.channel_flow is not None:
            out.update(self.channel_flow.sample_entries())
        self._last_sample = out
        return out

    # checkpoints -------------------------------------------------------------------------
    def checkpoint(self) -> dict[str, Any]:
        """Everything needed to resume bit-identically: state copy, RNG state, controller."""
        state = self.state.copy()
        state.rng_state = self.rng.bit_generator.state
        drive = self.term("drive")
        return {
            "state": state,
            "feedback": _Feedback(**vars(self.feedback)),
            "drive_force": drive.amplitude if drive is not None else None,
            "neighbours": set(self._neighbours),
            "neighbour_changes": list(self.neighbour_changes),
            "last_sample": dict(self._last_sample) if self._last_sample else None,
            "target_area": self.target_area.copy(),
            "invalid": (self.invalid_time, self.invalid_reason),
        }

    def restore(self, checkpoint: dict[str, Any]) -> None:
        """Return to a :meth:`checkpoint` (same parameters): the run continues bit-identically."""
        self.state = checkpoint["state"].copy()
        self.rng.bit_generator.state = checkpoint["state"].rng_state
        self.feedback = _Feedback(**vars(checkpoint["feedback"]))
        drive = self.term("drive")
        if drive is not None:
            drive.amplitude = checkpoint["drive_force"]
        self._neighbours = set(checkpoint["neighbours"])
        self.neighbour_changes = list(checkpoint["neighbour_changes"])
        self._last_sample = checkpoint["last_sample"]
        self.invalid_time, self.invalid_reason = checkpoint.get("invalid", (None, ""))
        if "target_area" in checkpoint:
            self.target_area[:] = checkpoint["target_area"]
            if drive is not None and self.wall_label is not None:
                for label in range(self.wall_label):
                    if self.state.area[label] > 0:
                        drive.force_area[label] = self.target_area[label]
        if self.wall_label is not None:
            self.refresh_bubbles()
