"""The channel's events between sweeps: outlet removal, inlet nucleation, tracked foam motion.

See :mod:`potts.channel` for the design; :class:`ChannelFlow` is what :class:`~potts.model.
PottsModel` calls once per MCS in the channel mode. All its memory lives in ``state.channel``
(the ledger), so checkpoints and saved states carry it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from .channel import BACK_WALL, in_measure_region, new_ledger, nucleation_seed, relabel

if TYPE_CHECKING:
    from .model import PottsModel

# Rows tried per MCS for a nucleation seed before it waits for the next MCS.
NUCLEATION_TRIES = 8


class ChannelFlow:
    """Nucleation at the inlet, removal at the outlet and the measured flow of one channel model.

    Parameters
    ----------
    model : PottsModel
        A model in the channel mode (``parameters.channel`` set), after its terms are built.

    Attributes
    ----------
    width : int
        W, rows between the walls [pixel].
    nucleation_area : int
        A_n, sites of each nucleated bubble [pixel].
    nucleation_period : float
        MCS between nucleations (inf: none).
    seed_area : int
        Sites a nucleated bubble starts with [pixel].
    inlet_width, outlet_width : int
        [pixel]; the outlet is at ``outlet_x = nx - outlet_width``.
    """

    def __init__(self, model: PottsModel) -> None:
        self.model = model
        p = model.parameters.channel
        lattice = model.lattice
        self.width = lattice.ny - 2 * p.wall_thickness
        present = model.bubbles
        area = p.nucleation_area or float(np.median(model.target_area[present]))
        self.nucleation_area = max(4, round(area))
        v0 = model.parameters.flow_velocity
        if p.nucleation_period is not None:
            self.nucleation_period = float(p.nucleation_period)
        elif v0:
            # The injected area flux A_n / period equals v0 W.
            self.nucleation_period = self.nucleation_area / (v0 * self.width)
        else:
            self.nucleation_period = math.inf
        self.seed_area = int(p.seed_area or max(4, self.nucleation_area // 8))
        side = math.sqrt(self.nucleation_area)
        self.inlet_width = int(p.inlet_width or math.ceil(2 * side))
        self.outlet_width = int(p.outlet_width or math.ceil(2 * side))
        if self.inlet_width + self.outlet_width > lattice.nx / 2:
            raise ValueError(
                f"inlet_width + outlet_width = {self.inlet_width + self.outlet_width} is not "
                f"allowed: expected at most half the channel length nx / 2 = {lattice.nx / 2}"
            )
        self.outlet_x = lattice.nx - self.outlet_width
        model.state.channel = new_ledger(model.state, present, self.nucleation_period)

    # events --------------------------------------------------------------------------------
    def after_sweep(self, medium_before: int) -> None:
        """Book the sweep's exchange with the medium, then remove, nucleate and track."""
        model = self.model
        state = model.state
        ledger = state.channel
        ledger["drained_area"] += int(state.area[model.medium_label]) - int(medium_before)
        self._remove()
        if state.time >= ledger["next_nucleation"]:
            if self._nucleate():
                ledger["next_nucleation"] += self.nucleation_period
            else:
                ledger["deferred"] += 1
        self._track()
        lb = model.large_bubble
        if (
            lb is not None
            and math.isnan(ledger["lb_exit_time"])
            and state.sum_x[lb] / state.area[lb] >= self.outlet_x
        ):
            ledger["lb_exit_time"] = float(state.time)

    def _remove(self) -> None:
        model = self.model
        state = model.state
        small = model.small_bubbles
        leaving = small[state.sum_x[small] / state.area[small] >= self.outlet_x]
        if leaving.size == 0:
            return
        ledger = state.channel
        for label in leaving:
            ledger["removed_area"] += int(state.area[label])
            ledger["removals"] += 1
            ledger["bubble_id"][label] = -1
            relabel(state, model.lattice, np.argwhere(state.labels == label), model.medium_label)
            model.forget_bubble(int(label))
        model.refresh_bubbles()

    def _nucleate(self) -> bool:
        model = self.model
        state = model.state
        free = np.flatnonzero(state.area[: model.wall_label] == 0)
        if free.size == 0:
            return False
        t = model.parameters.channel.wall_thickness
        # Rows in random order; a seed refused at one row (it would split a donor or take half
        # of a young, still small bubble) is tried at the next, up to NUCLEATION_TRIES rows.
        rows = t + model.rng.permutation(model.lattice.ny - 2 * t)[:NUCLEATION_TRIES]
        for row in rows:
            sites = nucleation_seed(
                state.labels, model.wall_label, model.medium_label, self.seed_area, int(row)
            )
            if sites is not None:
                break
        else:
            return False
        label = int(free[0])
        relabel(state, model.lattice, sites, label)
        model.set_target_area(label, float(self.nucleation_area))
        ledger = state.channel
        ledger["bubble_id"][label] = ledger["next_id"]
        ledger["next_id"] += 1
        ledger["injected_area"] += self.nucleation_area  # the target area injected
        ledger["nucleations"] += 1
        model.refresh_bubbles()
        return True

    def _track(self) -> None:
        """Add this MCS's mean displacement of the bubbles in the measurement region."""
        model = self.model
        state = model.state
        ledger = state.channel
        centroids = state.centroids()
        small = model.small_bubbles
        same = ledger["previous_id"][small] == ledger["bubble_id"][small]
        kept = small[same & in_measure_region(ledger["previous_x"][small], model.lattice.nx)]
        if kept.size:
            ledger["tracked_x"] += float(np.mean(centroids[kept, 0] - ledger["previous_x"][kept]))
            ledger["tracked_y"] += float(np.mean(centroids[kept, 1] - ledger["previous_y"][kept]))
        ledger["previous_x"] = centroids[:, 0].copy()
        ledger["previous_y"] = centroids[:, 1].copy()
        ledger["previous_id"] = ledger["bubble_id"].copy()

    # observables ---------------------------------------------------------------------------
    def records(self, pair: tuple[int, int], centroids: np.ndarray) -> bool:
        """Whether a neighbour change of ``pair`` counts: both bubbles between inlet and outlet."""
        x = centroids[list(pair), 0]
        return bool(np.all((x >= BACK_WALL + self.inlet_width) & (x < self.outlet_x)))

    def sample_entries(self) -> dict[str, Any]:
        """The bookkeeping for a sample: integers, plus the LB exit time (NaN if none)."""
        model = self.model
        state = model.state
        ledger = state.channel
        small = model.small_bubbles
        middle = small[
            in_measure_region(state.sum_x[small] / state.area[small], state.labels.shape[1])
        ]
        return {
            # Bubbles grow downstream as the pressure falls: the local area sets the velocity.
            "middle_area_mean": float(np.mean(state.area[middle])) if middle.size else np.nan,
            "bubble_area_total": int(state.area[: model.wall_label].sum()),
            "medium_area": int(state.area[model.medium_label]),
            "wall_area": int(state.area[model.wall_label]),
            "injected_area": int(ledger["injected_area"]),
            "removed_area": int(ledger["removed_area"]),
            "drained_area": int(ledger["drained_area"]),
            "nucleations": int(ledger["nucleations"]),
            "removals": int(ledger["removals"]),
            "deferred": int(ledger["deferred"]),
            "bubble_count": int(model.bubbles.size),
            "lb_exit_time": float(ledger["lb_exit_time"]),
        }
