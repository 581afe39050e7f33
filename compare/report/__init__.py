"""The comparison report: one self-contained HTML page plus per-model CSV and JSON files.

>>> from compare.report import write_report
>>> write_report(comparison, out_dir)  # doctest: +SKIP
PosixPath('.../index.html')

``index.html`` embeds every figure as a base64 PNG and its CSS inline; it has no script and no
link, so it opens in a browser without a network. Missing pieces (a model not run, a fit that
failed, a size scan of one LB) print "not available: <reason>" where they would have been.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .. import theory
from ..outputs import write_json
from . import html
from .accuracy_section import AccuracyInput, accuracy_section
from .figures import (
    Drawn,
    Unavailable,
    foams_figure,
    png_base64,
    probability_figure,
    reduced_figure,
    size_figure,
    trajectory_figure,
    velocity_time_figure,
)
from .studies_section import studies_section
from .study_inputs import StudyInput
from .tables import (
    Table,
    agreement,
    agreement_sentences,
    cost_table,
    exponents_table,
    fits_table,
    number,
    size_agreement_sentence,
    thresholds_table,
)

if TYPE_CHECKING:
    from ..experiments import Comparison

__all__ = ["write_report", "agreement", "FIGURE_IDS", "TABLE_IDS"]

FIGURE_IDS = ("fig-foams", "fig-trajectory", "fig-velocity-time", "fig-reduced", "fig-size")
TABLE_IDS = ("tab-thresholds", "tab-fits", "tab-exponents", "tab-cost")
MODEL_ORDER = ("vertex", "potts")


def _version() -> str:
    try:
        return metadata.version("foamflow")
    except metadata.PackageNotFoundError:  # running from a source tree
        return "0+unknown"


def _ordered(models: dict[str, Any]) -> dict[str, Any]:
    first = [name for name in MODEL_ORDER if name in models]
    return {name: models[name] for name in first + [n for n in models if n not in first]}


def _figure(identifier: str, caption: str, build: Callable[[], Drawn]) -> str:
    try:
        drawn = build()
    except Unavailable as missing:
        return html.unavailable_figure(identifier, str(missing), caption)
    except Exception as error:  # noqa: BLE001 - one bad figure must not lose a sweep's report
        warnings.warn(f"report figure {identifier} failed: {error!r}", stacklevel=2)
        reason = f"the figure failed: {type(error).__name__}: {error}"
        return html.unavailable_figure(identifier, reason, caption)
    return html.figure(identifier, png_base64(drawn.figure), caption, drawn.notes)


def _table(identifier: str, caption: str, build: Callable[[], Table]) -> str:
    try:
        content = build()
    except Exception as error:  # noqa: BLE001 - same reason as for figures
        warnings.warn(f"report table {identifier} failed: {error!r}", stacklevel=2)
        reason = f"not available: the table failed: {type(error).__name__}: {error}"
        content = Table(["model", "content"], [["all", reason]])
    if not content.rows:
        content = Table(
            content.columns,
            [
                ["not available: no model in the comparison"]
                + ["not available"] * (len(content.columns) - 1)
            ],
        )
    return html.table(identifier, content, caption)


def _header(comparison: Comparison) -> list[tuple[str, str]]:
    scene = comparison.scene
    models = ", ".join(_ordered(comparison.models)) or "none"
    return [
        ("scene source", str(scene.source)),
        ("scene hash", scene.content_hash()),
        ("seed", str(scene["foam.seed"])),
        ("foamflow version", _version()),
        ("date (UTC)", datetime.now(UTC).isoformat(timespec="seconds")),
        ("wall time", f"{comparison.wall_seconds:.1f} s"),
        ("models", models),
        (
            "LB",
            f"{number(scene['large_bubble.area_ratio'])} small-bubble areas, "
            f"D/d = {number(comparison.size_ratio)}",
        ),
        ("box", f"{scene['foam.nx']} x {scene['foam.ny']} bubbles: {BOX_BIAS}"),
    ]


BOX_BIAS = (
    "not shown converged. At the paper's LB of 20 areas (3 foams or seeds per v0, P0 scaled with "
    "the box) the vertex threshold falls by 30 % from 24 x 14 to 36 x 20 and its relative "
    "velocity at 2 v_th almost doubles; the Potts threshold rises by 42 % and its relative "
    "velocity keeps growing to 48 x 28 (docs/studies/box-*-default, docs/physics-findings.md "
    "item 19; item 17 for the LB of 7): a threshold measured here carries a box bias of that "
    "order, of opposite sign in the two models, until `foam study box` shows a step that "
    "changes it by less than its interval"
)

READING = (
    "D is the diameter of the disc of the LB's area and d the film length of one small bubble "
    "(three hexagon edges), compare.theory.bubble_sizes: an LB of 20 areas has D/d = "
    f"{theory.bubble_sizes(1.0, 20.0).ratio:.2f}, the paper's 'D/d = 3', so the paper's "
    "prefactors 0.2 and 0.25 read 1.107 times larger in this convention (0.22 and 0.28)."
)


def _captions(comparison: Comparison) -> dict[str, str]:
    duration = comparison.scene["run.duration"]
    unit = comparison.scene["run.duration_unit"].replace("_", " ")
    return {
        "fig-foams": (
            "Final foams of each model's example run (a migrating v0 of the velocity curve), "
            f"both after run.duration = {number(duration)} ({unit}): the same distance travelled "
            "by the flow. LB highlighted."
        ),
        "fig-probability": (
            "Migration probability p(v0), one panel per model: dots, the fraction of the runs "
            "at each v0 that migrated (error bars sqrt(p(1-p)/n), at least 1/2n); ticks at 0 "
            "and 1, every run (x: invalid, not counted); line, the probit "
            "Phi(ln(v0/v_th)/s) fitted by maximum likelihood; band, the 95 % "
            "profile-likelihood interval of v_th. Runs differ by their seed: the Potts noise, "
            "the vertex foam's jitter (foam.jitter)."
        ),
        "fig-trajectory": (
            "LB trajectory relative to the imposed flow, (x_LB - v0 t, y_LB) from its start "
            "(open circle), in small-bubble sizes sqrt(A) of each model (length_scale); dots: "
            "T1 events involving the LB."
        ),
        "fig-velocity-time": (
            "LB velocity over v0 against time in flow lengths t v0 / sqrt(A) (centred finite "
            "difference of x_LB, 5-sample moving average), one panel per model; grey lines: T1 "
            "events involving the LB. The paper's Fig vdet: a jump at each T1 avalanche, then "
            "a decay towards v0."
        ),
        "fig-reduced": (
            "Reduced relative velocity (v_LB - v0)/(v0 D/d) against v_th/v0 (the paper's Fig "
            "vdev0fit), mean over the measurement window with its standard error, v_th the "
            "measured threshold of each model (p = 1/2). Lines: eq anal_approx (solid) and eq "
            "anal_exact (dash-dot) times each model's fitted prefactor, drawn at x v_th,fit/v_th "
            "so that they meet the points they were fitted to; dashed: prefactor 1, where no "
            "fit exists."
        ),
        "fig-size": (
            "Threshold against LB size D/d, log-log. Each model's thresholds are normalised by "
            "its own value at the largest LB, so that both share one axis (their velocity units "
            "differ); error bars: the 95 % interval of each threshold. Solid: fitted power laws. "
            "Through 1 at the largest LB, the slopes of eq vth: dashed L_geo = d, dotted "
            "L_geo = D, dark alpha = 2/3 (vertex friction), light alpha = 0.5; green dash-dot: "
            "the experimental -3.7."
        ),
    }


def _write_data(comparison: Comparison, out_dir: Path) -> list[str]:
    written = []
    for name, result in _ordered(comparison.models).items():
        if result.curve is not None:
            path = out_dir / f"results-{name}.csv"
            result.curve.assign(model=name).to_csv(path, index=False)
            written.append(path.name)
        path = out_dir / f"threshold-{name}.json"
        write_json(path, result.threshold_json())
        written.append(path.name)
    return written


def write_report(
    comparison: Comparison,
    out_dir: Path,
    accuracy: Sequence[AccuracyInput] = (),
    studies: Sequence[StudyInput] = (),
) -> Path:
    """Write ``index.html``, ``results-<model>.csv`` and ``threshold-<model>.json``.

    Parameters
    ----------
    comparison : compare.experiments.Comparison
        What ``foam compare`` measured; any model may be missing, and any model may lack its
        fits, size scan or example run.
    out_dir : Path
        An existing folder (the caller makes the write atomic, see
        :func:`compare.outputs.atomic_directory`).
    accuracy : sequence of AccuracyInput
        Earlier ``foam accuracy`` outputs to show in a section "What accuracy costs"
        (:mod:`compare.report.accuracy_section`); none by default.
    studies : sequence of StudyInput
        Earlier ``foam study`` outputs to show in a section "Studies", one part each
        (:mod:`compare.report.studies_section`); none by default.

    Returns
    -------
    Path
        The path of ``index.html``.

    Raises
    ------
    NotADirectoryError
        If ``out_dir`` is not an existing folder.
    """
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise NotADirectoryError(
            f"out_dir = {str(out_dir)!r} is not allowed: not an existing folder"
        )
    models = _ordered(comparison.models)
    written = _write_data(comparison, out_dir)
    captions = _captions(comparison)
    builders: dict[str, Callable[[], Drawn]] = {
        "fig-foams": lambda: foams_figure(models),
        "fig-probability": lambda: probability_figure(models),
        "fig-trajectory": lambda: trajectory_figure(models),
        "fig-velocity-time": lambda: velocity_time_figure(models),
        "fig-reduced": lambda: reduced_figure(models, comparison.size_ratio),
        "fig-size": lambda: size_figure(models),
    }
    absent = [name for name in MODEL_ORDER if name not in models]
    body = [html.definition_list(_header(comparison)), html.paragraph(READING)]
    if absent:
        body.append(
            html.paragraph(
                f"not available: not run in this comparison: {', '.join(absent)}.",
                css_class="missing",
            )
        )
    body.append("<h2>Agreement</h2>")
    body.append(
        html.paragraph(
            agreement_sentences(models) + " " + size_agreement_sentence(models),
            identifier="agreement",
            css_class="agreement",
        )
    )
    body.append("<h2>Figures</h2>")
    body += [_figure(key, captions[key], build) for key, build in builders.items()]
    body.append("<h2>Tables</h2>")
    body += [
        _table(
            "tab-thresholds",
            "Measured thresholds: p(v0) = 1/2 with its 95 % profile-likelihood interval (each "
            "model in its own units)",
            lambda: thresholds_table(models),
        ),
        _table(
            "tab-fits",
            "Fits of the velocity curve to eq anal_approx and eq anal_exact",
            lambda: fits_table(models),
        ),
        _table(
            "tab-exponents",
            "Exponent of v_th against D/d; in brackets the distance of the "
            "fit from each prediction",
            lambda: exponents_table(models),
        ),
        _table(
            "tab-cost",
            "Runs and time spent (CPU seconds: the runs' summed wall times)",
            lambda: cost_table(models, comparison.wall_seconds),
        ),
    ]
    body += accuracy_section(list(accuracy), comparison.scene.content_hash())
    body += studies_section(list(studies), comparison.scene.content_hash())
    body.append(html.paragraph("Files beside this page: " + ", ".join(written + ["index.html"])))
    index = out_dir / "index.html"
    page = html.page("foamflow comparison: vertex and Potts models", body)
    index.write_text(page, encoding="utf-8")  # the page declares utf-8 (±, σ)
    return index
