"""The report's "Studies" section: one part per ``foam study`` folder the user asked for.

``foam compare SCENE --study DIR`` (repeatable) or the scene key ``compare.studies`` name the
folders (:mod:`compare.report.study_inputs` reads them). Each part shows the study's command,
its CPU time, its table (values with 95 % intervals), its figure embedded, and the honesty
rules as text: a refused fit prints its reason instead of a number, a box ladder that did not
converge says "not converged", a step within wide intervals says "no change resolved at this
precision", and a matched study prints chi2/dof and whether the models agree, or that it was
not measured. Box and size studies are drawn by :mod:`.box_section` and :mod:`.size_section`;
matched and prefactor studies here.
"""

from __future__ import annotations

from typing import Any

from ..matched_outputs import resolution_clauses
from . import html
from .box_section import box_section
from .size_section import size_section
from .study_cells import Z_95, finite, interval, study_header, threshold_cells, velocity_cells
from .study_inputs import StudyInput
from .tables import Table, number

__all__ = ["studies_section", "agreement_verdict", "AGREEMENT_LEVEL"]

AGREEMENT_LEVEL = 0.05  # compare.matched: p >= 0.05 is "agree"


def agreement_verdict(agreement: dict[str, Any] | None, log_units: bool = False) -> str:
    """chi2/dof, its p-value and whether the models agree, or "not measured".

    With the offset the data can resolve (``resolution``, log units for the thresholds) when
    the study recorded it: an agreement through intervals wider than
    :data:`compare.matched_outputs.RESOLVED_THRESHOLD_FACTOR` is said not to be a measurement.
    """
    if not agreement or agreement.get("agree") is None or not agreement.get("dof"):
        return "not measured: nothing to compare (no pair with both values)"
    word = "the models agree" if agreement["agree"] else "the models disagree"
    text = (
        f"chi2/dof = {number(agreement['chi2_per_dof'], 3)} over {agreement['dof']} dof, "
        f"p = {number(agreement['p_value'], 2)}: {word} (p >= {AGREEMENT_LEVEL:g} agrees)"
    )
    return text + resolution_clauses(
        bool(agreement["agree"]),
        agreement.get("resolution"),
        agreement.get("offset"),
        agreement.get("offset_stderr"),
        log_units,
    )


def _agreement_table(agreements: dict[str, Any]) -> Table:
    rows = []
    for name, pair in agreements.items():
        matched = "matched physics" if "alpha = 1 " in f"{name} " else "beside it, not matched"
        for key, label in (("threshold", "reduced thresholds"), ("curve", "reduced curves")):
            verdict = agreement_verdict(pair.get(key), log_units=key == "threshold")
            rows.append([name, matched, label, verdict])
    if not rows:
        rows.append(["none", "n/a", "n/a", "not measured: the study compared no variant"])
    return Table(["comparison", "physics", "quantity", "chi2/dof and verdict"], rows)


def _matched_rows(rows: list[dict[str, Any]]) -> Table:
    body = []
    for row in rows:
        v_star = velocity_cells(row.get("v_star"), row.get("v_star_stderr"))
        u_cells = ["n/a", "n/a"]
        if finite(row.get("u_threshold")):
            u_cells = [number(row["u_threshold"], 4), interval(row.get("u_low"), row.get("u_high"))]
        body.append(
            [
                str(row.get("variant")),
                str(row.get("model")),
                number(row.get("alpha"), 3),
                *v_star,
                number(row.get("tau"), 3),
                *threshold_cells(row)[:2],
                *u_cells,
                str(row.get("runs", "n/a")),
                number(row.get("cpu_seconds"), 4),
            ]
        )
    columns = ["variant", "model", "alpha", "V*", "95 % interval", "tau", "v_th", "95 % interval"]
    return Table(columns + ["u_th = v_th / V*", "95 % interval", "runs", "CPU s"], body)


def _matched(item: StudyInput, identifier: str, scene_hash: str) -> list[str]:
    summary = item.summary
    body = study_header(f"matched physics: {item.path}", summary, scene_hash)
    body.append(
        html.table(
            f"tab-{identifier}-agreement",
            _agreement_table(summary["agreements"]),
            "Vertex variants against Potts in reduced units (each model's own V*): chi-square "
            "per degree of freedom of the differences over the combined errors",
        )
    )
    body.append(
        html.table(
            f"tab-{identifier}",
            _matched_rows(summary["rows"]),
            "Velocity scale V* (95 %), threshold in model units and reduced, u_th = v_th / V* "
            "(95 %, V*'s error included)",
        )
    )
    body.append(
        _study_figure(
            item,
            identifier,
            "matched.png",
            "reduced thresholds (bands, 95 %) "
            "and reduced velocity curves of the variants (the study's figure)",
        )
    )
    return body


