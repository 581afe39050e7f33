"""effects.t2 (vertex.t2): a squeezed three-sided bubble disappears, the network stays valid.

Asserted: one T2 takes V, E, F down by 2, 3, 1 and leaves a valid torus network (degree 3,
V - E + F = 0, positive areas summing to the box, no crossing films); the refusals; a triangle
whose gas has (nearly) gone is removed during a run with the invariants intact at every sample,
its area and reference area recorded; a run checkpointed after a T2 resumes bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from vertex import GasPressure, LineTension, PlateFriction, T1Settings, TimeStepRule, VertexModel
from vertex.t2 import apply_t2, t2_candidates
from vertex.topology import check_topology, face_walk_reference

from .test_hard_cases import _refusing_triangle
from .test_topology import honeycomb

TRIANGLE = 20  # the three-sided bubble of _refusing_triangle


def test_t2_removes_the_triangle_and_keeps_a_valid_torus_network():
    mesh = _refusing_triangle()
    before = (mesh.n_vertices, mesh.n_edges, mesh.n_bubbles)
    area_before = face_walk_reference(mesh)[0]
    target_sum = mesh.target_area.sum()
    record = apply_t2(mesh, TRIANGLE)
    assert not record.refused, record.reason
    assert (mesh.n_vertices, mesh.n_edges, mesh.n_bubbles) == (
        before[0] - 2,
        before[1] - 3,
        before[2] - 1,
    )
    check_topology(mesh)  # degree 3, V - E + F = 0, areas > 0 summing to the box, no crossing
    assert record.area == pytest.approx(area_before[TRIANGLE], rel=1e-9)
    assert mesh.target_area.sum() == pytest.approx(target_sum - record.target_area, rel=1e-12)
    # The other bubbles keep their ids in order, and the triangle's area went to its neighbours.
    kept = record.bubble_map >= 0
    after = face_walk_reference(mesh)[0]
    assert np.sum(after - area_before[kept]) == pytest.approx(area_before[TRIANGLE], rel=1e-9)


def test_t2_is_refused_where_it_would_not_be_a_triangle_collapse():
    mesh = honeycomb(6, 4, jitter=0.05, seed=1)
    record = apply_t2(mesh, 3)  # a hexagon
    assert record.refused and "6 sides" in record.reason
    assert mesh.n_bubbles == 24
    lb = _refusing_triangle()
    lb.large_bubble = TRIANGLE
    assert apply_t2(lb, TRIANGLE).refused


def test_candidates_are_small_and_three_sided_only():
    mesh = _refusing_triangle()
    areas = face_walk_reference(mesh)[0]
    assert t2_candidates(mesh, areas, 10.0).tolist() == [TRIANGLE]
    assert t2_candidates(mesh, areas, 0.5 * areas[TRIANGLE]).size == 0


def _squeezed(t2_max_area):
    """The triangle of _refusing_triangle with its gas (nearly) gone (reference area 1e-6 A):
    tension squeezes it while T1s on its films are refused, under a flow of 0.5 U."""
    mesh = _refusing_triangle()
    mesh.target_area[TRIANGLE] = 1e-6
    return VertexModel(
        mesh,
        (LineTension(1.0), GasPressure(10.0)),
        PlateFriction(),
        TimeStepRule(),
        T1Settings(0.05, 1.5),
        flow_velocity=0.5,
        t2_max_area=t2_max_area,
    )


def test_a_squeezed_triangle_is_removed_and_the_run_reaches_its_end():
    model = _squeezed(0.01)
    problems = []

    def check(elapsed, duration):
        try:
            check_topology(model.mesh)
        except ValueError as error:
            problems.append(str(error))

    result = model.run(2.0, 21, check)
    assert problems == []
    assert result.state.time >= 2.0 and len(result.samples["time"]) == 21
    done = [e for e in model.t2_events if not e["refused"]]
    assert [e["bubble"] for e in done] == [TRIANGLE]
    assert 0 < done[0]["area"] < 0.01
    assert result.state.t2_area_lost == pytest.approx(done[0]["area"])
    assert result.state.t2_target_area_lost == pytest.approx(1e-6)
    assert np.isfinite(result.samples["mean_foam_vx"][1:]).all()
    # Without T2 the triangle lives on squeezed (below 0.01 A) and, its pressure stiff, it
    # bounds the step: measured 6366 steps against 335 with the T2 for the same 2 time units.
    plain = _squeezed(None)
    kept = plain.run(2.0, 21)
    assert kept.state.steps > 5 * result.state.steps
    assert face_walk_reference(plain.mesh)[0][TRIANGLE] < 0.01


def test_a_run_checkpointed_after_a_t2_resumes_bit_for_bit():
    whole = _squeezed(0.01).run(1.0, 11)
    saved = {}
    model = _squeezed(0.01)

    def keep(elapsed, duration):
        if model.state.t2_total and "data" not in saved:
            saved["data"] = model.checkpoint()

    model.run(1.0, 11, keep)
    assert "data" in saved
    resumed = _squeezed(0.01)
    resumed.restore(saved["data"])
    again = resumed.run(1.0, 11)
    for name, values in whole.samples.items():
        np.testing.assert_array_equal(values, again.samples[name], err_msg=name)
    np.testing.assert_array_equal(resumed.mesh.positions, whole.state.mesh.positions)


def test_t2_costs_nothing_when_the_scene_does_not_list_it(monkeypatch):
    """Without ``effects.t2`` the T2 scan is never called (the same run takes no T2 path)."""

    def fail(*args, **kwargs):
        raise AssertionError("the T2 scan ran although effects.t2 is absent")

    monkeypatch.setattr(VertexModel, "_t2", fail)
    result = _squeezed(None).run(0.05, 3)
    assert result.state.t2_total == 0 and result.state.steps > 0
