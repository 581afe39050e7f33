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
from .threshold import RunEvidence
from .threshold_search import MeasuredThreshold, is_valid, measure_threshold
from .worker_pool import kept_pool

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

    def run(self, specs: list[RunSpec], on_failure: str = "raise") -> list[dict[str, Any]]:
        """Run (or read from the cache) every spec; summaries in the same order.

        With ``on_failure = "report"`` a run that failed (twice) is a summary with verdict
        "failed" instead of an error for the whole batch (:func:`compare.sweep.failed_summary`).
        """
        return run_many(
            specs,
            workers=self.workers,
            scheduler=self.scheduler,
            cache_dir=self.cache_dir,
            progress=self.progress,
            on_failure=on_failure,
        )


def size_ratio(scene: Scene, area_ratio: float | None = None) -> float:
    """D/d of the scene's large bubble, with the one definition of :func:`theory.bubble_sizes`."""
    ratio = scene["large_bubble.area_ratio"] if area_ratio is None else area_ratio
    return theory.bubble_sizes(1.0, ratio).ratio


def _at_velocity(scene: Scene, v0: float) -> Scene:
    return scene.with_overrides([f"effects.flow.velocity={float(v0)!r}"])


def _evidence(summary: dict[str, Any], v0: float | None = None) -> RunEvidence:
    if summary.get("verdict") == "failed":
        # A run that failed twice is kept as no evidence, with its reason (a threshold search
        # must not lose its other runs to one crash).
        return RunEvidence(
            v0=float(v0),
            migrating=False,
            details={"verdict": "failed", "invalid_reason": summary.get("invalid_reason", "")},
        )
    stderr = summary.get("lb_relative_velocity_stderr")
    return RunEvidence(
        v0=float(summary["v0"]),
        migrating=bool(summary["migrating"]),
        lb_relative_velocity=float(summary["lb_relative_velocity"]),
        stderr=math.nan if stderr is None else float(stderr),
        details={
            "seed": summary.get("seed"),
            "verdict": summary.get("verdict", ""),
            "invalid_reason": summary.get("invalid_reason", ""),
            "t1_lb_in_window": summary.get("t1_lb_in_window"),
            "lb_relative_displacement": summary.get("lb_relative_displacement"),
            "lb_elongation": summary.get("lb_elongation"),
            "lb_across_flow": summary.get("lb_across_flow"),
            "window_cut_short": summary.get("window_cut_short"),
            "stopped_early_at": summary.get("stopped_early_at"),
            # The rule's name only ("migrating", "plug", "window closed"); the run says why.
            "stopped_early_rule": (summary.get("stopped_early_rule") or "").split(":")[0] or None,
            "wall_seconds": summary.get("wall_seconds"),
            "scene_hash": summary.get("scene_hash"),
        },
    )


def _seconds(runs: tuple[RunEvidence, ...] | list[RunEvidence]) -> float:
    return sum(float(r.details.get("wall_seconds") or 0.0) for r in runs)


def ensemble_scenes(scene: Scene, model: str, velocities: list[float]) -> list[Scene]:
    """One scene per requested v0; a v0 listed k times gets seeds foam.seed + 0 .. k - 1.

    The same seeds at every v0 (common random numbers): the vertex ensemble is the same set of
    foams at each velocity, so p(v0) is read on one ensemble.
    """
    base_seed = scene["foam.seed"]
    seen: dict[float, int] = {}
    scenes = []
    for v0 in velocities:
        k = seen.get(float(v0), 0)
        seen[float(v0)] = k + 1
        sized = _at_velocity(scene, v0)
        scenes.append(sized.with_overrides([f"foam.seed={base_seed + k}"]) if k else sized)
    return scenes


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
    repeated = [v0 for v0 in velocities for _ in range(seeds)]
    specs = [RunSpec(s, model) for s in ensemble_scenes(scene, model, repeated)]
    # A run that failed (twice) is no evidence, as in a threshold search: majority leaves it
    # out, and one crashed seed no longer stops a whole study (docs/physics-findings.md 29).
    summaries = options.run(specs, on_failure="report")
    evidence = [_evidence(summary, v0) for summary, v0 in zip(summaries, repeated, strict=True)]
    if seeds == 1:
        return evidence
    return [majority(evidence[i * seeds : (i + 1) * seeds]) for i in range(len(velocities))]


