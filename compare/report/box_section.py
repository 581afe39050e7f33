"""The report section of a box-convergence study (``foam study box``, ``box_convergence.json``).

Each box's threshold and relative velocity at 2 v_th with their 95 % intervals, the step to the
next box in sigmas, and a verdict per step in the project's words (docs/studies/README.md):

- "not converged" when the step moved v_th or (v_LB - v0)/v0 by 1.96 combined sigmas or more;
- "no change resolved at this precision" when the step is within the intervals (the study's
  ``converged``) but one of the two boxes measured a quantity less precisely than the study
  asked for (its 95 % half-width above ``compare.relative_precision``): a wide interval hides
  a change as easily as it shows none;
- "converged at this precision" otherwise.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..schema.core import COMPARE
from . import html
from .figures import png_base64
from .study_cells import (
    UNITS,
    Z_95,
    finite,
    percent,
    study_header,
    threshold_cells,
    velocity_cells,
)
from .study_inputs import StudyInput
from .tables import Table, number

__all__ = ["box_section", "step_verdicts", "study_precision"]

NOT_CONVERGED = "not converged"
UNRESOLVED = "no change resolved at this precision"
CONVERGED = "converged at this precision"


def study_precision(summary: dict[str, Any]) -> float:
    """The relative precision the study asked of each threshold (its scene's, else the default)."""
    value = summary.get("scene", {}).get("compare", {}).get("relative_precision")
    return float(value) if finite(value) else float(COMPARE["relative_precision"].default)


def _box(row: dict[str, Any]) -> str:
    return f"{row['nx']} x {row['ny']}"


def _too_wide(row: dict[str, Any], precision: float) -> list[str]:
    """The quantities of one box measured less precisely than ``precision`` (95 % half-width)."""
    wide = []
    half = row.get("relative_uncertainty")
    if not finite(half) or float(half) > precision:
        shown = f"±{percent(half)} %" if finite(half) else "no interval"
        wide.append(f"v_th {shown} at {_box(row)}")
    value, stderr = row.get("lb_relative_velocity"), row.get("lb_relative_velocity_stderr")
    if finite(value) and finite(stderr) and float(value) != 0.0:
        half = Z_95 * float(stderr) / abs(float(value))
        if half > precision:
            wide.append(f"(v_LB - v0)/v0 ±{percent(half)} % at {_box(row)}")
    return wide


def step_verdicts(rows: list[dict[str, Any]], precision: float) -> list[str]:
    """One verdict per box on its step to the next larger box (the last box has none).

    Parameters
    ----------
    rows : list of dict
        ``box_convergence.json``'s rows, smallest box first.
    precision : float
        The relative 95 % half-width the study asked of a threshold (compare.relative_precision).
    """
    verdicts = []
    for i, row in enumerate(rows):
        if i == len(rows) - 1:
            verdicts.append("largest box: no step beyond it")
            continue
        steps = {
            "v_th": row.get("threshold_step_sigma"),
            "(v_LB - v0)/v0": row.get("velocity_step_sigma"),
        }
        if not row.get("converged"):
            moved = [
                f"{name} moved {float(s):.1f} σ"
                for name, s in steps.items()
                if finite(s) and float(s) >= Z_95
            ]
            unknown = [name for name, s in steps.items() if not finite(s)]
            why = moved + [f"{name}: no step measured (missing at one box)" for name in unknown]
            verdicts.append(f"{NOT_CONVERGED}: " + ("; ".join(why) or "the study says so"))
            continue
        wide = _too_wide(row, precision) + _too_wide(rows[i + 1], precision)
        if wide:
            verdicts.append(
                f"{UNRESOLVED}: the step is within the intervals, but "
                + "; ".join(wide)
                + f": wider than the study's ±{percent(precision)} % (compare.relative_precision)"
            )
        else:
            verdicts.append(
                f"{CONVERGED}: both steps below 1.96 σ, every quantity within "
                f"±{percent(precision)} %"
            )
    return verdicts


def _ladder_sentence(rows: list[dict[str, Any]], verdicts: list[str], claimed: Any) -> str:
    steps = verdicts[:-1]
    # Converged from a box only if every step from it on is: a later jump undoes the claim.
    for i in range(len(steps)):
        if all(v.startswith(CONVERGED) for v in steps[i:]):
            return (
                f"converged at this precision from {_box(rows[i])}: no step from it on changed "
                "v_th or (v_LB - v0)/v0 beyond its interval"
            )
    resolved = [_box(r) for r, v in zip(rows, steps, strict=False) if v.startswith(CONVERGED)]
    if resolved:
        return (
            f"{NOT_CONVERGED}: the step from {resolved[0]} is within its intervals, but a later "
            "step is not converged at this precision"
        )
    if any(v.startswith(UNRESOLVED) for v in verdicts):
        box = f"{claimed[0]} x {claimed[1]}" if claimed else "a box"
        return (
            f"{NOT_CONVERGED}: the study's own smallest converged box ({box}) is a step "
            f"within wide intervals: {UNRESOLVED}, not a converged box"
        )
    return f"{NOT_CONVERGED}: every step moved v_th or (v_LB - v0)/v0 beyond its interval"


def _table(rows: list[dict[str, Any]], verdicts: list[str], units: str) -> Table:
    body = []
    for i, (row, verdict) in enumerate(zip(rows, verdicts, strict=True)):
        steps = (row.get("threshold_step_sigma"), row.get("velocity_step_sigma"))
        step = ", ".join(f"{float(s):.2f}" if finite(s) else "n/a" for s in steps)
        body.append(
            [
                _box(row),
                str(row.get("bubbles", "n/a")),
                number(row.get("reference_pressure"), 4),
                *threshold_cells(row),
                number(row.get("width_ratio"), 3),
                *velocity_cells(
                    row.get("lb_relative_velocity"), row.get("lb_relative_velocity_stderr")
                ),
                str(row.get("runs", "n/a")),
                number(row.get("cpu_seconds"), 4),
                step if i < len(rows) - 1 else "n/a",
                verdict,
            ]
        )
    columns = [
        "box",
        "bubbles",
        "P0 [Pa]",
        f"v_th [{units}]",
        "95 % interval",
        "half-width",
        "width v(p=0.84)/v(p=0.16)",
        "(v_LB - v0)/v0 at 2 v_th",
        "95 % interval",
        "runs",
        "CPU s",
        "step to the next box [σ]: v_th, velocity",
        "verdict",
    ]
    return Table(columns, body)


def _figure(rows: list[dict[str, Any]], units: str) -> str:
    """v_th and (v_LB - v0)/v0 against the box length, 95 % error bars, as base64 PNG."""
    figure = Figure(figsize=(9, 3.6))
    FigureCanvasAgg(figure)
    left, right = figure.subplots(1, 2)
    nx = np.array([float(r["nx"]) for r in rows])
    labels = [_box(r) for r in rows]
    measured = [finite(r.get("v_threshold")) and finite(r.get("interval_low")) for r in rows]
    for x, row, ok in zip(nx, rows, measured, strict=True):
        if ok:
            v = float(row["v_threshold"])
            error = [[v - float(row["interval_low"])], [float(row["interval_high"]) - v]]
            left.errorbar([x], [v], yerr=error, fmt="o", color="k", capsize=3)
        value, stderr = row.get("lb_relative_velocity"), row.get("lb_relative_velocity_stderr")
        if finite(value):
            bar = Z_95 * float(stderr) if finite(stderr) else 0.0
            right.errorbar([x], [float(value)], yerr=[bar], fmt="s", color="tab:blue", capsize=3)
    for axis, label in ((left, f"v_th [{units}] (95 %)"), (right, "(v_LB - v0)/v0 at 2 v_th")):
        axis.set_xticks(nx, labels)
        axis.set_xlabel("box (bubbles)")
        axis.set_ylabel(label)
    figure.tight_layout()
    return png_base64(figure)


def box_section(item: StudyInput, identifier: str, scene_hash: str) -> list[str]:
    """HTML pieces of one box study's section (see the module docstring)."""
    summary = item.summary
    rows = list(summary["rows"])
    model = str(summary["model"])
    units = UNITS.get(model, "model units")
    precision = study_precision(summary)
    verdicts = step_verdicts(rows, precision)
    body = study_header(f"box convergence, {model}: {item.path}", summary, scene_hash)
    body.append(
        html.paragraph(
            _ladder_sentence(rows, verdicts, summary.get("smallest_converged")),
            identifier=f"{identifier}-verdict",
            css_class="agreement",
        )
    )
    body.append(
        html.table(
            f"tab-{identifier}",
            _table(rows, verdicts, units),
            "Threshold (p = 1/2) and relative velocity at 2 v_th per box, with their 95 % "
            "intervals; the step to the next box in combined sigmas (below 1.96: within the "
            f"intervals) and its verdict against the study's precision ±{percent(precision)} %",
        )
    )
    if item.figure is None and rows:
        png = _figure(rows, units)
    else:
        png = item.figure
    if png is None:
        body.append(html.unavailable_figure(f"fig-{identifier}", "no box in the study", ""))
    else:
        body.append(
            html.figure(
                f"fig-{identifier}",
                png,
                f"{model}: v_th (left) and (v_LB - v0)/v0 at 2 v_th (right) against the box, "
                "95 % error bars",
            )
        )
    return body
