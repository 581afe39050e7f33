"""Where the measurement window of a vertex run must end: before the LB reaches the line L.

The line L is a rigid row of vertices moved at v0 (the paper's boundary condition). An LB that
migrates ahead of the foam closes in on it from behind; within about its own size of L it feels
the imposed velocity directly (the demo's example run at 0.063 m/s doubled its velocity there),
so a velocity measured past that point belongs to the boundary, not to the foam. The window
therefore ends at the last sample before the LB's edge comes within one LB radius of L
(its centre within one LB diameter), in either direction along the flow.

L moves at v0 between re-walks (the model re-walks it across the box when the LB reaches it, or
after a T1 on one of its films); its position over time is rebuilt here from its start and the
re-walk events, so no model change is needed.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["line_positions", "line_gaps", "line_approach_time", "APPROACH_RADII"]

APPROACH_RADII = 1.0
"""The window ends when the gap between the LB's edge and L falls below this many LB radii."""


def line_positions(
    time: np.ndarray, start_x: float, flow_velocity: float, rewalks: list[dict]
) -> np.ndarray:
    """x of the line L at each time [length], unwrapped along the flow.

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times [time].
    start_x : float
        Mean abscissa of L at time 0 [length].
    flow_velocity : float
        v0 [length/time].
    rewalks : list of dict
        The model's line events, each with ``time`` and ``x`` (the abscissa L was re-walked
        at), in time order, in the same units.
    """
    time = np.asarray(time, dtype=float)
    x = start_x + flow_velocity * time
    for event in sorted(rewalks, key=lambda e: e["time"]):
        after = time >= event["time"]
        x[after] = event["x"] + flow_velocity * (time[after] - event["time"])
    return x


def line_gaps(
    trajectory: pd.DataFrame,
    box_length: float,
    start_x: float,
    flow_velocity: float,
    rewalks: list[dict],
) -> np.ndarray:
    """Gap between the LB's edge (a disc of its area) and L, in LB radii, per sample.

    Parameters
    ----------
    trajectory : DataFrame
        ``time``, ``lb_x`` (unwrapped) and ``lb_area`` columns, one unit system.
    box_length : float
        Lx, the period along the flow [length].
    start_x, flow_velocity, rewalks :
        As for :func:`line_positions`.
    """
    time = trajectory["time"].to_numpy(float)
    lb_x = trajectory["lb_x"].to_numpy(float)
    radius = np.sqrt(np.maximum(trajectory["lb_area"].to_numpy(float), 0.0) / np.pi)
    ahead = np.mod(line_positions(time, start_x, flow_velocity, rewalks) - lb_x, box_length)
    return (np.minimum(ahead, box_length - ahead) - radius) / radius


def line_approach_time(time: np.ndarray, gaps: np.ndarray, after: float) -> float | None:
    """The first sample time later than ``after`` (the transient) at which the gap
    (:func:`line_gaps`) is below ``APPROACH_RADII``, or None."""
    time = np.asarray(time, dtype=float)
    close = np.flatnonzero((time > after) & (np.asarray(gaps) < APPROACH_RADII))
    return float(time[close[0]]) if close.size else None
