"""The report section of a size study (``foam study size``, ``size_scan.json``).

Each LB size's threshold and relative velocity with their 95 % intervals, then the exponent of
v_th against D/d, or the reason it was refused. The refusal rules of
:func:`compare.size_study.fit_size_exponent` are checked again on the rows (at least 4 measured
sizes: the power law's 2 parameters + 2; a span of at least 3x in D/d), so a JSON that carries a
fit the rules do not allow still shows the reason, never the number. A study that extends
written ones (``foam study size --extend``) also lists its parts with their commands and CPU
seconds, each row's source, and every LB size measured twice with the verdict of the repeat.
"""

from __future__ import annotations

from typing import Any

from ..size_slopes import shape_sentence, size_shape
from . import html
from .box_section import NOT_CONVERGED, UNRESOLVED, study_precision
from .study_cells import finite, percent, study_header, threshold_cells, velocity_cells
from .study_inputs import StudyInput
from .tables import Table, number

__all__ = ["size_section", "refusal", "MIN_SIZES_FOR_EXPONENT", "MIN_SIZE_SPAN_FOR_EXPONENT"]

# The rules of compare.experiments (a test checks that they are the same numbers).
MIN_SIZES_FOR_EXPONENT = 4
MIN_SIZE_SPAN_FOR_EXPONENT = 3.0


def refusal(rows: list[dict[str, Any]]) -> str:
    """Why the rows allow no exponent ("" when they allow one), in the study's own words."""
    sizes = [
        float(r["size_ratio"])
        for r in rows
        if finite(r.get("size_ratio"))
        and finite(r.get("v_threshold"))
        and float(r["v_threshold"]) > 0
        and finite(r.get("log_sigma"))
        and float(r["log_sigma"]) > 0
    ]
    if len(sizes) < MIN_SIZES_FOR_EXPONENT:
        return (
            f"{len(sizes)} LB size(s) with a measured threshold; an exponent needs at least "
            f"{MIN_SIZES_FOR_EXPONENT}"
        )
    span = max(sizes) / min(sizes)
    if span < MIN_SIZE_SPAN_FOR_EXPONENT:
        return (
            f"the measured sizes span {span:.2f}x in D/d; an exponent needs at least "
            f"{MIN_SIZE_SPAN_FOR_EXPONENT:g}x"
        )
    return ""


def _exponent_sentence(summary: dict[str, Any]) -> str:
    fit, reason = summary.get("fit"), summary.get("reason") or ""
    checked = refusal(summary["rows"])
    if fit is None or checked:
        why = reason or checked or "the study wrote no fit"
        if fit is not None:
            why = f"{checked} (the JSON holds a fit; the report refuses it)"
        rows = summary["rows"]
        shape = shape_sentence(
            size_shape(
                [r.get("size_ratio") for r in rows],
                [r.get("v_threshold") for r in rows],
                [r.get("log_sigma") for r in rows],
            )
        )
        return f"no exponent: {why}" + (f"; {shape}" if shape else "")
    low, high = fit["interval"]
    text = (
        f"v_th ~ (D/d)^p, p = {number(fit['exponent'], 3)} (95 %: {number(low, 3)} .. "
        f"{number(high, 3)}) from {fit['sizes']} sizes over {number(fit['span'], 3)}x in D/d; "
        f"chi2/dof = {number(fit['chi2'] / fit['dof'], 3)} over {fit['dof']} (p = "
        f"{number(fit['p_value'], 2)})"
    )
    if fit.get("note"):
        text += f"; {fit['note']}"
    if not fit.get("meets_acceptance"):
        text += "; below the acceptance (>= 6 sizes over >= 5x): a small configuration"
    return text


def _provenance(summary: dict[str, Any]) -> list[tuple[str, bool]]:
    """Sentences on the parts of an extended study and its repeats: (text, agrees)."""
    parts = [
        f"{p['source']}{': ' + p['command'] if p.get('command') else ''} "
        f"({number(p.get('cpu_seconds'), 4)} CPU s)"
        for p in summary.get("cpu_parts", [])
    ]
    lines = [("Joined from " + "; ".join(parts), True)] if parts else []
    for repeat in summary.get("repeats", []):
        verdict = repeat.get("verdict", "n/a")
        text = f"LB {number(repeat.get('area_ratio'), 4)} measured twice: {verdict}, "
        lines.append((text + str(repeat.get("detail", "")), bool(repeat.get("agree"))))
    return lines