def _fits_table(fits: list[Any]) -> Table:
    rows = []
    for fit in fits:
        if not isinstance(fit, dict):
            continue
        label = " / ".join(str(fit[k]) for k in ("model", "name", "observable") if k in fit)
        value = fit.get("value", fit.get("prefactor"))
        if fit.get("reason") or not finite(value):
            rows.append([label or "fit", f"no fit: {fit.get('reason') or 'no value'}", "n/a"])
            continue
        bounds = fit.get("interval")
        if not (isinstance(bounds, list) and len(bounds) == 2) and finite(fit.get("stderr")):
            half = Z_95 * float(fit["stderr"])
            bounds = [float(value) - half, float(value) + half]
        shown = interval(*bounds) if isinstance(bounds, list) and len(bounds) == 2 else "n/a"
        rows.append([label or "fit", number(value, 4), shown])
    return Table(["fit", "value", "95 % interval"], rows)


def _prefactor_rows(rows: list[dict[str, str]]) -> Table:
    def as_float(text: str) -> float | None:
        try:
            return float(text)
        except (TypeError, ValueError):
            return None

    body = []
    for row in rows:
        value, stderr = as_float(row["value"]), as_float(row["stderr"])
        cells = velocity_cells(value, stderr)
        if not finite(value):
            cells = [f"not measured: {row.get('note') or 'no value'}", "n/a"]
        body.append(
            [
                row["model"],
                row["knob"],
                row["setting"],
                row["observable"],
                *cells,
                number(as_float(row["error"]), 3),
                number(as_float(row["cpu_seconds"]), 4),
            ]
        )
    columns = ["model", "knob", "setting", "observable", "value", "95 % interval", "error"]
    return Table(columns + ["CPU s"], body)


def _prefactor(item: StudyInput, identifier: str, scene_hash: str) -> list[str]:
    summary = item.summary
    model = f", {summary['model']}" if summary.get("model") else ""
    body = study_header(f"prefactor{model}: {item.path}", summary, scene_hash)
    lines = summary.get("summary") or []
    for line in [lines] if isinstance(lines, str) else lines:
        body.append(html.paragraph(str(line), css_class="agreement"))
    if summary.get("reason"):
        body.append(
            html.paragraph(
                f"no fit: {summary['reason']}",
                identifier=f"{identifier}-refusal",
                css_class="missing",
            )
        )
    body += [html.paragraph(str(note), css_class="missing") for note in summary.get("notes", [])]
    if isinstance(summary.get("fits"), list) and summary["fits"]:
        body.append(
            html.table(
                f"tab-{identifier}-fits",
                _fits_table(summary["fits"]),
                "The study's fits: value with its 95 % interval, or why it was refused",
            )
        )
    body.append(
        html.table(
            f"tab-{identifier}",
            _prefactor_rows(item.rows),
            "Measured values per setting (95 % interval: value -+ 1.96 standard errors)",
        )
    )
    body.append(_study_figure(item, identifier, "prefactor.png", "the study's figure"))
    return body


def _study_figure(item: StudyInput, identifier: str, name: str, caption: str) -> str:
    if item.figure is None:
        return html.unavailable_figure(f"fig-{identifier}", f"no {name} in the folder", caption)
    return html.figure(f"fig-{identifier}", item.figure, caption)


SECTIONS = {"box": box_section, "size": size_section, "matched": _matched, "prefactor": _prefactor}


def studies_section(inputs: list[StudyInput], scene_hash: str) -> list[str]:
    """HTML pieces of the section "Studies", one part per study folder, in the order given.

    Parameters
    ----------
    inputs : list of StudyInput
        As loaded by :func:`compare.report.study_inputs.load_study`.
    scene_hash : str
        The compared scene's content hash: a study measured on another scene says so.
    """
    if not inputs:
        return []
    body = [
        "<h2>Studies</h2>",
        html.paragraph(
            "Earlier `foam study` outputs, each with its command, CPU time, table (95 % "
            "intervals) and figure. A fit the study refused shows its reason, not a number; a "
            "box step within intervals wider than the study's precision is 'no change resolved "
            "at this precision', not a converged box."
        ),
    ]
    for number_, item in enumerate(inputs, start=1):
        body += SECTIONS[item.kind](item, f"study-{number_}-{item.kind}", scene_hash)
    return body
