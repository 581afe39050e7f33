"""Upkeep of the driven line L: after a T1 on one of its edges, and when the LB reaches it."""

import numpy as np
import pytest

from vertex import (
    GasPressure,
    LineTension,
    PlateFriction,
    T1Settings,
    TimeStepRule,
    VertexModel,
    relax,
)
from vertex.flow import line_mean_x, periodic_offset, walk_line
from vertex.geometry import face_first_half_edges, half_edge_vectors
from vertex.integrate import repair_after_t1
from vertex.topology import apply_t1

from .conftest import honeycomb, perturbed

TERMS = (LineTension(1.0), GasPressure(100.0))
T1 = T1Settings(0.05, 1.5, "one")


def _assert_closed_line(mesh, line):
    vectors = half_edge_vectors(mesh)
    tails = mesh.half_edge_tail()
    rise = 0.0
    for a, b in zip(line, np.roll(line, -1), strict=True):
        steps = [h for h in mesh.vertex_half_edges[a] if tails[h ^ 1] == b]
        assert steps, f"L vertices {a} and {b} are not joined by an edge"
        rise += vectors[steps[0], 1]
    assert rise == pytest.approx(mesh.box[1], rel=1e-9)


def test_t1_on_an_edge_of_the_line_rewalks_it():
    mesh = honeycomb(8, 6)
    model = VertexModel(mesh, TERMS, PlateFriction(), TimeStepRule(), T1, 0.1, line_position=5.0)
    line = model.state.line_vertices
    tails = model.mesh.half_edge_tail()
    # an edge with both ends on L (a film of L itself)
    edge = next(
        h >> 1
        for v in line
        for h in model.mesh.vertex_half_edges[v]
        if tails[h ^ 1] in set(line.tolist())
    )
    record = apply_t1(model.mesh, int(edge), 0.075)
    assert not record.refused
    repair_after_t1(model.mesh, model.state.face_first, record)
    model._record_t1s([record])
    assert model.line_events and model.line_events[-1]["reason"] == "t1"
    _assert_closed_line(model.mesh, model.state.line_vertices)
    assert abs(periodic_offset(line_mean_x(model.mesh, model.state.line_vertices), 5.0, 99)) < 1.0


def test_line_through_the_large_bubble_is_detected_and_moved_to_the_far_side():
    # The check runs at every sample (and before the first step). Here L is walked right through
    # the LB's region on purpose; it must be moved before any step is taken with it.
    mesh = honeycomb(12, 8)
    mesh.large_bubble = 4 * 12 + 3
    mesh.target_area[mesh.large_bubble] = 7.0
    relax(mesh, face_first_half_edges(mesh), TERMS, tolerance=1e-6, t1=T1)
    probe = VertexModel(mesh, TERMS, PlateFriction(), TimeStepRule(), T1, 0.3)
    lb_x = probe._lb_centroid()[0]
    radius = np.sqrt(7.0 / np.pi)
    model = VertexModel(
        mesh, TERMS, PlateFriction(), TimeStepRule(), T1, 0.3, line_position=lb_x + 0.3
    )
    assert model._lb_on_line()  # the walk went through the LB's films
    result = model.run(3.0, 20)
    first = result.line_events[0]
    assert first["reason"] == "large_bubble" and first["time"] == 0.0
    assert not model._lb_on_line()
    lb_now = result.samples["lb_x"][-1]
    gap = periodic_offset(lb_now, line_mean_x(model.mesh, model.state.line_vertices), mesh.box[0])
    assert abs(gap) > radius + 0.5
    _assert_closed_line(model.mesh, model.state.line_vertices)
    assert any("because the LB reached it" in note for note in result.notes)


def test_line_in_a_strongly_disordered_foam_is_a_closed_loop():
    # Vertices displaced by up to 0.2 (a third of a film): the greedy walk meets vertices whose
    # neighbours all lie below; walk_line must still return a connected loop wrapping once in y,
    # from the greedy walk or from its cheapest-loop fallback, which is also checked directly.
    from vertex.flow import _cheapest_loop

    mesh = perturbed(honeycomb(40, 26), 0.2, seed=7)
    for x_line in (5.0, 20.0, 51.0):
        _assert_closed_line(mesh, walk_line(mesh, x_line))
    vectors = half_edge_vectors(mesh)
    heads = mesh.half_edge_tail() ^ 0
    heads[0::2], heads[1::2] = mesh.edge_vertices[:, 1], mesh.edge_vertices[:, 0]
    local_x = (mesh.positions[:, 0] - 20.0 + 0.5 * mesh.box[0]) % mesh.box[0] - 0.5 * mesh.box[0]
    start = int(np.argmin(np.abs(local_x)))
    loop = _cheapest_loop(mesh, start, local_x, vectors, heads, 2.0)
    _assert_closed_line(mesh, loop)
    assert np.all(np.abs(local_x[loop]) <= 2.0)
