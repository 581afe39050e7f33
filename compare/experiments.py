"""Protocols over many runs: threshold per model, velocity curve, LB size scan, both models.

Every multi-run step goes through :func:`compare.sweep.run_many`, so it runs in parallel (local
process pool or dask.distributed) and each run is cached under the content hash of its scene.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from . import theory
from .fitting import (
    PowerLawFit,
    VelocityLawFit,
    fit_power_law,
    fit_velocity_law_approx,
    fit_velocity_law_exact,
    reduced_relative_velocity,
)
from .scene import Scene
from .sweep import RunSpec, run_many
from .threshold import RunEvidence, ThresholdNotBracketedError, ThresholdResult, find_threshold

__all__ = [
    "SweepOptions",
    "ModelComparison",
    "Comparison",
    "classify",
    "model_threshold",
    "velocity_curve",
    "size_scan",
    "compare_models",
    "size_ratio",
]


@dataclass(frozen=True)
class SweepOptions:
    """Where and how the runs of a protocol execute.

    Attributes
    ----------
    workers : int or None
        Local processes (None: all cores; 1: in this process).
    scheduler : str or None
        A dask.distributed scheduler address; overrides ``workers``.
    cache_dir : str or None
        Folder of the per-run cache (None: no cache).
    progress : bool or None
        Show a progress bar of runs done and left (None: only on a terminal).
    """

    workers: int | None = None
    scheduler: str | None = None
    cache_dir: str | None = None
    progress: bool | None = None

    def run(self, specs: list[RunSpec]) -> list[dict[str, Any]]:
        """Run (or read from the cache) every spec; summaries in the same order."""
        return run_many(
            specs,
            workers=self.workers,
            scheduler=self.scheduler,
            cache_dir=self.cache_dir,
            progress=self.progress,
        )


def size_ratio(scene: Scene, area_ratio: float | None = None) -> float:
    """D/d of the scene's large bubble, with the one definition of :func:`theory.bubble_sizes`."""
    ratio = scene["large_bubble.area_ratio"] if area_ratio is None else area_ratio
    return theory.bubble_sizes(1.0, ratio).ratio


def _at_velocity(scene: Scene, v0: float) -> Scene:
    return scene.with_overrides([f"effects.flow.velocity={float(v0)!r}"])


def _evidence(summary: dict[str, Any]) -> RunEvidence:
    stderr = summary.get("lb_relative_velocity_stderr")
    return RunEvidence(
        v0=float(summary["v0"]),
        migrating=bool(summary["migrating"]),
        lb_relative_velocity=float(summary["lb_relative_velocity"]),
        stderr=math.nan if stderr is None else float(stderr),
        details={
            "t1_lb_in_window": summary.get("t1_lb_in_window"),
            "lb_relative_displacement": summary.get("lb_relative_displacement"),
            "wall_seconds": summary.get("wall_seconds"),
            "scene_hash": summary.get("scene_hash"),
        },
    )


def _seconds(runs: tuple[RunEvidence, ...] | list[RunEvidence]) -> float:
    return sum(float(r.details.get("wall_seconds") or 0.0) for r in runs)


def classify(
    scene: Scene, model: str, velocities: list[float], options: SweepOptions, seeds: int = 1
) -> list[RunEvidence]:
    """Run ``model`` at each v0 and say whether the LB migrates (runs in parallel, cached).

    With ``seeds`` > 1 each v0 is run with ``foam.seed`` + 0 .. seeds - 1 and the evidence is
    their vote (:func:`majority`). The vertex model has no random numbers: when the foam does
    not depend on the seed either (:func:`seed_changes_the_foam`) its runs would all be the
    same, and one is made.
    """
    if model == "vertex" and not seed_changes_the_foam(scene):
        seeds = 1
    base_seed = scene["foam.seed"]
    specs = [
        RunSpec(_at_velocity(scene, v0).with_overrides([f"foam.seed={base_seed + k}"]), model)
        if seeds > 1
        else RunSpec(_at_velocity(scene, v0), model)
        for v0 in velocities
        for k in range(seeds)
    ]
    evidence = [_evidence(summary) for summary in options.run(specs)]
    if seeds == 1:
        return evidence
    return [majority(evidence[i * seeds : (i + 1) * seeds]) for i in range(len(velocities))]


def seed_changes_the_foam(scene: Scene) -> bool:
    """Whether ``foam.seed`` changes the built foam: a Voronoi foam, or polydisperse areas (a
    monodisperse hexagonal foam is the same honeycomb whatever the seed)."""
    return scene["foam.kind"] != "hexagonal" or scene["foam.polydispersity"] > 0


