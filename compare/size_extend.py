"""Extending a written size study with more LB sizes, without running its sizes again.

A size study's sizes cost CPU hours, and its run cache may be gone; ``foam study size ...
--extend DIR`` reads the rows of the study written in ``DIR`` (repeatable) and joins them to the
sizes computed now, into one study fitted by today's rules (:func:`compare.size_study.
fit_size_exponent`). The rows join honestly only when they measure the same thing:

- the written study is a size study (:func:`compare.size_outputs.read_written_study`);
- its model, seed, units, box length in LB diameters (K) and friction exponent alpha are this
  study's, and its base scene is this one in every key but those the study sets per size (the
  box ``foam.nx``/``foam.ny``, ``large_bubble.area_ratio`` and the scaled
  ``effects.pressure.reference_pressure``);
- every written row has the box, P0 and D/d this study gives its LB size (so the scaling of the
  box and of P0 was the same, and so was the definition of D).

Anything else is refused with the key and both values (a ``SceneError``: exit 2, nothing
written). A size measured in more than one part keeps the computed row, else the one of the
first ``--extend`` folder that has it; the others are set against it (:func:`compare_repeat`:
with the same seed and unchanged model code the thresholds are identical, so intervals that do
not overlap are a loud reproducibility failure). Every row keeps its ``source`` (``computed``
or the folder) and ``source_command``; the CPU time is the sum of the parts, listed.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from . import theory
from .cache import json_ready
from .experiments import SweepOptions
from .scene import Scene, SceneError
from .size_outputs import UNITS, read_written_study
from .size_study import (
    SizeStudy,
    fit_size_exponent,
    friction_alpha,
    scene_box_per_diameter,
    set_against_predictions,
    size_study,
    sized_scene,
)

__all__ = [
    "VARIED_PER_SIZE",
    "WrittenSizeStudy",
    "combine_size_studies",
    "compare_repeat",
    "extended_size_study",
    "read_extensions",
]

# The scene keys the size study sets for each LB size (sized_scene): not compared.
VARIED_PER_SIZE = frozenset(
    {"foam.nx", "foam.ny", "large_bubble.area_ratio", "effects.pressure.reference_pressure"}
)
# The columns a written row must have to join a fit and to be checked.
NEEDED_COLUMNS = (
    "area_ratio",
    "size_ratio",
    "nx",
    "ny",
    "reference_pressure",
    "v_threshold",
    "interval_low",
    "interval_high",
    "log_sigma",
    "runs",
    "cpu_seconds",
)
COMPUTED = "computed"
_ABSENT = "absent"


@dataclass
class WrittenSizeStudy:
    """A written size study read for extension.

    Attributes
    ----------
    folder : Path
    record : dict
        Its ``size_scan.json``.
    table : DataFrame
        Its ``size_scan.csv``, one row per LB size.
    """

    folder: Path
    record: dict[str, Any]
    table: pd.DataFrame


def _flat(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """{"foam": {"nx": 12}} -> {"foam.nx": 12}; lists stay values."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flat(value, f"{name}."))
        else:
            flat[name] = value
    return flat


def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def _same(written: Any, mine: Any) -> bool:
    """Equal values; floats to 1e-12 (a JSON or CSV round trip), two missing values alike."""
    if _missing(written) or _missing(mine):
        return _missing(written) and _missing(mine)
    if isinstance(mine, (int, float)) and isinstance(written, (int, float)):
        return math.isclose(float(written), float(mine), rel_tol=1e-12, abs_tol=0.0)
    return written == mine


def _refuse(folder: Path, what: str, written: Any, mine: Any, why: str = "") -> SceneError:
    tail = f" ({why})" if why else ""
    return SceneError(
        f"--extend {folder}: {what} differs: written {written!r}, this study {mine!r}; its rows "
        f"measure another study and are not allowed to join this one{tail}"
    )


def _check(
    written: WrittenSizeStudy, scene: Scene, model: str, k: float, scale_pressure: bool
) -> None:
    """Refuse (SceneError) a written study that does not measure what this one measures."""
    record, folder = written.record, written.folder
    expected = {
        "model": model,
        "seed": scene["foam.seed"],
        "units": UNITS.get(model, ""),
        "box_per_diameter": k,
        "alpha": friction_alpha(scene, model),
    }
    for key, mine in expected.items():
        if not _same(record.get(key, _ABSENT), mine):
            raise _refuse(folder, key, record.get(key, _ABSENT), mine)
    theirs, ours = _flat(record["scene"]), _flat(json_ready(scene.to_dict()))
    for key in sorted((set(theirs) | set(ours)) - VARIED_PER_SIZE):
        if not _same(theirs.get(key, _ABSENT), ours.get(key, _ABSENT)):
            raise _refuse(
                folder, f"scene key {key}", theirs.get(key, _ABSENT), ours.get(key, _ABSENT)
            )
    absent = [c for c in NEEDED_COLUMNS if c not in written.table.columns]
    if absent:
        raise SceneError(
            f"--extend {folder}: size_scan.csv has no {', '.join(absent)} column(s); a size "
            "study's rows are needed"
        )
    for row in written.table.to_dict(orient="records"):
        ratio = float(row["area_ratio"])
        sized = sized_scene(scene, ratio, k, scale_pressure)
        mine = {
            "nx": sized["foam.nx"],
            "ny": sized["foam.ny"],
            "reference_pressure": sized["effects.pressure.reference_pressure"]
            if sized.has("effects.pressure")
            else math.nan,
            "size_ratio": theory.bubble_sizes(1.0, ratio).ratio,
        }
        for column, value in mine.items():
            if not _same(row[column], value):
                raise _refuse(
                    folder,
                    f"LB {ratio:g}'s {column}",
                    row[column],
                    value,
                    "another box or P0 scaling: --box-per-diameter, --fixed-pressure?",
                )


