"""The size study: the threshold against LB size in boxes scaled with the LB (issue 10, item 1).

The paper's open question (section par_seuil): eq vth predicts v_th ~ (D/d)^p with p between
-1.5 and -4 depending on L_geo (d or D) and on the friction exponent alpha
(:func:`compare.theory.predicted_size_exponents`); the experiment gives -3.7. A scan at fixed
box mixes the LB size with the box effects (a large LB in a small box feels the driven line L;
docs/studies/README.md), so here the box grows with the LB: ``nx`` is chosen so that the box is
``K`` LB diameters long (K = ``box_per_diameter``, by default the scene's own), ``ny`` keeps the
scene's aspect ratio (even, for the honeycomb), the LB keeps its fractional position and
``P0`` scales with the box length as in :func:`compare.studies.box_convergence`.

At each size: the threshold (:func:`compare.experiments.model_threshold`, the
``measure_threshold`` protocol with its 95 % interval) and the LB relative velocity at 2 v_th
(:func:`compare.studies.threshold_and_velocity`). The exponent is a weighted least-squares fit
in log-log (:func:`fit_size_exponent`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from . import theory
from .experiments import (
    MIN_SIZE_SPAN_FOR_EXPONENT,
    MIN_SIZES_FOR_EXPONENT,
    SIZE_FIT_LEVEL,
    SweepOptions,
    rejected_power_law,
)
from .fitting import fit_power_law
from .foam.hexagonal import hexagonal_box
from .scene import Scene, SceneError
from .studies import _boxed, _steps, threshold_and_velocity

__all__ = [
    "SizeExponent",
    "SizeStudy",
    "fit_size_exponent",
    "parse_area_ratios",
    "set_against_predictions",
    "scaled_box",
    "scene_box_per_diameter",
    "size_study",
    "sized_scene",
]

Z_95 = 1.959963984540054
# The acceptance of issue 10: at least 6 sizes spanning at least 5x in D/d.
ACCEPTANCE_SIZES = 6
ACCEPTANCE_SPAN = 5.0
# Below this goodness-of-fit p-value the thresholds scatter beyond their own intervals.
GOODNESS_OF_FIT_LEVEL = SIZE_FIT_LEVEL
# A box shorter than this many LB diameters puts the LB against its own periodic image.
MIN_BOX_PER_DIAMETER = 1.5


def parse_area_ratios(text: str, minimum: int = 2) -> list[float]:
    """``"4,7,12"`` -> [4.0, 7.0, 12.0], increasing and > 1; a clear error otherwise.

    ``minimum`` is the fewest values allowed: 2 for a study on its own, 1 when it extends a
    written study (``--extend``), which brings the other sizes.
    """
    values = []
    for item in str(text).split(","):
        try:
            value = float(item)
        except ValueError:
            raise SceneError(
                f"--area-ratios item {item.strip()!r} is not allowed: expected a number > 1"
            ) from None
        if not math.isfinite(value) or value <= 1.0:
            raise SceneError(f"--area-ratios item {item.strip()!r} is not allowed: expected > 1")
        values.append(value)
    if len(values) < minimum or any(b <= a for a, b in zip(values, values[1:], strict=False)):
        raise SceneError(
            f"--area-ratios = {text!r} is not allowed: expected at least {minimum} increasing "
            "value(s)"
        )
    return values


def _lb_diameter(area_ratio: float) -> float:
    """D in units of sqrt(A) (:func:`compare.theory.bubble_sizes`)."""
    return theory.bubble_sizes(1.0, area_ratio).lb_size


def scene_box_per_diameter(scene: Scene) -> float:
    """The scene's own box length in LB diameters, Lx / D [-]."""
    length = float(hexagonal_box(scene["foam.nx"], scene["foam.ny"])[0])
    return length / _lb_diameter(scene["large_bubble.area_ratio"])


def scaled_box(scene: Scene, area_ratio: float, box_per_diameter: float) -> tuple[int, int]:
    """(nx, ny) of the box K LB diameters long with the scene's aspect ratio.

    Parameters
    ----------
    scene : Scene
        Gives the aspect ratio ny / nx and the foam kind (a honeycomb needs an even ny).
    area_ratio : float
        The LB's area in small-bubble areas, > 1.
    box_per_diameter : float
        K = Lx / D, >= ``MIN_BOX_PER_DIAMETER``.
    """
    if not box_per_diameter >= MIN_BOX_PER_DIAMETER:
        raise SceneError(
            f"--box-per-diameter = {box_per_diameter!r} is not allowed: expected >= "
            f"{MIN_BOX_PER_DIAMETER} (a shorter box puts the LB against its periodic image)"
        )
    spacing = float(hexagonal_box(1, 2)[0])  # centre spacing along x [sqrt(A)]
    nx = max(2, round(box_per_diameter * _lb_diameter(area_ratio) / spacing))
    rows = nx * scene["foam.ny"] / scene["foam.nx"]
    ny = max(2, 2 * round(rows / 2)) if scene["foam.kind"] == "hexagonal" else max(2, round(rows))
    if area_ratio >= 0.5 * nx * ny:
        raise SceneError(
            f"large_bubble.area_ratio = {area_ratio!r} is not allowed in a {nx} x {ny} box: the "
            "LB would take half the foam; raise --box-per-diameter"
        )
    return nx, ny


