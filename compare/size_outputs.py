"""The size study's output folder: ``size_scan.csv``, ``size_scan.json``, ``size_scan.png``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .outputs import write_json
from .scene import Scene
from .size_slopes import shape_sentence
from .size_study import SizeStudy

__all__ = [
    "exponent_sentence",
    "read_written_study",
    "refit_written_study",
    "repeat_warnings",
    "write_size_study",
]

UNITS = {"vertex": "m/s", "potts": "pixel/MCS"}


def repeat_warnings(study: SizeStudy) -> list[str]:
    """One loud line per LB size whose repeated measurements disagree (``study.repeats``)."""
    return [
        f"REPRODUCIBILITY: LB {r['area_ratio']:g} {r['verdict']}: {r['detail']}"
        for r in study.repeats
        if not r["agree"]
    ]


def exponent_sentence(study: SizeStudy) -> str:
    """One line: the exponent with its interval and each prediction in sigmas, or the reason.

    Repeated sizes that disagree (an extended study, :mod:`compare.size_extend`) come first.
    """
    warnings = "; ".join(repeat_warnings(study))
    sentence = _fit_sentence(study)
    return f"{warnings}; {sentence}" if warnings else sentence


def _fit_sentence(study: SizeStudy) -> str:
    fit = study.fit
    if fit is None:
        shape = shape_sentence(study.shape())
        return f"no exponent: {study.reason}" + (f"; {shape}" if shape else "")
    parts = [
        f"v_th ~ (D/d)^p, p = {fit.exponent:.2f} (95 %: {fit.interval[0]:.2f} .. "
        f"{fit.interval[1]:.2f}) from {fit.sizes} sizes over {fit.span:.2f}x, "
        f"chi2/dof = {fit.chi2 / fit.dof:.2f} (p = {fit.p_value:.2g})"
    ]
    for name, against in study.predictions.items():
        inside = "inside" if against["inside_95"] else "outside"
        parts.append(
            f"{name}: {against['predicted']:.2f} ({against['sigmas']:+.1f} sigma, {inside})"
        )
    if not fit.meets_acceptance:
        parts.append("below the acceptance (>= 6 sizes over >= 5x): a small configuration")
    return "; ".join(parts)


def _draw(ax: Any, study: SizeStudy, model: str) -> None:
    table = study.table
    found = table[np.isfinite(table["v_threshold"].to_numpy(float))]
    x = found["size_ratio"].to_numpy(float)
    y = found["v_threshold"].to_numpy(float)
    errors = np.vstack([y - found["interval_low"], found["interval_high"] - y])
    ax.errorbar(x, y, yerr=errors, fmt="o", color="k", capsize=3, label=f"{model}: v_th (95 %)")
    if len(x):
        grid = np.geomspace(table["size_ratio"].min() * 0.9, table["size_ratio"].max() * 1.1, 50)
        anchor_x, anchor_y = float(np.exp(np.mean(np.log(x)))), float(np.exp(np.mean(np.log(y))))
        if study.fit is not None:
            fit = study.fit
            ax.plot(
                grid,
                fit.prefactor * grid**fit.exponent,
                "k-",
                label=f"fit p = {fit.exponent:.2f} ({fit.interval[0]:.2f} .. "
                f"{fit.interval[1]:.2f})",
            )
        styles = iter(["--", ":", "-."])
        for name, against in study.predictions.items():
            if name.startswith("experiment"):
                continue
            slope = against["predicted"]
            ax.plot(
                grid,
                anchor_y * (grid / anchor_x) ** slope,
                next(styles, "--"),
                color="tab:blue",
                label=f"{name}: p = {slope:.2f}",
            )
    if "v_experiment" in table:
        ax.plot(
            table["size_ratio"],
            table["v_experiment"],
            "s-",
            color="tab:red",
            label="experiment 68 (h/D)^3.7 at the scene's h, D",
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("D/d")
    ax.set_ylabel(f"v_th [{UNITS.get(model, '')}]")
    ax.legend(fontsize=8)


def write_size_study(
    study: SizeStudy, folder: Path, scene: Scene, model: str, command: str
) -> None:
    """Write the CSV, the JSON (command, scene, CPU and wall seconds) and the figure."""
    study.table.to_csv(folder / "size_scan.csv", index=False)
    write_json(
        folder / "size_scan.json",
        {
            "model": model,
            "command": command,
            "scene_hash": scene.content_hash(),
            "seed": scene["foam.seed"],
            "units": UNITS.get(model, ""),
            "summary": exponent_sentence(study),
            **study.to_dict(),
            "scene": scene.to_dict(),
        },
    )
    _write_figure(study, folder, model)


def refit_written_study(folder: Path) -> SizeStudy:
    """Apply the current fit rules to a written size study, in place (no run is repeated).

    The thresholds (``size_scan.csv``) stay as measured; the fit, its reason, the predictions'
    comparison, the summary and the figure are made again by :func:`compare.size_study.
    fit_size_exponent`, so a study written before a rule changed says what the rule says now.
    The JSON keeps its command, scene and CPU time and gains ``refitted_by_rules_of``, which
    records that this happened.
    """
    import matplotlib

    matplotlib.use("Agg")

    from .size_study import fit_size_exponent

    folder = Path(folder)
    record, table = read_written_study(folder)
    fit, reason = fit_size_exponent(table["size_ratio"], table["v_threshold"], table["log_sigma"])
    predictions = {
        name: fit.against(value["predicted"]) if fit else {"predicted": value["predicted"]}
        for name, value in record["predictions"].items()
    }
    study = SizeStudy(
        table=table,
        fit=fit,
        reason=reason,
        alpha=record["alpha"],
        box_per_diameter=record["box_per_diameter"],
        predictions=predictions,
        box_checks=record.get("box_checks", []),
        cpu_seconds=record["cpu_seconds"],
        wall_seconds=record["wall_seconds"],
        extended=record.get("extended", []),
        repeats=record.get("repeats", []),
        cpu_parts=record.get("cpu_parts", []),
    )
    record.update(study.to_dict())
    record["summary"] = exponent_sentence(study)
    record["refitted_by_rules_of"] = "compare.size_study.fit_size_exponent, after the study ran"
    write_json(folder / "size_scan.json", record)
    _write_figure(study, folder, record["model"])
    return study


def read_written_study(folder: Path) -> tuple[dict[str, Any], Any]:
    """The JSON record and the CSV table (a DataFrame) of a written size study.

    Raises
    ------
    ValueError
        When ``folder`` lacks ``size_scan.json`` or ``size_scan.csv``, or its JSON is not a size
        study's (no ``rows``, ``scene``, ``model`` or ``box_per_diameter``); nothing is written.
    """
    import json

    import pandas as pd

    folder = Path(folder)
    missing = [n for n in ("size_scan.json", "size_scan.csv") if not (folder / n).is_file()]
    if missing:
        raise ValueError(
            f"folder = {str(folder)!r} is not allowed: it has no {', '.join(missing)} "
            "(a `foam study size` output folder is needed)"
        )
    record = json.loads((folder / "size_scan.json").read_text())
    needed = ("rows", "scene", "model", "box_per_diameter", "cpu_seconds")
    absent = [k for k in needed if not isinstance(record, dict) or k not in record]
    if absent:
        raise ValueError(
            f"folder = {str(folder)!r} is not allowed: its size_scan.json has no "
            f"{', '.join(absent)} (a `foam study size` output folder is needed)"
        )
    return record, pd.read_csv(folder / "size_scan.csv")


def _write_figure(study: SizeStudy, folder: Path, model: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5), dpi=110)
    _draw(ax, study, model)
    ax.set_title(f"{model}: threshold against LB size, box {study.box_per_diameter:.2f} D long")
    fig.tight_layout()
    fig.savefig(folder / "size_scan.png")
    plt.close(fig)
