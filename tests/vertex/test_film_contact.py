"""effects.film_contact (vertex.film_contact): a bubble's corner closed onto its own film.

A corner of a honeycomb bubble is closed by hand (its side e1 laid along e2 at a gap below the
contact distance); the reconnection must leave a valid network with every vertex where it was
and move gas only between the four bubbles around e1, by the sliver and one triangle.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from tests.vertex.test_topology import honeycomb, sides
from vertex import GasPressure, LineTension, PlateFriction, T1Settings, TimeStepRule, VertexModel
from vertex.film_contact import ContactWatch, contact_pairs, resolve_contact
from vertex.geometry import face_areas, face_first_half_edges
from vertex.step_guard import network_problem
from vertex.topology import check_topology, edge_lengths

GAP = 0.004  # [sqrt(A)], below the default contact distance 0.01


def _closed_corner(fraction=0.35):
    """A 6 x 4 honeycomb whose bubble 9 has its corner at vertex a closed: the neighbour v
    (one side e1 away) is moved onto the far side e2 = (a, b) of a, at GAP from it, inside the
    bubble. Returns (mesh, v, e1, e2)."""
    mesh = honeycomb(6, 4)
    bubble = 9
    start = int(np.flatnonzero(mesh.half_edge_face == bubble)[0])
    h = start
    while True:
        nxt = int(mesh.half_edge_next[h])
        # e1 = h (v -> a), e2 = nxt (a -> b): lay v along e2, at 0.35 of its length
        v = int(mesh.edge_vertices[h >> 1, h & 1])
        a = int(mesh.edge_vertices[nxt >> 1, nxt & 1])
        trial = mesh.copy()
        step = mesh.edge_shift[nxt >> 1] * (1 - 2 * (nxt & 1)) * mesh.box
        head = int(mesh.edge_vertices[nxt >> 1, 1 - (nxt & 1)])
        along = mesh.positions[head] + step - mesh.positions[a]
        inward = np.array([-along[1], along[0]]) / np.hypot(*along)  # left of e2: inside B
        back = mesh.edge_shift[h >> 1] * (1 - 2 * (h & 1)) * mesh.box  # a seen from v
        trial.positions[v] = mesh.positions[a] - back + fraction * along + GAP * inward
        if network_problem(trial) is None:
            return trial, v, h >> 1, nxt >> 1
        h = nxt
        if h == start:
            raise AssertionError("no corner of bubble 9 could be closed validly")


def test_a_closed_corner_is_found_and_reconnected_with_no_vertex_moved():
    mesh, v, e1, e2 = _closed_corner()
    vertex_half, side_half, gap, clearance = contact_pairs(mesh, face_first_half_edges(mesh), 0.01)
    assert vertex_half.size >= 1
    assert gap[0] == pytest.approx(GAP, rel=1e-9) and clearance == gap[0]
    assert side_half[0] >> 1 == e2
    assert int(mesh.edge_vertices[vertex_half[0] >> 1, vertex_half[0] & 1]) == v
    before_areas, before_positions = face_areas(mesh), mesh.positions.copy()
    before_sides = sides(mesh)
    counts = (mesh.n_vertices, mesh.n_edges, mesh.n_bubbles)
    record = resolve_contact(mesh, int(vertex_half[0]), int(side_half[0]), gap[0], 0.05, 0.075)
    assert not record.refused, record.reason
    assert record.kind == "in place" and record.edge == e1 and record.film == e2
    check_topology(mesh)  # degree 3, V - E + F = 0, positive areas summing to the box, no crossing
    assert (mesh.n_vertices, mesh.n_edges, mesh.n_bubbles) == counts
    np.testing.assert_array_equal(mesh.positions, before_positions)
    # A T1's side counts: the two bubbles beside e1 lose a side, the two at its ends gain one.
    change = sides(mesh) - before_sides
    assert sorted(change[change != 0]) == [-1, -1, 1, 1]
    # Gas moves only among those four: B's sliver (|e2| GAP / 2 at most) and one triangle.
    moved = face_areas(mesh) - before_areas
    assert np.count_nonzero(np.abs(moved) > 1e-12) <= 4
    assert abs(moved.sum()) < 1e-12
    assert abs(moved[record.bubble]) <= 0.5 * edge_lengths(mesh).max() * GAP
    assert record.area_moved == pytest.approx(np.abs(moved).max())
    # The contact is gone: v is now an end of e2.
    assert v in mesh.edge_vertices[e2]


def test_a_short_film_is_not_a_closed_corner():
    """A vertex near a film only because the side between them is short (a regular corner of
    120 degrees) is the T1 rule's: refused, and refused again only while it stays so."""
    mesh = honeycomb(6, 4)
    edge = 0
    tail, head = mesh.edge_vertices[edge]
    vector = mesh.positions[head] + mesh.edge_shift[edge] * mesh.box - mesh.positions[tail]
    mesh.positions[head] = mesh.positions[tail] + 0.01 * vector / np.hypot(*vector)
    mesh.positions[head] -= mesh.edge_shift[edge] * mesh.box
    vertex_half, side_half, gap, _ = contact_pairs(mesh, face_first_half_edges(mesh), 0.01)
    assert vertex_half.size  # 0.01 * sin(120 deg) = 0.0087 < 0.01
    record = resolve_contact(mesh, int(vertex_half[0]), int(side_half[0]), gap[0], 0.05, 0.075)
    assert record.refused and not record.lasting
    assert "short film" in record.reason


