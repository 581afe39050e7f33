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
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .scene import Scene, SceneError
from .sweep import RunSpec, run_many

__all__ = [
    "Knob",
    "KNOBS",
    "knobs_for",
    "parse_knob",
    "Ladder",
    "AccuracyStudy",
    "accuracy_study",
    "OBSERVABLES",
    "timed_runner",
]

# Observables read from each run's summary (value key, stderr key; None: from the seeds'
# scatter only) and the threshold, which needs a threshold search per setting.
OBSERVABLES: dict[str, tuple[str, str | None]] = {
    "lb_relative_velocity": ("lb_relative_velocity", "lb_relative_velocity_stderr"),
    "mean_foam_velocity": ("mean_foam_velocity", None),
}
THRESHOLD = "threshold"
# Seeds per Potts setting unless --seeds says otherwise: the error bars (and so the target
# choice and the floor) come from the scatter of the seeds, which one run cannot give.
POTTS_MIN_SEEDS = 3
# Blocks a single-seed setting is paired with the reference on: the window's own 8. Finer
# blocks were tried (32 on the quick scene's time-step ladder): their differences are dominated
# by T1s that happen a few samples apart in the two runs, which cancel over a longer block, and
# they gave larger error bars (1.1 % against 0.78 % at safety 0.4).
PAIRED_BLOCKS = 8
# With this many seeds per setting the difference's error is the scatter of the seeds' paired
# differences instead (independent foams or noise: no block artefacts).
PAIRED_SEEDS = 3
# The observable velocity: twice the threshold, well into migration (a plug run at v0 ~ v_th
# has a relative velocity of -v0 and the error would measure the vote, not the velocity).
VELOCITY_FACTOR = 2.0


@dataclass(frozen=True)
class Knob:
    """One accuracy knob and its default ladder.

    Attributes
    ----------
    name : str
        What ``--knob`` calls it: a scene key, or ``foam.box`` (foam.nx and foam.ny together).
    models : tuple of str
        The models it applies to.
    ladder : tuple of float
        Default settings, coarsest first, the most accurate last (absolute values, or factors
        of the scene's value when ``relative``).
    relative : bool
        Settings are factors of the scene's own value (box side, run length).
    integer : bool
        Settings are whole numbers.
    paired : bool
        A setting's runs pair block by block with the reference's (same window, same seeds),
        so the error bar of a difference comes from paired blocks (:func:`paired_stderr`);
        not for the run length (other windows) or the number of seeds.
    resolution : callable
        ``resolution(setting) -> h``, positive, going to 0 towards the exact answer.
    what : str
        One line for the report: what refining it means.
    """

    name: str
    models: tuple[str, ...]
    ladder: tuple[float, ...]
    resolution: Callable[[float], float]
    what: str
    relative: bool = False
    integer: bool = False
    paired: bool = True

    def settings(self, scene: Scene, ladder: tuple[float, ...] | None = None) -> list[float]:
        """The ladder in scene units (factors applied)."""
        values = list(ladder or self.ladder)
        if self.relative:
            values = [v * self.base(scene) for v in values]
        return [int(round(v)) for v in values] if self.integer else [float(v) for v in values]

    def base(self, scene: Scene) -> float:
        """The scene's own value of the knob."""
        return float(scene["foam.nx"] if self.name == "foam.box" else scene[self.name])

    def overrides(self, scene: Scene, setting: float) -> list[str]:
        """Scene overrides that put the knob at ``setting``."""
        if self.name == "foam.box":
            factor = setting / scene["foam.nx"]
            ny = max(2, round(scene["foam.ny"] * factor))
            if scene["foam.kind"] == "hexagonal":
                ny += ny % 2
            return [f"foam.nx={int(setting)}", f"foam.ny={ny}"]
        if self.name == "compare.seeds_per_velocity":
            return [f"compare.seeds_per_velocity={int(setting)}"]
        if self.name == "potts.tile_visit_mcs" and scene["potts.tile_size"] == 0:
            # The visit length only exists on a tiled sweep: tiles three bubbles wide.
            side = max(8, round(3 * math.sqrt(scene["potts.pixels_per_bubble"])))
            return [f"potts.tile_size={side}", f"potts.tile_visit_mcs={setting!r}"]
        value = int(setting) if self.integer else float(setting)
        return [f"{self.name}={value!r}"]


