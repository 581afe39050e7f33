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
from vertex.film_contact import ContactWatch, _cross, contact_pairs, resolve_contact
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


def test_a_closed_corner_is_found_and_reconnected_with_no_vertex_moved(monkeypatch):
    """In place (ORDER set to it alone: "at v" is valid here and would be taken)."""
    import vertex.film_contact as film_contact

    monkeypatch.setattr(film_contact, "ORDER", ("in place",))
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


def test_at_v_moves_the_zip_point_to_v_and_keeps_v_third_film():
    """ "At v" (the default's first construction): Q, joined to a's and v's third films, goes to
    v (where the zip of e1 onto e2 ends); P leaves v along e2' by epsilon' (0.075), the new
    film's length. Asserted: one end of the new film (Q) is where v was, the new film is
    epsilon' long, two vertices moved, gas moves among four bubbles only and the total area is
    exact, the network is valid and the contact gone; and that a reconnection back (``previous``
    naming the pair the film would get) takes in place instead (``BACK_ORDER``)."""
    distance = 0.01
    mesh, v, e1, e2 = _closed_corner()
    vertex_half, side_half, gap, _ = contact_pairs(mesh, face_first_half_edges(mesh), distance)
    before_positions, before_areas = mesh.positions.copy(), face_areas(mesh)
    v_point = mesh.positions[v].copy()
    work = mesh.copy()
    record = resolve_contact(
        mesh, int(vertex_half[0]), int(side_half[0]), gap[0], 0.05, 0.075, distance
    )
    assert not record.refused, record.reason
    assert record.kind == "at v" and record.edge == e1 and not record.back
    check_topology(mesh)
    ends = mesh.edge_vertices[e1]
    points = [mesh.positions[x] for x in ends]
    at_v = [x for x, p in zip(ends, points, strict=True) if np.hypot(*(p - v_point)) < 1e-12]
    assert len(at_v) == 1  # Q sits where v was
    assert edge_lengths(mesh)[e1] == pytest.approx(0.075, rel=1e-9)
    moved = face_areas(mesh) - before_areas
    assert abs(moved.sum()) < 1e-12
    assert np.count_nonzero(np.abs(moved) > 1e-12) <= 4
    assert record.area_moved == pytest.approx(np.abs(moved).max())
    assert np.count_nonzero(np.any(mesh.positions != before_positions, axis=1)) == 2
    _, _, after_gap, _ = contact_pairs(mesh, face_first_half_edges(mesh), distance)
    assert after_gap.size == 0
    # The same contact as a reconnection back: in place, no vertex moved.
    new_pair = tuple(int(mesh.half_edge_face[2 * e1 + k]) for k in (0, 1))
    back = resolve_contact(
        work,
        int(vertex_half[0]),
        int(side_half[0]),
        gap[0],
        0.05,
        0.075,
        distance,
        previous={e1: new_pair},
    )
    assert back.back and back.kind == "in place"
    np.testing.assert_array_equal(work.positions, before_positions)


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


def _thin_wedge_beyond(mesh, v, e1, e2, along=0.30, width=0.03):
    """Make B's wedge beyond v thin too: B's other film f at v (from its other corner w) is
    laid along the rest of e2, w moved to ``along`` past v and ``width`` inside B [sqrt(A)].
    Returns (w, f)."""
    nxt, face = mesh.half_edge_next, mesh.half_edge_face
    own = np.flatnonzero(face == 9)
    h = next(int(x) for x in own if x >> 1 == e1)  # v -> a
    into = next(int(x) for x in own if int(nxt[x]) == h)  # w -> v
    g = int(nxt[h])  # a -> b
    step = lambda x: (  # noqa: E731
        mesh.positions[mesh.edge_vertices[x >> 1, 1 - (x & 1)]]
        + mesh.edge_shift[x >> 1] * (1 - 2 * (x & 1)) * mesh.box
        - mesh.positions[mesh.edge_vertices[x >> 1, x & 1]]
    )
    unit = step(g) / np.hypot(*step(g))
    inward = np.array([-unit[1], unit[0]])
    w = int(mesh.edge_vertices[into >> 1, into & 1])
    w_seen_from_v = mesh.positions[v] - step(into)
    mesh.positions[w] += mesh.positions[v] + along * unit + width * inward - w_seen_from_v
    assert network_problem(mesh) is None
    return w, into >> 1


def _triangle(p, q, r):
    return 0.5 * abs(_cross(q - p, r - p))