def test_the_watch_scans_only_when_the_clearance_may_be_below_the_distance():
    watch = ContactWatch(0.01)
    velocity = np.array([[1.0, 0.0], [0.0, 0.5]])
    assert watch.due(velocity, 1e-3)  # never measured
    watch.budget = 0.05
    assert not watch.due(velocity, 1e-3)  # 0.05 - 2 * 1 * 1e-3 = 0.048 > 0.01
    assert watch.budget == pytest.approx(0.048)
    assert watch.due(velocity, 0.02)  # 0.048 - 0.04 < 0.01
    with pytest.raises(ValueError, match="distance"):
        ContactWatch(0.0)


def _contact_model(mesh, distance=0.01):
    return VertexModel(
        mesh,
        (LineTension(1.0), GasPressure(10.0)),
        PlateFriction(),
        TimeStepRule(),
        T1Settings(),
        contact_distance=distance,
    )


def test_a_run_reconnects_the_corner_and_resumes_bit_for_bit():
    """In a run the closed corner is reconnected after the first step; a checkpoint taken
    after it (the watch's bound and the contact log included) resumes bit for bit."""
    mesh, _, e1, _ = _closed_corner()
    original = _contact_model(mesh)
    original.run(0.01, 3)
    done = [e for e in original.contact_events if not e["refused"]]
    assert done and done[0]["edge"] == e1 and original.state.contact_total == len(done)
    check_topology(original.mesh)
    saved = pickle.loads(pickle.dumps(original.checkpoint()))
    resumed = _contact_model(mesh)
    resumed.restore(saved)
    expected, got = original.run(0.02, 5), resumed.run(0.02, 5)
    for column, values in expected.samples.items():
        assert np.array_equal(values, got.samples[column], equal_nan=True), column
    assert original.contact_events == resumed.contact_events
    assert original.contact.budget == resumed.contact.budget


def test_nothing_is_scanned_when_the_scene_does_not_list_it(monkeypatch):
    def fail(self, info):
        raise AssertionError("the contact scan ran although effects.film_contact is absent")

    monkeypatch.setattr(VertexModel, "_film_contact", fail)
    mesh, _, _, _ = _closed_corner()
    model = _contact_model(mesh, distance=None)
    model.run(0.002, 2)  # the closed corner stays: only the step guard would stop the run
    assert model.contact is None and model.contact_events == []


