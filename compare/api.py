"""The Python API under the CLI: ``compare.run(scene, model)``.

Notebooks, scripts and the ``foam`` command all go through :func:`run`, so they use the same code.

Examples
--------
>>> import compare
>>> result = compare.run("quick", "vertex", overrides=["effects.flow.velocity=0.02"])
>>> result.summary["migrating"], result.trajectory["lb_x"].iloc[-1]  # doctest: +SKIP
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .analysis import WindowStats, measure_window
from .result import ModelRun
from .scene import Scene, SceneError, load_scene

__all__ = [
    "run",
    "RunResult",
    "MODELS",
    "bubble_size",
    "model_time_scene",
    "validity",
    "FLUX_TOLERANCE",
    "FLUX_NOISE_ERRORS",
    "FLUX_HARD_LIMIT",
    "check_scene",
]

MODELS = ("vertex", "potts")
Progress = Callable[[float, float], None]


class RunStoppedError(RuntimeError):
    """A run that stopped early (a broken vertex network, an ambiguous Potts centroid) before
    its measurement window held enough samples: nothing to measure, and the reason."""


# A run is "invalid" (no evidence for plug or migrating) when the foam's mean velocity over the
# window is off the imposed v0 by more than FLUX_TOLERANCE * v0 plus FLUX_NOISE_ERRORS standard
# errors of that mean. Measured on the built-in scenes (docs/hard-cases.md): valid runs of
# `quick` stay within 1.1 % of v0 (vertex at 0.03 and 0.3 m/s, 10x threshold; Potts at 0.03 and
# 0.1 pixel/MCS) and within 6.3 % in the Potts channel (the compressed foam moves slower than the
# injected flux); the broken runs of issue 12 are 26 % (vertex, 75x threshold), 37 % (vertex,
# P0 = 100 Pa), both `default`, and 63 % (Potts at 1 pixel/MCS) off. 10 % lies between.
FLUX_TOLERANCE = 0.10
FLUX_NOISE_ERRORS = 3.0
# The noise allowance cannot excuse a foam this far off v0 (fraction of v0): the default scene
# at P0 = 100 Pa and 0.3 m/s moves at 0.75 v0 with a block error large enough to pass the rule
# above (docs/hard-cases.md), while no valid run of the built-in scenes is more than 6.3 % off.
FLUX_HARD_LIMIT = 0.20
# A vertex relaxation that ran out of steps still counts as relaxed when its largest residual
# force is below this [gamma h]: the foams of 48 x 28 and 72 x 42 (P0 scaled with the box) stop
# at 1.6e-9 .. 1.9e-8, a round-off floor above the default tolerance of 1e-9, while the flow's
# friction forces are ~ lambda Ca^(2/3) ~ 0.07 gamma h at 0.015 m/s, 5 orders above; a foam that
# did not relax (jitter 0.05, docs/physics-findings.md item 16) stopped at 0.25 gamma h.
RELAXED_ENOUGH = 1e-6
_BLOCKS = 8


def _block_stderr(values: np.ndarray, n_blocks: int = _BLOCKS) -> float:
    """Standard error of the mean of a correlated series from ``n_blocks`` block means."""
    blocks = [np.nanmean(b) for b in np.array_split(values, n_blocks) if np.isfinite(b).any()]
    if len(blocks) < 2:
        return 0.0
    return float(np.std(blocks, ddof=1) / np.sqrt(len(blocks)))


def validity(model_run: ModelRun, stats: WindowStats) -> tuple[str, str]:
    """Is the window evidence for plug flow or migration? ``("", "")`` if so, else why not.

    A run is invalid, whatever its LB did, when

    - the model stopped it early because its state broke (``network_invalid_at``: crossing
      vertex films; ``lattice_invalid_at``: an ambiguous Potts centroid);
    - a measurement is NaN or infinite;
    - the imposed flux was not reached: ``|<v_foam> - v0| > FLUX_TOLERANCE v0 +
      FLUX_NOISE_ERRORS stderr`` (block-averaged standard error of the foam's mean velocity),
      and in any case when it is more than ``FLUX_HARD_LIMIT v0`` off;
    - the LB never moved over the window (centroid and area constant to the last bit: the
      lattice accepted no copy into or out of it), while the foam flowed;
    - the vertex foam did not relax before the flow (``relax.converged`` false: the start is
      not the equilibrium foam the scene describes);
    - the LB reached the driven line L before the window held 3 samples
      (``lb_reaches_line_at``, :mod:`compare.adapters.line_window`).

    Returns
    -------
    verdict_reason : tuple of str
        ``("invalid", reason)`` or ``("", "")`` when the run is valid.
    """
    extra = model_run.summary_extra
    time_unit = model_run.units.get("time", "")
    relax = extra.get("relax")
    if (
        isinstance(relax, dict)
        and relax.get("converged") is False
        and not relax.get("residual_force_gamma_h", math.inf) <= RELAXED_ENOUGH
    ):
        return "invalid", (
            f"the foam did not relax before the flow (max |F| = "
            f"{relax.get('residual_force_gamma_h', float('nan')):.3g} gamma h after "
            f"{relax.get('steps')} steps): the run does not start from the scene's foam"
        )
    if isinstance(relax, dict) and relax.get("degenerate_film"):
        return "invalid", (
            f"the foam did not relax before the flow: a film was squeezed to "
            f"{relax.get('shortest_film', float('nan')):.3g} sqrt(A) without its T1 "
            f"({relax.get('method')}), a four-fold vertex the flow's time step cannot pass"
        )
    reach = extra.get("lb_reaches_line_at")
    if reach is not None and (model_run.window_end is None or model_run.window_end >= reach):
        return "invalid", (
            f"the LB came within one LB radius of the driven line L at t = {reach:.4g} "
            f"{time_unit}, before a measurement window could end ahead of it"
        )
    for key in ("network_invalid_at", "lattice_invalid_at"):
        when = extra.get(key)
        if when is not None:
            why = next((n for n in model_run.notes if "invalid" in n or "stopped" in n), "")
            return "invalid", f"the model stopped the run ({key} = {when:.4g} {time_unit}): {why}"
    traj = model_run.trajectory
    window = traj[(traj["time"] >= stats.start) & (traj["time"] <= stats.end)]
    has_lb = bool(np.isfinite(window["lb_x"].to_numpy(float)).any())
    measured = {"mean foam velocity": stats.mean_foam_velocity}
    if has_lb:
        measured.update(
            {"LB velocity": stats.lb_velocity, "LB displacement": stats.lb_relative_displacement}
        )
    bad = [name for name, value in measured.items() if not np.isfinite(value)]
    if bad:
        return "invalid", f"not finite over the window: {', '.join(bad)}"
    v0 = model_run.flow_velocity
    if v0 <= 0:
        return "", ""
    foam = window["mean_foam_vx"].to_numpy(float)
    noise = FLUX_NOISE_ERRORS * _block_stderr(foam)
    off = stats.mean_foam_velocity - v0
    if abs(off) > min(FLUX_TOLERANCE * v0 + noise, FLUX_HARD_LIMIT * v0):
        return "invalid", (
            f"imposed flux not reached: the foam moves at {stats.mean_foam_velocity:.4g}, "
            f"v0 = {v0:.4g} {model_run.units.get('velocity', '')} ({100 * off / v0:+.0f} %; "
            f"allowed {100 * FLUX_TOLERANCE:.0f} % of v0 + {noise:.2g} noise)"
        )
    columns = [c for c in ("lb_x", "lb_y", "lb_area") if c in window]
    if has_lb and all(window[c].nunique(dropna=False) == 1 for c in columns):
        return "invalid", (
            f"the LB never moved in the window [{stats.start:.4g}, {stats.end:.4g}] {time_unit} "
            "(centroid and area constant) while the foam flowed: no move into or out of it was "
            "accepted (Potts: lower potts.area_stiffness or raise potts.temperature)"
        )
    return "", ""


# Refused up front (check_scene): v0 beyond this many velocity units U (the vertex network breaks
# from about 18 U; speeds of 1e154 U overflow their squares), and runs that need more than
# MAX_STEPS vertex steps by the step rule's own bounds (days of CPU at ~1e4 steps/s).
MAX_REDUCED_VELOCITY = 1.0e4
MAX_STEPS = 1.0e9
MAX_MCS = 1.0e8  # Potts: ~7 hours at the 4000 MCS/s of the quick lattice on one core


def _check_potts_duration(scene: Scene) -> None:
    """The Potts run, in whole MCS, must hold a window of >= 3 MCS and at most MAX_MCS."""
    timed, _ = model_time_scene(scene, "potts")
    duration, transient = timed["run.duration"], timed["run.transient"]
    what = f"run.duration = {scene['run.duration']!r} ({scene['run.duration_unit']})"
    if duration - transient < 3.0:
        raise SceneError(
            f"{what} is not allowed: it is {duration:.3g} MCS, its window after run.transient "
            f"{transient:.3g} MCS shorter than 3 MCS (one sample per MCS at most); expected a "
            "longer run.duration or a lower effects.flow.velocity"
        )
    if duration > MAX_MCS:
        raise SceneError(
            f"{what} is not allowed: it is {duration:.3g} MCS, expected at most {MAX_MCS:.0g}"
        )


def check_scene(scene: Scene, model: str) -> None:
    """Refuse, before any work, a scene that ``model`` cannot run (a :class:`SceneError`).

    - vertex: the reduced units (length sqrt(A), velocity, time, gas modulus) must be finite and
      positive, as must v0 in them (``foam.gap = 1e300`` overflows them);
    - vertex with a flow and a large bubble: the line L sits half a box from the LB centroid
      and is re-walked when the LB rim comes within half a bubble of it, so half the box along
      the flow must exceed the LB radius sqrt(area_ratio / pi) plus one small bubble, or L
      would be re-walked at every sample (``foam.nx`` too small);
    - vertex: v0 at most :data:`MAX_REDUCED_VELOCITY` U, and at most :data:`MAX_STEPS` steps by
      the step rule's bounds (dt <= ``vertex.dt_max``, v0 dt <= max_displacement epsilon).
    """
    _adapter(model)
    if model == "potts":
        _check_potts_duration(scene)
        return
    from .adapters.vertex import scene_units
    from .foam.hexagonal import hexagonal_box
    from .schema.core import T1

    keys = "foam.bubble_area, foam.gap, effects.tension, effects.friction"
    try:
        units = scene_units(scene)
        values = {"velocity": units.velocity, "time": units.time, "pressure": units.pressure}
        if scene.has("effects.pressure"):
            modulus = units.gas_modulus(scene["effects.pressure.reference_pressure"])
            values["gas modulus"] = modulus
        if scene.has("effects.flow"):
            values["v0"] = scene["effects.flow.velocity"] / units.velocity
    except (OverflowError, ZeroDivisionError, ValueError) as error:
        raise SceneError(
            f"the vertex model's reduced units cannot be formed from {keys}: {error}"
        ) from None
    for name, value in values.items():
        if not (np.isfinite(value) and (value > 0 or name == "v0" and value == 0)):
            raise SceneError(
                f"the vertex model's reduced {name} = {value!r} is not allowed: {keys} must give "
                "finite, positive units"
            )
    v0 = values.get("v0", 0.0)
    if v0 > MAX_REDUCED_VELOCITY:
        raise SceneError(
            f"effects.flow.velocity = {scene['effects.flow.velocity']!r} m/s is not allowed: it is "
            f"{v0:.3g} U (U = {units.velocity:.3g} m/s from {keys}), expected <= "
            f"{MAX_REDUCED_VELOCITY:g} U (18 U already breaks the default foam's network)"
        )
    epsilon = scene["effects.t1.epsilon"] if scene.has("effects.t1") else T1["epsilon"].default
    duration, _ = model_time_scene(scene, model)
    reduced = duration["run.duration"] / units.time
    dt_bound = scene["vertex.dt_max"]
    if v0 > 0:
        dt_bound = min(dt_bound, scene["vertex.max_displacement"] * epsilon / v0)
    if reduced / dt_bound > MAX_STEPS:
        raise SceneError(
            f"run.duration = {scene['run.duration']!r} ({scene['run.duration_unit']}) is not "
            f"allowed: it is {reduced:.3g} reduced times, at least {reduced / dt_bound:.3g} steps "
            f"of dt <= vertex.dt_max (and <= vertex.max_displacement * epsilon / v0); expected at "
            f"most {MAX_STEPS:.0g} steps: shorten run.duration or check the units ({keys})"
        )
    if scene.has("effects.flow") and scene.has("large_bubble"):
        half_box = 0.5 * float(hexagonal_box(scene["foam.nx"], scene["foam.ny"])[0])
        radius = float(np.sqrt(scene["large_bubble.area_ratio"] / np.pi))
        if half_box < radius + 1.0:
            nx = int(np.ceil(2 * (radius + 1.0) / (half_box * 2 / scene["foam.nx"])))
            raise SceneError(
                f"foam.nx = {scene['foam.nx']} is not allowed with large_bubble.area_ratio = "
                f"{scene['large_bubble.area_ratio']:g}: the line L, half a box ({half_box:.2f} "
                f"bubble sizes) from the LB centroid, must clear the LB radius ({radius:.2f}) by "
                f"one bubble; expected foam.nx >= {nx}"
            )


def _version() -> str:
    try:
        return metadata.version("foamflow")
    except metadata.PackageNotFoundError:  # running from a source tree
        return "0+unknown"


@dataclass
class RunResult:
    """One run of one model on one scene.

    Attributes
    ----------
    summary : dict
        Everything ``summary.json`` holds (JSON-ready).
    model_run : ModelRun
        The model's raw output (trajectory, T1 events, final state, drawing function).
    """

    summary: dict[str, Any]
    model_run: ModelRun

    @property
    def trajectory(self) -> pd.DataFrame:
        """Time series of the measurements, one row per sample."""
        return self.model_run.trajectory

    @property
    def t1_events(self) -> pd.DataFrame:
        """One row per T1 event (vertex) or neighbour change (Potts)."""
        return self.model_run.t1_events


def _adapter(model: str) -> Callable[..., ModelRun]:
    if model == "vertex":
        from .adapters.vertex import run_vertex

        return run_vertex
    if model == "potts":
        from .adapters.potts import run_potts

        return run_potts
    raise SceneError(f"--model {model!r} is not allowed: expected one of {', '.join(MODELS)}")


def bubble_size(scene: Scene, model: str) -> float:
    """Small-bubble size sqrt(A) in the model's length unit (m for vertex, pixels for Potts)."""
    if model == "vertex":
        return float(scene["foam.bubble_area"]) ** 0.5
    return float(scene["potts.pixels_per_bubble"]) ** 0.5


def model_time_scene(scene: Scene, model: str) -> tuple[Scene, float]:
    """The scene with ``run.duration`` and ``run.transient`` in the model's own time unit.

    Returns the scene an adapter reads and the model time of one ``run.duration_unit``.
    With ``flow_length`` that time is sqrt(A) / v0 in the model's units, so one scene gives both
    models runs over the same distance travelled by the flow.
    """
    if scene["run.duration_unit"] == "model_time":
        return scene, 1.0
    per_unit = bubble_size(scene, model) / scene["effects.flow.velocity"]
    converted = scene.with_overrides(
        [
            f"run.duration={scene['run.duration'] * per_unit!r}",
            f"run.transient={scene['run.transient'] * per_unit!r}",
            "run.duration_unit='model_time'",
        ]
    )
    return converted, per_unit


def run(
    scene: Scene | str,
    model: str,
    overrides: Iterable[str] = (),
    progress: Progress | None = None,
    checkpoint_dir: Path | None = None,
    checkpoint_every: float | None = None,
) -> RunResult:
    """Build the scene's foam, run one model on it and measure the LB over the window.

    Parameters
    ----------
    scene : Scene or str
        A resolved scene, or a built-in name / TOML path.
    model : {"vertex", "potts"}
        Which model to run.
    overrides : iterable of str
        ``section.key=value`` overrides applied on top of the scene.
    progress : callable, optional
        ``progress(model_time, total_time)``, called now and then during the run.
    checkpoint_dir : Path, optional
        Folder of ``checkpoint.pkl`` (:mod:`compare.checkpoints`): when it holds one of this
        scene, model and version, the run resumes from it; then it is replaced every
        ``checkpoint_every``.
    checkpoint_every : float, optional
        Interval between checkpoints in the scene's time unit (``run.duration_unit``).

    Returns
    -------
    RunResult
        ``summary["verdict"]`` is "plug", "migrating" or "invalid" (:func:`validity`), with
        ``summary["invalid_reason"]`` ("" when valid); ``summary["migrating"]`` is kept and is
        False when invalid.
    """
    from .foam.build import build_foam

    adapter = _adapter(model)
    if isinstance(scene, str):
        scene = load_scene(scene, overrides)
    elif overrides:
        scene = scene.with_overrides(overrides)
    check_scene(scene, model)
    start = time.perf_counter()
    network = build_foam(scene)
    timed, time_per_unit = model_time_scene(scene, model)
    if checkpoint_dir is None:
        model_run = adapter(timed, network, progress=progress)
    else:
        from .checkpoints import Checkpointer

        header = {"model": model, "version": _version(), "scene_hash": scene.content_hash()}
        every = (checkpoint_every or 0.0) * time_per_unit
        saver = Checkpointer(Path(checkpoint_dir), every, header)
        model_run = adapter(timed, network, progress=progress, checkpoints=saver)
    wall = time.perf_counter() - start
    has_flow = scene.has("effects.flow")
    try:
        stats = measure_window(model_run, timed["run.transient"])
    except ValueError as error:
        if model_run.window_end is None:
            raise
        stops = [note for note in model_run.notes if "stopped" in note or "invalid" in note]
        raise RunStoppedError(
            f"the {model} run stopped before its measurement window "
            f"({'; '.join(stops) or model_run.notes[-1]}): {error}"
        ) from error
    invalid, invalid_reason = validity(model_run, stats)
    verdict = invalid or ("migrating" if stats.migrating else "plug")
    events = model_run.t1_events
    summary: dict[str, Any] = {
        "model": model,
        "version": _version(),
        "scene_source": scene.source,
        "scene_hash": scene.content_hash(),
        "seed": scene["foam.seed"],
        "units": model_run.units,
        "v0": model_run.flow_velocity if has_flow else 0.0,
        "lb_velocity": stats.lb_velocity,
        "lb_relative_velocity": stats.lb_relative_velocity,
        "lb_relative_velocity_stderr": stats.lb_velocity_stderr,
        "lb_relative_displacement": stats.lb_relative_displacement,
        "mean_foam_velocity": stats.mean_foam_velocity,
        "capillary_number": None,
        "verdict": verdict,
        "invalid_reason": invalid_reason,
        # Kept for older readers: False when invalid (an invalid run is no evidence of migration).
        "migrating": stats.migrating and verdict != "invalid",
        "window": [stats.start, stats.end],
        "window_cut_short": model_run.window_end is not None,
        "t1_total": int(len(events)),
        "t1_lb": int(events["involves_lb"].astype(bool).sum()),
        "t1_in_window": stats.t1_in_window,
        "t1_lb_in_window": stats.t1_lb_in_window,
        "t1_in_window_raw": stats.t1_in_window_raw,
        "t1_lb_in_window_raw": stats.t1_lb_in_window_raw,
        "steps": int(model_run.steps),
        "wall_seconds": wall,
        "notes": list(model_run.notes),
        "model_duration": timed["run.duration"],
        "model_transient": timed["run.transient"],
        "model_time_per_duration_unit": time_per_unit,
        # run.stop_when_settled (compare.settled): when and by which rule the run ended early.
        "stopped_early_at": None,
        "stopped_early_rule": None,
    }
    summary.update(model_run.summary_extra)
    summary["scene"] = scene.to_dict()
    return RunResult(summary, model_run)
