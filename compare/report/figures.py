"""The report's matplotlib figures, each built from a :class:`compare.experiments.Comparison`.

Every builder returns a :class:`Drawn` (the figure and notes on the pieces it had to leave out)
or raises :class:`Unavailable` with the reason the page prints in place of the figure. No
simulation happens here: the builders only read DataFrames, fits and example runs.

Axes are model-neutral where the two models share them: lengths in small-bubble sizes sqrt(A)
(each model's ``length_scale``), times in flow lengths t v0 / sqrt(A), velocities over v0.
"""

from __future__ import annotations

import base64
import io
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, NullFormatter

from .. import theory
from .series import lb_t1_times, lb_velocity, predicted_exponents, relative_trajectory

__all__ = [
    "Unavailable",
    "Drawn",
    "MODEL_COLOURS",
    "NO_FIT",
    "probability_figure",
    "new_figure",
    "png_base64",
    "foams_figure",
    "trajectory_figure",
    "velocity_time_figure",
    "reduced_figure",
    "size_figure",
]

MODEL_COLOURS = {"vertex": "#1f4e9c", "potts": "#c0392b"}
NO_FIT = "fewer than 3 migrating points above threshold, or the fit did not converge"
"""Why compare.experiments leaves a fit at None."""


class Unavailable(Exception):
    """A figure (or a piece of one) cannot be drawn; the message is the reason shown."""


@dataclass
class Drawn:
    """A finished figure and the pieces it left out ("potts: no example run")."""

    figure: Figure
    notes: list[str] = field(default_factory=list)


def new_figure(width: float, height: float) -> Figure:
    """A figure on its own Agg canvas [inches].

    Not made through pyplot: the report never touches pyplot's global list of open figures or
    its backend, so writing one from a notebook leaves the notebook's plotting alone, and a
    figure is freed as soon as it is saved and dropped (nothing to close).
    """
    figure = Figure(figsize=(width, height))
    FigureCanvasAgg(figure)
    return figure


def png_base64(figure: Figure, dpi: int = 100) -> str:
    """Encode ``figure`` as base64 PNG text, then clear it."""
    buffer = io.BytesIO()
    # No "Software" text chunk: the page must hold no network address, even encoded.
    figure.savefig(buffer, format="png", dpi=dpi, metadata={"Software": None})
    figure.clear()
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def _colour(model: str) -> str:
    return MODEL_COLOURS.get(model, "#555555")


# --------------------------------------------------------------------------- example runs


@dataclass(frozen=True)
class _Example:
    model: str
    run: Any
    v0: float
    length_scale: float


def _examples(models: Mapping[str, Any], notes: list[str], need_flow: bool) -> list[_Example]:
    """The models' example runs that can be drawn; the others become notes.

    ``need_flow``: the figure divides by v0 and sqrt(A) and needs a time series.
    """
    found = []
    for name, result in models.items():
        run = getattr(result, "example", None)
        if run is None:
            notes.append(f"{name}: not available: no example run")
            continue
        model_run = run.model_run
        v0 = float(run.summary.get("v0", getattr(model_run, "flow_velocity", 0.0)) or 0.0)
        length = float(getattr(model_run, "length_scale", math.nan))
        if need_flow and not (v0 > 0 and length > 0):
            notes.append(f"{name}: not available: example run has v0 = {v0!r}, sqrt(A) = {length}")
            continue
        if need_flow and len(run.trajectory) < 2:
            notes.append(f"{name}: not available: fewer than two trajectory samples")
            continue
        found.append(_Example(name, run, v0, length))
    return found


def _none_left(notes: list[str]) -> Unavailable:
    # the page prints "not available: " once, before the reasons
    reasons = [note.replace(": not available: ", ": ") for note in notes]
    return Unavailable("; ".join(reasons) if reasons else "no model in the comparison")


def foams_figure(models: Mapping[str, Any]) -> Drawn:
    """The example runs' final foams side by side (same distance travelled by the flow)."""
    notes: list[str] = []
    examples = _examples(models, notes, need_flow=False)
    drawable = []
    for example in examples:
        if getattr(example.run.model_run, "draw", None) is None:
            notes.append(f"{example.model}: not available: the model run has no drawing function")
        else:
            drawable.append(example)
    if not drawable:
        raise _none_left(notes)
    figure = new_figure(6.0 * len(drawable), 4.6)
    axes = figure.subplots(1, len(drawable), squeeze=False)
    for ax, example in zip(axes[0], drawable, strict=True):
        example.run.model_run.draw(ax)
        units = example.run.summary.get("units", {}) or {}
        ax.set_title(f"{example.model}: v0 = {example.v0:.3g} {units.get('velocity', '')}")
        ax.set_aspect("equal")
        ax.set_xlabel(f"x [{units.get('length', 'model length')}]")
        ax.set_ylabel(f"y [{units.get('length', 'model length')}]")
    figure.tight_layout()
    return Drawn(figure, notes)