def test_a_short_side_gets_the_papers_t1_and_its_hysteresis():
    """A closed corner whose side e1 is shorter than epsilon gets the paper's T1, which gives
    e1 the length epsilon' (0.075): in place it would keep 0.03 and the corner at its other end
    would close next (film 207 of the squeezed-triangle case flipped 89 times at 0.19 epsilon)."""
    mesh, _, e1, _ = _closed_corner(fraction=0.05)
    assert edge_lengths(mesh)[e1] < 0.05
    vertex_half, side_half, gap, _ = contact_pairs(mesh, face_first_half_edges(mesh), 0.01)
    record = resolve_contact(mesh, int(vertex_half[0]), int(side_half[0]), gap[0], 0.05, 0.075)
    assert not record.refused, record.reason
    assert record.kind == "T1" and record.edge == e1
    assert edge_lengths(mesh)[e1] == pytest.approx(0.075, rel=1e-9)
    check_topology(mesh)


def _pinched_hexagon(gap=0.004):
    """A 6 x 4 honeycomb whose bubble 9 is pinched: one corner v pushed across the bubble to
    within ``gap`` of its opposite film, a neck with two sides on one side and three on the
    other. Returns (mesh, vertex half-edge, side half-edge)."""
    mesh = honeycomb(6, 4)
    bubble = 9
    start = int(np.flatnonzero(mesh.half_edge_face == bubble)[0])
    cycle = [start]
    while int(mesh.half_edge_next[cycle[-1]]) != start:
        cycle.append(int(mesh.half_edge_next[cycle[-1]]))
    vertex_half, side_half = cycle[0], cycle[2]
    v = int(mesh.edge_vertices[vertex_half >> 1, vertex_half & 1])
    points = [mesh.positions[v]]
    for h in cycle:
        e, s = h >> 1, h & 1
        tail, head = mesh.edge_vertices[e, s], mesh.edge_vertices[e, 1 - s]
        step = mesh.positions[head] + (1 - 2 * s) * mesh.edge_shift[e] * mesh.box
        points.append(points[-1] + step - mesh.positions[tail])
    tail, head = points[2], points[3]
    along = head - tail
    inward = np.array([-along[1], along[0]]) / np.hypot(*along)
    mesh.positions[v] = tail + 0.5 * along + gap * inward
    assert network_problem(mesh) is None
    return mesh, vertex_half, side_half


def test_a_pinched_neck_splits_its_bubble_with_the_gas_shared_by_area():
    """effects.film_contact.neck = "split": the facing films meet and one film forms across the
    neck. A T1's counts are not enough: V + 2, E + 3, F + 1 (V - E + F stays 0), every vertex
    trivalent, the total area exact, the film's far bubble's area exact (the new vertices lie on
    its film), no vertex moved, and the reference area shared so that both parts keep B's
    ratio of reference to actual area (B's pressure)."""
    from vertex.neck import split_neck

    mesh, vertex_half, side_half = _pinched_hexagon()
    bubble, far = int(mesh.half_edge_face[side_half]), int(mesh.half_edge_face[side_half ^ 1])
    before = face_areas(mesh)
    work, record = split_neck(mesh, vertex_half, side_half, 0.075, 0.01)
    assert work is not None, record.reason
    check_topology(work)
    assert (work.n_vertices, work.n_edges, work.n_bubbles) == (
        mesh.n_vertices + 2,
        mesh.n_edges + 3,
        mesh.n_bubbles + 1,
    )
    np.testing.assert_array_equal(work.positions[: mesh.n_vertices], mesh.positions)
    after = face_areas(work)
    assert after.sum() == pytest.approx(before.sum(), rel=1e-12)
    assert after[far] == pytest.approx(before[far], rel=1e-12)
    new = record.new_bubble
    assert after[new] <= after[bubble]
    ratio = work.target_area[[bubble, new]] / after[[bubble, new]]
    assert ratio[0] == pytest.approx(ratio[1], rel=1e-12)
    assert work.target_area.sum() == pytest.approx(mesh.target_area.sum(), rel=1e-12)
    # Gas moves only into the bubble beyond v's cut film: a thin triangle, s |f| sin / 2.
    change = after[: mesh.n_bubbles].copy()
    change[bubble] += after[new]
    change -= before
    assert np.count_nonzero(np.abs(change) > 1e-12) <= 2
    assert record.area_moved == pytest.approx(np.abs(change).max(), rel=1e-9)
    assert record.area_moved < 0.075 * edge_lengths(mesh).max()
    # The parts are bubbles of at least three sides.
    assert sides(work)[new] >= 3 and sides(work)[bubble] >= 3
