"""Outputs of ``foam accuracy``: accuracy.csv, accuracy.json, one figure per knob, index.html.

The page is self-contained (figures base64-embedded, inline CSS), like the ``foam compare``
report, whose HTML pieces it reuses.
"""

from __future__ import annotations

import base64
import math
from html import escape
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .accuracy import AccuracyStudy, Ladder, machine_load
from .outputs import ACCURACY_CSV_COLUMNS, write_json
from .report import html
from .report.figures import new_figure, png_base64
from .report.tables import Table, number

__all__ = ["accuracy_table", "write_accuracy", "choice_sentence"]

CSV_COLUMNS = ACCURACY_CSV_COLUMNS
PHYSICS_NOTE = (
    "Physics keys are not ladders here: epsilon (effects.t1.epsilon, the liquid fraction of the "
    "films), the Potts temperature (it decides whether the foam is frozen or flows), v0, the "
    "tension, the friction law: changing them changes the answer, so there is no exact setting "
    "to converge to. foam keys lists every key with its role."
)


def accuracy_table(study: AccuracyStudy) -> pd.DataFrame:
    """One row per (knob, setting, observable): the issue's columns, then the extra ones.

    ``error`` is relative to the most accurate setting (empty on that setting);
    ``error_richardson`` relative to the extrapolated limit when the convergence is regular.
    """
    rows = []
    for ladder in study.ladders:
        for name, data in ladder.measured.items():
            result = ladder.analysis[name]
            for i, setting in enumerate(ladder.settings):
                rich = result["richardson_errors"]
                rows.append(
                    {
                        "model": study.model,
                        "knob": ladder.knob.name,
                        "setting": setting,
                        "observable": name,
                        "value": data["value"][i],
                        "stderr": data["stderr"][i],
                        "error": result["errors"][i],
                        "cpu_seconds": data["cpu_seconds"][i],
                        "error_stderr": result["error_stderrs"][i],
                        "error_richardson": math.nan if rich is None else rich[i],
                        "resolution": ladder.resolution[i],
                        "size": ladder.sizes[i],
                        "runs": int(data["runs"][i]),
                    }
                )
    return pd.DataFrame(rows)


def choice_sentence(ladder: Ladder, name: str, target: float) -> str:
    """Which setting reaches ``target`` and at what cost, or why none does."""
    result = ladder.analysis[name]
    index = result["choice"][target]
    if index is None:
        unknown = not np.isfinite(_basis_errors(result)[1][:-1]).any()
        return (
            f"no setting of the ladder has its error and error bar below {100 * target:g} % "
            f"(against {result['basis']})"
            + ("; this observable has no error bar from one run per setting" if unknown else "")
        )
    cpu = ladder.measured[name]["cpu_seconds"][index]
    return (
        f"{ladder.knob.name} = {ladder.settings[index]:g}: {cpu:.3g} CPU s "
        f"(error {100 * _basis_errors(result)[0][index]:.2g} % +- "
        f"{100 * _basis_errors(result)[1][index]:.2g} % against {result['basis']})"
    )


