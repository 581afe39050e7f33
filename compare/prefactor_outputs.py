"""The prefactor study's output folder: ``prefactor.csv`` (the accuracy format),
``prefactor.json`` and one figure per knob, ``prefactor-<knob>.png`` (u_th with its 95 %
interval and c with its error against the setting)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .outputs import ACCURACY_CSV_COLUMNS as CSV_COLUMNS
from .outputs import write_json
from .prefactor_study import LATTICE, PrefactorLadder, PrefactorStudy, prefactor_table
from .scene import Scene

__all__ = ["ladder_sentence", "study_sentence", "write_prefactor"]

SYMBOL = {"u_threshold": "u_th = v_th / V*", "prefactor": "c (eq anal_approx)"}


def _test_sentence(test: dict[str, Any], what: str) -> str:
    constant, power = test["constant"], test["power"]
    if constant is None:
        return f"{what}: not tested ({test['reason']})"
    word = "differs beyond its errors" if constant["rejected"] else "no dependence resolved"
    text = (
        f"{what}: against a constant chi2/dof = {constant['chi2'] / constant['dof']:.2f} over "
        f"{constant['dof']} (p = {constant['p_value']:.2g}): {word}"
    )
    if power is None:
        return text + f"; no power law ({test['reason']})"
    low, high = power["interval"]
    return text + f"; d ln / d ln setting = {power['slope']:.2f} (95 %: {low:.2f} .. {high:.2f})"


def ladder_sentence(ladder: PrefactorLadder) -> str:
    """One line per tested observable of one knob, and what was not measured and why."""
    parts = [_test_sentence(t, SYMBOL[name]) for name, t in ladder.tests.items()]
    missing = [f"{r['setting']:g}: {r['notes']}" for r in ladder.rows if r["notes"]]
    if missing:
        parts.append("not measured at " + "; ".join(missing))
    return f"{ladder.knob.name}: " + "; ".join(parts)


def _depends(ladder: PrefactorLadder, name: str) -> bool | None:
    constant = ladder.tests[name]["constant"]
    return None if constant is None else bool(constant["rejected"])


def study_sentence(study: PrefactorStudy, name: str = "u_threshold") -> str:
    """Is a dependence of ``name`` on the lattice, on the temperature, on neither, untested?"""
    found = {ladder.knob.name: _depends(ladder, name) for ladder in study.ladders}
    lattice = [k for k in LATTICE if found.get(k)]
    untested = [k for k, v in found.items() if v is None]
    what = SYMBOL[name]
    if lattice:
        text = f"{what} depends on the lattice ({', '.join(lattice)}): a disagreement in it can be "
        text += "the lattice's, not the physics'"
    elif found.get("potts.temperature"):
        text = f"{what} depends on the temperature; no lattice dependence resolved"
        text += "" if all(k in found for k in LATTICE) else " (not every lattice knob was run)"
    else:
        text = f"{what}: no dependence resolved on any knob run at this precision"
    if untested:
        text += f"; not tested on {', '.join(untested)} (too few measured settings)"
    return text


def _figure(ladder: PrefactorLadder, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.4, 6.4), dpi=100, sharex=True)
    x = np.array([r["setting"] for r in ladder.rows], float)
    u = np.array([r["u_threshold"] for r in ladder.rows], float)
    lo = np.array([r["u_low"] for r in ladder.rows], float)
    hi = np.array([r["u_high"] for r in ladder.rows], float)
    ok = np.isfinite(u)
    top.errorbar(x[ok], u[ok], yerr=[u[ok] - lo[ok], hi[ok] - u[ok]], fmt="o", capsize=3)
    c = np.array([r["prefactor"] for r in ladder.rows], float)
    dc = np.array([r["prefactor_stderr"] for r in ladder.rows], float)
    good = np.isfinite(c)
    bottom.errorbar(x[good], c[good], yerr=dc[good], fmt="s", color="tab:red", capsize=3)
    for axes, values, name in ((top, u, "u_threshold"), (bottom, c, "prefactor")):
        power = ladder.tests[name]["power"]
        if power is not None:
            grid = np.geomspace(x.min(), x.max(), 40)
            fitted = power["p_value"] >= 0.05
            axes.plot(
                grid,
                power["amplitude"] * grid ** power["slope"],
                "--" if fitted else ":",
                color="#888888",
                label=f"power law, slope {power['slope']:.2f}, p = {power['p_value']:.2g}"
                + ("" if fitted else " (rejected: not a power law)"),
            )
            axes.legend(fontsize=7)
        for xi, vi in zip(x, values, strict=True):
            if not math.isfinite(vi):
                axes.annotate("not measured", (xi, 0.02), xycoords=("data", "axes fraction"))
        axes.set_xscale("log")
        axes.set_xticks(x, [f"{v:g}" for v in x])
        axes.minorticks_off()
    top.set_yscale("log")
    top.set_ylabel("u_th = v_th / V* (95 %)")
    bottom.set_ylabel("c of eq anal_approx")
    bottom.set_xlabel(ladder.knob.name)
    top.set_title(f"Potts: reduced threshold and prefactor against {ladder.knob.name}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_prefactor(study: PrefactorStudy, folder: Path, scene: Scene, command: str) -> None:
    """Write prefactor.csv, prefactor.json (command, scene, tests, CPU) and the figures."""
    table = prefactor_table(study)
    table.to_csv(
        folder / "prefactor.csv", index=False, columns=CSV_COLUMNS + list(table.columns[8:])
    )
    write_json(
        folder / "prefactor.json",
        {
            "model": "potts",
            "command": command,
            "scene_hash": scene.content_hash(),
            "seed": scene["foam.seed"],
            "units": {"v_star": "pixel/MCS", "v_threshold": "pixel/MCS"},
            "summary": [study_sentence(study, "u_threshold"), study_sentence(study, "prefactor")]
            + [ladder_sentence(ladder) for ladder in study.ladders],
            "ladders": [
                {
                    "knob": ladder.knob.name,
                    "what": ladder.knob.what,
                    "settings": ladder.settings,
                    "reference": ladder.settings[ladder.reference],
                    "tests": ladder.tests,
                    "rows": ladder.rows,
                }
                for ladder in study.ladders
            ],
            "cpu_seconds": study.cpu_seconds,
            "wall_seconds": study.wall_seconds,
            "scene": scene.to_dict(),
        },
    )
    for ladder in study.ladders:
        _figure(ladder, folder / f"prefactor-{ladder.knob.name}.png")
