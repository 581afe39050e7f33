"""Runs whose verdict is settled stop early: the stopped run is the full run's prefix, says so,
and keeps the full run's verdict; velocity curves never stop early."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from compare import api
from compare.analysis import MIGRATION_DISPLACEMENT, MIGRATION_T1S, measure_window
from compare.experiments import SweepOptions, classify_each, velocity_curve
from compare.scene import load_scene
from compare.settled import MARGIN, PLUG_ERRORS, SettleRule, prefix

# The quick vertex foam well above its threshold (~0.05 m/s): the LB migrates within the window.
FAST = ["effects.flow.velocity=0.15"]


def _replayed_stop(result, mode: str) -> tuple[float, str] | None:
    """Where the rule stops when replayed on the full run's prefixes (sample by sample)."""
    summary, model_run = result.summary, result.model_run
    rule = SettleRule(mode, summary["model_transient"], summary["model_duration"])
    for t in model_run.trajectory["time"].to_numpy(float):
        if rule.due(t):
            settled = rule.settled(prefix(model_run, t))
            if settled:
                return float(t), settled
    return None


# A quick Potts plug run that the plug rule (margin 2: the reach below 0.25 d) settles at 0.68
# of the run: one of the runs of the quick Potts threshold search of
# benchmarks/bench_time_to_answer.py (its p(v0) is wide: plug and migrating runs from 0.016
# to 0.22 pixel/MCS). The run at 0.85 x 0.0555 used before settles only without the margin.
SLOW_POTTS = ["effects.flow.velocity=0.06284405215263703", "foam.seed=2"]


@pytest.mark.parametrize(
    "model, overrides, mode, verdict",
    [("vertex", FAST, "migrating", "migrating"), ("potts", SLOW_POTTS, "both", "plug")],
)
def test_stopped_run_is_the_prefix_of_the_full_run(model, overrides, mode, verdict):
    """Online and replayed rules stop at the same sample; the stopped trajectory equals the full
    run's up to there bit for bit (same seed, same state), with the full run's verdict."""
    full = api.run("quick", model, overrides)
    replay = _replayed_stop(full, mode)
    assert replay is not None, f"this {model} run should settle ({mode})"
    stopped = api.run("quick", model, [*overrides, f"run.stop_when_settled={mode!r}"])
    when = stopped.summary["stopped_early_at"]
    assert when is not None and stopped.summary["stopped_early_rule"].startswith(replay[1])
    # Potts T1s are confirmed potts.flicker_time after they happen, so online may stop later.
    slack = 0.0 if model == "vertex" else full.summary["scene"]["potts"]["flicker_time"] + 10.0
    assert replay[0] <= when <= replay[0] + slack
    traj = full.trajectory
    expected = traj[traj["time"] <= when].reset_index(drop=True)
    # A Potts neighbour change within flicker_time of the stop is not yet confirmed: the full
    # run may later drop it as a flicker (its regain comes after the stop), so the T1 counts
    # are the full run's only up to when - flicker_time; every other column to the stop.
    t1_columns = [c for c in expected.columns if c.startswith("t1_")]
    flicker = full.summary["scene"]["potts"]["flicker_time"] if model == "potts" else 0.0
    final = expected["time"] <= when - flicker
    pd.testing.assert_frame_equal(
        stopped.trajectory.drop(columns=t1_columns),
        expected.drop(columns=t1_columns),
        check_exact=True,
    )
    pd.testing.assert_frame_equal(
        stopped.trajectory.loc[final, t1_columns], expected.loc[final, t1_columns], check_exact=True
    )
    assert stopped.summary["verdict"] == full.summary["verdict"] == verdict
    assert stopped.summary["window"][1] == pytest.approx(when)
    assert any("stopped early" in note for note in stopped.summary["notes"])


def test_migrating_rule_needs_twice_the_verdicts_evidence():
    """Where the rule stops a run as migrating, the window so far already shows MARGIN times the
    displacement and net LB T1s that migration needs (and the full run migrates)."""
    full = api.run("quick", "vertex", FAST)
    t, rule = _replayed_stop(full, "migrating")
    assert rule in ("migrating", "window closed")
    partial = measure_window(prefix(full.model_run, t), full.summary["model_transient"])
    if rule == "migrating":
        size = full.model_run.length_scale
        assert partial.lb_relative_displacement > MARGIN * MIGRATION_DISPLACEMENT * size
        assert partial.t1_lb_in_window >= MARGIN * MIGRATION_T1S
    assert full.summary["migrating"]


def test_plug_rule_keeps_a_margin_of_two():
    """Where the plug rule stops a run, the window so far extrapolated to the run's end at the LB
    velocity + PLUG_ERRORS block errors stays below 0.5 d / MARGIN (half of what migration
    needs), after half the window; and the full run is plug."""
    full = api.run("quick", "potts", SLOW_POTTS)
    t, rule = _replayed_stop(full, "both")
    assert rule == "plug"
    summary = full.summary
    transient, end = summary["model_transient"], summary["model_duration"]
    stats = measure_window(prefix(full.model_run, t), transient)
    assert stats.end - transient >= 0.5 * (end - transient)
    upper = max(stats.lb_relative_velocity + PLUG_ERRORS * stats.lb_velocity_stderr, 0.0)
    reach = stats.lb_relative_displacement + upper * (end - stats.end)
    assert reach < MIGRATION_DISPLACEMENT * full.model_run.length_scale / MARGIN
    assert summary["verdict"] == "plug"


def test_off_is_the_full_run():
    """The default (off) never stops a run: the window reaches the run's end."""
    result = api.run("quick", "vertex", [*FAST, "run.duration=4.0", "run.transient=1.0"])
    assert result.summary["stopped_early_at"] is None
    assert result.summary["scene"]["run"]["stop_when_settled"] == "off"


def test_threshold_runs_stop_but_curve_points_do_not():
    """compare.early_stop reaches the threshold search's runs; the velocity curve at the same v0
    reports the full-window LB velocity (the value of a run with the rule off)."""
    scene = load_scene("quick", [*FAST, "compare.early_stop='migrating'"])
    options = SweepOptions(workers=1)
    (evidence,) = classify_each(scene, "vertex", [0.15], options)
    assert evidence.details["stopped_early_at"] is not None
    # The rule's name only, as the threshold.json and the time-to-answer benchmark read it.
    assert evidence.details["stopped_early_rule"] in ("migrating", "window closed")
    curve = velocity_curve(
        scene.with_overrides(["compare.seeds_per_velocity=1"]), "vertex", [0.15], options
    )
    full = api.run("quick", "vertex", FAST)
    assert curve["lb_relative_velocity"].iloc[0] == full.summary["lb_relative_velocity"]
    assert not math.isclose(evidence.lb_relative_velocity, full.summary["lb_relative_velocity"])


def test_bad_mode_names_the_key():
    with pytest.raises(ValueError, match="run.stop_when_settled = 'sometimes'"):
        SettleRule("sometimes", 0.0, 1.0)
