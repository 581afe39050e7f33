"""The report's tables and its agreement numbers, as plain strings ready for HTML.

A model that lacks a piece (no fit, one LB size) keeps its row, with "not available: <reason>"
in the cells that would hold the missing numbers, so that no cell is ever empty.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .figures import NO_FIT, Unavailable, fit_threshold_ratio
from .series import predicted_exponents

__all__ = [
    "Table",
    "PAPER_PREFACTORS",
    "Agreement",
    "agreement",
    "number",
    "plus_minus",
    "thresholds_table",
    "fits_table",
    "exponents_table",
    "cost_table",
    "agreement_sentences",
    "size_agreement_sentence",
]

PAPER_PREFACTORS = {"anal_approx": 0.2, "anal_exact": 0.25}
"""Prefactors the paper fitted at D/d = 3 (Fig vdev0fit)."""
AGREEMENT_SIGMAS = 2.0


@dataclass(frozen=True)
class Table:
    """Column headers and rows of strings."""

    columns: list[str]
    rows: list[list[str]]


def number(value: Any, digits: int = 3) -> str:
    """``value`` to ``digits`` significant figures; "n/a" for None or NaN."""
    if value is None:
        return "n/a"
    value = float(value)
    return f"{value:.{digits}g}" if math.isfinite(value) else "n/a"


def plus_minus(value: float, error: float) -> str:
    """``value ± error``, the error to 2 significant figures and the value to the same decimal."""
    value, error = float(value), float(error)
    if not (math.isfinite(error) and error > 0):
        return f"{number(value, 4)} ± {number(error, 2)}"
    decimals = max(0, 1 - math.floor(math.log10(error)))
    return f"{value:.{decimals}f} ± {error:.{decimals}f}"


def _interval(threshold: Any) -> str:
    lo, hi = threshold.interval
    return f"[{number(lo, 4)}, {number(hi, 4)}]"


def thresholds_table(models: Mapping[str, Any]) -> Table:
    """Measured threshold of each model: p(v0) = 1/2 with its 95 % interval, the transition's
    width, the goodness of the probit, and the runs' own bracket beside them."""
    rows = []
    for name, result in models.items():
        threshold = result.threshold
        fit = threshold.fit
        low, high = threshold.bracket
        if threshold.measured:
            value = number(threshold.v_threshold, 4)
            half = f"± {_percent(threshold.relative_uncertainty)} %"
        else:
            value = f"not measured: {threshold.reason}"
            half = "n/a"
        if math.isfinite(fit.log_width):
            width = (
                f"≤ {number(math.exp(2 * fit.log_width_upper), 3)} (step)"
                if fit.separated
                else f"{number(fit.width_ratio, 3)} (≤ {number(math.exp(2 * fit.log_width_upper))})"
            )
        else:
            width = "n/a"
        goodness = (
            f"p = {number(fit.p_value, 2)} ({fit.dof} dof)" if math.isfinite(fit.p_value) else "n/a"
        )
        flags = [] if threshold.converged else ["precision not reached"]
        flags += [f"{threshold.invalid_runs} invalid"] if threshold.invalid_runs else []
        flags += [f"{threshold.pinned_runs} pinned"] if threshold.pinned_runs else []
        rows.append(
            [
                name,
                value,
                _interval(threshold) if threshold.measured else "n/a",
                half,
                width,
                goodness,
                f"[{number(low, 4)}, {number(high, 4)}]",
                str((result.units or {}).get("velocity", "model units")),
                str(len(threshold.runs)),
                ", ".join(flags) or "converged",
            ]
        )
    columns = [
        "model",
        "v_th (p = 1/2)",
        "95 % interval",
        "half-width",
        "width v(p=0.84)/v(p=0.16)",
        "goodness of fit",
        "runs' bracket (none / all migrate)",
        "units",
        "runs",
        "search",
    ]
    return Table(columns, rows)


RESIDUAL_CRITERION = 0.2
"""Issue 4, acceptance 4: residuals of the anal_approx fit below 20 % of the mean."""


def _residual(fraction: float) -> str:
    verdict = "<" if fraction < RESIDUAL_CRITERION else ">="
    return f"{100.0 * fraction:.3g} % ({verdict} {100 * RESIDUAL_CRITERION:g} %)"