def trajectory_figure(models: Mapping[str, Any]) -> Drawn:
    """LB path relative to the flow, (x - v0 t, y) in bubble sizes, LB T1s as dots."""
    notes: list[str] = []
    examples = _examples(models, notes, need_flow=True)
    if not examples:
        raise _none_left(notes)
    figure = new_figure(8.0, 4.6)
    ax = figure.subplots()
    for example in examples:
        path = relative_trajectory(example.run.trajectory, example.v0, example.length_scale)
        colour = _colour(example.model)
        ax.plot(path["x"], path["y"], color=colour, label=example.model)
        ax.plot(path["x"].iloc[:1], path["y"].iloc[:1], "o", color=colour, mfc="white")
        t1 = lb_t1_times(example.run.t1_events)
        t1 = t1[(t1 >= path["time"].iloc[0]) & (t1 <= path["time"].iloc[-1])]
        if t1.size:
            ax.plot(
                np.interp(t1, path["time"], path["x"]),
                np.interp(t1, path["time"], path["y"]),
                ".",
                color=colour,
                markersize=5,
                label=f"{example.model}: LB T1",
            )
    ax.set_xlabel("(x_LB - v0 t) / sqrt(A)  [bubble sizes, > 0: ahead of the flow]")
    ax.set_ylabel("y_LB / sqrt(A)  [bubble sizes]")
    ax.axvline(0.0, color="0.7", linewidth=0.8)
    ax.legend(loc="best", fontsize=8)
    figure.tight_layout()
    return Drawn(figure, notes)


def velocity_time_figure(models: Mapping[str, Any]) -> Drawn:
    """v_LB / v0 against time in flow lengths, one panel per model, LB T1s marked (Fig vdet)."""
    notes: list[str] = []
    examples = _examples(models, notes, need_flow=True)
    if not examples:
        raise _none_left(notes)
    figure = new_figure(9.0, 2.8 * len(examples))
    axes = figure.subplots(len(examples), 1, squeeze=False)
    for ax, example in zip(axes[:, 0], examples, strict=True):
        trajectory = example.run.trajectory
        time = trajectory["time"].to_numpy(float)
        flow_time = example.v0 / example.length_scale  # flow lengths per model time
        velocity = lb_velocity(time, trajectory["lb_x"].to_numpy(float)) / example.v0
        colour = _colour(example.model)
        window = example.run.summary.get("window")
        if window and all(w is not None and math.isfinite(w) for w in window):
            ax.axvspan(window[0] * flow_time, window[1] * flow_time, color="0.93", zorder=0)
        for moment in lb_t1_times(example.run.t1_events):
            ax.axvline(moment * flow_time, color="0.55", linewidth=0.6, zorder=1)
        ax.axhline(1.0, color="k", linestyle=":", linewidth=0.8)
        ax.plot(time * flow_time, velocity, color=colour, linewidth=1.2, zorder=2)
        ax.set_ylabel("v_LB / v0")
        ax.set_title(
            f"{example.model}: grey lines = LB T1 events, shaded = measurement window",
            fontsize=9,
        )
    axes[-1, 0].set_xlabel("t v0 / sqrt(A)  [flow lengths]")
    figure.tight_layout()
    return Drawn(figure, notes)


# --------------------------------------------------------------------------- laws and sizes


def _migrating_points(curve: pd.DataFrame) -> pd.DataFrame:
    rows = curve[curve["migrating"].astype(bool) & (curve["x"] < 1.0)]
    return rows[np.isfinite(rows["y"].to_numpy(float))]


def fit_threshold_ratio(result: Any, fit: Any) -> float:
    """v_th(fit) / the curve's anchor (the measured threshold): maps the curve's x to the
    fit's x."""
    anchor = getattr(result, "curve_anchor", math.nan)
    if not math.isfinite(anchor):
        anchor = float(result.threshold.v_threshold)
    return float(fit.v_threshold) / float(anchor)


