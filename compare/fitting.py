"""Fits of measured LB velocities and thresholds to the paper's laws, and block averages.

- :func:`fit_velocity_law_approx` / :func:`fit_velocity_law_exact`: v_th and a prefactor c from
  mean relative velocities above threshold, <v - v0> = c v0 (D/d) f(v_th/v0), with f from eq
  anal_approx or eq anal_exact (weighted least squares on the given standard errors).
- :func:`reduced_relative_velocity`: the paper's reduced form (v_LB - v0)/(v0 D/d) against
  v_th/v0 (Fig vdev0fit).
- :func:`fit_power_law`: exponent of v_th against D/d in log-log, with its uncertainty.
- :func:`block_average`, :func:`cycle_block_average`: means with standard errors from block
  averages, over equal blocks or over migration cycles (T1 times).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from .theory import relative_velocity_approx, relative_velocity_exact

__all__ = [
    "VelocityLawFit",
    "fit_velocity_law",
    "fit_velocity_law_approx",
    "fit_velocity_law_exact",
    "ReducedVelocities",
    "reduced_relative_velocity",
    "PowerLawFit",
    "fit_power_law",
    "block_average",
    "CycleAverage",
    "cycle_block_average",
]

ReducedLaw = Callable[[NDArray], NDArray]


def _vector(name: str, value: ArrayLike) -> NDArray:
    array = np.asarray(value, dtype=float)
    if array.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains non-finite values: {array[~np.isfinite(array)][:3]}")
    return array


def _positive_vector(name: str, value: ArrayLike) -> NDArray:
    array = _vector(name, value)
    if np.any(array <= 0):
        raise ValueError(f"{name} = {array[array <= 0][:3]} is not allowed: expected values > 0")
    return array


# --------------------------------------------------------------------------- velocity laws


@dataclass(frozen=True)
class VelocityLawFit:
    """Result of fitting <v - v0> = c v0 (D/d) f(v_th/v0).

    Attributes
    ----------
    law : str
        Which f: ``"anal_approx"``, ``"anal_exact"`` or ``"custom"`` (a label for reports).
    v_threshold, v_threshold_stderr : float
        Fitted v_th and its standard error [velocity].
    prefactor, prefactor_stderr : float
        Fitted c and its standard error [-].
    covariance : ndarray, shape (2, 2)
        Covariance of (v_th, c).
    v0, data, stderr : ndarray, shape (n,)
        The fitted points [velocity].
    residuals : ndarray, shape (n,)
        data - model [velocity].
    chi2 : float
        Sum of squared normalised residuals.
    dof : int
        n - 2.
    size_ratio : float
        D/d used.
    """

    law: str
    v_threshold: float
    v_threshold_stderr: float
    prefactor: float
    prefactor_stderr: float
    covariance: NDArray
    v0: NDArray
    data: NDArray
    stderr: NDArray
    residuals: NDArray
    chi2: float
    dof: int
    size_ratio: float
    reduced_law: ReducedLaw

    @property
    def reduced_chi2(self) -> float:
        """chi2 / dof (about 1 if the law and the error bars are right)."""
        return self.chi2 / self.dof if self.dof > 0 else math.nan

    @property
    def max_residual_fraction(self) -> float:
        """max |residual| / mean(data): the "residuals below 20 % of the mean" criterion."""
        return float(np.max(np.abs(self.residuals)) / np.mean(self.data))

    def predict(self, v0: ArrayLike) -> NDArray:
        """Model <v - v0> at the fitted parameters [velocity]."""
        v0 = _positive_vector("v0", np.atleast_1d(v0))
        return _velocity_model(
            v0, self.v_threshold, self.prefactor, self.size_ratio, self.reduced_law
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "law": self.law,
            "v_threshold": self.v_threshold,
            "v_threshold_stderr": self.v_threshold_stderr,
            "prefactor": self.prefactor,
            "prefactor_stderr": self.prefactor_stderr,
            "size_ratio": self.size_ratio,
            "chi2": self.chi2,
            "dof": self.dof,
            "max_residual_fraction": self.max_residual_fraction,
            "v0": self.v0.tolist(),
            "residuals": self.residuals.tolist(),
        }


def _velocity_model(v0, v_threshold, prefactor, size_ratio, reduced_law) -> NDArray:
    return prefactor * v0 * size_ratio * reduced_law(v_threshold / v0)


def fit_velocity_law(
    v0: ArrayLike,
    relative_velocity: ArrayLike,
    stderr: ArrayLike,
    size_ratio: float,
    reduced_law: ReducedLaw,
    v_threshold_guess: float | None = None,
    absolute_sigma: bool = True,
    law: str = "custom",
) -> VelocityLawFit:
    """Fit v_th and c in <v - v0> = c v0 (D/d) f(v_th/v0) by weighted least squares.

    The start is the best point of a profile over v_th (c is linear, solved exactly at each
    v_th), then scipy ``least_squares`` refines both; the covariance is (J^T J)^-1 of the
    normalised residuals, scaled by chi2/dof unless ``absolute_sigma``.

    Parameters
    ----------
    v0 : array, shape (n,)
        Imposed flow velocities, > 0, n >= 3 [velocity].
    relative_velocity : array, shape (n,)
        Measured mean v_LB - v0 [velocity].
    stderr : array, shape (n,)
        Standard errors of ``relative_velocity``, > 0.
    size_ratio : float
        D/d (:func:`compare.theory.bubble_sizes`), > 0.
    reduced_law : callable
        f(x) with x = v_th/v0, vectorised, 0 for x >= 1.
    v_threshold_guess : float, optional
        Start value of v_th; by default the profile's best.
    absolute_sigma : bool
        Treat ``stderr`` as absolute (True) or as relative weights (False).
    law : str
        Label stored in the result.
    """
    v0 = _positive_vector("v0", v0)
    data = _vector("relative_velocity", relative_velocity)
    sigma = _positive_vector("stderr", stderr)
    if not (v0.shape == data.shape == sigma.shape):
        raise ValueError(
            f"v0, relative_velocity and stderr must have one shape: {v0.shape}, {data.shape}, "
            f"{sigma.shape}"
        )
    if v0.size < 3:
        raise ValueError(f"{v0.size} points are not enough: fitting v_th and c needs n >= 3")
    if not math.isfinite(size_ratio) or size_ratio <= 0:
        raise ValueError(f"size_ratio = {size_ratio!r} is not allowed: expected D/d > 0")

    def shape(v_threshold: float) -> NDArray:
        return v0 * size_ratio * reduced_law(np.full_like(v0, v_threshold) / v0)

    def best_prefactor(v_threshold: float) -> tuple[float, float]:
        g = shape(v_threshold) / sigma
        weight = float(np.dot(g, g))
        c = float(np.dot(g, data / sigma)) / weight if weight > 0 else 0.0
        return c, float(np.sum((data / sigma - c * g) ** 2))

    if v_threshold_guess is None:
        candidates = v0.min() * np.geomspace(0.02, 0.999, 120)
        chi2s = [best_prefactor(v)[1] for v in candidates]
        start = float(candidates[int(np.argmin(chi2s))])
    else:
        start = float(v_threshold_guess)
        if not math.isfinite(start) or start <= 0:
            raise ValueError(f"v_threshold_guess = {start!r} is not allowed: expected > 0")
    # Fit ln(v_th) so that v_th stays positive; the covariance is converted back below.
    solution = least_squares(
        lambda p: (data - p[1] * shape(math.exp(p[0]))) / sigma,
        x0=[math.log(start), best_prefactor(start)[0]],
        method="lm",
        xtol=1e-12,
        ftol=1e-12,
    )
    log_threshold, prefactor = solution.x
    v_threshold = math.exp(log_threshold)
    jacobian = solution.jac * np.array([1.0 / v_threshold, 1.0])  # d/d(v_th) = d/d(ln v_th)/v_th
    covariance = np.linalg.pinv(jacobian.T @ jacobian)
    residuals = data - prefactor * shape(v_threshold)
    chi2 = float(np.sum((residuals / sigma) ** 2))
    dof = v0.size - 2
    if not absolute_sigma:
        covariance = covariance * chi2 / dof
    return VelocityLawFit(
        law=law,
        v_threshold=v_threshold,
        v_threshold_stderr=float(math.sqrt(covariance[0, 0])),
        prefactor=float(prefactor),
        prefactor_stderr=float(math.sqrt(covariance[1, 1])),
        covariance=covariance,
        v0=v0,
        data=data,
        stderr=sigma,
        residuals=residuals,
        chi2=chi2,
        dof=dof,
        size_ratio=float(size_ratio),
        reduced_law=reduced_law,
    )


def fit_velocity_law_approx(
    v0: ArrayLike,
    relative_velocity: ArrayLike,
    stderr: ArrayLike,
    size_ratio: float,
    **options: Any,
) -> VelocityLawFit:
    """:func:`fit_velocity_law` with eq anal_approx (the paper's c = 0.2 at D/d = 3)."""
    return fit_velocity_law(
        v0,
        relative_velocity,
        stderr,
        size_ratio,
        relative_velocity_approx,
        law="anal_approx",
        **options,
    )


def fit_velocity_law_exact(
    v0: ArrayLike,
    relative_velocity: ArrayLike,
    stderr: ArrayLike,
    size_ratio: float,
    **options: Any,
) -> VelocityLawFit:
    """:func:`fit_velocity_law` with eq anal_exact at this D/d (the paper's c = 0.25)."""

    def law(x: NDArray) -> NDArray:
        return relative_velocity_exact(x, size_ratio)

    return fit_velocity_law(
        v0, relative_velocity, stderr, size_ratio, law, law="anal_exact", **options
    )


@dataclass(frozen=True)
class ReducedVelocities:
    """The paper's reduced form (Fig vdev0fit), arrays of shape (n,).

    Attributes
    ----------
    x : ndarray
        v_th / v0.
    y : ndarray
        (v_LB - v0) / (v0 D/d).
    y_err : ndarray
        Standard error of y.
    """

    x: NDArray
    y: NDArray
    y_err: NDArray


def reduced_relative_velocity(
    v0: ArrayLike,
    relative_velocity: ArrayLike,
    stderr: ArrayLike,
    size_ratio: float,
    v_threshold: float,
) -> ReducedVelocities:
    """Convert measured relative velocities to (v_LB - v0)/(v0 D/d) against v_th/v0.

    A law <v - v0> = c v0 (D/d) f(x) becomes y = c f(x): both models' points and the analytic
    curves (times their prefactors) share one plot.
    """
    v0 = _positive_vector("v0", v0)
    data = _vector("relative_velocity", relative_velocity)
    sigma = _vector("stderr", stderr)
    if not (v0.shape == data.shape == sigma.shape):
        raise ValueError("v0, relative_velocity and stderr must have one shape")
    if not math.isfinite(v_threshold) or v_threshold <= 0:
        raise ValueError(f"v_threshold = {v_threshold!r} is not allowed: expected > 0")
    if not math.isfinite(size_ratio) or size_ratio <= 0:
        raise ValueError(f"size_ratio = {size_ratio!r} is not allowed: expected D/d > 0")
    scale = v0 * size_ratio
    return ReducedVelocities(v_threshold / v0, data / scale, sigma / scale)


# --------------------------------------------------------------------------- power law


@dataclass(frozen=True)
class PowerLawFit:
    """y = A x^p fitted in log-log.

    Attributes
    ----------
    exponent, exponent_stderr : float
        p and its standard error.
    prefactor, prefactor_stderr : float
        A and its standard error (from that of ln A).
    covariance : ndarray, shape (2, 2)
        Covariance of (ln A, p).
    log_residuals : ndarray, shape (n,)
        ln y - (ln A + p ln x).
    chi2 : float
        Weighted sum of squared log residuals (NaN without error bars).
    dof : int
        n - 2.
    """

    exponent: float
    exponent_stderr: float
    prefactor: float
    prefactor_stderr: float
    covariance: NDArray
    log_residuals: NDArray
    chi2: float
    dof: int

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "exponent": self.exponent,
            "exponent_stderr": self.exponent_stderr,
            "prefactor": self.prefactor,
            "prefactor_stderr": self.prefactor_stderr,
            "chi2": self.chi2,
            "dof": self.dof,
        }