def _inverse(x: float) -> float:
    return 1.0 / x


KNOBS: dict[str, Knob] = {
    k.name: k
    for k in (
        Knob(
            "vertex.time_step_safety",
            ("vertex",),
            (0.8, 0.4, 0.2, 0.1, 0.05, 0.025),
            float,
            "dt as a fraction of the stability limit; h = the fraction",
        ),
        Knob(
            "vertex.max_displacement",
            ("vertex",),
            (0.8, 0.4, 0.2, 0.1, 0.05),
            float,
            "largest vertex move per step [epsilon]; h = the cap",
        ),
        Knob(
            "effects.t1.new_length_ratio",
            ("vertex",),
            (3.0, 2.0, 1.5, 1.25, 1.125),
            lambda r: r - 1.0,
            "epsilon'/epsilon after a T1, towards a zero-length exchange; h = ratio - 1",
        ),
        Knob(
            "effects.pressure.reference_pressure",
            ("vertex",),
            (0.5, 1.0, 2.0, 4.0, 8.0),
            _inverse,
            "gas stiffness P0 towards the incompressible limit; h = 1 / P0",
            relative=True,
        ),
        Knob(
            "potts.pixels_per_bubble",
            ("potts",),
            (25, 49, 100, 196, 400),
            lambda n: n**-0.5,
            "lattice sites per small bubble; h = 1 / sqrt(sites per bubble)",
            integer=True,
        ),
        Knob(
            "potts.neighbour_order",
            ("potts",),
            (1, 2, 3, 4, 5, 6),
            _inverse,
            "boundary-energy stencil order (isotropy of the tension); h = 1 / order",
            integer=True,
        ),
        Knob(
            "potts.tile_visit_mcs",
            ("potts",),
            (1.0, 0.5, 0.25, 0.125),
            float,
            "MCS a tile runs per visit (tiles 3 bubbles wide if the scene has none); h = visit",
        ),
        Knob(
            "foam.box",
            ("vertex", "potts"),
            (1.0, 1.41421356, 2.0, 2.82842712),
            _inverse,
            "box side (nx, ny together, LB area fixed), factors of the scene's; h = 1 / nx",
            relative=True,
            integer=True,
        ),
        Knob(
            "run.duration",
            ("vertex", "potts"),
            (0.5, 1.0, 2.0, 4.0),
            _inverse,
            "length of the run (the window is duration - transient); h = 1 / duration",
            relative=True,
            paired=False,
        ),
        Knob(
            "compare.seeds_per_velocity",
            ("potts",),
            (1, 2, 4, 8),
            _inverse,
            "seeds averaged per setting (foam.seed, foam.seed + 1, ...); h = 1 / seeds",
            integer=True,
            paired=False,
        ),
    )
}
# The ladders of --quick: four settings, the most expensive ones left out.
QUICK_LADDERS: dict[str, tuple[float, ...]] = {
    "vertex.time_step_safety": (0.8, 0.4, 0.2, 0.1),
    "vertex.max_displacement": (0.8, 0.4, 0.2, 0.1),
    "effects.t1.new_length_ratio": (3.0, 2.0, 1.5, 1.25),
    "effects.pressure.reference_pressure": (0.5, 1.0, 2.0, 4.0),
    "potts.pixels_per_bubble": (25, 49, 100, 196),
    "potts.neighbour_order": (1, 2, 4, 6),
    "potts.tile_visit_mcs": (1.0, 0.5, 0.25, 0.125),
    "foam.box": (1.0, 1.25, 1.5, 2.0),
    "run.duration": (0.5, 1.0, 1.5, 2.0),
    "compare.seeds_per_velocity": (1, 2, 3, 4),
}
# What --quick studies when no --knob is given (the ladders the acceptance names).
QUICK_DEFAULT = {
    "vertex": ("vertex.time_step_safety", "foam.box"),
    "potts": ("potts.pixels_per_bubble", "foam.box"),
}


