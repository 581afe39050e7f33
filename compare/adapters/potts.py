"""Potts-model adapter: scene + FoamNetwork -> rasterised, relaxed, driven PottsModel -> ModelRun.

Units: pixels, MCS, pixels/MCS, pressure in J/pixel (P = -2 lambda (a - A)). Effects map to terms:
``effects.tension`` -> boundary energy J = ``potts.boundary_energy``; ``effects.pressure`` -> area
constraint lambda = ``potts.area_stiffness`` (the CPM's compressibility); ``effects.flow`` -> the
centre-of-mass drive steered so that the small bubbles move at v0 = ``effects.flow.velocity``
pixels/MCS. ``effects.friction`` and ``effects.t1`` have no CPM counterpart (Metropolis dynamics
is the friction, neighbour changes happen by themselves) and are noted. A Potts "T1 event" is a
neighbour pair lost or gained (a T1 makes one of each), detected with hysteresis
(``potts.contact_to_gain``); a loss and regain of the same pair within ``potts.flicker_time`` MCS
is a reverted film flicker (seen at rest too) and is not reported. A loss and a gain of four
distinct bubbles close in time and place are one T1 row (a, b lose contact, c, d gain it); an
unpaired change is a row with -1 for the missing pair. ``t1_total`` counts rows.

``potts.drive = "channel"`` (:mod:`potts.channel`, Sanyal & Glazier's set-up): the periodic
raster is cut to a channel by wall rows of ``potts.wall_thickness`` added at its y seam, so
bubbles that crossed the seam are clipped (each piece its own bubble, target area scaled by the
piece's share; slivers merged into a neighbour); a back wall closes the inlet end and the
bubbles of the last ``2 sqrt(A)`` pixels become the outlet medium. The flux is driven by
injection: a bubble of ``potts.nucleation_area`` every ``potts.nucleation_period`` MCS at the
back wall (defaults: the small-bubble area and A / (v0 W), so the injected flux is v0 W);
bubbles reaching the outlet are removed. ``mean_foam_vx`` is measured on the bubbles in the
middle of the channel; it is below v0 by the foam's compression (a / A_n). When the LB reaches
the outlet the measurement window ends (``window_end``, a note).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd

from potts import PottsModel, PottsParameters
from potts.channel import ChannelParameters, add_walls, channel_layout
from potts.lattice import MIN_TILE_SIZE
from potts.observables import pair_t1_events

from ..foam.network import FoamNetwork
from ..foam.raster import rasterise
from ..relaxed import fingerprint, relaxed_state, source_hash
from ..result import T1_COLUMNS, ModelRun, empty_t1_table
from ..scene import Scene, SceneError
from ..settled import SettleRule
from .lb_shape import pixel_shape

__all__ = ["run_potts", "draw_labels"]

# A loss and a gain form one T1 when at most this many MCS and small-bubble sizes apart.
PAIRING_TIME = 50.0
PAIRING_DISTANCE = 1.0

# Free bubble slots of a channel beyond its initial bubbles.
SPARE_SLOTS = 32

TRAJECTORY_KEYS = {
    "lb_pressure": "lb_pressure",
    "mean_pressure": "mean_pressure",
    "pressure_std": "pressure_std",
    "driving_force": "driving_force",
    "boundary_energy": "boundary_energy",
    "area_std": "area_std",
    "lb_area": "lb_area",
}


def _parameters(scene: Scene, target_area: np.ndarray, large_bubble: int | None, flow: bool):
    channel = None
    if scene["potts.drive"] == "channel":
        channel = ChannelParameters(
            wall_thickness=scene["potts.wall_thickness"],
            wall_energy=scene["potts.wall_energy"],
            nucleation_area=scene["potts.nucleation_area"] or None,
            nucleation_period=scene["potts.nucleation_period"] or None,
            spare_slots=SPARE_SLOTS,
        )
    return PottsParameters(
        neighbour_order=scene["potts.neighbour_order"],
        temperature=scene["potts.temperature"],
        boundary_energy=scene["potts.boundary_energy"] if scene.has("effects.tension") else None,
        area_stiffness=scene["potts.area_stiffness"] if scene.has("effects.pressure") else None,
        target_area=target_area,
        flow_velocity=scene["effects.flow.velocity"] if flow else None,
        feedback_time=scene["potts.feedback_time"],
        mobility_estimate=scene["potts.mobility_estimate"],
        connectivity=scene["potts.connectivity"],
        sampling=scene["potts.sampling"],
        tile_size=scene["potts.tile_size"],
        visit_duration=scene["potts.tile_visit_mcs"],
        threads=scene["potts.threads"],
        large_bubble=large_bubble,
        contact_to_gain=scene["potts.contact_to_gain"],
        channel=channel,
    )


def _channel_foam(
    labels: np.ndarray, target_area: np.ndarray, large_bubble: int | None, scene: Scene
) -> tuple[np.ndarray, np.ndarray, int | None]:
    """The channel layout; targets of clipped pieces scaled by their share of the bubble.

    Returns the labels (bubble slots, wall, medium), one target area per slot (free slots get
    the nucleation area) and the LB label (its largest piece), None if it was lost.
    """
    original_area = np.bincount(labels.ravel(), minlength=target_area.size)
    walled, origin = add_walls(labels, scene["potts.wall_thickness"])
    lb_piece = None
    if large_bubble is not None:
        pieces = np.flatnonzero(origin == large_bubble)
        piece_area = np.bincount(walled.ravel(), minlength=origin.size)[pieces]
        lb_piece = int(pieces[np.argmax(piece_area)])
    small = float(np.median(target_area))
    nucleation_area = scene["potts.nucleation_area"] or small
    outlet = int(np.ceil(2 * np.sqrt(nucleation_area)))
    layout, kept = channel_layout(
        walled, scene["potts.wall_thickness"], outlet, SPARE_SLOTS, keep=lb_piece
    )
    area = np.bincount(layout.ravel(), minlength=kept.size)[: kept.size]
    source = origin[kept]
    targets = np.full(kept.size + SPARE_SLOTS, float(nucleation_area))
    targets[: kept.size] = target_area[source] * area / original_area[source]
    lb = None
    if lb_piece is not None and lb_piece in kept:
        lb = int(np.flatnonzero(kept == lb_piece)[0])
    return layout, targets, lb


def _model(labels: np.ndarray, parameters: PottsParameters, rng: np.random.Generator):
    """The model; a channel that cannot be built from this foam is bad input (a SceneError)."""
    try:
        return PottsModel(labels, parameters, rng)
    except ValueError as error:
        if parameters.channel is None:
            raise
        raise SceneError(
            f"potts.drive = 'channel' is not allowed for this foam (foam.nx, foam.ny, "
            f"potts.wall_thickness): {error}"
        ) from error


def _annealed(
    labels: np.ndarray, parameters: PottsParameters, rng: np.random.Generator, scene: Scene
) -> tuple[np.ndarray, str]:
    """The labels after ``potts.relax_mcs`` undriven MCS, and ``rng`` advanced as they leave it.

    Computed once per set of inputs (:mod:`compare.relaxed`): the labels, the undriven
    parameters (no v0 among them), the generator's state and the MCS. The flow model starts
    from these labels and this generator state only, so a reused state gives the same run bit
    for bit. Returns the labels and where they came from ("computed", "memory", "disk").
    """
    mcs = scene["potts.relax_mcs"]
    key = fingerprint(
        "potts.relax", labels, parameters, rng.bit_generator.state, mcs, source_hash("potts")
    )

    def compute() -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        relaxing = _model(labels, parameters, rng)
        relaxing.run(mcs, sample_every=None)
        info = {"rng_state": rng.bit_generator.state, "relax_mcs": mcs}
        return {"labels": np.array(relaxing.state.labels)}, info

    arrays, info, source = relaxed_state(key, compute)
    rng.bit_generator.state = info["rng_state"]
    return arrays["labels"], source


def run_potts(
    scene: Scene,
    network: FoamNetwork,
    progress: Callable[[float, float], None] | None = None,
    checkpoints: Any = None,
) -> ModelRun:
    """Rasterise ``network``, relax (when ``run.relax``) and run the Potts model.

    Parameters
    ----------
    scene : Scene
        ``run.duration`` and ``run.transient`` in MCS (``compare.api`` converts flow lengths).
    network : FoamNetwork
        Lengths in sqrt(foam.bubble_area); rasterised at ``potts.pixels_per_bubble``.
    progress : callable, optional
        ``progress(elapsed_mcs, duration_mcs)``.
    checkpoints : compare.checkpoints.Checkpointer, optional
        Restores a saved run before it starts and saves one after samples (times in MCS).

    Returns
    -------
    ModelRun
        Trajectory in pixels and MCS (time 0 = start of the flow), neighbour changes as T1 rows.
    """
    tile_size = scene["potts.tile_size"]
    if 0 < tile_size < MIN_TILE_SIZE:
        raise SceneError(
            f"potts.tile_size = {tile_size} is not allowed: expected 0 (no tiles) or "
            f">= {MIN_TILE_SIZE}"
        )
    if tile_size > 0 and scene["potts.sampling"] == "random":
        raise SceneError(
            f"potts.tile_size = {tile_size} is not allowed with potts.sampling = 'random': "
            "expected 0 (random-site sampling is the untiled reference)"
        )
    labels, meta = rasterise(network, scene["potts.pixels_per_bubble"])
    pixels = float(meta["pixels_per_bubble"])
    target_area = network.target_area * pixels
    large_bubble = int(network.large_bubble) if network.large_bubble >= 0 else None
    channel = scene["potts.drive"] == "channel"
    if channel and scene.has("effects.flow") and not scene.has("effects.pressure"):
        raise SceneError(
            "effects.pressure = off is not allowed with potts.drive = 'channel' and a flow: "
            "expected the area term, whose pressure makes the injected bubbles push the foam"
        )
    if channel:
        n_bubbles = target_area.size
        labels, target_area, large_bubble = _channel_foam(labels, target_area, large_bubble, scene)
        meta["shape"] = list(labels.shape)
    notes = [f"lattice {meta['shape'][0]} x {meta['shape'][1]}, {pixels:.2f} pixels per bubble"]
    if channel:
        in_use = int(np.count_nonzero(np.bincount(labels.ravel())[: target_area.size]))
        notes.append(
            f"channel: walls of {scene['potts.wall_thickness']} rows cut the periodic foam at its "
            f"y seam (crossing bubbles clipped), a back wall closes the inlet and the outlet end "
            f"is medium: {n_bubbles} bubbles became {in_use}; the flux is driven by injection at "
            "the back wall, bubbles are removed at the outlet"
        )
        if large_bubble is None and network.large_bubble >= 0:
            notes.append("the large bubble was lost when the foam was cut to a channel")
    for effect in ("effects.friction", "effects.t1", "effects.t2", "effects.film_contact"):
        if scene.has(effect):
            notes.append(f"{effect} has no Potts counterpart: Metropolis dynamics stands for it")
    rng = np.random.default_rng(scene["foam.seed"])
    extra: dict[str, Any] = {"lattice_shape": meta["shape"], "pixels_per_bubble": pixels}
    if scene["run.relax"] and scene["potts.relax_mcs"] > 0:
        undriven = _parameters(scene, target_area, large_bubble, False)
        labels, extra["relax_reused"] = _annealed(labels, undriven, rng, scene)
        extra["relax_mcs"] = scene["potts.relax_mcs"]
    has_flow = scene.has("effects.flow")
    model = _model(labels, _parameters(scene, target_area, large_bubble, has_flow), rng)
    duration = max(1, round(scene["run.duration"]))
    sample_every = max(1, round(duration / scene["run.samples"]))

    record = scene["run.record_centroids"]

    def report(sample: dict[str, Any]) -> None:
        if record:
            # Unwrapped centroids [pixel] at this sample: the model's own running sums.
            sample = {**sample, "centroids": model.state.centroids()}
        samples.append(sample)
        if progress is not None:
            progress(sample["time"] - start_time, duration)
        if checkpoints is not None:
            gathered = {"start_time": start_time, "samples": samples}
            checkpoints.after_sample(model, sample["time"] - start_time, gathered)

    start_time = model.state.time
    samples = [model.sample()]
    if record:
        samples[0]["centroids"] = model.state.centroids()
    resumed = checkpoints.restore(model) if checkpoints is not None else None
    if resumed:
        start_time, samples = resumed["start_time"], list(resumed["samples"])

    def finish(samples: list[dict], notes: list[str], extra: dict, partial: bool) -> ModelRun:
        """The ModelRun of ``samples`` (the finished run, or the run so far for the rule)."""
        events = _t1_table(model, start_time, scene["potts.flicker_time"])
        trajectory = _trajectory(samples, start_time, model, events)
        forces = trajectory["driving_force"].to_numpy()
        window_end = None
        if channel:
            window_end = _channel_summary(model, samples, start_time, extra, notes)
        extra["lattice_invalid_at"] = None
        if model.invalid_time is not None:
            # Never silently wrong: the run stopped at its last valid sample and says why.
            extra["lattice_invalid_at"] = float(model.invalid_time - start_time)
            last = float(samples[-1]["time"] - start_time)
            window_end = last if window_end is None else min(window_end, last)
            notes.append(
                f"the run stopped at t = {extra['lattice_invalid_at']:.0f} MCS: "
                f"{model.invalid_reason}"
            )
        extra.update(
            temperature=scene["potts.temperature"],
            neighbour_order=scene["potts.neighbour_order"],
            terms=[term.name for term in model.terms],
            mean_driving_force=float(np.mean(forces)) if has_flow else 0.0,
            large_bubble_label=large_bubble,
        )
        state = model.state
        if large_bubble is not None and model.invalid_time is None:
            # The LB's final shape: a pinned LB is stretched across the flow (threshold_search).
            elongation, angle = pixel_shape(state.labels == large_bubble)
            extra["lb_elongation"] = elongation
            extra["lb_across_flow"] = bool(abs(math.cos(angle)) < math.sqrt(0.5))
        return ModelRun(
            model="potts",
            trajectory=trajectory,
            t1_events=events,
            flow_velocity=scene["effects.flow.velocity"] if has_flow else 0.0,
            units={
                "length": "pixel",
                "time": "MCS",
                "velocity": "pixel/MCS",
                "pressure": "J/pixel",
            },
            length_scale=float(np.sqrt(pixels)),
            steps=round(model.state.time - start_time),
            window_end=window_end,
            notes=notes,
            summary_extra=extra,
            draw=lambda ax: draw_labels(
                ax, state.labels, large_bubble, model.wall_label, model.medium_label
            ),
            state=None if partial else model.checkpoint(),
            centroids=np.stack([s["centroids"] for s in samples]) if record else None,
        )

    rule = None
    if has_flow and scene["run.stop_when_settled"] != "off":
        rule = SettleRule(scene["run.stop_when_settled"], scene["run.transient"], duration)
    settled_by = [""]

    def stop() -> bool:
        if rule is None or not rule.due(model.state.time - start_time):
            return False
        partial = finish(list(samples), list(notes), copy.deepcopy(extra), True)
        settled_by[0] = rule.settled(partial)
        return bool(settled_by[0])

    # The samples so far fall every sample_every MCS: the rest of the run samples on that grid.
    model.run(duration - (len(samples) - 1) * sample_every, sample_every, report, stop)
    if model.stopped_at is not None:
        when = float(model.stopped_at - start_time)
        extra["stopped_early_at"] = when
        extra["stopped_early_rule"] = f"{settled_by[0]}: {rule.describe(settled_by[0])}"
        notes.append(
            f"stopped early at t = {when:.0f} MCS (run.stop_when_settled = "
            f"{scene['run.stop_when_settled']!r}): {extra['stopped_early_rule']}; the LB velocity "
            "is over the shorter window"
        )
    return finish(samples, notes, extra, False)


def _channel_summary(
    model: PottsModel,
    samples: list[dict],
    start_time: float,
    extra: dict[str, Any],
    notes: list[str],
) -> float | None:
    """Channel entries of the summary; the end of the window if the LB reached the outlet."""
    first, last = samples[0], samples[-1]
    elapsed = last["time"] - first["time"]
    flow = model.channel_flow
    nucleations = last["nucleations"] - first["nucleations"]
    extra.update(
        channel_width=flow.width,
        wall_thickness=model.parameters.channel.wall_thickness,
        nucleation_area=flow.nucleation_area,
        nucleation_period=flow.nucleation_period,
        nucleations=nucleations,
        removals=last["removals"] - first["removals"],
        nucleations_deferred=last["deferred"] - first["deferred"],
        # Injected target area per MCS and unit width: v0 when nothing is deferred.
        injected_flux_per_width=(
            flow.nucleation_area * nucleations / (elapsed * flow.width) if elapsed > 0 else 0.0
        ),
        mean_bubble_area=float(np.mean([s["area_mean"] for s in samples])),
    )
    middle_area = np.nanmean([s.get("middle_area_mean", np.nan) for s in samples[1:]] or [np.nan])
    extra["middle_bubble_area"] = float(middle_area)
    notes.append(
        f"channel: the injection imposes the area flux v0 W; the foam, compressed by the pressure "
        f"that pushes it out (mid-channel a / A_n = {middle_area / flow.nucleation_area:.2f}), "
        "moves slower than v0 there: LB velocities relative to v0 carry that offset, compare "
        "them with mean_foam_vx"
    )
    deferred = last["deferred"] - first["deferred"]
    if deferred > 0.1 * max(nucleations, 1):
        notes.append(
            f"injection saturated: {deferred} MCS waited for a seed against {nucleations} "
            "nucleations (young bubbles at the back wall too small to give one); the flux is "
            "below v0 W"
        )
    exit_time = next((s["lb_exit_time"] for s in samples if not np.isnan(s["lb_exit_time"])), None)
    if exit_time is None:
        return None
    notes.append(
        f"the large bubble reached the outlet at t = {exit_time - start_time:.0f} MCS: the "
        "measurement window ends there"
    )
    return float(exit_time - start_time)


def _trajectory(
    samples: list[dict], start_time: float, model: PottsModel, events: pd.DataFrame
) -> pd.DataFrame:
    rows = []
    has_lb = model.large_bubble is not None
    for sample in samples:
        row = {
            "time": sample["time"] - start_time,
            "lb_x": sample.get("lb_x", np.nan),
            "lb_y": sample.get("lb_y", np.nan),
            "mean_foam_vx": sample["mean_foam_vx"],
            "mean_foam_vy": sample["mean_foam_vy"],
            "lb_sides": sample.get("lb_sides", 0),
        }
        for column, key in TRAJECTORY_KEYS.items():
            if key in sample:
                row[column] = sample[key]
        rows.append(row)
    table = pd.DataFrame(rows)
    # Cumulative counts of the confirmed changes since the start of the flow.
    times = np.sort(events["time"].to_numpy(float))
    lb_times = np.sort(events.loc[events["involves_lb"].astype(bool), "time"].to_numpy(float))
    table["t1_total"] = np.searchsorted(times, table["time"].to_numpy(), side="right")
    table["t1_lb"] = np.searchsorted(lb_times, table["time"].to_numpy(), side="right")
    if not has_lb:
        table["lb_sides"] = 0
    return table


def _t1_table(model: PottsModel, start_time: float, flicker_time: float) -> pd.DataFrame:
    """Confirmed neighbour changes of the flow, paired into T1s (a, b lose; c, d gain)."""
    changes = [c for c in model.confirmed_changes(flicker_time) if c.time > start_time]
    size = float(np.sqrt(np.median(model.target_area)))
    events = pair_t1_events(
        changes,
        (model.lattice.nx, model.lattice.ny),
        max_time=PAIRING_TIME,
        max_distance=PAIRING_DISTANCE * size,
    )
    if not events:
        return empty_t1_table()
    table = pd.DataFrame(events)
    table["time"] -= start_time
    table["edge"] = -1
    lb = model.large_bubble
    bubbles = table[["bubble_a", "bubble_b", "bubble_c", "bubble_d"]].to_numpy()
    table["involves_lb"] = (bubbles == lb).any(axis=1) if lb is not None else False
    return table[list(T1_COLUMNS)]


def draw_labels(
    ax: Any,
    labels: np.ndarray,
    large_bubble: int | None,
    wall_label: int | None = None,
    medium_label: int | None = None,
) -> None:
    """Draw the lattice: a pastel colour per bubble, the LB red, films and walls dark, medium blue.

    The walls and the medium exist in the channel mode only.
    """
    rng = np.random.default_rng(0)
    colours = 0.55 + 0.45 * rng.random((int(labels.max()) + 1, 3))
    image = colours[labels]
    if large_bubble is not None:
        image[labels == large_bubble] = (0.85, 0.2, 0.2)
    films = (labels != np.roll(labels, 1, axis=0)) | (labels != np.roll(labels, 1, axis=1))
    image[films] *= 0.35
    if wall_label is not None:
        image[labels == wall_label] = (0.25, 0.25, 0.25)
    if medium_label is not None:
        image[labels == medium_label] = (0.55, 0.7, 0.9)
    ax.imshow(image, origin="lower", interpolation="nearest")
    ax.set_xlabel("x [pixel]")
    ax.set_ylabel("y [pixel]")
    ax.set_title("Potts lattice (large bubble in red)")
