"""What a size scan says when one power law does not fit: local slopes and the curvature.

The size study's thresholds over a decade can reject v_th ~ (D/d)^p (the fit is then refused,
:func:`compare.size_study.fit_size_exponent`), yet still say something measurable:

* the **local slope** between neighbouring sizes, d ln v_th / d ln(D/d), with its standard error
  from the two thresholds' log-errors (independent runs, so they add in quadrature);
* a **curved law**, ln v_th = a + b u + c u^2 with u = ln(D/d / x_ref) (x_ref the geometric
  mean of the sizes), fitted by weighted least squares when there are at least 3 + 2 sizes and
  refused like the power law when the data reject it (goodness-of-fit p below the same level).
  Its effective exponent p(x) = b + 2 c ln(x / x_ref) at the smallest and largest size is the
  number to set against eq vth and the experiment: the paper's prediction is an asymptotic
  exponent, and the experiment's -3.7 was measured at D/d of a few to ten.

Nothing here is fitted through fewer points than parameters plus two, and no interval comes
from a law the data reject (the brief's rules for a figure with an uncertainty).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import stats

from .experiments import SIZE_FIT_LEVEL

__all__ = ["CURVED_PARAMETERS", "curved_fit", "local_slopes", "size_shape", "shape_sentence"]

Z_95 = 1.959963984540054
CURVED_PARAMETERS = 3


def _measured(size_ratio: Any, v_threshold: Any, log_sigma: Any):
    x = np.asarray(size_ratio, dtype=float)
    y = np.asarray(v_threshold, dtype=float)
    sigma = np.asarray(log_sigma, dtype=float)
    keep = np.isfinite(x) & np.isfinite(y) & (y > 0) & np.isfinite(sigma) & (sigma > 0)
    order = np.argsort(x[keep])
    return x[keep][order], y[keep][order], sigma[keep][order]


def local_slopes(size_ratio: Any, v_threshold: Any, log_sigma: Any) -> list[dict[str, float]]:
    """The slope of ln v_th against ln(D/d) between each pair of neighbouring measured sizes.

    Parameters
    ----------
    size_ratio, v_threshold, log_sigma : array, shape (n,)
        D/d [-], v_th [velocity] and the standard error of ln v_th; sizes without a finite
        threshold or error are left out.

    Returns
    -------
    list of dict
        ``from``, ``to`` (D/d), ``slope``, ``stderr`` and the 95 % ``interval`` [low, high].
    """
    x, y, sigma = _measured(size_ratio, v_threshold, log_sigma)
    slopes = []
    for i in range(x.size - 1):
        run = math.log(x[i + 1] / x[i])
        if run <= 0:
            continue
        slope = math.log(y[i + 1] / y[i]) / run
        stderr = math.hypot(sigma[i], sigma[i + 1]) / run
        slopes.append(
            {
                "from": float(x[i]),
                "to": float(x[i + 1]),
                "slope": slope,
                "stderr": stderr,
                "interval": [slope - Z_95 * stderr, slope + Z_95 * stderr],
            }
        )
    return slopes


def curved_fit(size_ratio: Any, v_threshold: Any, log_sigma: Any) -> dict[str, Any]:
    """ln v_th = a + b u + c u^2 (u = ln(x / x_ref)) by weighted least squares, or why not.

    Returns
    -------
    dict
        Without a fit: ``{"reason": str}``. With one: ``curvature`` c and its ``stderr``,
        ``curvature_resolved`` (|c| / stderr > 1.96), ``chi2``, ``dof``, ``p_value``,
        ``x_ref``, and ``exponent_at`` = [{"size_ratio", "exponent", "stderr", "interval"}] at
        the smallest and the largest measured size.
    """
    x, y, sigma = _measured(size_ratio, v_threshold, log_sigma)
    needed = CURVED_PARAMETERS + 2
    if x.size < needed:
        return {
            "reason": f"{x.size} sizes with a measured threshold; a curved law of "
            f"{CURVED_PARAMETERS} parameters needs at least {needed}"
        }
    x_ref = float(np.exp(np.mean(np.log(x))))
    u = np.log(x / x_ref)
    design = np.column_stack([np.ones_like(u), u, u**2])
    weights = 1.0 / sigma**2
    covariance = np.linalg.inv(design.T @ (weights[:, None] * design))
    coefficients = covariance @ (design.T @ (weights * np.log(y)))
    residuals = np.log(y) - design @ coefficients
    chi2 = float(np.sum(weights * residuals**2))
    dof = int(x.size - CURVED_PARAMETERS)
    p_value = float(stats.chi2.sf(chi2, dof))
    if p_value < SIZE_FIT_LEVEL:
        return {
            "reason": f"the data reject the curved law too: chi2/dof = {chi2 / dof:.2f} over "
            f"{dof} (p = {p_value:.2g})",
            "chi2": chi2,
            "dof": dof,
            "p_value": p_value,
        }
    curvature, curvature_err = float(coefficients[2]), float(math.sqrt(covariance[2, 2]))
    exponent_at = []
    for at in (x[0], x[-1]):
        gradient = np.array([0.0, 1.0, 2.0 * math.log(at / x_ref)])
        value = float(gradient @ coefficients)
        err = float(math.sqrt(gradient @ covariance @ gradient))
        exponent_at.append(
            {
                "size_ratio": float(at),
                "exponent": value,
                "stderr": err,
                "interval": [value - Z_95 * err, value + Z_95 * err],
            }
        )
    return {
        "curvature": curvature,
        "stderr": curvature_err,
        "curvature_resolved": bool(abs(curvature) > Z_95 * curvature_err),
        "chi2": chi2,
        "dof": dof,
        "p_value": p_value,
        "x_ref": x_ref,
        "exponent_at": exponent_at,
    }


def size_shape(size_ratio: Any, v_threshold: Any, log_sigma: Any) -> dict[str, Any]:
    """``{"local_slopes": ..., "curved": ...}``: both of the above for one size table."""
    return {
        "local_slopes": local_slopes(size_ratio, v_threshold, log_sigma),
        "curved": curved_fit(size_ratio, v_threshold, log_sigma),
    }


def shape_sentence(shape: dict[str, Any]) -> str:
    """One line: the local slopes and the curved law's end exponents, or why there is none."""
    slopes = ", ".join(
        f"{s['slope']:.2f} +- {s['stderr']:.2f} ({s['from']:.2f}->{s['to']:.2f})"
        for s in shape.get("local_slopes", [])
    )
    parts = [f"local slopes {slopes}"] if slopes else []
    curved = shape.get("curved", {})
    if "exponent_at" in curved:
        ends = "; ".join(
            f"{e['exponent']:.2f} (95 %: {e['interval'][0]:.2f} .. {e['interval'][1]:.2f}) "
            f"at D/d {e['size_ratio']:.2f}"
            for e in curved["exponent_at"]
        )
        bent = "resolved" if curved["curvature_resolved"] else "not resolved"
        parts.append(
            f"curved law (p = {curved['p_value']:.2g}, curvature {curved['curvature']:.2f} +- "
            f"{curved['stderr']:.2f}, {bent}): effective exponent {ends}"
        )
    elif curved.get("reason"):
        parts.append(f"no curved law: {curved['reason']}")
    return "; ".join(parts)