def _sizes_table(rows: list[dict[str, Any]], units: str) -> Table:
    sourced = any("source" in row for row in rows)
    body = []
    for row in rows:
        body.append(
            [
                number(row.get("area_ratio"), 4),
                number(row.get("size_ratio"), 3),
                f"{row.get('nx')} x {row.get('ny')}",
                *threshold_cells(row),
                number(row.get("width_ratio"), 3),
                *velocity_cells(
                    row.get("lb_relative_velocity"), row.get("lb_relative_velocity_stderr")
                ),
                number(row.get("v_experiment"), 3),
                number(row.get("over_experiment"), 3),
                str(row.get("runs", "n/a")),
                number(row.get("cpu_seconds"), 4),
                *([str(row.get("source", "n/a"))] if sourced else []),
            ]
        )
    columns = [
        "A_LB / A",
        "D/d",
        "box",
        f"v_th [{units}]",
        "95 % interval",
        "half-width",
        "width v(p=0.84)/v(p=0.16)",
        "(v_LB - v0)/v0 at 2 v_th",
        "95 % interval",
        "experiment 68 (h/D)^3.7 [m/s]",
        "v_th / experiment",
        "runs",
        "CPU s",
        *(["source"] if sourced else []),
    ]
    return Table(columns, body)


def _predictions_table(summary: dict[str, Any], fitted: bool) -> Table:
    rows = []
    for name, against in summary.get("predictions", {}).items():
        if fitted and finite(against.get("sigmas")):
            inside = "inside" if against.get("inside_95") else "outside"
            distance = f"{float(against['sigmas']):+.1f} σ, {inside} the 95 % interval"
        else:
            distance = "not compared: no exponent"
        rows.append([name, number(against.get("predicted"), 3), distance])
    return Table(["prediction", "exponent", "distance of the fit"], rows)


def _checks_table(summary: dict[str, Any], precision: float) -> Table:
    rows_by_ratio = {float(r["area_ratio"]): r for r in summary["rows"]}
    body = []
    for check in summary.get("box_checks", []):
        steps = (check.get("threshold_step_sigma"), check.get("velocity_step_sigma"))
        row = rows_by_ratio.get(float(check["area_ratio"]), {})
        half = row.get("relative_uncertainty")
        if not check.get("converged"):
            verdict = NOT_CONVERGED
        elif not finite(half) or float(half) > precision:
            verdict = f"{UNRESOLVED}: v_th ±{percent(half) if finite(half) else '?'} %"
        else:
            verdict = "within the intervals (the longer box's precision is not recorded)"
        body.append(
            [
                number(check["area_ratio"], 4),
                " -> ".join(f"{nx} x {ny}" for nx, ny in check["boxes"]),
                " -> ".join(number(v, 4) for v in check["v_threshold"]),
                " -> ".join(number(v, 4) for v in check["lb_relative_velocity"]),
                ", ".join(f"{float(s):.2f}" if finite(s) else "n/a" for s in steps),
                verdict,
            ]
        )
    columns = ["A_LB / A", "boxes", "v_th", "(v_LB - v0)/v0", "step [σ]: v_th, velocity"]
    return Table(columns + ["verdict"], body)


def size_section(item: StudyInput, identifier: str, scene_hash: str) -> list[str]:
    """HTML pieces of one size study's section (see the module docstring)."""
    summary = item.summary
    model = str(summary["model"])
    units = summary.get("units") or "model units"
    body = study_header(f"LB size scan, {model}: {item.path}", summary, scene_hash)
    sentence = _exponent_sentence(summary)
    css = "missing" if sentence.startswith("no exponent") else "agreement"
    body.append(html.paragraph(sentence, identifier=f"{identifier}-exponent", css_class=css))
    for i, (text, agrees) in enumerate(_provenance(summary)):
        mark = None if agrees else "missing"
        body.append(html.paragraph(text, identifier=f"{identifier}-part-{i}", css_class=mark))
    body.append(
        html.table(
            f"tab-{identifier}",
            _sizes_table(summary["rows"], units),
            "Threshold (p = 1/2) and relative velocity at 2 v_th per LB size, in a box "
            f"{number(summary.get('box_per_diameter'), 3)} LB diameters long, with their 95 % "
            "intervals",
        )
    )
    fitted = not sentence.startswith("no exponent")
    body.append(
        html.table(
            f"tab-{identifier}-predictions",
            _predictions_table(summary, fitted),
            "Predicted exponents of v_th against D/d, and the fit's distance from each",
        )
    )
    if summary.get("box_checks"):
        body.append(
            html.table(
                f"tab-{identifier}-box-checks",
                _checks_table(summary, study_precision(summary)),
                "The smallest and largest LB again in a longer box",
            )
        )
    if item.figure is None:
        body.append(
            html.unavailable_figure(f"fig-{identifier}", "no size_scan.png in the folder", "")
        )
    else:
        body.append(
            html.figure(
                f"fig-{identifier}",
                item.figure,
                f"{model}: threshold against D/d (log-log), 95 % error bars, with eq vth's "
                "slopes and the experiment (the study's own figure)",
            )
        )
    return body
