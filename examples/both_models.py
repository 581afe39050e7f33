# %% [markdown]
# # Both models on one foam: their migration thresholds
#
# The two models see the same foam (`quick`: 12 x 8 bubbles, a large bubble of 7). For each one,
# `compare.experiments.model_threshold` measures the imposed velocity v0 at which the large
# bubble migrates with probability 1/2: each v0 is run on an ensemble (seeds foam.seed, +1, ...;
# the Potts noise, the vertex foam's `foam.jitter`), a probit p(v0) is fitted by maximum
# likelihood and the threshold comes with its 95 % interval. Each model works in its own units
# (m/s for the vertex model, pixels per Monte Carlo step for the Potts model).
#
# Quick form (`FOAMFLOW_QUICK=1`, a few minutes): a +-30 % target from 2 runs per v0 (24 at most),
# runs of 6 flow lengths and a coarse Potts lattice. Full form: the scene's own settings.

# %%
import os
from pathlib import Path

import pandas as pd

from compare.experiments import SweepOptions, model_threshold
from compare.scene import load_scene
from compare.sweep import default_cache_dir

QUICK = os.environ.get("FOAMFLOW_QUICK") == "1"
OUT = Path(os.environ.get("FOAMFLOW_EXAMPLES_OUT", "results/examples"))
OUT.mkdir(parents=True, exist_ok=True)
coarse = [
    "compare.relative_precision=0.3",
    "compare.max_runs=24",
    "compare.seeds_per_velocity=2",
    "run.duration=6.0",
    "run.transient=1.5",
    "potts.pixels_per_bubble=36",
]
scene = load_scene("quick", coarse if QUICK else [])
# Runs are cached under the content of their scene: a second execution costs nothing.
options = SweepOptions(workers=1 if QUICK else None, cache_dir=str(default_cache_dir()))

# %% One threshold search per model.
rows = []
for model, units in (("vertex", "m/s"), ("potts", "pixel/MCS")):
    result = model_threshold(scene, model, options)
    low, high = result.interval
    rows.append(
        {
            "model": model,
            "v_threshold": result.v_threshold,  # NaN when not measured: see "reason"
            "interval_low": low,
            "interval_high": high,
            "transition_width": result.fit.width_ratio,  # v0(p = 0.84) / v0(p = 0.16)
            "units": units,
            "runs": len(result.runs),
            "reason": result.reason,
        }
    )
table = pd.DataFrame(rows)
table.to_csv(OUT / "thresholds.csv", index=False)
print(table.to_string(index=False, float_format=lambda x: f"{x:.3g}"))

# %% The runs behind one threshold: the fraction that migrated at each v0, and the fitted p.
levels = pd.DataFrame(result.probability_table())
print(f"\n{model} runs:\n{levels.to_string(index=False, float_format=lambda x: f'{x:.3g}')}")
