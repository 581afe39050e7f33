"""Hard cases that must stay numerically stable (the catalogue grows with every one we meet).

Each case is a scene that once misbehaved; the test states what went wrong and asserts the
physical or numerical fact that now holds.
"""

from __future__ import annotations

import numpy as np

import compare
from vertex.topology import check_topology, edge_lengths

HARD_CASES = {
    # A 3-sided bubble squeezed by a flow far above threshold (Ca ~ 0.08): every step wants a T1
    # on one of its films, and every one is refused (it would leave the bubble 2 sides). Before
    # the fix the refused film went on shrinking and one row was logged per step: the run filled
    # 5 GB of memory and never finished.
    "squeezed-triangle": [
        "foam.nx=12",
        "foam.ny=8",
        "large_bubble.area_ratio=12",
        "run.duration=10",
        "run.transient=2.5",
        "effects.flow.velocity=1.92",
    ],
}


def test_refused_t1s_are_logged_once_and_a_broken_network_ends_the_run():
    """The squeezed triangle: memory stays bounded, and the run never goes on silently broken.

    Known limit, kept here on purpose: at this velocity (25 times the threshold) two films still
    end up crossing after about 5 flow lengths; the run now detects it at the next sample, stops
    there, ends the measurement window at the last valid sample and says so in the notes.
    """
    result = compare.run("default", "vertex", overrides=HARD_CASES["squeezed-triangle"])
    summary = result.summary
    rows = len(result.model_run.trajectory)
    assert np.isfinite(result.trajectory["lb_x"]).all()
    if summary["network_invalid_at"] is None:
        check_topology(result.model_run.state.mesh)
        assert edge_lengths(result.model_run.state.mesh).min() > 0
    else:
        assert summary["window_cut_short"]
        assert any("became invalid" in note for note in summary["notes"])
        assert rows < summary["scene"]["run"]["samples"]
        # The window ends at the last sample taken while the network was valid.
        assert summary["window"][1] <= result.trajectory["time"].iloc[-1] + 1e-12
