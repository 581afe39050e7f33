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
    The same happens at 0.00516 s with ``per_step = "all"``, the paper's T1 rule, time-step
    safety 0.25 or half the displacement cap (measured): not a numerical artefact. The scene's
    ``effects.film_contact`` reconnects that corner (the next test).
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


def _squeezed_with_contacts(extra: list[str]):
    """The squeezed-triangle case with ``effects.film_contact`` through the adapter, the
    invariants checked at every sample (the catalogue's probe); returns (run, probe, model)."""
    from compare import api
    from compare.foam.build import build_foam
    from compare.scene import load_scene
    from tests.hard.test_catalogue import InvariantProbe

    class Probe(InvariantProbe):
        def after_sample(self, model, time, adapter=None):
            self.model = model
            super().after_sample(model, time, adapter)

    scene = load_scene(
        "default",
        [*HARD_CASES["squeezed-triangle"], "effects.film_contact.distance=0.01", *extra],
    )
    timed, _ = api.model_time_scene(scene, "vertex")
    probe = Probe("vertex")
    run = api._adapter("vertex")(timed, build_foam(scene), checkpoints=probe)
    return run, probe, probe.model


def test_film_contacts_carry_the_squeezed_triangle_past_its_closed_corner():
    """With ``effects.film_contact`` the corner that ended the run is reconnected, and the run
    goes on with the invariants at every sample; a safer step does the same.

    The first contact is the geometry that broke the run without it: hexagon 53's corner at
    vertex 129 closed, its 0.20-long side 207 lying on the LB's film 168, vertex 132 within
    0.01 of it (measured 0.0098 at 0.2278 reduced; it broke at 0.2295 without the effect).
    Known limit, kept here on purpose: the run still stops before its end. Measured at 0.5348
    of 0.73 reduced (26 contacts, no film reconnected more than 6 times; before the flip-back
    rules of vertex/film_contact.py, 136 contacts, film 207 reconnected 89 times, stop at
    0.546 at a neck) where film 137 (0.051 long, about epsilon) has both its end corners
    closed: in place closes the other one, the paper's T1 would cross film 101, and vertex 83
    goes through film 103 of bubble 30. The neck split (effects.film_contact.neck = "split")
    is not reached before that. Tolerances: the safer run (time-step safety 0.25) stopped at
    0.53482 against 0.53477, at the same films; asserted 0.01 reduced and 0.03 sqrt(A) on the
    LB path.
    """
    run, probe, model = _squeezed_with_contacts([])
    assert probe.samples > 400 and probe.problems == []
    done = [e for e in model.contact_events if not e["refused"]]
    first = done[0]
    assert (first["bubble"], first["vertex"], first["film"], first["edge"]) == (53, 132, 168, 207)
    assert first["kind"] == "in place" and first["time"] < 0.2295
    assert model.invalid_time > 2.0 * 0.2295  # well past where it broke without contacts
    assert model.step_failure is not None and model.step_failure["halvings"] == 6
    # No reconnection back and forth (a physical criterion, not a cap: a side below epsilon
    # gets the paper's T1, in place needs the other corner open by twice the distance).
    flips = np.bincount([e["edge"] for e in done])
    assert flips.max() <= 10
    safer_run, safer_probe, safer = _squeezed_with_contacts(["vertex.time_step_safety=0.25"])
    assert safer_probe.problems == []
    safer_first = next(e for e in safer.contact_events if not e["refused"])
    assert safer_first["edge"] == 207 and abs(safer_first["time"] - first["time"]) < 1e-3
    assert abs(safer.invalid_time - model.invalid_time) < 0.01
    rows = min(len(run.trajectory), len(safer_run.trajectory))
    size = run.length_scale
    for column in ("lb_x", "lb_y"):
        ours = run.trajectory[column].to_numpy(float)[:rows]
        theirs = safer_run.trajectory[column].to_numpy(float)[:rows]
        assert np.max(np.abs(ours - theirs)) < 0.03 * size
