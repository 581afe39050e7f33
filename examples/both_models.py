# %% [markdown]
# # Both models on one foam: their migration thresholds
#
# The two models see the same foam (`quick`: 12 x 8 bubbles, a large bubble of 7). For each one,
# `compare.experiments.model_threshold` brackets the imposed velocity v0 above which the large
# bubble migrates, then bisects the bracket. Each model works in its own units (m/s for the
# vertex model, pixels per Monte Carlo step for the Potts model).
#
# Quick form (`FOAMFLOW_QUICK=1`, about a minute): a coarse bisection (+-50 %) with runs of
# 6 flow lengths and a coarse Potts lattice. Full form: +-15 % and runs of 10 flow lengths.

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
    "compare.relative_precision=0.5",
    "compare.max_runs=6",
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
    low, high = result.bracket
    rows.append(
        {
            "model": model,
            "v_threshold": result.v_threshold,
            "bracket_low": low,
            "bracket_high": high,
            "units": units,
            "runs": len(result.runs),
        }
    )
table = pd.DataFrame(rows)
table.to_csv(OUT / "thresholds.csv", index=False)
print(table.to_string(index=False, float_format=lambda x: f"{x:.3g}"))

# %% The runs behind one threshold: plug flow below the bracket, migration above it.
evidence = pd.DataFrame(
    {"v0": [r.v0 for r in result.runs], "migrating": [r.migrating for r in result.runs]}
).sort_values("v0")
print(f"\n{model} runs:\n{evidence.to_string(index=False, float_format=lambda x: f'{x:.3g}')}")