def reduced_figure(models: Mapping[str, Any], size_ratio: float) -> Drawn:
    """(v_LB - v0)/(v0 D/d) against v_th/v0 with eq anal_approx and eq anal_exact (Fig vdev0fit).

    The points' x uses each model's bracketed threshold (the curve's ``x`` column). A fitted law
    c f(v_th,fit / v0) is drawn at the same abscissa, c f(x v_th,fit / v_th), so that the curve
    and the points it was fitted to line up.
    """
    notes: list[str] = []
    figure = new_figure(8.0, 5.0)
    ax = figure.subplots()
    x = np.linspace(1e-3, 1.05, 500)  # to the axis end: a fitted v_th below the bracket ends > 1
    drawn_points = 0
    fitted = {"anal_approx": False, "anal_exact": False}
    for name, result in models.items():
        colour = _colour(name)
        curve = result.curve
        if curve is None or len(curve) == 0 or "x" not in curve:
            notes.append(f"{name}: not available: no velocity curve")
            continue
        points = _migrating_points(curve)
        if len(points) == 0:
            notes.append(f"{name}: not available: no migrating point above threshold")
        else:
            error = points["y_err"].to_numpy(float)
            ax.errorbar(
                points["x"],
                points["y"],
                yerr=np.where(np.isfinite(error), error, 0.0),
                fmt="o",
                color=colour,
                capsize=3,
                label=f"{name} (runs)",
            )
            drawn_points += len(points)
        plug = curve[~curve["migrating"].astype(bool) & (curve["x"] < 1.0)]
        if len(plug):
            # runs above the bracketed threshold that did not migrate: shown, not fitted
            ax.plot(plug["x"], plug["y"], "o", mfc="white", color=colour, label=f"{name} (plug)")
            notes.append(f"{name}: {len(plug)} run(s) above v_th classified plug (open circles)")
        for law, fit, style in (
            ("anal_approx", result.fit_approx, "-"),
            ("anal_exact", result.fit_exact, "-."),
        ):
            if fit is None:
                continue
            fitted[law] = True
            ratio = fit_threshold_ratio(result, fit)
            y = fit.prefactor * np.asarray(fit.reduced_law(np.clip(x * ratio, 0.0, None)))
            ax.plot(x, y, style, color=colour, label=f"{name}: {law} x {fit.prefactor:.3g}")
        if result.fit_approx is None:
            why = (getattr(result, "fit_notes", {}) or {}).get("anal_approx") or NO_FIT
            notes.append(f"{name}: anal_approx fit not available: {why}")
    if drawn_points == 0:
        raise _none_left(notes)
    for law, done in fitted.items():
        if not done:
            notes.append(f"{law}: no fitted prefactor, drawn dashed with prefactor 1")
    if not fitted["anal_approx"]:
        ax.plot(x, theory.relative_velocity_approx(x), "--", color="k", label="anal_approx x 1")
    if not fitted["anal_exact"] and size_ratio > 1.0:
        ax.plot(
            x,
            theory.relative_velocity_exact(x, size_ratio),
            "--",
            color="0.45",
            label=f"anal_exact x 1 (D/d = {size_ratio:.3g})",
        )
    ax.set_xlim(0.0, 1.05)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("v_th / v0")
    ax.set_ylabel("(v_LB - v0) / (v0 D/d)")
    ax.legend(loc="best", fontsize=8)
    figure.tight_layout()
    return Drawn(figure, notes)