def classify_each(
    scene: Scene, model: str, velocities: list[float], options: SweepOptions
) -> list[RunEvidence]:
    """One piece of evidence per entry of ``velocities`` (repeats are ensemble members).

    Each run stops once its verdict is settled as ``compare.early_stop`` says
    (``run.stop_when_settled``, :mod:`compare.settled`): a threshold needs the verdicts only.
    """
    scene = _stopping(scene, scene["compare.early_stop"])
    specs = [RunSpec(s, model) for s in ensemble_scenes(scene, model, velocities)]
    summaries = options.run(specs, on_failure="report")
    return [_evidence(summary, v0) for summary, v0 in zip(summaries, velocities, strict=True)]


def _stopping(scene: Scene, mode: str) -> Scene:
    """``scene`` with ``run.stop_when_settled = mode`` (unchanged when it already is)."""
    if scene["run.stop_when_settled"] == mode:
        return scene
    return scene.with_overrides([f"run.stop_when_settled={mode!r}"])


def seed_changes_the_foam(scene: Scene) -> bool:
    """Whether ``foam.seed`` changes the built foam: a Voronoi foam, polydisperse areas or a
    vertex jitter (a monodisperse hexagonal foam is the same honeycomb whatever the seed)."""
    return (
        scene["foam.kind"] != "hexagonal"
        or scene["foam.polydispersity"] > 0
        or scene["foam.jitter"] > 0
    )


def majority(runs: list[RunEvidence]) -> RunEvidence:
    """One piece of evidence from runs at the same v0 with different seeds.

    Migrating when more than half of the runs migrate; the LB relative velocity is their mean,
    its standard error the scatter of the runs, ``std / sqrt(n)``: the seeds of a Potts run
    scatter more than each run's own block error says (quick scene, v0 = 0.27: seeds 1-3 mean
    0.276 v0, seeds 4-5 0.11 v0, each within-run error ~0.01 v0). Invalid runs are left out.
    The details keep each run's verdict and the summed T1 count and CPU time.
    """
    valid = [run for run in runs if is_valid(run)] or runs
    count = len(valid)
    velocities = np.array([run.lb_relative_velocity for run in valid])
    return RunEvidence(
        v0=runs[0].v0,
        migrating=sum(run.migrating for run in valid) * 2 > count,
        lb_relative_velocity=float(np.mean(velocities)),
        stderr=float(np.std(velocities, ddof=1) / np.sqrt(count)) if count > 1 else math.nan,
        details={
            "t1_lb_in_window": int(sum(run.details.get("t1_lb_in_window") or 0 for run in valid)),
            "lb_relative_displacement": float(
                np.mean([run.details.get("lb_relative_displacement") or 0.0 for run in valid])
            ),
            "wall_seconds": float(sum(run.details.get("wall_seconds") or 0.0 for run in runs)),
            "seed_votes": [bool(run.migrating) for run in valid],
            "invalid_runs": len(runs) - len(valid) if valid is not runs else len(runs),
            "scene_hash": runs[0].details.get("scene_hash"),
        },
    )


# The reference points the first bracket is scaled from (docs/physics-findings.md, item 16):
# vertex, the 24 x 14 paper foam (gamma = 0.025 N/m, lambda = 10, h = 1 mm, bubbles of 1e-5 m^2,
# LB of 20 areas, D/d = 2.71) migrates from about 0.03 m/s; Potts, the same foam at 100 pixels
# per bubble, T = 1, order 4, from about 0.011 pixel/MCS.
VERTEX_REFERENCE = {"v_th": 0.03, "size_ratio": 2.711, "tension": 0.025, "prefactor": 10.0}
POTTS_REFERENCE = {"v_th": 0.011, "size_ratio": 2.711}


