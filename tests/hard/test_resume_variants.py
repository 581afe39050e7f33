"""Resumed runs of the set-ups the subprocess test does not cover, in this process (cheaper).

A Checkpointer that raises after its second checkpoint stands in for the kill; the run is then
resumed from the folder by a fresh one. Summary (but the wall time), trajectory and T1 events
must equal those of the run without checkpoints, NaN for NaN.
"""

from __future__ import annotations

import math

import pytest

import compare.checkpoints as checkpoints
from compare import api

real_checkpointer = checkpoints.Checkpointer


class Killed(Exception):
    """The stand-in for SIGKILL."""


class KilledAfterTwo(real_checkpointer):
    def after_sample(self, model, time, adapter=None):
        super().after_sample(model, time, adapter)
        if self.saved >= 2:
            raise Killed


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


@pytest.mark.parametrize(
    ("model", "overrides"),
    [
        ("potts", ["potts.drive=channel", "run.duration=6"]),  # injection, outlet, ledger
        ("potts", ["potts.tile_size=24", "run.duration=6"]),  # tiled sweep, counter streams
        ("vertex", ["large_bubble=off", "run.duration=4"]),  # no LB: NaN LB columns
    ],
    ids=["potts-channel", "potts-tiles", "vertex-no-lb"],
)
def test_a_resumed_run_equals_the_uninterrupted_one(model, overrides, tmp_path, monkeypatch):
    reference = api.run("quick", model, overrides)
    monkeypatch.setattr(checkpoints, "Checkpointer", KilledAfterTwo)
    with pytest.raises(Killed):
        api.run("quick", model, overrides, checkpoint_dir=tmp_path, checkpoint_every=1.0)
    monkeypatch.setattr(checkpoints, "Checkpointer", real_checkpointer)
    resumed = api.run("quick", model, overrides, checkpoint_dir=tmp_path, checkpoint_every=1.0)
    expected, got = dict(reference.summary), dict(resumed.summary)
    expected.pop("wall_seconds"), got.pop("wall_seconds")
    # Where the relaxed start came from (computed, or reused from this process's memory: the
    # second run of a foam reuses the first one's) is provenance, not the run.
    for summary in (expected, got):
        summary.pop("relax_reused", None)
        if isinstance(summary.get("relax"), dict):
            summary["relax"] = {k: v for k, v in summary["relax"].items() if k != "reused"}
    assert _same(expected, got)
    assert reference.trajectory.equals(resumed.trajectory)
    assert reference.t1_events.equals(resumed.t1_events)