def read_extensions(
    folders: list[Path],
    scene: Scene,
    model: str,
    box_per_diameter: float | None = None,
    scale_pressure: bool = True,
) -> list[WrittenSizeStudy]:
    """Read and check the written studies ``folders`` against this study (module docstring).

    Parameters
    ----------
    folders : list of Path
        ``foam study size`` output folders, each given once.
    scene, model, box_per_diameter, scale_pressure
        This study's, as given to :func:`compare.size_study.size_study`.

    Raises
    ------
    SceneError
        A folder that is no size study, given twice, or measuring another study: the key and
        both values.
    """
    k = scene_box_per_diameter(scene) if box_per_diameter is None else float(box_per_diameter)
    seen: set[Path] = set()
    studies = []
    for folder in map(Path, folders):
        if folder.resolve() in seen:
            raise SceneError(f"--extend {folder} is not allowed twice: its rows would join twice")
        seen.add(folder.resolve())
        try:
            record, table = read_written_study(folder)
        except ValueError as error:
            raise SceneError(f"--extend: {error}") from None
        written = WrittenSizeStudy(folder, record, table)
        _check(written, scene, model, k, scale_pressure)
        studies.append(written)
    return studies


def _interval(row: dict[str, Any]) -> str:
    return f"{row['v_threshold']:.4g} ({row['interval_low']:.4g} .. {row['interval_high']:.4g})"


def compare_repeat(kept: dict[str, Any], other: dict[str, Any]) -> dict[str, Any]:
    """One LB size measured twice: do the two measurements agree?

    Parameters
    ----------
    kept, other : dict
        The two rows (``v_threshold``, ``interval_low``, ``interval_high``, ``runs``,
        ``note``, ``cpu_seconds``, ``source``); ``kept`` is the one the study keeps.

    Returns
    -------
    dict
        ``area_ratio``, ``sources`` ([kept, other]), ``verdict`` ("identical", "agree": the 95 %
        intervals overlap, "DISAGREE": they do not, or one has a threshold and the other none,
        "DIFFER": neither has a threshold and the runs or the reasons differ), ``agree``,
        ``same_runs`` (equal recorded CPU times: the same runs read twice, e.g. from the run
        cache, so no independent repeat), ``detail`` and the ``other`` row's ``cpu_seconds``.
    """
    measured = [not _missing(r["v_threshold"]) for r in (kept, other)]
    where = f"{kept['source']} against {other['source']}"
    if all(measured):
        fields = ("v_threshold", "interval_low", "interval_high", "runs")
        identical = all(_same(other[f], kept[f]) for f in fields)
        overlap = (
            kept["interval_low"] <= other["interval_high"]
            and other["interval_low"] <= kept["interval_high"]
        )
        verdict = "identical" if identical else "agree" if overlap else "DISAGREE"
        detail = f"v_th {_interval(kept)} against {_interval(other)} ({where})"
        if verdict == "DISAGREE":
            detail += ": the 95 % intervals do not overlap"
    elif any(measured):
        verdict = "DISAGREE"
        found, missing = (kept, other) if measured[0] else (other, kept)
        detail = (
            f"a threshold {_interval(found)} in {found['source']}, none in {missing['source']} "
            f"({missing.get('note')})"
        )
    else:
        notes = ["" if _missing(r.get("note")) else str(r["note"]) for r in (kept, other)]
        identical = _same(kept["runs"], other["runs"]) and notes[0] == notes[1]
        verdict = "identical" if identical else "DIFFER"
        detail = (
            f"no threshold in either: {kept['runs']} runs ({kept.get('note')}) against "
            f"{other['runs']} runs ({other.get('note')}) ({where})"
        )
    same_runs = float(kept["cpu_seconds"]) > 0 and _same(other["cpu_seconds"], kept["cpu_seconds"])
    if same_runs:
        detail += "; equal recorded CPU times: the same runs read twice, no independent repeat"
    return {
        "area_ratio": float(kept["area_ratio"]),
        "sources": [kept["source"], other["source"]],
        "verdict": verdict,
        "agree": verdict in ("identical", "agree"),
        "same_runs": bool(same_runs),
        "detail": detail,
        "cpu_seconds": float(other["cpu_seconds"]),
    }


