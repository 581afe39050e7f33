"""Series the report's figures plot: LB velocity, path relative to the flow, T1 times, slopes.

Plain NumPy and pandas, no plotting, so each can be checked against a known answer.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from .. import theory

__all__ = [
    "SMOOTHING_SAMPLES",
    "moving_average",
    "lb_velocity",
    "relative_trajectory",
    "lb_t1_times",
    "predicted_exponents",
]

SMOOTHING_SAMPLES = 5
"""Samples in the centred moving average of the LB velocity: light enough to keep the T1 jumps."""


def moving_average(values: ArrayLike, width: int) -> NDArray:
    """Centred moving average over ``width`` samples, windows shrinking at the ends.

    Parameters
    ----------
    values : array, shape (n,)
    width : int
        Odd number of samples, >= 1 (1 returns the input).

    Returns
    -------
    ndarray, shape (n,)
        A constant series is returned unchanged, ends included (the windows are renormalised).
    """
    values = np.asarray(values, dtype=float)
    if int(width) != width or width < 1 or width % 2 == 0:
        raise ValueError(f"width = {width!r} is not allowed: expected an odd integer >= 1")
    if width == 1 or values.size == 0:
        return values.copy()
    kernel = np.ones(int(width))
    counts = np.convolve(np.ones_like(values), kernel, mode="same")
    return np.convolve(values, kernel, mode="same") / counts


def lb_velocity(time: ArrayLike, lb_x: ArrayLike, width: int = SMOOTHING_SAMPLES) -> NDArray:
    """LB velocity along the flow: central finite difference of ``lb_x``, lightly smoothed.

    Parameters
    ----------
    time : array, shape (n,)
        Strictly increasing sample times [model time], n >= 2.
    lb_x : array, shape (n,)
        Unwrapped LB centroid x [model length].
    width : int
        Samples of the centred moving average (see :func:`moving_average`).

    Returns
    -------
    ndarray, shape (n,)
        v_LB [model length / model time].
    """
    time = np.asarray(time, dtype=float)
    lb_x = np.asarray(lb_x, dtype=float)
    if time.shape != lb_x.shape or time.size < 2 or np.any(np.diff(time) <= 0):
        raise ValueError("time must increase strictly and match lb_x in shape (n >= 2)")
    return moving_average(np.gradient(lb_x, time), min(width, _odd_at_most(time.size)))


def _odd_at_most(n: int) -> int:
    return n if n % 2 else n - 1


def relative_trajectory(trajectory: pd.DataFrame, v0: float, length_scale: float) -> pd.DataFrame:
    """LB path relative to the imposed flow, in small-bubble sizes, starting at the origin.

    Returns
    -------
    DataFrame
        Columns ``time`` [model time], ``x`` = (lb_x - lb_x(0) - v0 (t - t(0))) / sqrt(A) and
        ``y`` = (lb_y - lb_y(0)) / sqrt(A) [-].
    """
    if not math.isfinite(length_scale) or length_scale <= 0:
        raise ValueError(f"length_scale = {length_scale!r} is not allowed: expected > 0")
    time = trajectory["time"].to_numpy(float)
    x = trajectory["lb_x"].to_numpy(float)
    y = trajectory["lb_y"].to_numpy(float)
    return pd.DataFrame(
        {
            "time": time,
            "x": (x - x[0] - v0 * (time - time[0])) / length_scale,
            "y": (y - y[0]) / length_scale,
        }
    )


def lb_t1_times(t1_events: pd.DataFrame | None) -> NDArray:
    """Times of the T1 events that involve the LB [model time], sorted."""
    if t1_events is None or len(t1_events) == 0 or "involves_lb" not in t1_events:
        return np.empty(0)
    mask = t1_events["involves_lb"].fillna(False).astype(bool).to_numpy()
    return np.sort(t1_events["time"].to_numpy(float)[mask])


def predicted_exponents() -> dict[str, float]:
    """Exponents of v_th against D/d to compare a size scan with (eq vth and experiment)."""
    bubble, large = theory.ThresholdLength.BUBBLE, theory.ThresholdLength.LARGE_BUBBLE
    alpha = theory.VERTEX_FRICTION_EXPONENT
    return {
        "L_geo = d, alpha = 2/3": theory.threshold_exponent(alpha, bubble),
        "L_geo = D, alpha = 2/3": theory.threshold_exponent(alpha, large),
        "L_geo = d, alpha = 0.5": theory.threshold_exponent(0.5, bubble),
        "L_geo = D, alpha = 0.5": theory.threshold_exponent(0.5, large),
        "experiment": -theory.EXPERIMENTAL_THRESHOLD_EXPONENT,
    }
