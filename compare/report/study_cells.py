"""Table cells and shared text of the study sections: values with their 95 % intervals.

A study's JSON writes a quantity it did not measure as ``null``; every helper here turns that
into "n/a" (or "not measured: <reason>") rather than a number.
"""

from __future__ import annotations

import math
from html import escape
from typing import Any

from . import html
from .tables import number

__all__ = [
    "Z_95",
    "UNITS",
    "finite",
    "percent",
    "interval",
    "threshold_cells",
    "velocity_cells",
    "study_header",
]

Z_95 = 1.959963984540054
UNITS = {"vertex": "m/s", "potts": "pixel/MCS"}


def finite(value: Any) -> bool:
    """True for a number that is neither None nor NaN nor infinite."""
    if value is None or isinstance(value, bool):
        return False
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


def percent(fraction: float) -> str:
    """A relative half-width in per cent, 2 significant figures, never in e-notation."""
    value = 100.0 * float(fraction)
    return f"{value:.0f}" if value >= 10 else f"{value:.2g}"


def interval(low: Any, high: Any, digits: int = 4) -> str:
    """``[low, high]``, or "n/a" when either end is missing."""
    if not (finite(low) and finite(high)):
        return "n/a"
    return f"[{number(low, digits)}, {number(high, digits)}]"


def threshold_cells(row: dict[str, Any]) -> list[str]:
    """v_th, its 95 % interval and half-width of one study row; the reason when not measured.

    The row holds ``v_threshold``, ``interval_low``, ``interval_high``,
    ``relative_uncertainty`` and ``note`` as :func:`compare.studies.threshold_and_velocity`
    writes them.
    """
    if not finite(row.get("v_threshold")) or not finite(row.get("interval_low")):
        reason = row.get("note") or "no threshold in the row"
        return [f"not measured: {reason}", "n/a", "n/a"]
    half = row.get("relative_uncertainty")
    return [
        number(row["v_threshold"], 4),
        interval(row["interval_low"], row["interval_high"]),
        f"± {percent(half)} %" if finite(half) else "n/a",
    ]


def velocity_cells(value: Any, stderr: Any) -> list[str]:
    """A measured mean and its 95 % interval, mean -+ 1.96 standard errors."""
    if not finite(value):
        return ["n/a (no threshold to run at)", "n/a"]
    if not finite(stderr):
        return [number(value, 4), "n/a (no standard error)"]
    half = Z_95 * float(stderr)
    return [number(value, 4), interval(float(value) - half, float(value) + half)]


def study_header(title: str, summary: dict[str, Any], scene_hash: str) -> list[str]:
    """The heading, the command, the CPU time and, when measured on another scene, a warning."""
    cpu = summary.get("cpu_seconds")
    wall = summary.get("wall_seconds")
    cost = f"{number(cpu, 4)} CPU s (the runs' own times)" if finite(cpu) else "not recorded"
    if finite(wall):
        cost += f", {number(wall, 4)} s wall in the last invocation (cached runs cost none)"
    body = [
        f"<h3>{escape(title)}</h3>",
        html.paragraph(f"command: {summary.get('command') or 'not recorded'}"),
        html.paragraph(f"CPU time: {cost}"),
    ]
    theirs = summary.get("scene_hash")
    if isinstance(theirs, str) and theirs != scene_hash:
        body.append(
            html.paragraph(
                f"measured on another scene ({theirs[:12]}, this report's is {scene_hash[:12]}): "
                "its numbers belong to that scene",
                css_class="missing",
            )
        )
    return body
