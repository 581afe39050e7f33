"""The matched study's output folder: ``matched.csv``, ``matched_curves.csv``, ``matched.json``,
``matched.png`` (reduced velocity curves of the variants, reduced thresholds as bands)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .matched import Agreement, MatchedStudy
from .outputs import write_json
from .scene import Scene

__all__ = ["matched_sentence", "offset_clause", "write_matched"]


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
    resolution = agreement.resolution
    if not np.isfinite(resolution):
        return text
    if log_units:
        factor = float(np.exp(resolution))
        text += f" (a ratio within x{factor:.2f} is not resolved)"
        coarse = factor > RESOLVED_THRESHOLD_FACTOR
    else:
        text += f" (a common offset below {resolution:.3f} is not resolved)"
        coarse = resolution > RESOLVED_CURVE_OFFSET
    if agreement.agree and coarse:
        text += ", so the agreement is not a measurement"
    return text + offset_clause(agreement.offset, agreement.offset_stderr, log_units)


def offset_clause(offset: float, stderr: float, log_units: bool) -> str:
    """ "; but a common offset ... is resolved (z sigma)" when it is beyond 1.96 sigma, else ""."""
    if not (np.isfinite(offset) and np.isfinite(stderr) and stderr > 0):
        return ""
    z = abs(offset) / stderr
    if z <= 1.959963984540054:
        return ""
    if log_units:
        return f"; but a common ratio of x{np.exp(offset):.2f} is resolved ({z:.1f} sigma)"
    return f"; but a common offset of {offset:+.3f} +- {stderr:.3f} is resolved ({z:.1f} sigma)"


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