def fit_power_law(x: ArrayLike, y: ArrayLike, y_log_sigma: ArrayLike | None = None) -> PowerLawFit:
    """Fit ln y = ln A + p ln x by (weighted) linear least squares, e.g. v_th against D/d.

    Parameters
    ----------
    x, y : array, shape (n,)
        Positive abscissae (D/d) and ordinates (v_th).
    y_log_sigma : array, shape (n,), optional
        Standard errors of ln y (relative errors of y; for a bisection bracket use
        :attr:`compare.threshold.ThresholdResult.log_sigma`). Without them the fit is
        unweighted and the errors come from the scatter (n >= 3 needed).
    """
    x = _positive_vector("x", x)
    y = _positive_vector("y", y)
    if x.shape != y.shape:
        raise ValueError(f"x and y must have one shape: {x.shape}, {y.shape}")
    if np.unique(x).size < 2:
        raise ValueError("x needs at least two distinct values to fit an exponent")
    log_x, log_y = np.log(x), np.log(y)
    dof = x.size - 2
    if y_log_sigma is None:
        if dof < 1:
            raise ValueError(f"{x.size} points without error bars: the error needs n >= 3")
        weights = np.ones_like(x)
    else:
        sigma = _positive_vector("y_log_sigma", y_log_sigma)
        if sigma.shape != x.shape:
            raise ValueError("y_log_sigma must have the shape of x")
        weights = 1.0 / sigma**2
    design = np.column_stack([np.ones_like(log_x), log_x])
    normal = design.T @ (weights[:, None] * design)
    covariance = np.linalg.inv(normal)
    intercept, exponent = covariance @ (design.T @ (weights * log_y))
    log_residuals = log_y - (intercept + exponent * log_x)
    if y_log_sigma is None:
        chi2 = math.nan
        covariance = covariance * float(np.sum(log_residuals**2)) / dof
    else:
        chi2 = float(np.sum(weights * log_residuals**2))
    prefactor = math.exp(intercept)
    return PowerLawFit(
        exponent=float(exponent),
        exponent_stderr=float(math.sqrt(covariance[1, 1])),
        prefactor=prefactor,
        prefactor_stderr=prefactor * float(math.sqrt(covariance[0, 0])),
        covariance=covariance,
        log_residuals=log_residuals,
        chi2=chi2,
        dof=dof,
    )


