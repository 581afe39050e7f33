"""The scripts in ``examples/`` run in their quick form and say what the physics says.

Each script runs as a user would run it (``FOAMFLOW_QUICK=1 python examples/NAME.py``) in a
fresh folder with its own run cache, so nothing is read from an earlier run. Together they take
about a minute of CPU (``-m "not examples"`` skips them).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.examples


def run_example(name: str, tmp_path: Path) -> Path:
    """Run ``examples/<name>.py`` in quick form; returns the folder its results went to."""
    out = tmp_path / "out"
    env = {
        **os.environ,
        "FOAMFLOW_QUICK": "1",
        "FOAMFLOW_EXAMPLES_OUT": str(out),
        "FOAMFLOW_CACHE": str(tmp_path / "cache"),
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
        "MPLBACKEND": "Agg",
    }
    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / f"{name}.py")],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return out


def test_velocity_curve_grows_with_v0_above_threshold(tmp_path):
    out = run_example("velocity_curve", tmp_path)
    curve = pd.read_csv(out / "velocity_curve.csv")
    assert curve["v0"].tolist() == [0.1, 0.15, 0.25]  # m/s, all above v_th ~ 0.07 m/s
    assert curve["migrating"].all()
    # Above threshold the LB's lead over the foam grows with v0 (the paper's Fig. vdev0fit);
    # each step must exceed twice the standard errors of both points to count.
    steps = curve["lb_relative_velocity"].diff().iloc[1:].to_numpy()
    errors = (curve["stderr"] + curve["stderr"].shift()).iloc[1:].to_numpy()
    assert (steps > 2 * errors).all(), curve
    assert (out / "velocity_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_both_models_measure_their_thresholds(tmp_path):
    out = run_example("both_models", tmp_path)
    table = pd.read_csv(out / "thresholds.csv").set_index("model")
    assert set(table.index) == {"vertex", "potts"}
    for model, row in table.iterrows():
        assert row["interval_low"] <= row["v_threshold"] <= row["interval_high"], model
    # The vertex ensemble has a sharp step: its interval reaches the quick form's +-30 % target
    # within the budget. The Potts transition is a probability with a width of its own; with 2
    # seeds per v0 and 24 runs its interval is what those runs allow, and its width is reported.
    vertex = table.loc["vertex"]
    assert (vertex["interval_high"] / vertex["interval_low"]) ** 0.5 - 1 < 0.3
    assert table.loc["potts", "transition_width"] >= 1.0


def test_dask_sweep_of_an_accuracy_knob(tmp_path):
    out = run_example("dask_sweep", tmp_path)
    table = pd.read_csv(out / "epsilon_sweep.csv")
    assert table["epsilon"].tolist() == [0.1, 0.07, 0.05]
    # v0 = 0.15 m/s is twice the threshold: the LB leads the foam whatever epsilon (by more
    # than 3 standard errors; the runs of 4 flow lengths are too short for the migration
    # verdict, which also counts T1s). An accuracy knob changes the answer by less than the
    # regime: the LB velocities stay within a factor 2 of each other (measured spread
    # 0.022-0.028 m/s, the T1 sequence differs with epsilon).
    velocity = table["lb_relative_velocity"]
    assert (velocity > 3 * table["stderr"]).all(), table
    assert velocity.max() < 2 * velocity.min(), table
    assert (table["steps"] > 0).all()
