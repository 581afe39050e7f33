"""The compare adapter of the Potts model: a scene in, a ModelRun with the contract columns out."""

import subprocess
import sys

import numpy as np
import pytest

from compare.adapters.potts import run_potts
from compare.foam.build import build_foam
from compare.result import REQUIRED_TRAJECTORY, T1_COLUMNS
from compare.scene import load_scene

QUICK = [
    "run.duration=300",
    "run.transient=50",
    "run.samples=30",
    "run.duration_unit='model_time'",
    "potts.temperature=1.0",
    "potts.relax_mcs=200",
]


def test_quick_scene_runs_with_the_contract_columns():
    scene = load_scene("quick", QUICK)
    network = build_foam(scene)
    run = run_potts(scene, network)
    assert set(REQUIRED_TRAJECTORY) <= set(run.trajectory.columns)
    assert list(run.t1_events.columns) == list(T1_COLUMNS)
    assert run.steps == 300 and run.trajectory["time"].iloc[-1] == pytest.approx(300, abs=0.01)
    state = run.state["state"]
    assert state.area.sum() == state.labels.size  # periodic: area conserved exactly
    # The inflated LB grew to its target (7 bubbles) during the relaxation, within 5 %.
    pixels = run.summary_extra["pixels_per_bubble"]
    lb_area = run.trajectory["lb_area"].iloc[-1]
    assert lb_area == pytest.approx(7 * pixels, rel=0.05)
    # The feedback imposes v0 = effects.flow.velocity pixels/MCS on the small bubbles.
    mean_x_velocity = run.trajectory["mean_foam_vx"].iloc[1:].mean()
    assert mean_x_velocity == pytest.approx(scene["effects.flow.velocity"], rel=0.1)


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("potts.neighbour_order=7", "potts.neighbour_order"),
        ("potts.temperature=-1", "potts.temperature"),
        ("potts.pixels_per_bubble=9", "potts.pixels_per_bubble"),
        ("potts.tile_size=4", "potts.tile_size"),
        ("potts.tile_visit_mcs=0", "potts.tile_visit_mcs"),
        ("potts.threads=0", "potts.threads"),
    ],
)
def test_bad_input_exits_2_naming_the_key_and_leaves_nothing(tmp_path, override, key):
    out = tmp_path / "out"
    command = [sys.executable, "-m", "compare", "run", "quick", "--model", "potts", "--quiet"]
    done = subprocess.run(
        [*command, "--set", override, "--out", str(out)], capture_output=True, text=True
    )
    assert done.returncode == 2
    assert key in done.stderr
    assert not out.exists()


def test_neighbour_changes_are_paired_into_t1_rows():
    scene = load_scene("quick", [*QUICK, "effects.flow.velocity=0.15", "run.duration=1000"])
    run = run_potts(scene, build_foam(scene))
    events = run.t1_events
    assert len(events) == run.trajectory["t1_total"].iloc[-1] > 20
    bubbles = events[["bubble_a", "bubble_b", "bubble_c", "bubble_d"]].to_numpy()
    paired = (bubbles >= 0).all(axis=1)
    # A T1 is one loss and one gain of four distinct bubbles: most changes pair up (74 of 90).
    assert paired.mean() > 0.6
    assert all(len(set(row)) == 4 for row in bubbles[paired])
    lb = run.summary_extra["large_bubble_label"]
    assert np.array_equal(events["involves_lb"], (bubbles == lb).any(axis=1))
    assert run.trajectory["t1_lb"].iloc[-1] == events["involves_lb"].sum() > 0


def test_tiled_scene_runs_on_tiles_with_the_imposed_flux():
    # The quick lattice cut into 16-pixel tiles, visited 0.25 MCS at a time: the run uses the
    # tiled boundary set and the feedback still imposes v0 on the small bubbles.
    overrides = [*QUICK, "potts.tile_size=16", "effects.flow.velocity=0.05"]
    run = run_potts(load_scene("quick", overrides), build_foam(load_scene("quick", overrides)))
    state = run.state["state"]
    assert state.tile_count.size > 20 and state.n_boundary == state.tile_count.sum()
    assert state.area.sum() == state.labels.size
    assert run.trajectory["mean_foam_vx"].iloc[1:].mean() == pytest.approx(0.05, rel=0.1)
