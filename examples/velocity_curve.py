# %% [markdown]
# # The velocity curve of one model
#
# Run the vertex model on the `quick` scene (12 x 8 bubbles, a large bubble of 7) at several
# imposed velocities v0 above its migration threshold (about 0.07 m/s on this foam) and plot the
# large bubble's velocity relative to the foam, v_LB - v0, against v0.
#
# Quick form (`FOAMFLOW_QUICK=1`, about 20 s of CPU): three velocities, runs of 6 flow lengths.
# Full form: six velocities, runs of 20 flow lengths.

# %%
import os
from pathlib import Path

import matplotlib.pyplot as plt  # without a display, matplotlib falls back to a file backend
import pandas as pd

import compare

QUICK = os.environ.get("FOAMFLOW_QUICK") == "1"
OUT = Path(os.environ.get("FOAMFLOW_EXAMPLES_OUT", "results/examples"))
OUT.mkdir(parents=True, exist_ok=True)

velocities = [0.1, 0.15, 0.25] if QUICK else [0.08, 0.1, 0.13, 0.18, 0.25, 0.35]  # m/s
duration = ["run.duration=6.0", "run.transient=1.5"] if QUICK else ["run.duration=20.0"]

# %% One run per v0; compare.run returns the summary (a dict) and the trajectory (a DataFrame).
rows = []
for v0 in velocities:
    result = compare.run("quick", "vertex", overrides=[f"effects.flow.velocity={v0}", *duration])
    s = result.summary
    rows.append(
        {
            "v0": s["v0"],
            "lb_relative_velocity": s["lb_relative_velocity"],
            "stderr": s["lb_relative_velocity_stderr"],
            "migrating": s["migrating"],
            "t1_lb": s["t1_lb_in_window"],
            "wall_seconds": s["wall_seconds"],
        }
    )
curve = pd.DataFrame(rows)
curve.to_csv(OUT / "velocity_curve.csv", index=False)
print(curve.to_string(index=False, float_format=lambda x: f"{x:.3g}"))

# %% The figure: v_LB - v0 against v0, with the block-average standard errors.
fig, ax = plt.subplots(figsize=(5, 3.5))
ax.errorbar(curve["v0"], curve["lb_relative_velocity"], yerr=curve["stderr"], fmt="o-")
ax.axhline(0.0, color="grey", lw=0.8)
ax.set_xlabel("imposed velocity v0 (m/s)")
ax.set_ylabel("v_LB - v0 (m/s)")
ax.set_title("vertex model, quick scene")
fig.tight_layout()
fig.savefig(OUT / "velocity_curve.png", dpi=120)
print(f"figure: {OUT / 'velocity_curve.png'}")