def fits_table(models: Mapping[str, Any]) -> Table:
    """Fits of the velocity curve to eq anal_approx (both models) and eq anal_exact (vertex)."""
    rows = []
    for name, result in models.items():
        laws = [("anal_approx", result.fit_approx)]
        if result.fit_exact is not None or name == "vertex":
            laws.append(("anal_exact", result.fit_exact))
        for law, fit in laws:
            paper = number(PAPER_PREFACTORS[law], 2)
            measured = _interval(result.threshold) if result.threshold.measured else "n/a"
            if fit is None:
                why = (getattr(result, "fit_notes", {}) or {}).get(law) or NO_FIT
                missing = f"not available: {why}"
                rows.append([name, law, missing, measured, "n/a", "n/a", "n/a", "n/a", paper])
                continue
            rows.append(
                [
                    name,
                    law,
                    plus_minus(fit.v_threshold, fit.v_threshold_stderr),
                    measured,
                    plus_minus(fit.prefactor, fit.prefactor_stderr),
                    _residual(fit.max_residual_fraction),
                    number(fit.reduced_chi2),
                    str(fit.dof),
                    paper,
                ]
            )
    columns = [
        "model",
        "law",
        "fitted v_th",
        "measured v_th (95 %)",
        "prefactor",
        "max |residual| / mean",
        "chi2 / dof",
        "dof",
        "paper's prefactor (D/d = 3)",
    ]
    return Table(columns, rows)


def exponents_table(models: Mapping[str, Any]) -> Table:
    """Fitted exponent of v_th against D/d, and its distance to each prediction in sigmas."""
    predictions = predicted_exponents()
    rows = []
    for name, result in models.items():
        sizes = result.sizes
        if sizes is not None:
            sizes = sizes[sizes["v_threshold"].notna()]
        count = 0 if sizes is None else int(sizes["size_ratio"].nunique())
        fit = result.size_fit
        if fit is None:
            why = getattr(result, "size_note", "") or f"{count} LB size{'s' if count != 1 else ''}"
            reason = f"not available: {why}"
            rows.append([name, str(count), reason] + [number(p) for p in predictions.values()])
            continue
        span = f"{number(sizes['size_ratio'].min())} to {number(sizes['size_ratio'].max())}"
        cells = [name, f"{count} ({span})", plus_minus(fit.exponent, fit.exponent_stderr)]
        for predicted in predictions.values():
            if fit.exponent_stderr > 0:
                sigmas = (fit.exponent - predicted) / fit.exponent_stderr
                cells.append(f"{number(predicted)} ({sigmas:+.1f} σ)")
            else:
                cells.append(f"{number(predicted)} (exponent error 0)")
        rows.append(cells)
    columns = ["model", "LB sizes (D/d)", "exponent"] + [f"{label}" for label in predictions]
    return Table(columns, rows)


def cost_table(models: Mapping[str, Any], wall_seconds: float) -> Table:
    """Runs and seconds spent, per model and in total."""
    rows = []
    for name, result in models.items():
        wall = getattr(result, "wall_seconds", None)
        rows.append(
            [
                name,
                str(result.n_runs),
                number(result.cpu_seconds),
                number(wall) if wall is not None else "not recorded per model",
            ]
        )
    runs = sum(int(result.n_runs) for result in models.values())
    cpu = sum(float(result.cpu_seconds) for result in models.values())
    rows.append(["total", str(runs), number(cpu), number(wall_seconds)])
    return Table(["model", "runs", "CPU seconds", "wall seconds"], rows)


@dataclass(frozen=True)
class Agreement:
    """How well the Potts velocity curve agrees with the vertex model's.

    Attributes
    ----------
    prefactor_ratio, prefactor_ratio_stderr : float
        c_potts / c_vertex of eq anal_approx, and its standard error (independent fits).
    points : int
        Potts points above threshold with a finite, positive error bar.
    within_own_law : int
        Those within 2 sigma of the Potts fit, c_potts f(v_th,fit / v0): the shape collapses.
    within_vertex_law : int
        Those within 2 sigma of c_vertex f(v_th,fit / v0): the vertex law with its prefactor,
        each model keeping its own threshold (thresholds are in different units).
    """

    prefactor_ratio: float
    prefactor_ratio_stderr: float
    points: int
    within_own_law: int
    within_vertex_law: int


