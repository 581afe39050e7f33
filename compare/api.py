"""The Python API under the CLI: ``compare.run(scene, model)``.

Notebooks, scripts and the ``foam`` command all go through :func:`run`, so they use the same code.

Examples
--------
>>> import compare
>>> result = compare.run("quick", "vertex", overrides=["effects.flow.velocity=0.02"])
>>> result.summary["migrating"], result.trajectory["lb_x"].iloc[-1]  # doctest: +SKIP
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from importlib import metadata
from typing import Any

import pandas as pd

from .analysis import measure_window
from .result import ModelRun
from .scene import Scene, SceneError, load_scene

__all__ = ["run", "RunResult", "MODELS", "bubble_size", "model_time_scene"]

MODELS = ("vertex", "potts")
Progress = Callable[[float, float], None]


class RunStoppedError(RuntimeError):
    """A run that stopped early (a broken vertex network, an ambiguous Potts centroid) before
    its measurement window held enough samples: nothing to measure, and the reason."""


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

    Returns
    -------
    RunResult
    """
    from .foam.build import build_foam

    adapter = _adapter(model)
    if isinstance(scene, str):
        scene = load_scene(scene, overrides)
    elif overrides:
        scene = scene.with_overrides(overrides)
    start = time.perf_counter()
    network = build_foam(scene)
    timed, time_per_unit = model_time_scene(scene, model)
    model_run = adapter(timed, network, progress=progress)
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
        "migrating": stats.migrating,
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
    }
    summary.update(model_run.summary_extra)
    summary["scene"] = scene.to_dict()
    return RunResult(summary, model_run)