# --------------------------------------------------------------------------- block averages


def block_average(series: ArrayLike, n_blocks: int) -> tuple[float, float]:
    """Mean of a time series and its standard error from ``n_blocks`` equal blocks.

    The block means are nearly independent when a block is much longer than the correlation
    time; their scatter / sqrt(n_blocks) is then the standard error of the mean. The first
    len % n_blocks samples (the transient end of the series) are dropped.

    Parameters
    ----------
    series : array, shape (n,)
        Samples at equal time steps, n >= n_blocks.
    n_blocks : int
        Number of blocks, >= 2.

    Returns
    -------
    mean, stderr : float
    """
    values = _vector("series", series)
    if int(n_blocks) != n_blocks or n_blocks < 2:
        raise ValueError(f"n_blocks = {n_blocks!r} is not allowed: expected an integer >= 2")
    n_blocks = int(n_blocks)
    if values.size < n_blocks:
        raise ValueError(f"series has {values.size} samples, fewer than n_blocks = {n_blocks}")
    usable = values[values.size % n_blocks :]
    block_means = usable.reshape(n_blocks, -1).mean(axis=1)
    return float(block_means.mean()), float(block_means.std(ddof=1) / math.sqrt(n_blocks))


@dataclass(frozen=True)
class CycleAverage:
    """Time average over complete migration cycles.

    Attributes
    ----------
    mean : float
        Time-weighted mean over the complete cycles (total integral / total duration).
    stderr : float
        Its standard error from the scatter of the cycle means (ratio estimator); NaN with
        fewer than two cycles.
    boundaries : ndarray, shape (n_cycles + 1,)
        Cycle start times after merging avalanches.
    cycle_means, cycle_durations : ndarray, shape (n_cycles,)
    """

    mean: float
    stderr: float
    boundaries: NDArray
    cycle_means: NDArray
    cycle_durations: NDArray

    @property
    def n_cycles(self) -> int:
        return int(self.cycle_durations.size)