def agreement(models: Mapping[str, Any]) -> Agreement:
    """The agreement paragraph's numbers; :class:`Unavailable` (raised) says what is missing."""
    for name in ("vertex", "potts"):
        if name not in models:
            raise Unavailable(f"{name} was not run")
        if models[name].fit_approx is None:
            raise Unavailable(f"{name} has no anal_approx fit")
    vertex, potts = models["vertex"].fit_approx, models["potts"].fit_approx
    ratio = potts.prefactor / vertex.prefactor
    ratio_stderr = abs(ratio) * math.hypot(
        potts.prefactor_stderr / potts.prefactor, vertex.prefactor_stderr / vertex.prefactor
    )
    curve = models["potts"].curve
    points = curve[curve["migrating"].astype(bool) & (curve["x"] < 1.0)]
    sigma = points["y_err"].to_numpy(float)
    usable = np.isfinite(sigma) & (sigma > 0) & np.isfinite(points["y"].to_numpy(float))
    x = points["x"].to_numpy(float)[usable] * fit_threshold_ratio(models["potts"], potts)
    y, sigma = points["y"].to_numpy(float)[usable], sigma[usable]
    shape = np.asarray(potts.reduced_law(x))

    def within(prefactor: float) -> int:
        return int(np.sum(np.abs(y - prefactor * shape) <= AGREEMENT_SIGMAS * sigma))

    return Agreement(
        prefactor_ratio=float(ratio),
        prefactor_ratio_stderr=float(ratio_stderr),
        points=int(usable.sum()),
        within_own_law=within(potts.prefactor),
        within_vertex_law=within(vertex.prefactor),
    )


def agreement_sentences(models: Mapping[str, Any]) -> str:
    """The agreement paragraph, numbers included, or "not available: <reason>"."""
    try:
        found = agreement(models)
    except Unavailable as missing:
        return f"Agreement of the two models not available: {missing}."
    vertex, potts = models["vertex"].fit_approx, models["potts"].fit_approx
    text = (
        "Reduced prefactors of eq anal_approx: vertex "
        f"{plus_minus(vertex.prefactor, vertex.prefactor_stderr)}, Potts "
        f"{plus_minus(potts.prefactor, potts.prefactor_stderr)}; ratio Potts / vertex = "
        f"{found.prefactor_ratio:.2f} ± {found.prefactor_ratio_stderr:.2f}"
    )
    if found.prefactor_ratio_stderr > 0:
        sigmas = abs(found.prefactor_ratio - 1.0) / found.prefactor_ratio_stderr
        text += f" ({sigmas:.1f} σ from 1)"
    text += ". "
    if found.points == 0:
        return text + "No Potts point above threshold has an error bar to test the collapse with."
    share = 100.0 / found.points
    return text + (
        f"Potts points within {AGREEMENT_SIGMAS:g} σ of their own fitted law: "
        f"{found.within_own_law} of {found.points} ({share * found.within_own_law:.0f} %); "
        f"within {AGREEMENT_SIGMAS:g} σ of the vertex law (vertex prefactor, each model's own "
        f"threshold): {found.within_vertex_law} of {found.points} "
        f"({share * found.within_vertex_law:.0f} %)."
    )


def size_agreement_sentence(models: Mapping[str, Any]) -> str:
    """The fitted size exponents of the two models and their distance in sigmas."""
    for name in ("vertex", "potts"):
        if name not in models:
            return f"Size exponents of the two models: not available: {name} was not run."
        if models[name].size_fit is None:
            why = getattr(models[name], "size_note", "") or "no size fit"
            return f"Size exponents of the two models: not available: {name}: {why}."
    vertex, potts = models["vertex"].size_fit, models["potts"].size_fit
    spread = math.hypot(vertex.exponent_stderr, potts.exponent_stderr)
    text = (
        f"Size exponents: vertex {plus_minus(vertex.exponent, vertex.exponent_stderr)}, Potts "
        f"{plus_minus(potts.exponent, potts.exponent_stderr)}"
    )
    if spread > 0:
        text += f"; difference {abs(vertex.exponent - potts.exponent) / spread:.1f} σ"
    return text + "."


def _percent(fraction: float) -> str:
    """A relative uncertainty in per cent: 2 significant figures, never in e-notation."""
    value = 100.0 * fraction
    return f"{value:.0f}" if value >= 10 else f"{value:.2g}"
