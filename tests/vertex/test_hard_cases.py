"""Hard cases that must stay numerically stable (the catalogue grows with every one we meet).

Each case is a scene that once misbehaved; the test states what went wrong and asserts the
physical or numerical fact that now holds.
"""

from __future__ import annotations

import numpy as np
import pytest

import compare
from vertex import GasPressure, LineTension, PlateFriction, T1Settings, TimeStepRule, VertexModel
from vertex.topology import apply_t1, edge_lengths

from .test_topology import honeycomb as honeycomb_with_jitter
from .test_topology import shrink, sides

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


def _refusing_triangle():
    """A jittered 8 x 6 honeycomb in which bubble 20 was made a triangle by three T1s, with one
    of its films then shrunk below epsilon: every step wants a T1 there, and each is refused."""
    mesh = honeycomb_with_jitter(8, 6, jitter=0.1, seed=4)
    bubble = 20
    while sides(mesh)[bubble] > 3:
        own = np.flatnonzero(
            (mesh.half_edge_face[0::2] == bubble) | (mesh.half_edge_face[1::2] == bubble)
        )
        edge = int(own[np.argmax(edge_lengths(mesh)[own])])
        shrink(mesh, edge, 0.05)
        assert not apply_t1(mesh, edge, 0.075).refused
    own = np.flatnonzero(
        (mesh.half_edge_face[0::2] == bubble) | (mesh.half_edge_face[1::2] == bubble)
    )
    shrink(mesh, int(own[0]), 0.02)
    return mesh


def test_refused_t1s_are_logged_once_until_the_topology_changes(monkeypatch):
    """Every refusal is counted; a film refused again before any T1 is performed is not
    re-logged (the squeezed triangle once logged one row per step and filled 5 GB).

    The record stream the model receives is captured, and the log it should keep is derived
    from it: the first refusal of each film in each interval between performed T1s. The log
    must be exactly that, and the refusal counter the length of the whole stream. Measured:
    298 refusals over 505 steps, 2 of them logged.
    """
    stream = []
    record_t1s = VertexModel._record_t1s

    def spy(self, records):
        stream.append([(int(r.edge), bool(r.refused)) for r in records])
        record_t1s(self, records)

    monkeypatch.setattr(VertexModel, "_record_t1s", spy)
    model = VertexModel(
        _refusing_triangle(),
        (LineTension(1.0), GasPressure(100.0)),
        PlateFriction(),
        TimeStepRule(),
        # The paper's rule: it tries the held film at every step, which is what fills a log
        # (the refractory default tries only shrinking films and refuses 21 times here).
        T1Settings(0.05, 1.5, rule="paper"),
    )
    result = model.run(0.5, 11)
    expected, seen = [], set()
    for edge, refused in (record for step in stream for record in step):
        if not refused:
            seen.clear()
            expected.append((edge, False))
        elif edge not in seen:
            seen.add(edge)
            expected.append((edge, True))
    refusals = sum(refused for step in stream for _, refused in step)
    logged = [(e["edge"], e["refused"]) for e in result.t1_events]
    assert logged == expected
    assert result.state.t1_refused == refusals
    # The case is a real one: the same film was refused on many steps, far more than logged.
    assert refusals > 100 * sum(refused for _, refused in logged)
    assert result.state.t1_total == sum(not refused for _, refused in logged)


def test_a_network_that_breaks_ends_the_run_at_its_last_valid_sample():
    """The squeezed triangle: the run never goes on silently broken.

    Known limit, kept here on purpose: at this velocity (25 times the threshold) a corner of
    hexagon 53 meets the LB's 2.37-long straight film 168 after about 5 flow lengths (not the
    triangle: ``effects.t2`` changes nothing here). The step guard rejects that step and halves
    dt six times; the floor still crosses, so the run stops at step 1499 (0.229 reduced time)
    with the network as before that step, ends the window at the last valid sample and says so.
    """
    result = compare.run("default", "vertex", overrides=HARD_CASES["squeezed-triangle"])
    summary = result.summary
    rows = len(result.model_run.trajectory)
    assert np.isfinite(result.trajectory["lb_x"]).all()
    assert summary["network_invalid_at"] is not None
    assert summary["window_cut_short"]
    assert any("became invalid" in note for note in summary["notes"])
    assert rows < summary["scene"]["run"]["samples"]
    # The window ends at the last sample taken while the network was valid, before the break.
    assert summary["window"][1] == pytest.approx(result.trajectory["time"].iloc[-1], abs=1e-12)
    assert summary["window"][1] < summary["network_invalid_at"]
