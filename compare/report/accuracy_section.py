"""The accuracy section of the comparison report: what the scene's accuracy knobs cost.

``foam compare SCENE --accuracy DIR`` (repeatable, one folder per model) reads the output of an
earlier ``foam accuracy`` (``accuracy.json`` and its ``knob-*.png``) and shows, per model and
knob, the convergence, the cheapest setting for each target and the error-against-CPU figure.
A folder measured on another scene is still shown, under a line that says so and names both
scene hashes: the costs then belong to that scene, not to the one compared.
"""

from __future__ import annotations

import base64
import json
import math
from dataclasses import dataclass
from html import escape
from pathlib import Path
from typing import Any

from . import html
from .tables import Table

__all__ = ["AccuracyInput", "load_accuracy", "accuracy_section"]


class AccuracyInputError(ValueError):
    """An ``--accuracy`` folder that is not the output of ``foam accuracy``."""


@dataclass(frozen=True)
class AccuracyInput:
    """One ``foam accuracy`` output, read back.

    Attributes
    ----------
    path : Path
        The folder.
    summary : dict
        ``accuracy.json``.
    figures : dict of str to str
        Knob name to its figure, base64 PNG (knobs without a figure file are left out).
    """

    path: Path
    summary: dict[str, Any]
    figures: dict[str, str]

    @property
    def model(self) -> str:
        return str(self.summary["model"])


def load_accuracy(path: Path) -> AccuracyInput:
    """Read a ``foam accuracy`` output folder.

    Raises
    ------
    AccuracyInputError
        If ``path`` is not a folder, or its ``accuracy.json`` is missing, unreadable or lacks
        the model and the ladders; the message names the path and what was expected.
    """
    path = Path(path)
    source = path / "accuracy.json"
    if not source.is_file():
        raise AccuracyInputError(
            f"--accuracy {str(path)!r} is not allowed: no accuracy.json there (expected the "
            "output folder of `foam accuracy`)"
        )
    try:
        summary = json.loads(source.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as error:
        raise AccuracyInputError(f"--accuracy {str(source)!r} cannot be read: {error}") from None
    missing = [key for key in ("model", "ladders", "scene_hash") if key not in summary]
    if missing:
        raise AccuracyInputError(
            f"--accuracy {str(source)!r} is not allowed: it lacks {', '.join(missing)} (written "
            "by an older foam accuracy?)"
        )
    figures = {}
    for knob in {ladder["knob"] for ladder in summary["ladders"]}:
        png = path / f"knob-{knob}.png"
        if png.is_file():
            figures[knob] = base64.b64encode(png.read_bytes()).decode("ascii")
    return AccuracyInput(path=path, summary=summary, figures=figures)


def _order(fit: dict[str, Any]) -> str:
    if not fit.get("regular"):
        return "no power law resolved"
    return f"order {fit['order']:.2f} +- {fit['order_stderr']:.2f}"


def _cheapest(ladder: dict[str, Any], target: str) -> str:
    setting = ladder["cheapest"].get(target)
    if setting is None:
        return "not reached"
    seconds = ladder["cheapest_cpu_seconds"].get(target)
    cost = "" if seconds is None or not math.isfinite(seconds) else f" ({seconds:.3g} CPU s)"
    return f"{setting:g}{cost}"


def _ladder_table(summary: dict[str, Any]) -> Table:
    # The targets the study chose for (10, 5, 1 % and its --target), largest first.
    first = summary["ladders"][0]["cheapest"] if summary["ladders"] else {}
    targets = sorted(first, key=float)
    rows = []
    for ladder in summary["ladders"]:
        floor = ladder["statistical_floor_setting"]
        rows.append(
            [
                ladder["knob"],
                ladder["observable"],
                " .. ".join(f"{s:g}" for s in (ladder["settings"][0], ladder["settings"][-1])),
                _order(ladder["fit"]),
                "" if floor is None else f"{floor:g}",
                *[_cheapest(ladder, t) for t in reversed(targets)],
            ]
        )
    columns = ["knob", "observable", "settings", "convergence", "floor from"]
    columns += [f"cheapest for {100 * float(t):g} %" for t in reversed(targets)]
    return Table(columns, rows)


def accuracy_section(inputs: list[AccuracyInput], scene_hash: str) -> list[str]:
    """HTML pieces of the section "What accuracy costs", one part per ``foam accuracy`` output.

    Parameters
    ----------
    inputs : list of AccuracyInput
        As loaded by :func:`load_accuracy`, in the order given on the command line.
    scene_hash : str
        The compared scene's content hash: an input measured on another scene says so.
    """
    if not inputs:
        return []
    body = ["<h2>What accuracy costs</h2>"]
    for item in inputs:
        summary = item.summary
        name = f"accuracy-{escape(item.model)}"
        body.append(f"<h3>{escape(item.model)}: {escape(str(item.path))}</h3>")
        body.append(html.paragraph(f"command: {summary.get('command', 'not recorded')}"))
        if summary["scene_hash"] != scene_hash:
            body.append(
                html.paragraph(
                    f"measured on another scene ({summary['scene_hash'][:12]}, this report's is "
                    f"{scene_hash[:12]}): these costs belong to that scene",
                    css_class="missing",
                )
            )
        body += [html.paragraph(note, css_class="missing") for note in summary.get("notes", [])]
        body.append(
            html.table(
                f"tab-{name}",
                _ladder_table(summary),
                "Each knob's ladder: convergence, where the error stops falling, and the "
                "cheapest setting whose error plus one standard error is below each target",
            )
        )
        for knob, png in sorted(item.figures.items()):
            body.append(
                html.figure(
                    f"fig-{name}-{knob}",
                    png,
                    f"{knob}: relative error against CPU seconds per setting (log-log)",
                )
            )
    return body
