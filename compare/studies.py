"""Long studies over many thresholds: the box-convergence ladder.

A threshold measured in a small periodic box is biased: the driven line L is a few bubbles from
the LB on either side, and the pressure drop across L grows with the box length (about 130 Pa
over 24 bubbles at 0.063 m/s against P0 = 1000 Pa), so areas drift more in longer boxes unless
the gas stiffness grows with them. :func:`box_convergence` measures the threshold and the LB
relative velocity at twice the threshold against the box size (and, with ``scale_pressure``,
P0 in proportion to the box length), so that a study can use the smallest box whose next step
changes neither by more than their intervals.

Every run goes through :func:`compare.sweep.run_many` (pool or dask, cached, resumable).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from .experiments import (
    SweepOptions,
    _seconds,
    model_threshold,
    seed_changes_the_foam,
    velocity_curve,
)
from .scene import Scene, SceneError

__all__ = ["BoxConvergence", "box_convergence", "parse_boxes", "threshold_and_velocity"]

Z_95 = 1.959963984540054


def parse_boxes(text: str) -> list[tuple[int, int]]:
    """``"24x14,36x20"`` -> [(24, 14), (36, 20)]; a clear error for anything else."""
    boxes = []
    for item in str(text).split(","):
        parts = item.strip().lower().split("x")
        if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
            raise SceneError(
                f"--boxes item {item.strip()!r} is not allowed: expected NXxNY, e.g. 24x14"
            )
        nx, ny = (int(p) for p in parts)
        if nx < 2 or ny < 2:
            raise SceneError(f"--boxes item {item.strip()!r} is not allowed: NX and NY >= 2")
        boxes.append((nx, ny))
    if len(boxes) < 2:
        raise SceneError(f"--boxes = {text!r} is not allowed: a ladder needs at least 2 boxes")
    return boxes


@dataclass
class BoxConvergence:
    """The ladder's table and what it concludes.

    Attributes
    ----------
    table : DataFrame
        One row per box: ``nx``, ``ny``, ``bubbles``, ``reference_pressure``, ``v_threshold``,
        ``interval_low``, ``interval_high``, ``relative_uncertainty``, ``width_ratio``,
        ``lb_relative_velocity`` and ``lb_relative_velocity_stderr`` (at 2 v_th, ensemble mean
        and its scatter), ``runs``, ``cpu_seconds``, ``note``; and, against the next larger box,
        ``threshold_step_sigma`` and ``velocity_step_sigma`` (the change over the combined
        errors in sigmas; below 1.96, within the 95 % intervals, is converged) and ``converged``.
    smallest_converged : tuple of int or None
        The smallest box whose next step changed neither observable beyond its errors.
    cpu_seconds : float
    wall_seconds : float
    """

    table: pd.DataFrame
    smallest_converged: tuple[int, int] | None
    cpu_seconds: float
    wall_seconds: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "smallest_converged": list(self.smallest_converged)
            if self.smallest_converged
            else None,
            "cpu_seconds": self.cpu_seconds,
            "wall_seconds": self.wall_seconds,
            "rows": self.table.replace({np.nan: None}).to_dict(orient="records"),
        }


def _boxed(scene: Scene, nx: int, ny: int, scale_pressure: bool) -> Scene:
    overrides = [f"foam.nx={nx}", f"foam.ny={ny}"]
    if scale_pressure and scene.has("effects.pressure"):
        # P0 in proportion to the box length keeps the pressure drop across L the same fraction
        # of P0, so the areas drift alike in every box.
        p0 = scene["effects.pressure.reference_pressure"] * nx / scene["foam.nx"]
        overrides.append(f"effects.pressure.reference_pressure={p0!r}")
    return scene.with_overrides(overrides)


def box_convergence(
    scene: Scene,
    model: str,
    boxes: list[tuple[int, int]],
    options: SweepOptions,
    scale_pressure: bool = True,
) -> BoxConvergence:
    """Threshold and relative velocity at 2 v_th against box size (see the module docstring).

    Parameters
    ----------
    scene : Scene
        The scene at its own box; the LB keeps its area ratio and fractional position.
    model : {"vertex", "potts"}
    boxes : list of (nx, ny)
        The ladder, smallest first.
    options : SweepOptions
    scale_pressure : bool
        Scale ``effects.pressure.reference_pressure`` with nx / scene's nx.
    """
    start = time.perf_counter()
    rows = []
    for nx, ny in boxes:
        boxed = _boxed(scene, nx, ny, scale_pressure)
        rows.append(
            {
                "nx": nx,
                "ny": ny,
                "bubbles": nx * ny,
                "reference_pressure": boxed["effects.pressure.reference_pressure"]
                if boxed.has("effects.pressure")
                else math.nan,
                **threshold_and_velocity(boxed, model, options),
            }
        )
    table = pd.DataFrame(rows)
    table = _steps(table)
    converged = table[table["converged"].astype(bool)]
    smallest = (
        (int(converged.iloc[0]["nx"]), int(converged.iloc[0]["ny"])) if len(converged) else None
    )
    return BoxConvergence(
        table=table,
        smallest_converged=smallest,
        cpu_seconds=float(table["cpu_seconds"].sum()),
        wall_seconds=time.perf_counter() - start,
    )


def threshold_and_velocity(scene: Scene, model: str, options: SweepOptions) -> dict[str, Any]:
    """The threshold (its 95 % interval) and the LB relative velocity at 2 v_th on one scene.

    Returns
    -------
    dict
        ``v_threshold``, ``interval_low``, ``interval_high``, ``relative_uncertainty``,
        ``width_ratio``, ``lb_relative_velocity`` and ``lb_relative_velocity_stderr``
        ((v_LB - v0)/v0 at v0 = 2 v_th: ensemble mean and its scatter; NaN without a
        threshold), ``runs``, ``cpu_seconds`` (the runs' own times), ``note`` (why no threshold).
    """
    threshold = model_threshold(scene, model, options)
    row: dict[str, Any] = {
        "v_threshold": threshold.v_threshold,
        "interval_low": threshold.interval[0] if threshold.measured else math.nan,
        "interval_high": threshold.interval[1] if threshold.measured else math.nan,
        "relative_uncertainty": threshold.relative_uncertainty if threshold.measured else math.nan,
        "width_ratio": threshold.fit.width_ratio,
        "lb_relative_velocity": math.nan,
        "lb_relative_velocity_stderr": math.nan,
        "runs": len(threshold.runs),
        "cpu_seconds": _seconds(threshold.runs),
        "note": threshold.reason,
    }
    if threshold.measured:
        curve = velocity_curve(scene, model, [2.0 * threshold.v_threshold], options)
        point = curve.iloc[0]
        row["lb_relative_velocity"] = float(point["lb_relative_velocity"] / point["v0"])
        row["lb_relative_velocity_stderr"] = float(point["stderr"] / point["v0"])
        seeds = scene["compare.seeds_per_velocity"]
        row["runs"] += seeds if seed_changes_the_foam(scene) or model == "potts" else 1
        row["cpu_seconds"] += float(point["wall_seconds"] or 0.0)
    return row


def _steps(table: pd.DataFrame) -> pd.DataFrame:
    """Each box against the next larger one: the change in units of the combined errors."""
    log_v = np.log(table["v_threshold"].to_numpy(float))
    log_sigma = np.log(
        table["interval_high"].to_numpy(float) / table["interval_low"].to_numpy(float)
    ) / (2 * Z_95)
    velocity = table["lb_relative_velocity"].to_numpy(float)
    velocity_sigma = table["lb_relative_velocity_stderr"].to_numpy(float)
    threshold_step = np.full(len(table), np.nan)
    velocity_step = np.full(len(table), np.nan)
    for i in range(len(table) - 1):
        threshold_step[i] = abs(log_v[i + 1] - log_v[i]) / math.hypot(
            log_sigma[i], log_sigma[i + 1]
        )
        velocity_step[i] = abs(velocity[i + 1] - velocity[i]) / math.hypot(
            velocity_sigma[i], velocity_sigma[i + 1]
        )
    with np.errstate(invalid="ignore"):
        converged = (threshold_step < Z_95) & (velocity_step < Z_95)
    return table.assign(
        threshold_step_sigma=threshold_step,
        velocity_step_sigma=velocity_step,
        converged=converged,
    )