def _rows(table: pd.DataFrame, source: str, command: str) -> list[dict[str, Any]]:
    """The table's rows with their provenance (a row an earlier extension read keeps its own)."""
    rows = []
    for row in table.to_dict(orient="records"):
        if _missing(row.get("source")) or row.get("source") == COMPUTED:
            row["source"], row["source_command"] = source, command
        rows.append(row)
    return rows


def combine_size_studies(
    computed: SizeStudy | None,
    written: list[WrittenSizeStudy],
    alpha: float,
    box_per_diameter: float,
) -> SizeStudy:
    """One study from the computed sizes and the written ones, fitted by today's rules.

    Parameters
    ----------
    computed : SizeStudy or None
        The sizes computed now (None: only written studies are joined).
    written : list of WrittenSizeStudy
        Checked by :func:`read_extensions`.
    alpha, box_per_diameter : float
        This study's (the predictions' alpha; K).

    Returns
    -------
    SizeStudy
        Rows sorted by area ratio with ``source`` and ``source_command``; ``extended``,
        ``repeats`` and ``cpu_parts`` filled; ``cpu_seconds`` the sum of the parts, the CPU of
        a repeat that is the same runs read twice counted once.
    """
    start = time.perf_counter()
    parts: list[tuple[str, str, pd.DataFrame]] = []
    cpu_parts: list[dict[str, Any]] = []
    if computed is not None:
        parts.append((COMPUTED, "", computed.table))
        cpu_parts.append({"source": COMPUTED, "cpu_seconds": computed.cpu_seconds})
    for study in written:
        command = str(study.record.get("command", ""))
        parts.append((str(study.folder), command, study.table))
        cpu_parts.append(
            {
                "source": str(study.folder),
                "command": command,
                "cpu_seconds": study.record["cpu_seconds"],
            }
        )
    kept: dict[float, dict[str, Any]] = {}
    kept_from: dict[float, str] = {}  # the part a kept row was read from
    repeats = []
    for source, command, table in parts:
        for row in _rows(table, source, command):
            ratio = float(row["area_ratio"])
            if ratio in kept:
                repeats.append(compare_repeat(kept[ratio], row))
            else:
                kept[ratio], kept_from[ratio] = row, source
    twice = sum(r["cpu_seconds"] for r in repeats if r["same_runs"])
    if twice:
        cpu_parts.append(
            {"source": "the same runs in two parts, counted once", "cpu_seconds": -twice}
        )
    table = pd.DataFrame([kept[r] for r in sorted(kept)])
    table = table[
        [c for c in table.columns if not c.startswith("source")] + ["source", "source_command"]
    ]
    fit, reason = fit_size_exponent(table["size_ratio"], table["v_threshold"], table["log_sigma"])
    checks = [{**c, "source": COMPUTED} for c in (computed.box_checks if computed else [])]
    for study in written:
        checks += [{"source": str(study.folder), **c} for c in study.record.get("box_checks", [])]
    extended = [
        {
            "folder": str(study.folder),
            "command": study.record.get("command"),
            "scene_hash": study.record.get("scene_hash"),
            "cpu_seconds": study.record["cpu_seconds"],
            "wall_seconds": study.record.get("wall_seconds"),
            "sizes": [float(r) for r in study.table["area_ratio"]],
            "kept": [r for r in sorted(kept) if kept_from[r] == str(study.folder)],
        }
        for study in written
    ]
    return SizeStudy(
        table=table,
        fit=fit,
        reason=reason,
        alpha=alpha,
        box_per_diameter=box_per_diameter,
        predictions=set_against_predictions(fit, alpha),
        box_checks=checks,
        cpu_seconds=float(sum(p["cpu_seconds"] for p in cpu_parts)),
        wall_seconds=(computed.wall_seconds if computed else 0.0) + time.perf_counter() - start,
        extended=extended,
        repeats=repeats,
        cpu_parts=cpu_parts,
    )


def extended_size_study(
    scene: Scene,
    model: str,
    area_ratios: list[float],
    options: SweepOptions,
    folders: list[Path],
    box_per_diameter: float | None = None,
    scale_pressure: bool = True,
    check_box: float | None = None,
) -> SizeStudy:
    """:func:`compare.size_study.size_study` at ``area_ratios`` joined to written studies.

    Every folder is read and checked before any run (:func:`read_extensions`); with no
    ``area_ratios`` nothing is computed and the written studies are joined alone.

    Parameters
    ----------
    scene, model, area_ratios, options, box_per_diameter, scale_pressure, check_box
        As for :func:`compare.size_study.size_study` (``check_box`` needs computed sizes).
    folders : list of Path
        The written studies to extend, at least one.
    """
    if not folders:
        raise SceneError("--extend is needed: at least one written size study to extend")
    if check_box is not None and not area_ratios:
        raise SceneError("--check-box is not allowed without computed sizes (--area-ratios)")
    k = scene_box_per_diameter(scene) if box_per_diameter is None else float(box_per_diameter)
    written = read_extensions(folders, scene, model, k, scale_pressure)
    computed = (
        size_study(scene, model, area_ratios, options, k, scale_pressure, check_box)
        if area_ratios
        else None
    )
    return combine_size_studies(computed, written, friction_alpha(scene, model), k)