def first_bracket(scene: Scene, model: str) -> tuple[float, float]:
    """The first two velocities of a threshold search: eq vth scaled to the scene, x 1/2 and 2.

    With ``compare.first_bracket = "scene"`` it is ``compare.<model>_bracket`` as given.
    Otherwise the threshold of a reference foam is scaled by eq vth, Ca_th ~ (h d / D^2)^(1/alpha)
    at fixed h and d, i.e. v_th ~ (D/d)^(-2/alpha): alpha is the friction exponent for the
    vertex model (whose velocity also scales as gamma and as lambda^(-1/alpha) at fixed force),
    1 for the Potts model (its dissipation is linear in velocity).
    """
    if scene["compare.first_bracket"] == "scene":
        low, high = scene[f"compare.{model}_bracket"]
        return float(low), float(high)
    ratio = size_ratio(scene) if scene.has("large_bubble") else VERTEX_REFERENCE["size_ratio"]
    if model == "vertex":
        alpha = scene["effects.friction.exponent"] if scene.has("effects.friction") else 1.0
        ref = VERTEX_REFERENCE
        guess = ref["v_th"] * (ratio / ref["size_ratio"]) ** (-2.0 / alpha)
        if scene.has("effects.tension"):
            guess *= scene["effects.tension.surface_tension"] / ref["tension"]
        if scene.has("effects.friction"):
            guess *= (scene["effects.friction.prefactor"] / ref["prefactor"]) ** (-1.0 / alpha)
    else:
        guess = POTTS_REFERENCE["v_th"] * (ratio / POTTS_REFERENCE["size_ratio"]) ** -2.0
    return guess / 2.0, guess * 2.0


# The threshold search steps down no further than the first bracket's lower end / 64 (six
# halvings): a Potts run is a fixed number of flow lengths, so a run there costs 64 x one at the
# bracket, and a foam that still migrates at every v0 there (a fluidised one, T = 4) has no
# threshold worth those runs (docs/physics-findings.md item 27). A constant, not a scene key:
# a key would change every scene's hash and with it every committed study's cache.
THRESHOLD_FLOOR_FACTOR = 64.0