def _basis_errors(result: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    if result["richardson_errors"] is not None:
        return result["richardson_errors"], result["richardson_stderrs"]
    return result["errors"], result["error_stderrs"]


def _fit_text(result: dict[str, Any]) -> str:
    fit = result["fit"]
    if fit.regular:
        return (
            f"order {fit.order:.2f} +- {fit.order_stderr:.2f}, Richardson limit "
            f"{fit.limit:.4g} +- {fit.limit_stderr:.2g}"
        )
    return f"no regular convergence: {fit.reason}"


def _floor_text(ladder: Ladder, result: dict[str, Any]) -> str:
    floor = result["floor"]
    if floor is None:
        return "the error is above its error bars at every compared setting (no floor reached)"
    sigma = result["error_stderrs"][floor]
    return (
        f"from {ladder.knob.name} = {ladder.settings[floor]:g} the error is within 2 error "
        f"bars of zero (statistical floor about {100 * sigma:.2g} %)"
    )


def ladder_summary(study: AccuracyStudy) -> list[dict[str, Any]]:
    """JSON-ready analysis per (knob, observable)."""
    out = []
    for ladder in study.ladders:
        for name, result in ladder.analysis.items():
            cost = result["cost_exponent"]
            out.append(
                {
                    "knob": ladder.knob.name,
                    "observable": name,
                    "settings": ladder.settings,
                    "fit": result["fit"].to_dict(),
                    "errors_against": result["basis"],
                    "monotone_within_error_bars": result["monotone"],
                    "statistical_floor_setting": None
                    if result["floor"] is None
                    else ladder.settings[result["floor"]],
                    "cost_exponent_against_size": None if cost is None else cost.to_dict(),
                    "cheapest": {
                        f"{t:g}": None if i is None else ladder.settings[i]
                        for t, i in result["choice"].items()
                    },
                    "cheapest_cpu_seconds": {
                        f"{t:g}": None
                        if i is None
                        else float(ladder.measured[name]["cpu_seconds"][i])
                        for t, i in result["choice"].items()
                    },
                }
            )
    return out


def _figure(ladder: Ladder, target: float) -> str:
    """Log-log error against CPU seconds, one series per observable, the order in the legend."""
    figure = new_figure(6.4, 4.2)
    axes = figure.add_subplot()
    drawn = False
    for name, data in ladder.measured.items():
        result = ladder.analysis[name]
        errors, sigmas = _basis_errors(result)
        keep = np.isfinite(errors) & (errors > 0)
        if not keep.any():
            continue
        fit = result["fit"]
        order = f", order {fit.order:.2f} +- {fit.order_stderr:.2f}" if fit.regular else ""
        axes.errorbar(
            data["cpu_seconds"][keep],
            errors[keep],
            yerr=np.minimum(np.nan_to_num(sigmas[keep]), 0.999 * errors[keep]),
            marker="o",
            capsize=3,
            label=f"{name}{order}",
        )
        for x, y, s in zip(
            data["cpu_seconds"][keep], errors[keep], np.array(ladder.settings)[keep], strict=True
        ):
            axes.annotate(f"{s:g}", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
        drawn = True
    axes.axhline(target, color="#888888", linestyle="--", linewidth=1, label=f"target {target:g}")
    axes.set_xscale("log")
    axes.set_yscale("log")
    axes.set_xlabel("CPU seconds per setting (s)")
    axes.set_ylabel("relative error")
    axes.set_title(ladder.knob.name, fontsize=10)
    if drawn:
        axes.legend(fontsize=7)
    figure.tight_layout()
    return png_base64(figure, dpi=90)


def _settings_table(study: AccuracyStudy, table: pd.DataFrame, knob: str) -> Table:
    part = table[table["knob"] == knob]
    rows = [
        [
            number(r.setting, 4),
            r.observable,
            f"{number(r.value, 4)} +- {number(r.stderr, 2)}",
            "reference" if not math.isfinite(r.error) else _percent(r.error, r.error_stderr),
            "" if not math.isfinite(r.error_richardson) else f"{100 * r.error_richardson:.3g} %",
            f"{r.cpu_seconds:.3g}",
            str(r.runs),
        ]
        for r in part.itertuples()
    ]
    columns = [
        "setting",
        "observable",
        "value +- stderr",
        "error",
        "vs Richardson",
        "CPU s",
        "runs",
    ]
    return Table(columns, rows)


def _percent(error: float, stderr: float) -> str:
    bar = f" +- {100 * stderr:.2g} %" if math.isfinite(stderr) else " (no error bar)"
    return f"{100 * error:.3g} %{bar}"


def write_accuracy(study: AccuracyStudy, out_dir: Path, command: str) -> list[str]:
    """Write accuracy.csv, accuracy.json, knob-*.png and index.html into ``out_dir``."""
    table = accuracy_table(study)
    table.to_csv(
        out_dir / "accuracy.csv", index=False, columns=CSV_COLUMNS + list(table.columns[8:])
    )
    header = [
        ("command", command),
        ("model", study.model),
        ("scene", f"{study.scene.source} ({study.scene.content_hash()[:12]})"),
        ("v0", f"{study.v0:.4g} {study.units.get('velocity', '')} = 2 v_th"),
        ("v_th", study.v_threshold_source),
        ("seeds per setting", str(study.seeds)),
        (
            "CPU time",
            f"{study.cpu_seconds:.0f} s: the ladders' runs (process time after the kernels are "
            "loaded) and the threshold search (its runs' wall time)",
        ),
        ("wall time", f"{study.wall_seconds:.0f} s ({machine_load()} at the end)"),
    ]
    body = [html.definition_list(header)]
    body += [html.paragraph(note, css_class="missing") for note in study.notes]
    body.append(html.paragraph(PHYSICS_NOTE))
    body.append(html.paragraph(_target_intro(study)))
    for ladder in study.ladders:
        body.append(f"<h2>{escape(ladder.knob.name)}</h2>")
        body.append(html.paragraph(ladder.knob.what))
        png = _figure(ladder, study.target)
        (out_dir / f"knob-{ladder.knob.name}.png").write_bytes(base64.b64decode(png))
        body.append(
            html.figure(
                f"figure-{ladder.knob.name}",
                png,
                "relative error against CPU seconds (log-log); the most accurate setting is "
                "the reference and is not drawn",
            )
        )
        body.append(
            html.table(
                f"table-{ladder.knob.name}",
                _settings_table(study, table, ladder.knob.name),
                ladder.knob.name,
            )
        )
        items = []
        for name, result in ladder.analysis.items():
            items.append((f"{name}: convergence", _fit_text(result)))
            items.append((f"{name}: floor", _floor_text(ladder, result)))
            items.append(
                (
                    f"{name}: monotone",
                    "the error falls monotonically within 2 error bars"
                    if result["monotone"]
                    else "the error does not fall monotonically (a finer setting is off by more "
                    "than 2 error bars)",
                )
            )
            if result["cost_exponent"] is not None:
                cost = result["cost_exponent"]
                items.append(
                    (
                        f"{name}: cost",
                        f"CPU seconds ~ size^{cost.exponent:.2f} +- {cost.exponent_stderr:.2f}",
                    )
                )
            for target in study.targets:
                items.append((f"{name}: {100 * target:g} %", choice_sentence(ladder, name, target)))
        body.append(html.definition_list(items))
    (out_dir / "index.html").write_text(html.page(f"What accuracy costs: {study.model}", body))
    write_json(
        out_dir / "accuracy.json",
        {
            "command": command,
            "model": study.model,
            "scene_source": study.scene.source,
            "scene_hash": study.scene.content_hash(),
            "v0": study.v0,
            "v_threshold": study.v_threshold,
            "v_threshold_source": study.v_threshold_source,
            "seeds_per_setting": study.seeds,
            "quick": study.quick,
            "targets": list(study.targets),
            "cpu_seconds": study.cpu_seconds,
            "wall_seconds": study.wall_seconds,
            "machine": machine_load(),
            "notes": study.notes,
            "ladders": ladder_summary(study),
            "scene": study.scene.to_dict(),
        },
    )
    figures = [f"knob-{ladder.knob.name}.png" for ladder in study.ladders]
    return ["accuracy.csv", "accuracy.json", "index.html", *figures]


def _target_intro(study: AccuracyStudy) -> str:
    return (
        "Each knob is run at a ladder of settings, the last the most accurate; the others are "
        "measured against it (and against the Richardson extrapolation f0 + C h^p where the "
        "fit finds a significant power law). For each target the cheapest setting whose "
        "error plus one standard error is below the target is named; CPU seconds are per "
        "setting (every seed), the process time of the runs after the kernels are loaded."
    )
