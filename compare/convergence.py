"""Numerics of an accuracy ladder: errors, Richardson extrapolation, target choice, floor, cost.

A ladder is a list of settings of one knob ordered from the coarsest to the most accurate, each
with a measured value, its standard error and the CPU seconds it cost. Every function here takes
plain arrays, so the tests can hand it synthetic ladders with known answers.

The resolution ``h`` of a setting is a positive number that goes to 0 as the setting approaches
the exact answer (the time-step safety itself, 1 / pixels-per-bubble^(1/2), 1 / box side, ...):
the Richardson model is ``f(h) = f0 + C h^p``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "relative_errors",
    "ConvergenceFit",
    "fit_convergence",
    "select_cheapest",
    "statistical_floor",
    "falls_monotonically",
    "analyse_ladder",
]

# Error bars are one standard error; "consistent with zero" and "within error bars" use two.
COVERAGE = 2.0
# A power law f0 + C h^p has three parameters: one more point than that leaves a residual.
MIN_SETTINGS_FOR_ORDER = 4
# The orders a fit may take; one that ends on a bound is no power law.
ORDER_BOUNDS = (0.05, 10.0)


def relative_errors(
    values: ArrayLike, stderrs: ArrayLike, reference: float, reference_stderr: float
) -> tuple[NDArray, NDArray]:
    """|f_i - f_ref| / |f_ref| and its standard error (the two errors added in quadrature).

    Parameters
    ----------
    values, stderrs : array, shape (n,)
        The ladder's values and their standard errors (NaN: unknown, e.g. one run of an
        observable without a within-run error).
    reference, reference_stderr : float
        The value errors are measured against (the most accurate setting, or the Richardson
        limit) and its standard error.

    Returns
    -------
    errors, error_stderrs : ndarray, shape (n,)
        Relative errors (dimensionless); NaN when the reference is 0 or not finite. An
        unknown error bar stays NaN: such a setting is never chosen for a target.
    """
    values = np.asarray(values, float)
    stderrs = np.asarray(stderrs, float)
    ref_se = reference_stderr
    if not math.isfinite(reference) or reference == 0.0:
        nan = np.full(values.shape, math.nan)
        return nan, nan
    errors = np.abs(values - reference) / abs(reference)
    sigma = np.sqrt(stderrs**2 + ref_se**2) / abs(reference)
    return errors, sigma


@dataclass(frozen=True)
class ConvergenceFit:
    """``f(h) = limit + coefficient h^order`` fitted to a ladder, or why not.

    Attributes
    ----------
    regular : bool
        True when the fit converged with an order and a coefficient each more than
        ``COVERAGE`` standard errors from zero: the ladder converges as a power of h and the
        limit is a Richardson extrapolation.
    order, order_stderr : float
        Fitted convergence order p and its standard error (NaN when not fitted).
    limit, limit_stderr : float
        Extrapolated f0 and its standard error.
    coefficient : float
        C.
    reason : str
        Why the convergence is not called regular (empty when it is).
    """

    regular: bool
    order: float = math.nan
    order_stderr: float = math.nan
    limit: float = math.nan
    limit_stderr: float = math.nan
    coefficient: float = math.nan
    reason: str = ""

    def to_dict(self) -> dict[str, float | bool | str]:
        """JSON-ready fields."""
        return {
            "regular": self.regular,
            "order": self.order,
            "order_stderr": self.order_stderr,
            "limit": self.limit,
            "limit_stderr": self.limit_stderr,
            "coefficient": self.coefficient,
            "reason": self.reason,
        }


def _three_point_order(h: NDArray, f: NDArray) -> float:
    """Order from the three finest settings (exact for f0 + C h^p on a geometric ladder)."""
    d_coarse, d_fine = f[-3] - f[-2], f[-2] - f[-1]
    ratio = h[-3] / h[-2]
    if d_fine == 0 or d_coarse / d_fine <= 0 or ratio <= 1:
        return 1.0
    return float(np.clip(math.log(d_coarse / d_fine) / math.log(ratio), 0.1, 8.0))  # in bounds


def fit_convergence(
    h: ArrayLike, values: ArrayLike, stderrs: ArrayLike, absolute: bool = True
) -> ConvergenceFit:
    """Weighted least squares of ``f = f0 + C h^p`` (p > 0) over a ladder.

    Parameters
    ----------
    h : array, shape (n,)
        Positive resolutions, distinct (any order).
    values, stderrs : array, shape (n,)
        Measured values and standard errors; zero or NaN errors are replaced by the smallest
        positive one (or by 1e-3 of the values' spread when none is positive), so a noise-free
        ladder still fits.
    absolute : bool
        The errors are standard errors (True), or only relative weights whose scale the
        scatter about the fit sets (False: a deterministic ladder, whose error bars are upper
        bounds, see :func:`analyse_ladder`).

    Returns
    -------
    ConvergenceFit
        With ``regular`` False and a reason when there are fewer than
        ``MIN_SETTINGS_FOR_ORDER`` settings, the fit fails, p <= 0 or C is not significant.
    """
    from scipy.optimize import curve_fit

    h = np.asarray(h, float)
    f = np.asarray(values, float)
    se = np.asarray(stderrs, float)
    keep = np.isfinite(f) & np.isfinite(h) & (h > 0)
    h, f, se = h[keep], f[keep], se[keep]
    if h.size < MIN_SETTINGS_FOR_ORDER:
        return ConvergenceFit(
            False,
            reason=f"{h.size} settings with a value; an order needs {MIN_SETTINGS_FOR_ORDER}",
        )
    order = np.argsort(-h)  # coarse to fine
    h, f, se = h[order], f[order], se[order]
    positive = se[np.isfinite(se) & (se > 0)]
    floor = positive.min() if positive.size else 1e-3 * max(np.ptp(f), abs(f).max(), 1e-300)
    se = np.where(np.isfinite(se) & (se > 0), se, floor)
    p0 = _three_point_order(h, f)
    scale = h.max()
    c0 = (f[0] - f[-1]) / max((h[0] / scale) ** p0 - (h[-1] / scale) ** p0, 1e-12)

    def model(x: NDArray, f0: float, c: float, p: float) -> NDArray:
        return f0 + c * (x / scale) ** p

    try:
        params, covariance = curve_fit(
            model,
            h,
            f,
            p0=[f[-1], c0, p0],
            sigma=se,
            absolute_sigma=absolute,
            bounds=([-np.inf, -np.inf, ORDER_BOUNDS[0]], [np.inf, np.inf, ORDER_BOUNDS[1]]),
            maxfev=20000,
        )
    except (RuntimeError, ValueError) as error:
        return ConvergenceFit(False, reason=f"the fit of f0 + C h^p failed: {error}")
    errors = np.sqrt(np.clip(np.diag(covariance), 0.0, np.inf))
    f0, c, p = (float(v) for v in params)
    fit = dict(
        order=p,
        order_stderr=float(errors[2]),
        limit=f0,
        limit_stderr=float(errors[0]),
        coefficient=c / scale**p,
    )
    if not (math.isfinite(errors[1]) and abs(c) > COVERAGE * errors[1]):
        return ConvergenceFit(
            False,
            **fit,
            reason=(
                "the values do not change with the setting by more than their errors "
                f"(C = {c:.3g} +- {errors[1]:.2g} at the coarsest setting): no order to fit"
            ),
        )
    if min(p - ORDER_BOUNDS[0], ORDER_BOUNDS[1] - p) < 1e-3:
        return ConvergenceFit(
            False,
            **fit,
            reason=f"the fitted order ran to the edge of its range ({p:.3g}): not a power law",
        )
    if not (math.isfinite(errors[2]) and COVERAGE * errors[2] < p):
        return ConvergenceFit(
            False,
            **fit,
            reason=f"the fitted order p = {p:.3g} +- {errors[2]:.2g} is not determined",
        )
    return ConvergenceFit(True, **fit)


def select_cheapest(
    cpu_seconds: ArrayLike, errors: ArrayLike, error_stderrs: ArrayLike, target: float
) -> int | None:
    """Index of the cheapest setting whose error and error bar are both below ``target``.

    "Below" means the upper end of the one-standard-error bar, error + stderr, is below the
    target, so that a setting with a small error but a wide bar is not picked. NaN errors or
    error bars never qualify (the reference itself is passed as NaN when errors are measured
    against it; an unknown error bar cannot be below anything).

    Returns
    -------
    int or None
        Position in the arrays, or None when no setting qualifies.
    """
    cpu = np.asarray(cpu_seconds, float)
    upper = np.asarray(errors, float) + np.asarray(error_stderrs, float)
    good = np.flatnonzero(np.isfinite(upper) & (upper < target))
    if good.size == 0:
        return None
    return int(good[np.argmin(cpu[good])])


def statistical_floor(errors: ArrayLike, error_stderrs: ArrayLike) -> int | None:
    """Where the error stops falling: the coarsest setting from which every finer one (NaN
    entries, such as the reference, skipped) has an error within ``COVERAGE`` standard errors
    of zero. Settings in ladder order, coarse to fine.

    Returns
    -------
    int or None
        Index of that setting; None when even the finest compared setting is off zero.
    """
    e = np.asarray(errors, float)
    s = np.nan_to_num(np.asarray(error_stderrs, float))
    found = None
    for i in range(e.size - 1, -1, -1):
        if not math.isfinite(e[i]):
            continue
        if e[i] > COVERAGE * s[i]:
            break
        found = i
    return found


def falls_monotonically(errors: ArrayLike, error_stderrs: ArrayLike) -> bool:
    """Whether no finer setting has an error larger than a coarser one's beyond their error
    bars: e_j - e_i <= COVERAGE * sqrt(s_i^2 + s_j^2) for every i < j (NaN entries skipped)."""
    e = np.asarray(errors, float)
    s = np.nan_to_num(np.asarray(error_stderrs, float))
    idx = [i for i in range(e.size) if math.isfinite(e[i])]
    for a, i in enumerate(idx):
        for j in idx[a + 1 :]:
            if e[j] - e[i] > COVERAGE * math.hypot(s[i], s[j]):
                return False
    return True


def analyse_ladder(
    resolution: ArrayLike,
    sizes: ArrayLike,
    values: ArrayLike,
    stderrs: ArrayLike,
    cpu_seconds: ArrayLike,
    targets: tuple[float, ...],
    difference_stderrs: ArrayLike | None = None,
    deterministic: bool = False,
) -> dict[str, Any]:
    """Everything the accuracy map reports for one observable on one ladder.

    Parameters
    ----------
    resolution : array, shape (n,)
        h of each setting, coarsest (largest) first; the last setting is the most accurate.
    sizes : array, shape (n,)
        Lattice sites or bubbles of each setting (a cost exponent is fitted when they vary).
    values, stderrs, cpu_seconds : array, shape (n,)
        What each setting measured and cost [s].
    targets : tuple of float
        Relative errors to choose the cheapest adequate setting for.
    difference_stderrs : array, shape (n,), optional
        Standard errors of (f_i - f_ref) from paired runs (NaN where not paired, and at the
        reference). Where given they replace the quadrature sum of the two values' errors,
        both for the error bars and as the weights of the Richardson fit (the reference then
        weighs like the best-determined setting): a deterministic model's settings share
        most of their window's fluctuation, and it cancels in the difference.
    deterministic : bool
        A model without noise (the vertex model): on each foam the settings differ only by
        their numerics, the error bars are upper bounds, so the fit takes them as weights and
        its errors from the scatter about the power law.

    Returns
    -------
    dict
        ``errors``/``error_stderrs`` against the most accurate setting (NaN there);
        ``fit`` (:class:`ConvergenceFit`); ``richardson_errors``/``richardson_stderrs``
        against the fitted limit when the convergence is regular (else None); ``basis``, the
        errors the choices use; ``choice``: target -> index or None; ``floor``
        (:func:`statistical_floor`); ``monotone`` (:func:`falls_monotonically`);
        ``cost_exponent``: a :class:`compare.fitting.PowerLawFit` of CPU seconds against size,
        or None.
    """
    from .fitting import fit_power_law

    h = np.asarray(resolution, float)
    f = np.asarray(values, float)
    se = np.asarray(stderrs, float)
    cpu = np.asarray(cpu_seconds, float)
    errors, sigmas = relative_errors(f, se, float(f[-1]), float(se[-1]))
    fit_se = se
    if difference_stderrs is not None:
        paired = np.asarray(difference_stderrs, float)
        use = np.isfinite(paired)
        if use[:-1].all() and use.any():
            sigmas = np.where(use, paired / abs(f[-1]), sigmas)
            fit_se = np.append(paired[:-1], np.nanmin(paired[:-1]))
    errors[-1] = sigmas[-1] = math.nan
    fit = fit_convergence(h, f, fit_se, absolute=not deterministic)
    out: dict[str, Any] = {
        "errors": errors,
        "error_stderrs": sigmas,
        "fit": fit,
        "richardson_errors": None,
        "richardson_stderrs": None,
    }
    basis_e, basis_s = errors, sigmas
    out["basis"] = "the most accurate setting"
    if fit.regular:
        r_e, r_s = relative_errors(f, fit_se, fit.limit, fit.limit_stderr)
        out["richardson_errors"], out["richardson_stderrs"] = r_e, r_s
        basis_e, basis_s = r_e, r_s
        out["basis"] = "the Richardson limit"
    out["choice"] = {t: select_cheapest(cpu, basis_e, basis_s, t) for t in targets}
    out["floor"] = statistical_floor(errors, sigmas)
    out["monotone"] = falls_monotonically(errors, sigmas)
    size = np.asarray(sizes, float)
    out["cost_exponent"] = None
    if np.unique(size).size >= 3 and np.all(cpu > 0):
        out["cost_exponent"] = fit_power_law(size, cpu)
    return out