def knobs_for(model: str) -> list[str]:
    """Names of the knobs that apply to ``model``."""
    return [name for name, knob in KNOBS.items() if model in knob.models]


def parse_knob(text: str, model: str, scene: Scene) -> tuple[Knob, list[float] | None]:
    """``NAME`` or ``NAME=v1,v2,...`` (settings coarsest first) -> the knob and its settings.

    Raises
    ------
    SceneError
        Naming the knob: an unknown name, a physics key, a knob of the other model, fewer than
        4 settings, or a setting the scene schema refuses.
    """
    name, _, given = text.partition("=")
    name = name.strip()
    allowed = ", ".join(knobs_for(model))
    if name not in KNOBS or model not in KNOBS[name].models:
        role = _key_role(name)
        why = {
            "physics": "it is physics, not numerics: changing it changes the answer, there is "
            "no exact setting to converge to",
            "": "no such knob",
        }.get(role, f"it has role {role!r} and no ladder here")
        if name in KNOBS:
            why = f"it is a knob of the {' and '.join(KNOBS[name].models)} model"
        raise SceneError(
            f"--knob {name!r} is not allowed for the {model} model ({why}): expected one of "
            f"{allowed}"
        )
    knob = KNOBS[name]
    if not given:
        return knob, None
    try:
        settings = [float(v) for v in given.split(",") if v.strip()]
    except ValueError:
        raise SceneError(
            f"--knob {text!r}: settings of {name} must be numbers separated by commas"
        ) from None
    if len(settings) < 4:
        raise SceneError(
            f"--knob {text!r}: {name} needs at least 4 settings (coarsest first), got "
            f"{len(settings)}"
        )
    for setting in settings:
        value = setting * knob.base(scene) if knob.relative else setting
        try:
            scene.with_overrides(knob.overrides(scene, round(value) if knob.integer else value))
        except SceneError as error:
            raise SceneError(
                f"--knob {name}: setting {setting:g} is not allowed: {error}"
            ) from None
    return knob, settings


def _key_role(name: str) -> str:
    """The schema role of a scene key ('' when there is no such key)."""
    from .schema import SECTIONS

    section, _, key = name.rpartition(".")
    spec = SECTIONS.get(section, {}).get(key)
    return spec.role if spec is not None else ""


# --------------------------------------------------------------------------- CPU time per run

_WARM: set[tuple] = set()


def _warm_up(scene: Scene, model: str) -> None:
    """Run the scene once for a moment, untimed, the first time this process meets its kind.

    The first run in a process loads the numba kernels from the disk cache (seconds); without
    this the first setting of a ladder would carry that cost.
    """
    sections = tuple(
        s for s in ("effects.t1", "effects.pressure", "effects.friction") if scene.has(s)
    )
    kind = (model, sections, scene["potts.tile_size"] > 0, scene["potts.neighbour_order"])
    if kind in _WARM:
        return
    _WARM.add(kind)
    from .api import run

    # Relaxation on (its kernels are other specialisations: the Potts relaxation compiles the
    # drive term out), but only a few of its steps.
    short = scene.with_overrides(
        [
            "run.duration=0.05",
            "run.transient=0.0",
            "run.samples=10",
            "potts.relax_mcs=2",
            "vertex.relax_max_steps=20",
        ]
    )
    try:
        run(short, model)
    except Exception:  # noqa: BLE001 - a warm-up that cannot measure has still compiled
        pass


