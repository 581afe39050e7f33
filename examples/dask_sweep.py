# %% [markdown]
# # A parameter sweep on a dask cluster: an accuracy knob and its cost
#
# `effects.t1.epsilon` is the film length below which the vertex model makes a T1 (in units of
# the small-bubble size). It is an accuracy knob: the LB velocity should converge as it shrinks;
# its cost shows in the steps and wall time of each run. This sweep runs the vertex model at one
# v0 for several epsilon on a dask `LocalCluster` (here two local processes; pass a scheduler
# address to use a real cluster) through `compare.sweep.run_many`, which caches every run.
#
# Quick form (`FOAMFLOW_QUICK=1`, well under 2 minutes on 2 cores): three epsilon, runs of
# 4 flow lengths. Full form: five epsilon, runs of 20 flow lengths.

# %%
import os
from pathlib import Path

import pandas as pd
from dask.distributed import LocalCluster

from compare.scene import load_scene
from compare.sweep import RunSpec, default_cache_dir, run_many

QUICK = os.environ.get("FOAMFLOW_QUICK") == "1"
OUT = Path(os.environ.get("FOAMFLOW_EXAMPLES_OUT", "results/examples"))
epsilons = [0.1, 0.07, 0.05] if QUICK else [0.1, 0.07, 0.05, 0.035, 0.025]
duration = ["run.duration=4.0", "run.transient=1.0"] if QUICK else ["run.duration=20.0"]
scene = load_scene("quick", ["effects.flow.velocity=0.15", *duration])
specs = [RunSpec(scene.with_overrides([f"effects.t1.epsilon={e}"]), "vertex") for e in epsilons]

# %% Two worker processes of one thread each (numba kernels are single-threaded per run).
# The worker processes re-import this file: only the parent runs the sweep.
if __name__ == "__main__":
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        summaries = run_many(specs, scheduler=cluster, cache_dir=default_cache_dir())

    # What the knob changes, and what it costs.
    table = pd.DataFrame(
        {
            "epsilon": epsilons,
            "lb_relative_velocity": [s["lb_relative_velocity"] for s in summaries],
            "stderr": [s["lb_relative_velocity_stderr"] for s in summaries],
            "migrating": [s["migrating"] for s in summaries],
            "steps": [s["steps"] for s in summaries],
            "wall_seconds": [s["wall_seconds"] for s in summaries],
        }
    )
    OUT.mkdir(parents=True, exist_ok=True)
    table.to_csv(OUT / "epsilon_sweep.csv", index=False)
    print(table.to_string(index=False, float_format=lambda x: f"{x:.3g}"))
    print(f"{summaries.stats.computed} runs computed, {summaries.stats.cached} from the cache")
