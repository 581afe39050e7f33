"""Error rate of the settled-verdict rule (compare.settled) against full runs.

Each run is done once in full (``run.stop_when_settled = "off"``); the rule is then replayed on
prefixes of it: at each time the rule would check, the run so far is the full run cut there
(trajectory, T1 table, the line-approach time and the invalid markers when they fall before
the cut), which is what the adapter builds during a run with the rule on. For each rule variant
this gives the time it stops, the verdict it would report and the LB velocity over the shorter
window, against the full run's. (Potts neighbour changes are confirmed flicker_time after they
happen, so the replay sees a T1 up to potts.flicker_time earlier than the online rule: its
stops are, if anything, earlier and its errors no fewer.)

Usage::

    python benchmarks/early_stop_check.py --sets quick --out results/early_stop.json
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from itertools import zip_longest
from multiprocessing import get_context
from pathlib import Path

import numpy as np

# (scene, model, threshold, factors, seeds): near the thresholds measured by `foam compare`
# (quick vertex 0.0529 m/s measured by this branch, the others from README: quick Potts 0.0555
# pixel/MCS; default 0.0240 m/s, 0.00768).
SETS = {
    "quick": [
        ("quick", "vertex", 0.0529, (0.85, 1.0, 1.2, 1.5), (1, 2, 3)),
        ("quick", "potts", 0.0555, (0.85, 1.0, 1.2, 1.5), (1, 2, 3)),
    ],
    "default": [
        ("default", "vertex", 0.0240, (0.8, 1.0, 1.25, 1.6), (1, 2, 3)),
        ("default", "potts", 0.00768, (0.8, 1.0, 1.25, 1.6), (1, 2, 3)),
    ],
}
VARIANTS = [
    ("migrating", 2.0, 2.0),
    ("migrating", 1.0, 2.0),
    ("both", 2.0, 2.0),
    ("both", 2.0, 3.0),
]


def one(job):
    from compare import api
    from compare.analysis import measure_window
    from compare.settled import SettleRule, prefix

    scene_name, model, v0, seed = job
    start = time.process_time()
    result = api.run(scene_name, model, [f"effects.flow.velocity={v0!r}", f"foam.seed={seed}"])
    cpu = time.process_time() - start
    full = result.summary
    model_run = result.model_run
    transient, duration = full["model_transient"], full["model_duration"]
    times = model_run.trajectory["time"].to_numpy(float)
    out = {
        "scene": scene_name,
        "model": model,
        "v0": v0,
        "seed": seed,
        "cpu_seconds": cpu,
        "verdict": full["verdict"],
        "lb_relative_velocity": full["lb_relative_velocity"],
        "stderr": full["lb_relative_velocity_stderr"],
        "window": full["window"],
        "variants": {},
    }
    for mode, margin, plug_errors in VARIANTS:
        rule = SettleRule(mode, transient, duration, margin=margin, plug_errors=plug_errors)
        stop = None
        for t in times:
            if rule.due(t):
                partial = prefix(model_run, t)
                settled = rule.settled(partial)
                if settled:
                    stop = (t, settled, partial)
                    break
        name = f"{mode}/{margin:g}/{plug_errors:g}"
        if stop is None:
            out["variants"][name] = {"stopped_at": None, "verdict": full["verdict"]}
            continue
        t, settled, partial = stop
        stats = measure_window(partial, transient)
        invalid, _ = api.validity(partial, stats)
        verdict = invalid or ("migrating" if stats.migrating else "plug")
        out["variants"][name] = {
            "stopped_at": float(t),
            "fraction_of_run": float(t / duration),
            "rule": settled,
            "verdict": verdict,
            "lb_relative_velocity": stats.lb_relative_velocity,
            "stderr": stats.lb_velocity_stderr,
        }
    return out


def summarise(rows):
    lines = []
    for mode, margin, plug_errors in VARIANTS:
        name = f"{mode}/{margin:g}/{plug_errors:g}"
        for group in sorted({(r["scene"], r["model"]) for r in rows}):
            sel = [r for r in rows if (r["scene"], r["model"]) == group]
            valid = [r for r in sel if r["verdict"] in ("plug", "migrating")]
            stopped = [r for r in valid if r["variants"][name]["stopped_at"] is not None]
            wrong = [r for r in stopped if r["variants"][name]["verdict"] != r["verdict"]]
            saved = [1 - r["variants"][name]["fraction_of_run"] for r in stopped]
            dv = [
                abs(r["variants"][name]["lb_relative_velocity"] - r["lb_relative_velocity"])
                / max(r["stderr"] or 0.0, 1e-300)
                for r in stopped
                if r["stderr"]
            ]
            lines.append(
                f"{name:18s} {group[0]:8s} {group[1]:7s} runs {len(valid):3d} stopped "
                f"{len(stopped):3d} wrong {len(wrong):2d} mean flow time saved "
                f"{(np.sum(saved) / max(len(valid), 1)):.3f} |dv|/stderr median "
                f"{(np.median(dv) if dv else float('nan')):.2f}"
            )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sets", nargs="+", default=["quick"], choices=sorted(SETS))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("results/early_stop.json"))
    args = parser.parse_args()
    per_model = [
        [(scene, model, threshold * factor, seed) for factor in factors for seed in seeds]
        for name in args.sets
        for scene, model, threshold, factors, seeds in SETS[name]
    ]
    # Interleaved, so that a check read while it runs has every model.
    jobs = [job for group in zip_longest(*per_model) for job in group if job is not None]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
        for row in pool.map(one, jobs):
            rows.append(row)
            # Rewritten after each run (atomically), so a long check can be read while it runs.
            temporary = args.out.with_suffix(".tmp")
            temporary.write_text(json.dumps(rows, indent=1, default=float))
            temporary.replace(args.out)
    print("\n".join(summarise(rows)))


if __name__ == "__main__":
    main()