def test_the_zip_slides_the_new_corner_until_the_wedge_is_open(monkeypatch):
    """The zip: after the T1's connectivity, B's new corner P (v) slides along the rest e2' of
    e2 to where B's old wedge between e2' and f is REOPEN x distance wide. Asserted: only P
    moves, along e2', by REOPEN d / sin(wedge); the old wedge is REOPEN d wide at P'; the bubble
    beyond e2 gains the thin triangle (a, P', b) only; B gives the triangle of f and its
    moved copy, 0.5 |f| REOPEN d, to the bubble beyond f; the total area is exact and the
    network valid. (ORDER is set to the zip alone: in place is valid here and would be taken.)"""
    import vertex.film_contact as film_contact
    from vertex.film_contact import REOPEN, _edge_vectors

    monkeypatch.setattr(film_contact, "ORDER", ("zip",))
    distance = 0.01
    mesh, v, e1, e2 = _closed_corner()
    w, f = _thin_wedge_beyond(mesh, v, e1, e2)
    vertex_half, side_half, gap, _ = contact_pairs(mesh, face_first_half_edges(mesh), distance)
    assert int(mesh.edge_vertices[vertex_half[0] >> 1, vertex_half[0] & 1]) == v
    c = int(mesh.half_edge_face[side_half[0] ^ 1])  # beyond e2
    a = int(mesh.edge_vertices[int(mesh.half_edge_next[vertex_half[0]]) >> 1][0])
    a = a if a != v else int(mesh.edge_vertices[e1][1])
    vectors = _edge_vectors(mesh)
    # Points in v's frame: P = v, w and b (e2's far end), a.
    p = mesh.positions[v].copy()
    to_w = -vectors[f] if mesh.edge_vertices[f, 1] == v else vectors[f]
    w_point = p + to_w
    e2_half = int(side_half[0])
    e2_step = vectors[e2] * (1 - 2 * (e2_half & 1))
    to_a = vectors[e1] if mesh.edge_vertices[e1, 0] == v else -vectors[e1]
    a_point = p + to_a
    b_point = a_point + e2_step
    to_b = b_point - p
    sine = abs(_cross(to_b, to_w)) / (np.hypot(*to_b) * np.hypot(*to_w))
    before_areas, before_positions = face_areas(mesh), mesh.positions.copy()
    record = resolve_contact(
        mesh, int(vertex_half[0]), int(side_half[0]), gap[0], 0.05, 0.075, distance
    )
    assert not record.refused, record.reason
    assert record.kind == "zip" and record.edge == e1
    check_topology(mesh)  # degree 3, V - E + F = 0, positive areas, no crossing films
    moved_vertices = np.flatnonzero(np.any(mesh.positions != before_positions, axis=1))
    assert moved_vertices.tolist() == [v]
    shift = mesh.positions[v] - before_positions[v]
    assert abs(_cross(shift, to_b)) < 1e-12 * np.hypot(*to_b)  # along e2'
    assert float(shift @ to_b) > 0
    assert np.hypot(*shift) == pytest.approx(REOPEN * distance / sine, rel=1e-9)
    p_new = p + shift
    # The old wedge (P..w) is REOPEN x distance wide at P'.
    width = abs(_cross(to_w, p_new - p)) / np.hypot(*to_w)
    assert width == pytest.approx(REOPEN * distance, rel=1e-9)
    moved = face_areas(mesh) - before_areas
    assert abs(moved.sum()) < 1e-12
    assert np.count_nonzero(np.abs(moved) > 1e-12) <= 4
    # Beyond e2 (C): the thin triangle (a, P', b), part of B's sliver (a, v, b).
    assert moved[c] == pytest.approx(_triangle(a_point, p_new, b_point), rel=1e-9)
    sliver = _triangle(a_point, p, b_point)
    assert moved[c] < sliver <= 0.5 * np.hypot(*e2_step) * gap[0] * (1 + 1e-9)
    # B: its sliver (a, v, b) and the triangle of f and its moved copy, 0.5 |f| REOPEN d.
    given = _triangle(p, p_new, w_point)
    assert given == pytest.approx(0.5 * np.hypot(*to_w) * REOPEN * distance, rel=1e-9)
    assert -moved[record.bubble] == pytest.approx(sliver + given, rel=1e-9)
    assert record.area_moved == pytest.approx(np.abs(moved).max())
    # The contact is gone and B's corner at P' is no longer closed.
    _, _, after_gap, _ = contact_pairs(mesh, face_first_half_edges(mesh), distance)
    assert after_gap.size == 0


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