def size_figure(models: Mapping[str, Any]) -> Drawn:
    """v_th / v_th(largest LB) against D/d, log-log, fitted and predicted slopes."""
    notes: list[str] = []
    scans = []
    for name, result in models.items():
        sizes = result.sizes
        if sizes is not None and len(sizes):
            unmeasured = sizes[~np.isfinite(sizes["v_threshold"].to_numpy(float))]
            for ratio, why in zip(unmeasured["area_ratio"], unmeasured["note"], strict=True):
                notes.append(f"{name}: LB of {ratio:g} areas: threshold not measured: {why}")
            sizes = sizes[np.isfinite(sizes["v_threshold"].to_numpy(float))]
        if sizes is None or len(sizes) == 0:
            notes.append(f"{name}: not available: no size scan")
        elif sizes["size_ratio"].nunique() < 2:
            notes.append(f"{name}: not available: the size scan has one LB size")
        else:
            scans.append((name, result, sizes.sort_values("size_ratio")))
    if not scans:
        raise _none_left(notes)
    figure = new_figure(8.0, 5.0)
    ax = figure.subplots()
    low = min(float(s["size_ratio"].min()) for _, _, s in scans)
    high = max(float(s["size_ratio"].max()) for _, _, s in scans)
    for name, result, sizes in scans:
        colour = _colour(name)
        ratio = sizes["size_ratio"].to_numpy(float)
        reference = float(sizes["v_threshold"].iloc[-1])  # at the largest LB
        value = sizes["v_threshold"].to_numpy(float) / reference
        error = (
            np.abs(
                np.vstack(
                    [
                        sizes["v_threshold"] - sizes["interval_low"],
                        sizes["interval_high"] - sizes["v_threshold"],
                    ]
                )
            )
            / reference
        )
        ax.errorbar(ratio, value, yerr=error, fmt="o", color=colour, capsize=3, label=name)
        fit = result.size_fit
        if fit is None:
            why = getattr(result, "size_note", "") or "no power-law fit"
            notes.append(f"{name}: exponent not available: {why}")
            continue
        line = np.geomspace(ratio.min(), ratio.max(), 50)
        ax.plot(
            line,
            fit.prefactor * line**fit.exponent / reference,
            color=colour,
            label=f"{name} fit: {fit.exponent:.2f} +- {fit.exponent_stderr:.2f}",
        )
    line = np.geomspace(low, high, 50)
    # L_geo = d dashed, L_geo = D dotted; alpha = 2/3 dark, 0.5 light; experiment dash-dot green
    styles = [("--", "0.25"), (":", "0.25"), ("--", "0.6"), (":", "0.6"), ("-.", "#2e8b57")]
    for (label, exponent), (style, colour) in zip(
        predicted_exponents().items(), styles, strict=True
    ):
        ax.plot(
            line,
            (line / high) ** exponent,
            linestyle=style,
            color=colour,
            linewidth=1.1,
            label=f"{label}: {exponent:.2f}",
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    # a log axis over less than a decade: plain numbers, ticks at the scanned sizes
    ax.set_xticks(sorted({float(r) for _, _, s in scans for r in s["size_ratio"]}))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:.3g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.yaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    ax.yaxis.set_minor_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    ax.set_xlabel("D/d")
    ax.set_ylabel("v_th / v_th(largest LB)")
    ax.legend(loc="best", fontsize=7)
    figure.tight_layout()
    return Drawn(figure, notes)


def probability_figure(models: Mapping[str, Any]) -> Drawn:
    """p(v0): the fraction of runs that migrated at each v0 (binomial error bars), every run
    as a tick at 0 or 1, the fitted probit and the threshold's 95 % interval, one panel per
    model (each in its own units)."""
    notes: list[str] = []
    panels = [(name, result) for name, result in models.items() if result.threshold.runs]
    if not panels:
        raise Unavailable("no threshold runs")
    figure = new_figure(4.6 * len(panels), 3.8)
    axes = np.atleast_1d(figure.subplots(1, len(panels)))
    for ax, (name, result) in zip(axes, panels, strict=True):
        threshold = result.threshold
        colour = _colour(name)
        table = threshold.probability_table()
        v0 = np.array([row["v0"] for row in table])
        runs = np.array([row["runs"] for row in table], dtype=float)
        fraction = np.array([row["fraction"] for row in table])
        # Wilson-free binomial error: sqrt(p (1 - p) / n), floored at 1/(2n) so that 0 and 1
        # still show how many runs they rest on.
        error = np.maximum(np.sqrt(fraction * (1 - fraction) / runs), 0.5 / runs)
        ax.errorbar(v0, fraction, yerr=error, fmt="o", color=colour, capsize=3, label="runs")
        for run in threshold.runs:
            marker = "x" if run.details.get("verdict") == "invalid" else "|"
            ax.plot(run.v0, 1.04 if run.migrating else -0.04, marker, color="0.4", ms=6)
        if threshold.measured:
            line = np.geomspace(v0.min() / 1.1, v0.max() * 1.1, 200)
            ax.plot(line, threshold.fit.probability(line), "-", color=colour, label="probit")
            lo, hi = threshold.interval
            ax.axvspan(lo, hi, color=colour, alpha=0.15, label="95 % interval of v_th")
            ax.axvline(threshold.v_threshold, color=colour, lw=0.8)
        else:
            notes.append(f"{name}: no threshold: {threshold.reason}")
        if threshold.invalid_runs:
            notes.append(f"{name}: {threshold.invalid_runs} invalid run(s) (x), not counted")
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:.3g}"))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xticks(_log_ticks(v0.min(), v0.max()))
        ax.set_ylim(-0.1, 1.1)
        units = (result.units or {}).get("velocity", "")
        ax.set_xlabel(f"v0 [{units}]")
        ax.set_ylabel("fraction migrating")
        ax.set_title(name)
        ax.legend(loc="best", fontsize=7)
    figure.tight_layout()
    return Drawn(figure, notes)


def _log_ticks(low: float, high: float) -> list[float]:
    """At most 5 round ticks between ``low`` and ``high`` on a log axis."""
    ticks = np.geomspace(low, high, 5)
    return [float(f"{tick:.2g}") for tick in ticks]