def timed_runner(scene: dict[str, Any], model: str) -> dict[str, Any]:
    """:func:`compare.sweep.default_runner` plus ``cpu_seconds``, the process CPU time of the
    run (s) after a warm-up that loads the kernels (so compilation is not counted), and
    ``accuracy_blocks``: per observable, its means over ``PAIRED_BLOCKS`` equal stretches of
    the window (at least 4 samples each), which pair a setting with the reference."""
    from .analysis import _block_velocities
    from .api import run
    from .scene import resolve

    resolved = resolve(scene)
    _warm_up(resolved, model)
    start = time.process_time()
    result = run(resolved, model)
    cpu = time.process_time() - start
    summary = result.summary
    summary["cpu_seconds"] = cpu
    start, end = summary["window"]
    traj = result.trajectory
    window = traj[(traj["time"] >= start) & (traj["time"] <= end)]
    t = window["time"].to_numpy(float)
    blocks = max(2, min(PAIRED_BLOCKS, t.size // 4))
    lb = _block_velocities(t, window["lb_x"].to_numpy(float), blocks)
    edges = np.linspace(t[0], t[-1], blocks + 1)
    foam = [
        float(window["mean_foam_vx"].to_numpy(float)[(t >= a) & (t <= b)].mean())
        for a, b in zip(edges[:-1], edges[1:], strict=True)
    ]
    offset = summary["lb_velocity"] - summary["lb_relative_velocity"]
    summary["accuracy_blocks"] = {
        "lb_relative_velocity": [float(v - offset) for v in lb],
        "mean_foam_velocity": foam,
    }
    return summary


def paired_stderr(runs: list[dict[str, Any]], reference: list[dict[str, Any]], name: str) -> float:
    """Standard error of (setting - reference) for ``name`` from paired runs.

    Seed k of the setting is paired with seed k of the reference, and block b with block b
    (the same stretch of the window): the error is that of the mean of the pooled block
    differences (an upper bound: events a few samples apart in the two runs make large block
    differences that cancel in the window's mean), or with ``PAIRED_SEEDS`` seeds or more the
    scatter of the seeds' differences, std / sqrt(n), when that is larger. What the two share
    (the same foam and, for a deterministic model, nearly the same trajectory) cancels: this
    is the error of the numerics, not of the finite window (the ``run.duration`` knob measures
    that). NaN when blocks are missing or do not pair.
    """
    if len(runs) != len(reference):
        return math.nan
    scatter = math.nan
    if len(runs) >= PAIRED_SEEDS:
        d = np.array([a[name] - b[name] for a, b in zip(runs, reference, strict=True)], float)
        scatter = float(np.std(d, ddof=1) / math.sqrt(d.size)) if np.isfinite(d).all() else math.nan
    blocks = _paired_blocks(runs, reference, name)
    # Seeds whose foams relax to the same honeycomb give the same run: their scatter is 0
    # and says nothing; the block estimate then bounds the error.
    return float(np.nanmax([scatter, blocks])) if np.isfinite([scatter, blocks]).any() else math.nan


def _paired_blocks(runs: list[dict[str, Any]], reference: list[dict[str, Any]], name: str) -> float:
    """Standard error of the mean of the pooled block differences (NaN without blocks)."""
    differences = []
    for a, b in zip(runs, reference, strict=True):
        blocks_a = (a.get("accuracy_blocks") or {}).get(name)
        blocks_b = (b.get("accuracy_blocks") or {}).get(name)
        if not blocks_a or not blocks_b or len(blocks_a) != len(blocks_b):
            return math.nan
        differences += list(np.subtract(blocks_a, blocks_b))
    d = np.array(differences, float)
    if d.size < 3 or not np.isfinite(d).all():
        return math.nan
    return float(np.std(d, ddof=1) / math.sqrt(d.size))


def _cpu(summary: dict[str, Any]) -> float:
    """CPU seconds of a run; a run cached by another command has only its wall time."""
    value = summary.get("cpu_seconds")
    return float(value if value is not None else summary.get("wall_seconds") or 0.0)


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


def _combine(values: list[float], stderrs: list[float]) -> tuple[float, float]:
    """Mean of the seeds and its standard error: the seeds' scatter std / sqrt(n), or the
    runs' own errors combined when larger (two or three seeds estimate a scatter poorly)."""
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
        for name, (value_key, stderr_key) in OBSERVABLES.items():
            pairs = [
                _combine(
                    [g[value_key] for g in group],
                    [g.get(stderr_key) if stderr_key else None for g in group],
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


def machine_load() -> str:
    """The 1-minute load average and the core count (the machine is shared)."""
    try:
        load = os.getloadavg()[0]
    except OSError:
        return f"{os.cpu_count()} cores"
    return f"load average {load:.1f} on {os.cpu_count()} cores"