@kept_pool()  # the batches share one local pool (compare.worker_pool)
def model_threshold(scene: Scene, model: str, options: SweepOptions) -> MeasuredThreshold:
    """Measure the migration threshold of ``model`` on ``scene`` (:mod:`compare.threshold_search`).

    The search starts from :func:`first_bracket`; its target is ``compare.relative_precision``
    (relative half-width of the 95 % interval), its budget ``compare.max_runs`` runs; each
    velocity is run ``compare.seeds_per_velocity`` times (the ensemble). A vertex scene whose
    foam does not depend on the seed (no ``foam.jitter``, a monodisperse honeycomb) has no
    ensemble: each velocity is run once and the threshold comes from a step in p(v0).
    The search asks for no v0 below the first bracket's lower end / ``THRESHOLD_FLOOR_FACTOR``
    (64): when every run migrates down to there, or the fitted threshold lies below it, it
    reports no threshold and says so (``velocity_floor`` of :func:`measure_threshold`).
    """
    replicas = scene["compare.seeds_per_velocity"]
    if model == "vertex" and not seed_changes_the_foam(scene):
        replicas = 1
    workers = options.workers or 2
    bracket = first_bracket(scene, model)
    return measure_threshold(
        lambda velocities: classify_each(scene, model, list(velocities), options),
        bracket,
        precision=scene["compare.relative_precision"],
        max_runs=max(scene["compare.max_runs"], 2 * replicas),
        replicas=replicas,
        batch_levels=max(1, min(4, -(-workers // replicas))),
        seed=scene["foam.seed"],
        velocity_floor=bracket[0] / THRESHOLD_FLOOR_FACTOR,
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
    # The curve's points are LB velocities over the whole window: never a run stopped early.
    scene = _stopping(scene, "off")
    evidence = classify(scene, model, velocities, options, scene["compare.seeds_per_velocity"])
    return pd.DataFrame(
        {
            "v0": [e.v0 for e in evidence],
            "lb_relative_velocity": [e.lb_relative_velocity for e in evidence],
            "stderr": [e.stderr for e in evidence],
            "migrating": [e.migrating for e in evidence],
            "t1_lb_in_window": [e.details.get("t1_lb_in_window", 0) for e in evidence],
            "wall_seconds": [e.details.get("wall_seconds", 0.0) for e in evidence],
        }
    )


# No size exponent from fewer thresholds or a narrower span in D/d: through two or three nearby
# sizes a fitted exponent is noise with error bars (issue 9, item 5).
MIN_SIZES_FOR_EXPONENT = 4
MIN_SIZE_SPAN_FOR_EXPONENT = 3.0


@kept_pool()  # the batches share one local pool (compare.worker_pool)
def size_scan(
    scene: Scene,
    model: str,
    area_ratios: list[float],
    options: SweepOptions,
    known: dict[float, MeasuredThreshold] | None = None,
) -> tuple[pd.DataFrame, PowerLawFit | None, str]:
    """Threshold for several LB sizes, and the fitted exponent of v_th against D/d.

    Returns
    -------
    table : DataFrame
        One row per LB size: ``area_ratio``, ``size_ratio``, ``v_threshold`` (NaN when not
        measured), ``interval_low``/``interval_high`` (95 %), ``log_sigma``, ``runs``,
        ``cpu_seconds``, ``note`` (why a threshold is missing).
    fit : PowerLawFit or None
        The exponent, only from at least ``MIN_SIZES_FOR_EXPONENT`` measured thresholds
        spanning at least ``MIN_SIZE_SPAN_FOR_EXPONENT`` in D/d.
    reason : str
        Why there is no exponent (empty when there is one).

    ``known`` maps area ratios to thresholds already measured on this scene (the comparison's
    own LB), which are reused rather than searched again.
    """
    rows = []
    known = known or {}
    for ratio in area_ratios:
        sized = scene.with_overrides([f"large_bubble.area_ratio={float(ratio)!r}"])
        reused = float(ratio) in known
        result = known[float(ratio)] if reused else model_threshold(sized, model, options)
        rows.append(
            {
                "area_ratio": ratio,
                "size_ratio": size_ratio(scene, ratio),
                "v_threshold": result.v_threshold,
                "interval_low": result.interval[0] if result.measured else math.nan,
                "interval_high": result.interval[1] if result.measured else math.nan,
                "log_sigma": result.log_sigma,
                "runs": len(result.runs),
                "cpu_seconds": _seconds(result.runs),
                "note": result.reason,
                "reused": reused,
            }
        )
    table = pd.DataFrame(rows)
    found = table[np.isfinite(table["v_threshold"].to_numpy(float))]
    span = float(found["size_ratio"].max() / found["size_ratio"].min()) if len(found) else math.nan
    if len(found) < MIN_SIZES_FOR_EXPONENT:
        return (
            table,
            None,
            (
                f"{len(found)} LB size(s) with a measured threshold; an exponent needs at least "
                f"{MIN_SIZES_FOR_EXPONENT}"
            ),
        )
    if span < MIN_SIZE_SPAN_FOR_EXPONENT:
        return (
            table,
            None,
            (
                f"the measured sizes span {span:.2f}x in D/d; an exponent needs at least "
                f"{MIN_SIZE_SPAN_FOR_EXPONENT:g}x"
            ),
        )
    fit = fit_power_law(found["size_ratio"], found["v_threshold"], found["log_sigma"])
    refused = rejected_power_law(fit, len(found), span)
    return (table, None, refused) if refused else (table, fit, "")


SIZE_FIT_LEVEL = 0.05  # goodness of fit below which the thresholds reject the power law


def rejected_power_law(fit: Any, sizes: int, span: float) -> str:
    """Why a size fit the thresholds reject is not reported ("" when they do not reject it).

    No interval from a model the data reject: with chi2 p < :data:`SIZE_FIT_LEVEL` the
    thresholds scatter beyond their own intervals and v_th is not one power of D/d there.
    """
    from scipy import stats

    if not fit.dof:
        return ""
    p_value = float(stats.chi2.sf(fit.chi2, fit.dof))
    if p_value >= SIZE_FIT_LEVEL:
        return ""
    return (
        f"the data reject a single power law: chi2/dof = {fit.chi2 / fit.dof:.3g} over "
        f"{fit.dof} (p = {p_value:.2g}) from {sizes} sizes over {span:.2f}x; the "
        f"least-squares slope through them, {fit.exponent:.2f}, is no exponent"
    )


@dataclass
class ModelComparison:
    """Everything ``foam compare`` measured for one model (in that model's units).

    Attributes
    ----------
    model : str
    units : dict
    threshold : MeasuredThreshold
        The measured threshold on the scene's LB (p(v0) = 1/2 with its 95 % interval).
    curve : DataFrame
        Velocity curve above threshold, with reduced columns ``x`` = v_th/v0, ``y`` =
        (v_LB - v0)/(v0 D/d) and ``y_err``; ``x`` uses the measured threshold, or the velocity
        the curve is anchored to when none was measured (``curve_anchor``).
    curve_anchor : float
        The velocity the curve's factors multiply [velocity]; NaN when no run migrated.
    fit_approx, fit_exact : VelocityLawFit or None
        Fits of the curve to eq anal_approx and eq anal_exact (exact for the vertex model).
    fit_notes : dict
        Per law, why no fit is reported (empty string when it is).
    sizes : DataFrame
        Threshold against LB size.
    size_fit : PowerLawFit or None
        Exponent of v_th against D/d.
    size_note : str
        Why there is no exponent (empty when there is one).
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
    threshold: MeasuredThreshold
    curve: pd.DataFrame
    fit_approx: VelocityLawFit | None
    fit_exact: VelocityLawFit | None
    sizes: pd.DataFrame
    size_fit: PowerLawFit | None
    example: Any
    n_runs: int
    cpu_seconds: float
    wall_seconds: float = 0.0
    curve_anchor: float = math.nan
    fit_notes: dict[str, str] = field(default_factory=dict)
    size_note: str = ""

    def threshold_json(self) -> dict[str, Any]:
        """The content of ``threshold.json``."""
        out = {"model": self.model, "units": self.units, **self.threshold.to_dict()}
        out["fitted"] = {
            "anal_approx": self.fit_approx.to_dict() if self.fit_approx else None,
            "anal_exact": self.fit_exact.to_dict() if self.fit_exact else None,
            "notes": dict(self.fit_notes),
        }
        return out


@dataclass
class Comparison:
    """Both models on one foam."""

    scene: Scene
    size_ratio: float
    models: dict[str, ModelComparison] = field(default_factory=dict)
    wall_seconds: float = 0.0


# A fit of two parameters needs at least two more points than parameters.
MIN_POINTS_FOR_LAW_FIT = 4


ON_A_POINT = 0.25
"""A fitted v_th closer than this fraction of the points' spacing to a point, with an error
smaller than the same, is refused (:func:`_fit`)."""


def _fit(curve: pd.DataFrame, ratio: float, exact: bool) -> tuple[VelocityLawFit | None, str]:
    """Fit one velocity law to the migrating points, or say why not."""
    above = curve[curve["migrating"] & (curve["lb_relative_velocity"] > 0)]
    if len(above) < MIN_POINTS_FOR_LAW_FIT:
        return None, (
            f"{len(above)} migrating points with a positive relative velocity; a fit of v_th "
            f"and the prefactor needs at least {MIN_POINTS_FOR_LAW_FIT}"
        )
    stderr = np.maximum(above["stderr"].fillna(0).to_numpy(), 0.05 * above["lb_relative_velocity"])
    law = fit_velocity_law_exact if exact else fit_velocity_law_approx
    try:
        fit = law(above["v0"], above["lb_relative_velocity"], stderr, ratio)
    except (ValueError, RuntimeError) as error:
        return None, f"the fit failed: {error}"
    v0 = np.sort(above["v0"].to_numpy(float))
    spacing = float(np.min(np.diff(v0))) if v0.size > 1 else math.inf
    on_a_point = float(np.min(np.abs(v0 - fit.v_threshold)))
    if max(on_a_point, fit.v_threshold_stderr) < ON_A_POINT * spacing:
        # The law's v_th sits on a data point (within a quarter of the points' spacing) with an
        # error far smaller than that spacing: the law's singular onset pins it there (a point
        # just above v_th carries an infinite slope), so the error is not a measurement (issue 9,
        # item 5: v_th = 0.04548 +- 0.00003 fitted to points from 0.04549). "Within 2 errors"
        # alone missed the same case with errors of 5e-6.
        return None, (
            f"the fitted v_th = {fit.v_threshold:.4g} lands on the point v0 = "
            f"{v0[int(np.argmin(np.abs(v0 - fit.v_threshold)))]:.4g} with an error "
            f"({fit.v_threshold_stderr:.2g}) smaller than the spacing of the points "
            f"({spacing:.2g}): not a measurement"
        )
    return fit, ""


def curve_anchor(threshold: MeasuredThreshold) -> float:
    """The velocity the curve's factors multiply: the measured threshold, else the smallest
    v0 where every run migrated, else the smallest migrating v0, else NaN."""
    if threshold.measured:
        return threshold.v_threshold
    lo, hi = threshold.bracket
    if math.isfinite(hi):
        return hi
    moving = [run.v0 for run in threshold.valid_runs if run.migrating]
    return min(moving) if moving else math.nan


def compare_model(scene: Scene, model: str, options: SweepOptions) -> ModelComparison:
    """Threshold, velocity curve, fits and size scan of one model on ``scene``.

    A model whose threshold search saw no transition still gets its section: the runs, the
    reason, and no curve.
    """
    from . import api

    start = time.perf_counter()
    threshold = model_threshold(scene, model, options)
    ratio = size_ratio(scene)
    anchor = curve_anchor(threshold)
    fit_notes: dict[str, str] = {}
    if math.isfinite(anchor):
        velocities = [anchor * f for f in scene["compare.velocity_factors"]]
        curve = velocity_curve(scene, model, velocities, options)
        reduced = reduced_relative_velocity(
            curve["v0"],
            curve["lb_relative_velocity"],
            curve["stderr"].fillna(0.0),
            ratio,
            anchor,
        )
        curve = curve.assign(x=reduced.x, y=reduced.y, y_err=reduced.y_err)
        fit_approx, fit_notes["anal_approx"] = _fit(curve, ratio, exact=False)
        fit_exact = None
        if model == "vertex":
            fit_exact, fit_notes["anal_exact"] = _fit(curve, ratio, exact=True)
    else:
        velocities = []
        curve = pd.DataFrame(
            columns=["v0", "lb_relative_velocity", "stderr", "migrating", "t1_lb_in_window"]
            + ["wall_seconds", "x", "y", "y_err"]
        )
        fit_approx = fit_exact = None
        fit_notes["anal_approx"] = "no run migrated: no velocity curve"
    own = {float(scene["large_bubble.area_ratio"]): threshold}
    sizes, size_fit, size_note = size_scan(
        scene, model, scene["compare.area_ratios"], options, known=own
    )
    # The figures of one run show migration: take the middle one of the migrating curve points
    # (pinned LB states above threshold exist, see docs/physics-findings.md).
    migrating = curve.loc[curve["migrating"].astype(bool), "v0"].tolist() or velocities
    if not migrating:
        migrating = [max(run.v0 for run in threshold.runs)]
    example_v0 = migrating[len(migrating) // 2]
    example = api.run(_stopping(_at_velocity(scene, example_v0), "off"), model)
    scanned = sizes[~sizes["reused"].astype(bool)]  # the own LB's threshold is counted once
    runs = len(threshold.runs) + len(curve) + int(scanned["runs"].sum()) + 1
    seconds = (
        _seconds(threshold.runs)
        + float(pd.to_numeric(curve["wall_seconds"]).fillna(0.0).sum())
        + float(scanned["cpu_seconds"].sum())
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
        curve_anchor=anchor,
        fit_notes=fit_notes,
        size_note=size_note,
    )


@kept_pool()  # the batches share one local pool (compare.worker_pool)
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