def cycle_block_average(
    time: ArrayLike,
    values: ArrayLike,
    cycle_times: ArrayLike,
    min_cycle_duration: float = 0.0,
) -> CycleAverage:
    """Average a sampled quantity over the cycles between successive boundaries (T1 times).

    The LB velocity is a sawtooth (Fig vdet): one cycle is the natural block, and averaging
    over complete cycles removes the bias of a window that ends mid-cycle. T1s come in
    avalanches of 2 or 3 (Fig vdet): a boundary closer than ``min_cycle_duration`` to the
    previous kept one is merged into it. Inside each cycle the samples are integrated with the
    trapezoid rule, the values at the boundaries linearly interpolated.

    Parameters
    ----------
    time : array, shape (n,)
        Increasing sample times.
    values : array, shape (n,)
        Samples (e.g. LB velocity minus v0).
    cycle_times : array, shape (m,)
        Cycle boundaries (T1 times involving the LB); those outside [time[0], time[-1]] are
        ignored.
    min_cycle_duration : float
        Boundaries closer than this to the previous kept one are merged, >= 0.

    Raises
    ------
    ValueError
        If fewer than two boundaries (one complete cycle) fall inside the samples.
    """
    time = _vector("time", time)
    values = _vector("values", values)
    if time.shape != values.shape or time.size < 2 or np.any(np.diff(time) <= 0):
        raise ValueError("time must increase strictly and match values in shape (n >= 2)")
    if not math.isfinite(min_cycle_duration) or min_cycle_duration < 0:
        raise ValueError(
            f"min_cycle_duration = {min_cycle_duration!r} is not allowed: expected >= 0"
        )
    candidates = np.sort(np.asarray(cycle_times, dtype=float).ravel())
    candidates = candidates[(candidates >= time[0]) & (candidates <= time[-1])]
    kept: list[float] = []
    for moment in candidates:
        if not kept or moment - kept[-1] > min_cycle_duration:
            kept.append(float(moment))
    if len(kept) < 2:
        raise ValueError(
            f"cycle_times give {len(kept)} boundaries inside [{time[0]}, {time[-1]}]: "
            "a cycle average needs at least one complete cycle (two boundaries)"
        )
    boundaries = np.array(kept)
    means, durations = [], []
    for start, end in zip(boundaries[:-1], boundaries[1:], strict=True):
        inside = (time > start) & (time < end)
        t = np.concatenate([[start], time[inside], [end]])
        v = np.concatenate(
            [[np.interp(start, time, values)], values[inside], [np.interp(end, time, values)]]
        )
        durations.append(end - start)
        means.append(float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(t))) / (end - start))
    cycle_means, cycle_durations = np.array(means), np.array(durations)
    total = float(np.sum(cycle_durations))
    mean = float(np.sum(cycle_means * cycle_durations) / total)
    n = cycle_means.size
    if n < 2:
        stderr = math.nan
    else:
        # Ratio estimator of sum(integral) / sum(duration) over n independent cycles.
        spread = np.sum((cycle_durations * (cycle_means - mean)) ** 2)
        stderr = float(math.sqrt(n / (n - 1) * spread) / total)
    return CycleAverage(mean, stderr, boundaries, cycle_means, cycle_durations)
