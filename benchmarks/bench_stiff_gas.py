"""Cost of a stiff gas: `foam run quick --model vertex` at P0 = 1e5 Pa, implicit pressure, against
the explicit step at P0 = 1000 Pa (the baseline), measured in the same process.

Run by hand: ``.venv/bin/python benchmarks/bench_stiff_gas.py [--quick] [--explicit-stiff]
[--json]``. Each row is one whole vertex run of the quick scene through its adapter
(relaxation, then the flow; the wall time of the relaxation alone is shown too), v0 = 0.03 m/s,
10 flow lengths (3 with ``--quick``). ``--explicit-stiff`` adds the explicit step at 1e5 Pa (14
minutes on a loaded 2-core machine: 7 million steps, the relaxation stopping at its 200 000-step
limit). Ratios are against the first row; on a loaded machine only the ratios mean something.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import compare.adapters.vertex as vertex_adapter
from compare import api
from compare.analysis import measure_window
from compare.foam.build import build_foam
from compare.scene import load_scene

CASES = (
    (1000.0, "explicit"),
    (1000.0, "implicit"),
    (1.0e4, "implicit"),
    (1.0e5, "implicit"),
)


def run_case(p0: float, scheme: str, flow_lengths: float) -> dict:
    """One quick vertex run; wall times [s], steps, LB and foam velocity relative to v0."""
    scene = load_scene(
        "quick",
        [
            f"effects.pressure.reference_pressure={p0!r}",
            f"effects.pressure.scheme={scheme}",
            f"run.duration={flow_lengths!r}",
            f"run.transient={0.2 * flow_lengths!r}",
        ],
    )
    timed, _ = api.model_time_scene(scene, "vertex")
    relax_seconds = []
    original = vertex_adapter.relax

    def timed_relax(*args, **kwargs):
        start = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            relax_seconds.append(time.perf_counter() - start)

    vertex_adapter.relax = timed_relax
    try:
        start = time.perf_counter()
        run = api._adapter("vertex")(timed, build_foam(scene))
        wall = time.perf_counter() - start
    finally:
        vertex_adapter.relax = original
    stats = measure_window(run, timed["run.transient"])
    return {
        "reference_pressure_pa": p0,
        "scheme": scheme,
        "flow_lengths": flow_lengths,
        "wall_s": wall,
        "relax_s": sum(relax_seconds),
        "steps": run.steps,
        "relax_steps": run.summary_extra["relax"]["steps"],
        "lb_relative_velocity": stats.lb_relative_velocity / run.flow_velocity,
        "foam_velocity_over_v0": stats.mean_foam_velocity / run.flow_velocity,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 flow lengths instead of 10")
    parser.add_argument("--explicit-stiff", action="store_true", help="also explicit at 1e5 Pa")
    parser.add_argument(
        "--json",
        action="store_true",
        help="one JSON object on stdout, the table on stderr (foam bench --json)",
    )
    args = parser.parse_args()
    table = sys.stderr if args.json else sys.stdout
    flow_lengths = 3.0 if args.quick else 10.0
    cases = CASES + (((1.0e5, "explicit"),) if args.explicit_stiff else ())
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load",
        file=table,
    )
    print(f"average {os.getloadavg()[0]:.1f} at the start", file=table)
    run_case(1000.0, "implicit", 0.5)  # compile the kernels outside the timings
    rows = []
    print(
        "P0 [Pa]   scheme    wall [s]  relax [s]   steps  relax steps  (vLB-v0)/v0  ratio",
        file=table,
    )
    for p0, scheme in cases:
        row = run_case(p0, scheme, flow_lengths)
        row["cost_ratio"] = row["wall_s"] / (rows[0]["wall_s"] if rows else row["wall_s"])
        rows.append(row)
        print(
            f"{p0:8.0f}  {scheme:8s}  {row['wall_s']:8.2f}  {row['relax_s']:9.2f}  "
            f"{row['steps']:7d}  {row['relax_steps']:11d}  {row['lb_relative_velocity']:+11.4f}  "
            f"{row['cost_ratio']:5.2f}",
            file=table,
            flush=True,
        )
    print(f"load average {os.getloadavg()[0]:.1f} at the end", file=table)
    if args.json:
        json.dump({"stiff_gas": rows}, sys.stdout, indent=1)


if __name__ == "__main__":
    main()
