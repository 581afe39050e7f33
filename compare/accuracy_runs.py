"""The runs of ``foam accuracy``: CPU seconds per run, and the pairing of two settings.

:func:`timed_runner` is the sweep runner (a top-level function, so it pickles to pool and dask
workers); :func:`paired_stderr` is the error of a difference between two settings of the same
foams.
"""

from __future__ import annotations

import math
import os
import time
from typing import Any

import numpy as np

from .scene import Scene

__all__ = ["timed_runner", "paired_stderr", "machine_load", "PAIRED_BLOCKS", "PAIRED_SEEDS"]

# Blocks a single-seed setting is paired with the reference on: the window's own 8. Finer
# blocks were tried (32 on the quick scene's time-step ladder): their differences are dominated
# by T1s that happen a few samples apart in the two runs, which cancel over a longer block, and
# they gave larger error bars (1.1 % against 0.78 % at safety 0.4).
PAIRED_BLOCKS = 8
# With this many seeds per setting the difference's error is the scatter of the seeds' paired
# differences instead (independent foams or noise: no block artefacts).
PAIRED_SEEDS = 3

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
    # drive term out), but only a few of its steps, on a 4 x 4 foam without the LB: on the
    # scene's own foam, 20 relaxation steps leave the LB uninflated and its pressure drives a
    # T1 avalanche at the step floor (the default scene's warm-up, implicit gas, ran for more
    # than 6 CPU minutes).
    short = scene.with_overrides(
        [
            "foam.nx=4",
            "foam.ny=4",
            "large_bubble=off",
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
    # Pairs with an invalid run (its verdict) are left out, as the values leave them out.
    kept = [
        (a, b)
        for a, b in zip(runs, reference, strict=True)
        if a.get("verdict") != "invalid" and b.get("verdict") != "invalid"
    ]
    runs, reference = [a for a, _ in kept], [b for _, b in kept]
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


def machine_load() -> str:
    """The 1-minute load average and the core count (the machine is shared)."""
    try:
        load = os.getloadavg()[0]
    except OSError:
        return f"{os.cpu_count()} cores"
    return f"load average {load:.1f} on {os.cpu_count()} cores"