def majority(runs: list[RunEvidence]) -> RunEvidence:
    """One piece of evidence from runs at the same v0 with different seeds.

    Migrating when more than half of the runs migrate; the LB relative velocity is their mean,
    its standard error the scatter of the runs, ``std / sqrt(n)``: the seeds of a Potts run
    scatter more than each run's own block error says (quick scene, v0 = 0.27: seeds 1-3 mean
    0.276 v0, seeds 4-5 0.11 v0, each within-run error ~0.01 v0). The details keep each run's
    verdict and the summed T1 count and CPU time.
    """
    count = len(runs)
    velocities = np.array([run.lb_relative_velocity for run in runs])
    return RunEvidence(
        v0=runs[0].v0,
        migrating=sum(run.migrating for run in runs) * 2 > count,
        lb_relative_velocity=float(np.mean(velocities)),
        stderr=float(np.std(velocities, ddof=1) / np.sqrt(count)),
        details={
            "t1_lb_in_window": int(sum(run.details.get("t1_lb_in_window") or 0 for run in runs)),
            "lb_relative_displacement": float(
                np.mean([run.details.get("lb_relative_displacement") or 0.0 for run in runs])
            ),
            "wall_seconds": float(sum(run.details.get("wall_seconds") or 0.0 for run in runs)),
            "seed_votes": [bool(run.migrating) for run in runs],
            "scene_hash": runs[0].details.get("scene_hash"),
        },
    )


def model_threshold(scene: Scene, model: str, options: SweepOptions) -> ThresholdResult:
    """Bracket then bisect the migration threshold of ``model`` on ``scene``.

    The first guesses are ``compare.<model>_bracket``; precision and budget are
    ``compare.relative_precision`` and ``compare.max_runs`` (counted in velocities; each is run
    ``compare.seeds_per_velocity`` times). Each round runs as many velocities as there are
    workers.
    """
    low, high = scene[f"compare.{model}_bracket"]
    workers = options.workers or 2
    return find_threshold(
        None,
        low,
        high,
        scene["compare.relative_precision"],
        max_runs=scene["compare.max_runs"],
        classify_many=lambda velocities: classify(
            scene, model, list(velocities), options, scene["compare.seeds_per_velocity"]
        ),
        batch_size=max(1, min(workers, 4)),
    )


def velocity_curve(
    scene: Scene, model: str, velocities: list[float], options: SweepOptions
) -> pd.DataFrame:
    """Mean LB relative velocity (with standard error) at each v0.

    Each v0 is run ``compare.seeds_per_velocity`` times (seeds foam.seed, foam.seed + 1, ...)
    and the velocities averaged (:func:`majority`).

    Returns
    -------
    DataFrame
        Columns ``v0``, ``lb_relative_velocity``, ``stderr``, ``migrating``, ``t1_lb_in_window``,
        in the model's own units.
    """
    evidence = classify(scene, model, velocities, options, scene["compare.seeds_per_velocity"])
    return pd.DataFrame(
        {
            "v0": [e.v0 for e in evidence],
            "lb_relative_velocity": [e.lb_relative_velocity for e in evidence],
            "stderr": [e.stderr for e in evidence],
            "migrating": [e.migrating for e in evidence],
            "t1_lb_in_window": [e.details["t1_lb_in_window"] for e in evidence],
            "wall_seconds": [e.details["wall_seconds"] for e in evidence],
        }
    )


def size_scan(
    scene: Scene, model: str, area_ratios: list[float], options: SweepOptions
) -> tuple[pd.DataFrame, PowerLawFit | None]:
    """Threshold for several LB sizes, and the fitted exponent of v_th against D/d."""
    rows = []
    for ratio in area_ratios:
        sized = scene.with_overrides([f"large_bubble.area_ratio={float(ratio)!r}"])
        try:
            result = model_threshold(sized, model, options)
        except ThresholdNotBracketedError as error:
            # One LB size without a bracket (a small LB may never migrate in the range tried)
            # must not lose the others: it is a row without a threshold, and the reason.
            rows.append(
                {
                    "area_ratio": ratio,
                    "size_ratio": size_ratio(scene, ratio),
                    "v_threshold": math.nan,
                    "bracket_low": math.nan,
                    "bracket_high": math.nan,
                    "log_sigma": math.nan,
                    "runs": len(error.runs),
                    "cpu_seconds": _seconds(error.runs),
                    "note": str(error),
                }
            )
            continue
        rows.append(
            {
                "area_ratio": ratio,
                "size_ratio": size_ratio(scene, ratio),
                "v_threshold": result.v_threshold,
                "bracket_low": result.bracket[0],
                "bracket_high": result.bracket[1],
                "log_sigma": result.log_sigma,
                "runs": len(result.runs),
                "cpu_seconds": _seconds(result.runs),
                "note": "" if result.monotone else "non-monotone classification",
            }
        )
    table = pd.DataFrame(rows)
    fit = None
    found = table[np.isfinite(table["v_threshold"])]
    if len(found) >= 2:
        fit = fit_power_law(found["size_ratio"], found["v_threshold"], found["log_sigma"])
    return table, fit


