"""The matched study's output folder: ``matched.csv``, ``matched_curves.csv``, ``matched.json``,
``matched.png`` (reduced velocity curves of the variants, reduced thresholds as bands)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .matched import Agreement, MatchedStudy
from .outputs import write_json
from .scene import Scene

__all__ = ["matched_sentence", "resolution_clauses", "write_matched"]


# An agreement of thresholds whose combined 95 % interval spans more than this factor is
# reported as not resolved: two models 40 % apart would "agree" through such an interval.
RESOLVED_THRESHOLD_FACTOR = 1.25
# The same for the reduced velocity curves, in units of (v_LB - v0) / v0.
RESOLVED_CURVE_OFFSET = 0.02


def _verdict(agreement: Agreement, what: str, log_units: bool) -> str:
    if agreement.agree is None:
        return f"{what}: nothing to compare"
    word = "agree" if agreement.agree else "disagree"
    text = (
        f"{what}: chi2/dof = {agreement.chi2_per_dof:.2f} over {agreement.dof}, "
        f"p = {agreement.p_value:.2g}: they {word}"
    )
    return text + resolution_clauses(
        agreement.agree,
        agreement.resolution,
        agreement.offset,
        agreement.offset_stderr,
        log_units,
    )


def resolution_clauses(
    agree: bool,
    resolution: float | None,
    offset: float | None,
    offset_stderr: float | None,
    log_units: bool,
) -> str:
    """What an agreement can resolve, appended to its verdict ("" for what was not recorded).

    "; a ratio (log units) or a common offset within ``resolution`` is not resolved", with
    ", so the agreement is not a measurement" when the models agree through intervals wider
    than :data:`RESOLVED_THRESHOLD_FACTOR` (thresholds) or :data:`RESOLVED_CURVE_OFFSET`
    (curves); then "; but a common offset ... is resolved (z sigma)" beyond 1.96 sigma.
    """
    text = ""
    if _finite(resolution):
        if log_units:
            factor = float(np.exp(resolution))
            text += f"; a ratio within x{factor:.2f} is not resolved"
            coarse = factor > RESOLVED_THRESHOLD_FACTOR
        else:
            text += f"; a common offset below {resolution:.3f} is not resolved"
            coarse = resolution > RESOLVED_CURVE_OFFSET
        if agree and coarse:
            text += ", so the agreement is not a measurement"
    if not (_finite(offset) and _finite(offset_stderr) and offset_stderr > 0):
        return text
    z = abs(offset) / offset_stderr
    if z <= 1.959963984540054:
        return text
    if log_units:
        return text + f"; but a common ratio of x{np.exp(offset):.2f} is resolved ({z:.1f} sigma)"
    return (
        text + f"; but a common offset of {offset:+.3f} +- {offset_stderr:.3f} is resolved "
        f"({z:.1f} sigma)"
    )


def _finite(value: object) -> bool:
    return isinstance(value, (int, float)) and bool(np.isfinite(value))


def matched_sentence(study: MatchedStudy) -> str:
    """One line per comparison: reduced thresholds and curves, and whether they agree."""
    lines = []
    for name, pair in study.agreements.items():
        matched = "matched physics" if "alpha = 1" in name else "beside it, not matched"
        lines.append(
            f"{name} ({matched}): "
            + "; ".join(
                [
                    _verdict(pair["threshold"], "reduced thresholds", log_units=True),
                    _verdict(pair["curve"], "reduced velocity curves", log_units=False),
                ]
            )
        )
    return "\n".join(lines)


def write_matched(study: MatchedStudy, folder: Path, scene: Scene, command: str) -> None:
    """Write the tables, the JSON (command, scene, CPU and wall seconds) and the figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    study.table.to_csv(folder / "matched.csv", index=False)
    study.curves.to_csv(folder / "matched_curves.csv", index=False)
    write_json(
        folder / "matched.json",
        {
            "command": command,
            "scene_hash": scene.content_hash(),
            "seed": scene["foam.seed"],
            "summary": matched_sentence(study),
            "agreements": {
                name: {key: value.to_dict() for key, value in pair.items()}
                for name, pair in study.agreements.items()
            },
            "cpu_seconds": study.cpu_seconds,
            "wall_seconds": study.wall_seconds,
            "rows": study.table.replace({np.nan: None}).to_dict(orient="records"),
            "curves": study.curves.replace({np.nan: None}).to_dict(orient="records"),
            "scene": scene.to_dict(),
        },
    )
    fig, ax = plt.subplots(figsize=(7, 5), dpi=110)
    colours = iter(["tab:blue", "tab:cyan", "tab:red"])
    for _, row in study.table.iterrows():
        colour = next(colours, "k")
        if np.isfinite(row["u_threshold"]):
            ax.axvspan(row["u_low"], row["u_high"], color=colour, alpha=0.15)
        if len(study.curves):
            curve = study.curves[study.curves["variant"] == row["variant"]]
            ax.errorbar(
                curve["u"],
                curve["relative_velocity"],
                yerr=curve["stderr"],
                fmt="o-",
                color=colour,
                capsize=3,
                label=f"{row['variant']} (V* = {row['v_star']:.3g})",
            )
    ax.set_xscale("log")
    ax.set_xlabel("u = v0 / V*  (V* measured by relaxation, each model's own)")
    ax.set_ylabel("(v_LB - v0) / v0")
    ax.set_title("matched physics: reduced thresholds (bands, 95 %) and velocity curves")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(folder / "matched.png")
    plt.close(fig)
