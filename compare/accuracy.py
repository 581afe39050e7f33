"""What accuracy costs in time: a ladder of settings per accuracy knob, errors and CPU seconds.

:func:`accuracy_study` runs a scene at a ladder of settings of each knob (at least 4, the last
the most accurate), measures the observables at every setting, and hands the ladders to
:mod:`compare.convergence` (errors against the most accurate setting and against a Richardson
extrapolation, the fitted order, the cheapest setting below a target error, the statistical
floor). Every run goes through :func:`compare.sweep.run_many`: in parallel, cached, resumable.

The knobs are the scene keys of role ``accuracy`` (``foam keys``) that have a ladder here, plus
the two ``statistics`` knobs the cost of a result also depends on (the measurement window
``run.duration`` and, for the Potts model, the number of seeds). Physics keys (epsilon,
temperature, v0, ...) are refused: changing them changes the answer, there is nothing to
converge to.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .accuracy_knobs import KNOBS, QUICK_DEFAULT, QUICK_LADDERS, Knob, knobs_for, parse_knob
from .accuracy_runs import _cpu, machine_load, paired_stderr, timed_runner
from .scene import Scene
from .sweep import RunSpec, run_many

__all__ = [
    "Knob",
    "KNOBS",
    "QUICK_DEFAULT",
    "QUICK_LADDERS",
    "knobs_for",
    "parse_knob",
    "Ladder",
    "AccuracyStudy",
    "accuracy_study",
    "OBSERVABLES",
    "timed_runner",
    "machine_load",
]

OBSERVABLES: dict[str, tuple[str, str | None]] = {
    "lb_relative_velocity": ("lb_relative_velocity", "lb_relative_velocity_stderr"),
    "mean_foam_velocity": ("mean_foam_velocity", None),
}
THRESHOLD = "threshold"
# Seeds per Potts setting unless --seeds says otherwise: the error bars (and so the target
# choice and the floor) come from the scatter of the seeds, which one run cannot give.
POTTS_MIN_SEEDS = 3
# The observable velocity: twice the threshold, well into migration (a plug run at v0 ~ v_th
# has a relative velocity of -v0 and the error would measure the vote, not the velocity).
VELOCITY_FACTOR = 2.0


# --------------------------------------------------------------------------- the study


@dataclass
class Ladder:
    """One knob's ladder: settings, what each measured and cost, and the analysis.

    Attributes
    ----------
    knob : Knob
    settings : list of float
        Coarsest first, most accurate last (scene units).
    resolution : ndarray, shape (n,)
        h of each setting.
    sizes : ndarray, shape (n,)
        Lattice sites (Potts) or bubbles (vertex) of each setting's box.
    measured : dict
        Observable -> dict of arrays ``value``, ``stderr``, ``cpu_seconds``, ``runs``.
    analysis : dict
        Observable -> :func:`compare.convergence.analyse_ladder` output.
    """

    knob: Knob
    settings: list[float]
    resolution: np.ndarray
    sizes: np.ndarray
    measured: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    analysis: dict[str, dict[str, Any]] = field(default_factory=dict)


@dataclass
class AccuracyStudy:
    """Everything ``foam accuracy`` measured for one model on one scene."""

    model: str
    scene: Scene
    v0: float
    v_threshold: float
    v_threshold_source: str
    ladders: list[Ladder]
    seeds: int
    targets: tuple[float, ...]
    quick: bool
    target: float = 0.05
    cpu_seconds: float = 0.0
    wall_seconds: float = 0.0
    notes: list[str] = field(default_factory=list)
    units: dict[str, str] = field(default_factory=dict)


def _invalid(summary: dict[str, Any]) -> bool:
    """A run that is no evidence (broken network, flux not reached, ...: its verdict)."""
    return summary.get("verdict") == "invalid"


def _combine(values: list[float], stderrs: list[float]) -> tuple[float, float]:
    """Mean of the seeds and its standard error: the seeds' scatter std / sqrt(n), or the
    runs' own errors combined when larger (two or three seeds estimate a scatter poorly).
    No runs: NaN."""
    if not values:
        return math.nan, math.nan
    v = np.array(values, float)
    s = np.array([math.nan if x is None else x for x in stderrs], float)
    n = v.size
    own = math.sqrt(np.nansum(s**2)) / n if np.isfinite(s).any() else math.nan
    if n == 1:
        return float(v[0]), own
    scatter = float(np.std(v, ddof=1) / math.sqrt(n))
    return float(np.mean(v)), max(scatter, own) if math.isfinite(own) else scatter


def _size(scene: Scene, model: str) -> float:
    bubbles = scene["foam.nx"] * scene["foam.ny"]
    return float(bubbles * (scene["potts.pixels_per_bubble"] if model == "potts" else 1))


def _observable_velocity(
    scene: Scene, model: str, quick: bool, options
) -> tuple[float, str, float]:
    """The threshold v0 = 2 v_th is read from (measured, or with --quick the first bracket's
    centre), what it is, and the seconds the search cost (the runs' wall time)."""
    from .experiments import first_bracket, model_threshold

    low, high = first_bracket(scene, model)
    guess = math.sqrt(low * high)
    if quick:
        return guess, "first bracket (eq vth scaled to the scene), not measured: --quick", 0.0
    measured = model_threshold(scene, model, options)
    seconds = sum(float(r.details.get("wall_seconds") or 0.0) for r in measured.runs)
    if measured.measured:
        lo, hi = measured.interval
        return (
            measured.v_threshold,
            (
                f"measured: {measured.v_threshold:.4g}, 95 % interval {lo:.4g} .. {hi:.4g}, "
                f"{len(measured.runs)} runs, {seconds:.0f} s"
            ),
            seconds,
        )
    return (
        guess,
        f"first bracket: the threshold search did not measure one ({measured.reason})",
        seconds,
    )


def accuracy_study(
    scene: Scene,
    model: str,
    knobs: list[tuple[Knob, list[float] | None]],
    options,
    quick: bool = False,
    targets: tuple[float, ...] = (0.1, 0.05, 0.01),
    threshold: bool = False,
    seeds: int | None = None,
) -> AccuracyStudy:
    """Run every knob's ladder and analyse it.

    Parameters
    ----------
    scene : Scene
        The scene; its own settings are the ladders' reference point.
    model : {"vertex", "potts"}
    knobs : list of (Knob, settings or None)
        From :func:`parse_knob`; None settings take the default (or quick) ladder.
    options : compare.experiments.SweepOptions
        Where the runs execute and the cache.
    quick : bool
        Four-setting ladders and v_th from the first bracket instead of a threshold search.
    targets : tuple of float
        Relative errors the cheapest adequate setting is chosen for.
    threshold : bool
        Also measure the threshold at every setting (a threshold search each: expensive).
    seeds : int, optional
        Runs per setting (default ``compare.seeds_per_velocity``, at least
        ``POTTS_MIN_SEEDS`` for the Potts model); the vertex model runs one when the seed does
        not change its foam.
    """
    from .convergence import analyse_ladder
    from .experiments import seed_changes_the_foam

    start = time.perf_counter()
    v_th, source, search_seconds = _observable_velocity(scene, model, quick, options)
    v0 = VELOCITY_FACTOR * v_th
    at_v0 = scene.with_overrides([f"effects.flow.velocity={v0!r}"])
    notes = []
    if seeds is None:
        seeds = scene["compare.seeds_per_velocity"]
        if model == "potts" and seeds < POTTS_MIN_SEEDS:
            seeds = POTTS_MIN_SEEDS
            notes.append(
                f"{POTTS_MIN_SEEDS} seeds per setting (the scene has fewer): one Potts run's "
                "block error understates the scatter between seeds (physics-findings 12)"
            )
    if model == "vertex" and not seed_changes_the_foam(scene) and seeds > 1:
        notes.append("the seed does not change this vertex foam (no foam.jitter): one run each")
        seeds = 1
    ladders, specs, slices = [], [], []
    for knob, given in knobs:
        settings = knob.settings(
            scene, tuple(given) if given else QUICK_LADDERS[knob.name] if quick else None
        )
        set_scenes = [at_v0.with_overrides(knob.overrides(at_v0, s)) for s in settings]
        n_seeds = [int(s) if knob.name == "compare.seeds_per_velocity" else seeds for s in settings]
        for sc, n in zip(set_scenes, n_seeds, strict=True):
            first = len(specs)
            base_seed = sc["foam.seed"]
            specs += [
                RunSpec(sc.with_overrides([f"foam.seed={base_seed + k}"]), model) for k in range(n)
            ]
            slices.append((len(ladders), first, len(specs)))
        ladders.append(
            Ladder(
                knob,
                settings,
                np.array([knob.resolution(s) for s in settings], float),
                np.array([_size(sc, model) for sc in set_scenes]),
            )
        )
    summaries = run_many(
        specs,
        workers=options.workers,
        scheduler=options.scheduler,
        cache_dir=options.cache_dir,
        runner=timed_runner,
        progress=options.progress,
    )
    units = summaries[0]["units"] if summaries else {}
    per_ladder: dict[int, list[list[dict[str, Any]]]] = {}
    for index, first, last in slices:
        per_ladder.setdefault(index, []).append(summaries[first:last])
    total_cpu = search_seconds + sum(_cpu(s) for s in summaries)
    for index, ladder in enumerate(ladders):
        groups = per_ladder[index]
        invalid = sum(_invalid(g) for group in groups for g in group)
        if invalid:
            notes.append(
                f"{ladder.knob.name}: {invalid} invalid run(s) left out (compare.api verdicts)"
            )
        for name, (value_key, stderr_key) in OBSERVABLES.items():
            pairs = [
                _combine(
                    [g[value_key] for g in group if not _invalid(g)],
                    [g.get(stderr_key) if stderr_key else None for g in group if not _invalid(g)],
                )
                for group in groups
            ]
            paired = [
                paired_stderr(group, groups[-1], name) if ladder.knob.paired else math.nan
                for group in groups
            ]
            paired[-1] = math.nan
            ladder.measured[name] = {
                "value": np.array([p[0] for p in pairs]),
                "paired_stderr": np.array(paired, float),
                "stderr": np.array([p[1] for p in pairs]),
                "cpu_seconds": np.array([sum(_cpu(g) for g in group) for group in groups]),
                "runs": np.array([len(group) for group in groups]),
            }
        if threshold:
            ladder.measured[THRESHOLD] = _threshold_ladder(scene, model, ladder, options)
            total_cpu += float(ladder.measured[THRESHOLD]["cpu_seconds"].sum())
        for name, data in ladder.measured.items():
            ladder.analysis[name] = analyse_ladder(
                ladder.resolution,
                ladder.sizes,
                data["value"],
                data["stderr"],
                data["cpu_seconds"],
                targets,
                data.get("paired_stderr"),
                deterministic=model == "vertex" and ladder.knob.paired,
            )
    return AccuracyStudy(
        model=model,
        scene=scene,
        v0=v0,
        v_threshold=v_th,
        v_threshold_source=source,
        ladders=ladders,
        seeds=seeds,
        targets=targets,
        quick=quick,
        cpu_seconds=total_cpu,
        wall_seconds=time.perf_counter() - start,
        notes=notes,
        units=units,
    )


def _threshold_ladder(scene: Scene, model: str, ladder: Ladder, options) -> dict[str, np.ndarray]:
    """The threshold at every setting, each through the threshold protocol."""
    from .experiments import model_threshold

    values, stderrs, cpu, runs = [], [], [], []
    for setting in ladder.settings:
        result = model_threshold(
            scene.with_overrides(ladder.knob.overrides(scene, setting)), model, options
        )
        values.append(result.v_threshold)
        stderrs.append(result.v_threshold * result.log_sigma if result.measured else math.nan)
        cpu.append(sum(float(r.details.get("wall_seconds") or 0.0) for r in result.runs))
        runs.append(len(result.runs))
    return {
        "value": np.array(values, float),
        "stderr": np.array(stderrs, float),
        "cpu_seconds": np.array(cpu, float),
        "runs": np.array(runs),
    }