@dataclass
class ModelComparison:
    """Everything ``foam compare`` measured for one model (in that model's units).

    Attributes
    ----------
    model : str
    units : dict
    threshold : ThresholdResult
        Bracketed threshold on the scene's LB.
    curve : DataFrame
        Velocity curve above threshold, with reduced columns ``x`` = v_th/v0, ``y`` =
        (v_LB - v0)/(v0 D/d) and ``y_err``.
    fit_approx, fit_exact : VelocityLawFit or None
        Fits of the curve to eq anal_approx and eq anal_exact (exact for the vertex model).
    sizes : DataFrame
        Threshold against LB size.
    size_fit : PowerLawFit or None
        Exponent of v_th against D/d.
    example : object
        A :class:`compare.api.RunResult` of one migrating run (figures of the trajectory).
    n_runs : int
    cpu_seconds : float
        Sum of the runs' wall times (the work done, whatever the parallelism); cached runs count
        with the time they took when they were computed.
    wall_seconds : float
        Time this model's protocols took here.
    """

    model: str
    units: dict[str, str]
    threshold: ThresholdResult
    curve: pd.DataFrame
    fit_approx: VelocityLawFit | None
    fit_exact: VelocityLawFit | None
    sizes: pd.DataFrame
    size_fit: PowerLawFit | None
    example: Any
    n_runs: int
    cpu_seconds: float
    wall_seconds: float = 0.0

    def threshold_json(self) -> dict[str, Any]:
        """The content of ``threshold.json``."""
        out = {"model": self.model, "units": self.units, **self.threshold.to_dict()}
        out["fitted"] = {
            "anal_approx": self.fit_approx.to_dict() if self.fit_approx else None,
            "anal_exact": self.fit_exact.to_dict() if self.fit_exact else None,
        }
        return out


@dataclass
class Comparison:
    """Both models on one foam."""

    scene: Scene
    size_ratio: float
    models: dict[str, ModelComparison] = field(default_factory=dict)
    wall_seconds: float = 0.0


def _fit(curve: pd.DataFrame, ratio: float, exact: bool) -> VelocityLawFit | None:
    above = curve[curve["migrating"] & (curve["lb_relative_velocity"] > 0)]
    if len(above) < 3:
        return None
    stderr = np.maximum(above["stderr"].fillna(0).to_numpy(), 0.05 * above["lb_relative_velocity"])
    fit = fit_velocity_law_exact if exact else fit_velocity_law_approx
    try:
        return fit(above["v0"], above["lb_relative_velocity"], stderr, ratio)
    except (ValueError, RuntimeError):
        return None


def compare_model(scene: Scene, model: str, options: SweepOptions) -> ModelComparison:
    """Threshold, velocity curve, fits and size scan of one model on ``scene``."""
    from . import api

    start = time.perf_counter()
    threshold = model_threshold(scene, model, options)
    ratio = size_ratio(scene)
    velocities = [threshold.bracket[1] * f for f in scene["compare.velocity_factors"]]
    curve = velocity_curve(scene, model, velocities, options)
    reduced = reduced_relative_velocity(
        curve["v0"],
        curve["lb_relative_velocity"],
        curve["stderr"].fillna(0.0),
        ratio,
        threshold.v_threshold,
    )
    curve = curve.assign(x=reduced.x, y=reduced.y, y_err=reduced.y_err)
    fit_approx = _fit(curve, ratio, exact=False)
    fit_exact = _fit(curve, ratio, exact=True) if model == "vertex" else None
    sizes, size_fit = size_scan(scene, model, scene["compare.area_ratios"], options)
    # The figures of one run show migration: take the middle one of the migrating curve points
    # (pinned LB states above threshold exist, see docs/physics-findings.md).
    migrating = curve.loc[curve["migrating"], "v0"].tolist() or velocities
    example_v0 = migrating[len(migrating) // 2]
    example = api.run(_at_velocity(scene, example_v0), model)
    runs = len(threshold.runs) + len(curve) + int(sizes["runs"].sum()) + 1
    seconds = (
        _seconds(threshold.runs)
        + float(curve["wall_seconds"].fillna(0.0).sum())
        + float(sizes["cpu_seconds"].sum())
        + float(example.summary["wall_seconds"])
    )
    return ModelComparison(
        model=model,
        units=example.summary["units"],
        threshold=threshold,
        curve=curve,
        fit_approx=fit_approx,
        fit_exact=fit_exact,
        sizes=sizes,
        size_fit=size_fit,
        example=example,
        n_runs=runs,
        cpu_seconds=seconds,
        wall_seconds=time.perf_counter() - start,
    )


def compare_models(
    scene: Scene, options: SweepOptions, models: tuple[str, ...] = ("vertex", "potts")
) -> Comparison:
    """Run every protocol for each model on the same foam."""
    start = time.perf_counter()
    comparison = Comparison(scene=scene, size_ratio=size_ratio(scene))
    for model in models:
        comparison.models[model] = compare_model(scene, model, options)
    comparison.wall_seconds = time.perf_counter() - start
    return comparison