@dataclass
class SizeExponent:
    """The exponent p of v_th = A (D/d)^p with its 95 % interval.

    Attributes
    ----------
    exponent, stderr : float
        p and its standard error (scaled by sqrt(chi2 / dof) when the fit is rejected).
    interval : tuple of float
        95 % interval of p: +-1.96 stderr, or +-t(dof) stderr when scaled.
    prefactor : float
        A [velocity].
    chi2, dof, p_value : float, int, float
        Goodness of fit of the weighted fit (errors: the thresholds' log-intervals).
    scaled : bool
        Always False: a fit the data reject (p_value < 0.05) is refused, not widened.
    sizes : int
    span : float
        max / min of D/d over the fitted sizes.
    meets_acceptance : bool
        At least 6 sizes spanning at least 5x (issue 10).
    note : str
    """

    exponent: float
    stderr: float
    interval: tuple[float, float]
    prefactor: float
    chi2: float
    dof: int
    p_value: float
    scaled: bool
    sizes: int
    span: float
    meets_acceptance: bool
    note: str = ""

    def against(self, value: float) -> dict[str, Any]:
        """A predicted exponent set against this one: the difference in sigmas, inside?"""
        return {
            "predicted": value,
            "sigmas": (self.exponent - value) / self.stderr if self.stderr > 0 else math.inf,
            "inside_95": bool(self.interval[0] <= value <= self.interval[1]),
        }

    def to_dict(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        out["interval"] = list(self.interval)
        return out


def fit_size_exponent(
    size_ratio: Any, v_threshold: Any, log_sigma: Any
) -> tuple[SizeExponent | None, str]:
    """Fit ln v_th = ln A + p ln(D/d) by weighted least squares, or say why not.

    Parameters
    ----------
    size_ratio, v_threshold, log_sigma : array, shape (n,)
        D/d [-], v_th [velocity] and the standard error of ln v_th (the 95 % log-interval's
        half-width / 1.96); sizes with a NaN threshold or error are left out.

    Returns
    -------
    fit : SizeExponent or None
        None with fewer than ``MIN_SIZES_FOR_EXPONENT`` thresholds, a span under
        ``MIN_SIZE_SPAN_FOR_EXPONENT`` in D/d (through a few nearby sizes the exponent is
        noise with error bars), or when the thresholds reject the power law (goodness of fit
        p < ``GOODNESS_OF_FIT_LEVEL``).
    reason : str
        Why there is no fit (empty when there is one).
    """
    x = np.asarray(size_ratio, dtype=float)
    y = np.asarray(v_threshold, dtype=float)
    sigma = np.asarray(log_sigma, dtype=float)
    keep = np.isfinite(x) & np.isfinite(y) & (y > 0) & np.isfinite(sigma) & (sigma > 0)
    x, y, sigma = x[keep], y[keep], sigma[keep]
    if x.size < MIN_SIZES_FOR_EXPONENT:
        return None, (
            f"{x.size} LB size(s) with a measured threshold; an exponent needs at least "
            f"{MIN_SIZES_FOR_EXPONENT}"
        )
    span = float(x.max() / x.min())
    if span < MIN_SIZE_SPAN_FOR_EXPONENT:
        return None, (
            f"the measured sizes span {span:.2f}x in D/d; an exponent needs at least "
            f"{MIN_SIZE_SPAN_FOR_EXPONENT:g}x"
        )
    fit = fit_power_law(x, y, sigma)
    p_value = float(stats.chi2.sf(fit.chi2, fit.dof))
    # No interval from a model the data reject: a widened (Birge) interval would still be a
    # power law's (docs/physics-findings.md item 23).
    refused = rejected_power_law(fit, x.size, span)
    if refused:
        return None, refused
    stderr, quantile, note = fit.exponent_stderr, Z_95, ""
    scaled = False
    meets = x.size >= ACCEPTANCE_SIZES and span >= ACCEPTANCE_SPAN
    return (
        SizeExponent(
            exponent=fit.exponent,
            stderr=stderr,
            interval=(fit.exponent - quantile * stderr, fit.exponent + quantile * stderr),
            prefactor=fit.prefactor,
            chi2=fit.chi2,
            dof=fit.dof,
            p_value=p_value,
            scaled=scaled,
            sizes=int(x.size),
            span=span,
            meets_acceptance=meets,
            note=note,
        ),
        "",
    )


def friction_alpha(scene: Scene, model: str) -> float:
    """alpha of ``eta(v) v ~ v^alpha`` for this model on this scene [-]."""
    if model == "vertex" and scene.has("effects.friction"):
        return float(scene["effects.friction.exponent"])
    return theory.LINEAR_FRICTION_EXPONENT


def experiment_velocity(scene: Scene, area_ratio: float) -> float:
    """v_th of the experiment, Ca_th = 68 (h/D)^3.7, at the scene's h, gamma, eta_w [m/s]."""
    sizes = theory.bubble_sizes(scene["foam.bubble_area"], area_ratio * scene["foam.bubble_area"])
    ca = float(theory.experimental_threshold_capillary_number(scene["foam.gap"], sizes.lb_size))
    return (
        ca * scene["effects.tension.surface_tension"] / scene["effects.friction.liquid_viscosity"]
    )


@dataclass
class SizeStudy:
    """The size study's table, its exponent and what it is set against.

    Attributes
    ----------
    table : DataFrame
        One row per LB size: ``area_ratio``, ``size_ratio`` (D/d), ``nx``, ``ny``,
        ``bubbles``, ``reference_pressure``, the columns of
        :func:`compare.studies.threshold_and_velocity`, ``log_sigma`` and, for the vertex
        model, ``v_experiment`` (Ca_th = 68 (h/D)^3.7 at the scene's h and D, in m/s) and
        ``over_experiment`` (v_th / v_experiment).
    fit : SizeExponent or None
    reason : str
        Why there is no exponent (empty when there is one).
    predictions : dict
        Name -> {"predicted", "sigmas", "inside_95"} for eq vth (L_geo = d, D) at this
        model's alpha, and the experiment's -3.7 (only ``predicted`` without a fit).
    alpha : float
    box_per_diameter : float
    extended : list of dict
        With ``--extend`` (:mod:`compare.size_extend`): one entry per written study whose rows
        joined this one (folder, command, scene hash, CPU seconds, sizes read and kept).
    repeats : list of dict
        With ``--extend``: each LB size measured in more than one part, the two set against
        each other (:func:`compare.size_extend.compare_repeat`).
    cpu_parts : list of dict
        With ``--extend``: where ``cpu_seconds`` comes from, one entry per part.
    box_checks : list of dict
        With ``check_box``: the smallest and the largest LB again in a box ``check_box`` times
        longer, and the changes of v_th and of the relative velocity in sigmas of the combined
        errors (below 1.96: the box is converged at this precision), as in ``foam study box``.
    cpu_seconds, wall_seconds : float
    """

    table: pd.DataFrame
    fit: SizeExponent | None
    reason: str
    alpha: float
    box_per_diameter: float
    predictions: dict[str, dict[str, Any]] = field(default_factory=dict)
    box_checks: list[dict[str, Any]] = field(default_factory=list)
    cpu_seconds: float = 0.0
    wall_seconds: float = 0.0
    extended: list[dict[str, Any]] = field(default_factory=list)
    repeats: list[dict[str, Any]] = field(default_factory=list)
    cpu_parts: list[dict[str, Any]] = field(default_factory=list)

    def shape(self) -> dict[str, Any]:
        """Local slopes and the curved law (:func:`compare.size_slopes.size_shape`)."""
        from .size_slopes import size_shape

        return size_shape(
            self.table["size_ratio"], self.table["v_threshold"], self.table["log_sigma"]
        )

    def to_dict(self) -> dict[str, Any]:
        # A study that extends none has the JSON it always had.
        extension = (
            {"extended": self.extended, "repeats": self.repeats, "cpu_parts": self.cpu_parts}
            if self.extended
            else {}
        )
        return {
            **extension,
            "alpha": self.alpha,
            "box_per_diameter": self.box_per_diameter,
            "fit": self.fit.to_dict() if self.fit else None,
            "reason": self.reason,
            "predictions": self.predictions,
            "box_checks": self.box_checks,
            "shape": self.shape(),
            "cpu_seconds": self.cpu_seconds,
            "wall_seconds": self.wall_seconds,
            "rows": self.table.replace({np.nan: None}).to_dict(orient="records"),
        }


def set_against_predictions(fit: SizeExponent | None, alpha: float) -> dict[str, dict[str, Any]]:
    """eq vth's exponents (L_geo = d, D) at ``alpha`` and the experiment's, against ``fit``.

    Returns
    -------
    dict
        Name -> ``SizeExponent.against`` (only ``predicted`` without a fit).
    """
    predicted = {
        f"eq vth, {name}, alpha = {alpha:.3g}": value
        for name, value in theory.predicted_size_exponents(alpha).items()
    }
    predicted["experiment, Ca_th = 68 (h/D)^3.7"] = -theory.EXPERIMENTAL_THRESHOLD_EXPONENT
    return {
        name: fit.against(value) if fit else {"predicted": value}
        for name, value in predicted.items()
    }


def sized_scene(
    scene: Scene, area_ratio: float, box_per_diameter: float, scale_pressure: bool = True
) -> Scene:
    """The scene with an LB of ``area_ratio`` in its scaled box (P0 scaled with Lx)."""
    nx, ny = scaled_box(scene, area_ratio, box_per_diameter)
    boxed = _boxed(scene, nx, ny, scale_pressure)
    return boxed.with_overrides([f"large_bubble.area_ratio={float(area_ratio)!r}"])


def size_study(
    scene: Scene,
    model: str,
    area_ratios: list[float],
    options: SweepOptions,
    box_per_diameter: float | None = None,
    scale_pressure: bool = True,
    check_box: float | None = None,
) -> SizeStudy:
    """Threshold and relative velocity at 2 v_th against LB size (see the module docstring).

    Parameters
    ----------
    scene : Scene
        The scene with its own LB and box (sets K when ``box_per_diameter`` is None).
    model : {"vertex", "potts"}
    area_ratios : list of float
        LB areas in small-bubble areas, increasing.
    options : SweepOptions
    box_per_diameter : float, optional
        K = Lx / D; default: the scene's own.
    scale_pressure : bool
        Scale P0 with nx / scene's nx.
    check_box : float, optional
        Also measure the smallest and largest LB in boxes this factor longer (> 1).
    """
    start = time.perf_counter()
    k = scene_box_per_diameter(scene) if box_per_diameter is None else float(box_per_diameter)
    scenes = [sized_scene(scene, r, k, scale_pressure) for r in area_ratios]  # errors first
    physical = model == "vertex" and scene.has("effects.friction") and scene.has("effects.tension")
    rows = []
    for ratio, sized in zip(area_ratios, scenes, strict=True):
        row: dict[str, Any] = {
            "area_ratio": ratio,
            "size_ratio": theory.bubble_sizes(1.0, ratio).ratio,
            "nx": sized["foam.nx"],
            "ny": sized["foam.ny"],
            "bubbles": sized["foam.nx"] * sized["foam.ny"],
            "reference_pressure": sized["effects.pressure.reference_pressure"]
            if sized.has("effects.pressure")
            else math.nan,
            **threshold_and_velocity(sized, model, options),
        }
        low, high = row["interval_low"], row["interval_high"]
        row["log_sigma"] = math.log(high / low) / (2 * Z_95) if high > low > 0 else math.nan
        if physical:
            row["v_experiment"] = experiment_velocity(sized, ratio)
            row["over_experiment"] = row["v_threshold"] / row["v_experiment"]
        rows.append(row)
    table = pd.DataFrame(rows)
    fit, reason = fit_size_exponent(table["size_ratio"], table["v_threshold"], table["log_sigma"])
    alpha = friction_alpha(scene, model)
    predictions = set_against_predictions(fit, alpha)
    checks = []
    if check_box is not None:
        for i in sorted({0, len(area_ratios) - 1}):
            longer = sized_scene(scene, area_ratios[i], k * check_box, scale_pressure)
            checks.append(_box_check(table.iloc[i], longer, model, options))
    return SizeStudy(
        box_checks=checks,
        table=table,
        fit=fit,
        reason=reason,
        alpha=alpha,
        box_per_diameter=k,
        predictions=predictions,
        cpu_seconds=float(table["cpu_seconds"].sum()) + sum(c["cpu_seconds"] for c in checks),
        wall_seconds=time.perf_counter() - start,
    )


def _box_check(row: pd.Series, longer: Scene, model: str, options: SweepOptions) -> dict[str, Any]:
    """One LB in its study box and in a longer one: the step in sigmas (studies._steps)."""
    measured = threshold_and_velocity(longer, model, options)
    pair = pd.DataFrame([row[list(measured)].to_dict(), measured])
    step = _steps(pair).iloc[0]
    return {
        "area_ratio": float(row["area_ratio"]),
        "boxes": [[int(row["nx"]), int(row["ny"])], [longer["foam.nx"], longer["foam.ny"]]],
        "v_threshold": [float(row["v_threshold"]), measured["v_threshold"]],
        "lb_relative_velocity": [
            float(row["lb_relative_velocity"]),
            measured["lb_relative_velocity"],
        ],
        "threshold_step_sigma": float(step["threshold_step_sigma"]),
        "velocity_step_sigma": float(step["velocity_step_sigma"]),
        "converged": bool(step["converged"]),
        "cpu_seconds": measured["cpu_seconds"],
    }
