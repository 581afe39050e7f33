"""Tests of vertex/topology.py: the T1 of Cantat & Delannay (2005), the short-edge scan, the
non-adjacent selection and the topology checker.

Meshes are built here (a periodic honeycomb of unit-area hexagons, optionally with seeded vertex
jitter), independently of the foam builder in ``compare``.
"""

from __future__ import annotations

import numpy as np
import pytest

from vertex.mesh import Mesh
from vertex.topology import (
    apply_t1,
    check_topology,
    edge_lengths,
    edge_lengths_reference,
    face_walk_reference,
    find_crossings_reference,
    find_short_edges,
    find_short_edges_reference,
    non_adjacent,
    wrap_vertex,
)
from vertex.topology_kernels import T1_DONE, face_walk_kernel, first_crossing_kernel

# Edge of the regular hexagon of unit area, sqrt(2 / (3 sqrt 3)) (physics notes, section 4).
HEX_EDGE = np.sqrt(2.0 / (3.0 * np.sqrt(3.0)))


def honeycomb(nx: int, ny: int, jitter: float = 0.0, seed: int = 0) -> Mesh:
    """A periodic honeycomb of ``nx`` x ``ny`` unit-area pointy-top hexagons (ny even).

    Bubble centres sit on a triangular lattice of spacing ``sqrt(3) * HEX_EDGE``; vertices are
    deduplicated in wrapped coordinates. ``jitter`` moves every vertex by a uniform random vector
    of at most ``jitter * HEX_EDGE`` in each coordinate (seeded), and target areas are the
    resulting areas.
    """
    if ny % 2:
        raise ValueError(f"ny = {ny}: a periodic honeycomb needs an even number of rows")
    spacing = np.sqrt(3.0) * HEX_EDGE
    box = np.array([nx * spacing, ny * spacing * np.sqrt(3.0) / 2.0])
    origin = np.array([0.1, 0.13]) * HEX_EDGE  # keeps every vertex off the box boundary
    angles = np.pi / 6.0 + np.arange(6) * np.pi / 3.0
    corners = HEX_EDGE * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    vertex_ids: dict[tuple[int, int], int] = {}
    positions: list[np.ndarray] = []
    edge_of: dict[tuple[int, int, int, int], int] = {}
    edge_vertices, edge_shift, faces, half_edges_of_bubble = [], [], [], []
    for j in range(ny):
        for i in range(nx):
            centre = origin + np.array(
                [(i + 0.5 * (j % 2)) * spacing, j * spacing * np.sqrt(3) / 2]
            )
            points = centre + corners
            images = np.floor(points / box).astype(np.int64)
            wrapped = points - images * box
            ids = []
            for point in wrapped:
                key = tuple(np.round(point / (1e-6 * HEX_EDGE)).astype(np.int64))
                if key not in vertex_ids:
                    vertex_ids[key] = len(positions)
                    positions.append(point)
                ids.append(vertex_ids[key])
            bubble = len(half_edges_of_bubble)
            cycle = []
            for k in range(6):
                tail, head = ids[k], ids[(k + 1) % 6]
                shift = images[(k + 1) % 6] - images[k]
                twin_key = (head, tail, -shift[0], -shift[1])
                if twin_key in edge_of:
                    h = 2 * edge_of.pop(twin_key) + 1
                else:
                    edge_of[(tail, head, shift[0], shift[1])] = len(edge_vertices)
                    h = 2 * len(edge_vertices)
                    edge_vertices.append((tail, head))
                    edge_shift.append(shift)
                    faces.extend([-1, -1])
                faces[h] = bubble
                cycle.append(h)
            half_edges_of_bubble.append(cycle)
    assert not edge_of, "every film must be shared by two bubbles"
    nxt = np.empty(2 * len(edge_vertices), dtype=np.int64)
    for cycle in half_edges_of_bubble:
        for k in range(6):
            nxt[cycle[k]] = cycle[(k + 1) % 6]
    positions = np.array(positions)
    if jitter:
        rng = np.random.default_rng(seed)
        positions = positions + rng.uniform(-jitter, jitter, positions.shape) * HEX_EDGE
    mesh = Mesh(
        box,
        positions,
        np.array(edge_vertices),
        np.array(edge_shift),
        np.array(faces),
        nxt,
        np.ones(nx * ny),
    )
    mesh.target_area = face_walk_reference(mesh)[0]
    return mesh


def sides(mesh: Mesh) -> np.ndarray:
    return np.bincount(mesh.half_edge_face, minlength=mesh.n_bubbles)


def areas(mesh: Mesh) -> np.ndarray:
    return face_walk_reference(mesh)[0]


def edge_vector(mesh: Mesh, edge: int) -> np.ndarray:
    tail, head = mesh.edge_vertices[edge]
    return mesh.positions[head] + mesh.edge_shift[edge] * mesh.box - mesh.positions[tail]


def shrink(mesh: Mesh, edge: int, length: float) -> None:
    """Move the two ends of ``edge`` symmetrically along it until it has ``length``."""
    tail, head = mesh.edge_vertices[edge]
    vector = edge_vector(mesh, edge)
    excess = 0.5 * (1.0 - length / np.hypot(*vector)) * vector
    mesh.positions[tail] += excess
    mesh.positions[head] -= excess


def neighbour_pairs(mesh: Mesh) -> list[tuple[int, int]]:
    """Sorted list (with multiplicity) of the bubble pairs that share a film."""
    left, right = mesh.half_edge_face[0::2], mesh.half_edge_face[1::2]
    low, high = np.minimum(left, right).tolist(), np.maximum(left, right).tolist()
    return sorted(zip(low, high, strict=True))


def mesh_arrays(mesh: Mesh) -> dict[str, np.ndarray]:
    names = ["positions", "edge_vertices", "edge_shift", "half_edge_face", "half_edge_next"]
    return {name: getattr(mesh, name).copy() for name in names + ["vertex_half_edges"]}


def assert_unchanged(mesh: Mesh, before: dict[str, np.ndarray]) -> None:
    for name, array in before.items():
        np.testing.assert_array_equal(getattr(mesh, name), array, err_msg=name)


def swap_ends(mesh: Mesh, edge: int) -> None:
    """Exchange the positions of an edge's two ends (each in the other's frame)."""
    tail, head = mesh.edge_vertices[edge]
    frame = mesh.edge_shift[edge] * mesh.box
    mesh.positions[tail], mesh.positions[head] = (
        mesh.positions[head] + frame,
        mesh.positions[tail] - frame,
    )


def honeycomb_edges_by_kind(mesh: Mesh) -> dict[str, int]:
    """One edge of each of the honeycomb's three orientations inside the box, and one that
    crosses the periodic boundary."""
    vectors = np.array([edge_vector(mesh, e) for e in range(mesh.n_edges)])
    angle = np.round(np.degrees(np.arctan2(vectors[:, 1], vectors[:, 0])) % 180.0).astype(int)
    inside = ~mesh.edge_shift.any(axis=1)
    chosen = {f"angle {a}": int(np.flatnonzero(inside & (angle == a))[0]) for a in (30, 90, 150)}
    chosen["periodic"] = int(np.flatnonzero(~inside)[0])
    return chosen


# --------------------------------------------------------------------------- the edge scan


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_edge_lengths_kernel_equals_reference(seed):
    mesh = honeycomb(12, 8, jitter=0.2, seed=seed)
    mesh.positions += np.array([1.7, -2.3]) * mesh.box  # unwrapped positions: offsets do the work
    np.testing.assert_array_equal(edge_lengths(mesh), edge_lengths_reference(mesh))


def test_edge_lengths_of_the_honeycomb():
    """Every film of the unit-area honeycomb has length sqrt(2 / (3 sqrt 3)) = 0.62040."""
    lengths = edge_lengths(honeycomb(8, 6))
    assert lengths.shape == (144,)
    assert np.max(np.abs(lengths - 0.6204032394013997)) < 1e-12


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_find_short_edges_equals_reference(seed):
    mesh = honeycomb(12, 8, jitter=0.3, seed=seed)
    lengths = edge_lengths_reference(mesh)
    for epsilon in (0.2 * HEX_EDGE, np.quantile(lengths, 0.3), 2.0 * HEX_EDGE):
        short = find_short_edges(mesh, epsilon)
        np.testing.assert_array_equal(short, find_short_edges_reference(mesh, epsilon))
        assert short.dtype == np.int64
        assert short.size == np.count_nonzero(lengths < epsilon)
        assert np.all(np.diff(lengths[short]) >= 0.0)  # shortest first


@pytest.mark.parametrize("epsilon", [0.0, -0.1, np.nan])
def test_find_short_edges_rejects_bad_epsilon(epsilon):
    with pytest.raises(ValueError, match="epsilon"):
        find_short_edges(honeycomb(2, 2), epsilon)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_non_adjacent_edges_share_no_vertex_and_no_film(seed):
    mesh = honeycomb(12, 8, jitter=0.3, seed=seed)
    candidates = find_short_edges(mesh, 0.8 * HEX_EDGE)
    kept = non_adjacent(mesh, candidates)
    ends = mesh.edge_vertices[kept]
    assert np.unique(ends).size == 2 * kept.size  # no vertex shared
    joined = {tuple(sorted(pair)) for pair in mesh.edge_vertices.tolist()}
    for i in range(kept.size):
        for j in range(i + 1, kept.size):
            assert not any((min(x, y), max(x, y)) in joined for x in ends[i] for y in ends[j])
    # A subsequence of the candidates (shortest first), and greedy-maximal: every dropped edge
    # touches or is joined to a kept one.
    np.testing.assert_array_equal(kept, candidates[np.isin(candidates, kept)])
    kept_ends = set(ends.reshape(-1).tolist())
    near = set(kept_ends)
    for x, y in mesh.edge_vertices.tolist():
        if x in kept_ends or y in kept_ends:
            near.update((x, y))
    for e in np.setdiff1d(candidates, kept):
        assert set(mesh.edge_vertices[e].tolist()) & near
    assert 0 < kept.size < candidates.size


# --------------------------------------------------------------------------- one T1


@pytest.mark.parametrize("kind", ["angle 30", "angle 90", "angle 150", "periodic"])
@pytest.mark.parametrize(("epsilon", "new_length"), [(0.05, 0.075), (0.02, 0.03)])
def test_single_t1_on_the_honeycomb(kind, epsilon, new_length):
    """The paper's T1 on a film shrunk to epsilon, turned perpendicular with length epsilon'.

    The area change is FIRST order in epsilon: u and w move by O(epsilon) but they swing their
    long films (length l = 0.6204), sweeping a sliver of width O(epsilon) and length l. On the
    regular honeycomb each of a, b loses, and each of c, d gains, exactly
    dA = l (sqrt(3) epsilon / 2 + epsilon') / 2 = 0.0367 for epsilon = 0.05, epsilon' = 0.075
    (two quadrilaterals (x_p, u_old, midpoint, u_new) of area l (sqrt(3) epsilon / 2 +
    epsilon') / 4). The brief expected O(epsilon^2); that is not what the paper's construction
    gives, and the gas pressure has to restore these 3.7 % area jumps after each T1. Running
    it at epsilon = 0.02 too shows the change scales linearly (0.0147).
    """
    mesh = honeycomb(8, 6)
    edge = honeycomb_edges_by_kind(mesh)[kind]
    shrink(mesh, edge, epsilon)
    check_topology(mesh)
    old_direction = edge_vector(mesh, edge) / epsilon
    old_sides, old_areas = sides(mesh), areas(mesh)

    record = apply_t1(mesh, edge, new_length)

    assert not record.refused and record.reason == ""
    check_topology(mesh)
    new_vector = edge_vector(mesh, edge)
    assert abs(np.hypot(*new_vector) - new_length) < 1e-12
    assert abs(np.dot(old_direction, new_vector / new_length)) < 1e-12
    lose, gain = [record.bubble_a, record.bubble_b], [record.bubble_c, record.bubble_d]
    assert len(set(lose + gain)) == 4
    expected_sides = old_sides.copy()
    expected_sides[lose] -= 1
    expected_sides[gain] += 1
    np.testing.assert_array_equal(sides(mesh), expected_sides)
    area_change = areas(mesh) - old_areas
    swept = HEX_EDGE * (np.sqrt(3.0) * epsilon / 2.0 + new_length) / 2.0
    np.testing.assert_allclose(area_change[lose], -swept, rtol=0, atol=1e-12)
    np.testing.assert_allclose(area_change[gain], swept, rtol=0, atol=1e-12)
    others = np.setdiff1d(np.arange(mesh.n_bubbles), lose + gain)
    assert np.max(np.abs(area_change[others])) < 1e-12
    assert abs(areas(mesh).sum() - mesh.box.prod()) < 1e-12 * mesh.box.prod()
    # The new edge separates c and d.
    assert {int(mesh.half_edge_face[2 * edge]), int(mesh.half_edge_face[2 * edge + 1])} == set(gain)


@pytest.mark.parametrize("seed", [0, 1])
def test_t1_then_inverse_t1_restores_the_neighbour_pairs(seed):
    mesh = honeycomb(8, 6, jitter=0.15, seed=seed)
    original_pairs, original_sides = neighbour_pairs(mesh), sides(mesh)
    for edge in honeycomb_edges_by_kind(mesh).values():
        shrink(mesh, edge, 0.05)
        first = apply_t1(mesh, edge, 0.075)
        assert not first.refused
        assert neighbour_pairs(mesh) != original_pairs
        second = apply_t1(mesh, edge, 0.075)
        assert not second.refused
        # The inverse T1's bubbles are the first one's with the roles exchanged.
        assert (second.bubble_a, second.bubble_b) == (first.bubble_d, first.bubble_c)
        assert (second.bubble_c, second.bubble_d) == (first.bubble_a, first.bubble_b)
        assert neighbour_pairs(mesh) == original_pairs
        np.testing.assert_array_equal(sides(mesh), original_sides)
        assert abs(np.hypot(*edge_vector(mesh, edge)) - 0.075) < 1e-12
        check_topology(mesh)


def test_wrong_rotation_sense_is_caught_by_the_checker():
    """Putting u on b's side instead of a's (the other rotation sense) makes films cross while
    every area stays positive: the rotation sense is what keeps the network planar."""
    mesh = honeycomb(8, 6)
    edge = honeycomb_edges_by_kind(mesh)["angle 90"]
    shrink(mesh, edge, 0.05)
    assert not apply_t1(mesh, edge, 0.075).refused
    swap_ends(mesh, edge)
    assert areas(mesh).min() > 0.5
    with pytest.raises(ValueError, match="cross"):
        check_topology(mesh)


def test_t1_can_wrap_its_vertices_into_the_box():
    mesh = honeycomb(8, 6)
    edge = honeycomb_edges_by_kind(mesh)["periodic"]
    shrink(mesh, edge, 0.05)
    mesh.positions += 2.0 * mesh.box  # every vertex two boxes away: offsets stay valid
    record = apply_t1(mesh, edge, 0.075, wrap=True)
    assert not record.refused
    ends = mesh.positions[mesh.edge_vertices[edge]]
    assert np.all((ends >= 0.0) & (ends < mesh.box))
    assert abs(np.hypot(*edge_vector(mesh, edge)) - 0.075) < 1e-12
    check_topology(mesh)


def test_wrap_vertex_keeps_every_film():
    mesh = honeycomb(4, 4, jitter=0.1, seed=5)
    mesh.positions += np.array([3.3, -7.1]) * mesh.box
    lengths = edge_lengths(mesh)
    for vertex in range(mesh.n_vertices):
        wrap_vertex(mesh, vertex)
    assert np.all((mesh.positions >= 0.0) & (mesh.positions < mesh.box))
    assert np.max(np.abs(edge_lengths(mesh) - lengths)) < 1e-12
    check_topology(mesh)


# --------------------------------------------------------------------------- refusals


def test_t1_leaving_a_two_sided_bubble_is_refused():
    """Three T1s on films of one hexagon make it a triangle; a fourth T1 on one of its films
    would leave it with 2 sides and must be refused with the mesh unchanged."""
    mesh = honeycomb(8, 6, jitter=0.1, seed=4)
    bubble = 20
    while sides(mesh)[bubble] > 3:
        own = np.flatnonzero(
            (mesh.half_edge_face[0::2] == bubble) | (mesh.half_edge_face[1::2] == bubble)
        )
        edge = int(own[np.argmax(edge_lengths(mesh)[own])])
        shrink(mesh, edge, 0.05)
        assert not apply_t1(mesh, edge, 0.075).refused
    check_topology(mesh)
    assert sides(mesh)[bubble] == 3
    own = np.flatnonzero(
        (mesh.half_edge_face[0::2] == bubble) | (mesh.half_edge_face[1::2] == bubble)
    )
    for edge in own:
        before = mesh_arrays(mesh)
        record = apply_t1(mesh, int(edge), 0.075)
        assert record.refused
        assert record.reason == f"bubble {bubble} has 3 sides and would be left with 2"
        assert bubble in (record.bubble_a, record.bubble_b)
        assert_unchanged(mesh, before)


@pytest.mark.parametrize(
    ("nx", "ny", "expected"),
    [
        (1, 2, {"a == b": 2, "not distinct": 4}),  # each bubble is its own left/right neighbour
        (2, 2, {"c == d": 4, "ok": 8}),
    ],
)
def test_degenerate_small_boxes(nx, ny, expected):
    """In boxes one or two bubbles wide a film can have one bubble on both sides (a == b) or at
    both ends (c == d): those T1s are refused explicitly, the mesh left unchanged."""
    mesh = honeycomb(nx, ny)
    found: dict[str, int] = {}
    for edge in range(mesh.n_edges):
        trial = mesh.copy()
        shrink(trial, edge, 0.05)
        before = mesh_arrays(trial)
        record = apply_t1(trial, edge, 0.075)
        key = next((k for k in ("a == b", "c == d", "not distinct") if k in record.reason), "ok")
        found[key] = found.get(key, 0) + 1
        if record.refused:
            assert_unchanged(trial, before)
        check_topology(trial)
    assert found == expected


@pytest.mark.parametrize(("edge", "new_length"), [(-1, 0.1), (144, 0.1), (3, 0.0), (3, np.inf)])
def test_apply_t1_rejects_bad_input(edge, new_length):
    with pytest.raises(ValueError, match="edge" if new_length == 0.1 else "new_length"):
        apply_t1(honeycomb(8, 6), edge, new_length)


# --------------------------------------------------------------------------- many T1s


def random_t1_sequence(mesh: Mesh, rng: np.random.Generator, n_t1: int, shrink_first: bool):
    """Attempt ``n_t1`` T1s on random edges, checking every invariant after each attempt.

    With ``shrink_first`` each chosen film longer than epsilon is first shrunk to epsilon / 2
    along itself (as the dynamics would bring it below epsilon); a shrink that itself breaks
    planarity (it can, once earlier T1s have left non-convex bubbles) is undone and the edge
    skipped, because the acceptance is about the T1 operation, which must only be asked to act on
    a valid network. Without it, T1s hit films of any length in a foam that is not relaxed:
    many such T1s would make films cross, and ``apply_t1`` must refuse exactly those.

    Returns counts of outcomes, and the records of refusals for geometric reasons.
    """
    epsilon, new_length = 0.05, 0.075
    counts = {"done": 0, "done_periodic": 0, "done_small_bubble": 0, "sides": 0, "geometry": 0}
    counts.update({"degenerate": 0, "shrink_skipped": 0})
    geometric = []
    for _ in range(n_t1):
        edge = int(rng.integers(mesh.n_edges))
        if shrink_first and np.hypot(*edge_vector(mesh, edge)) > epsilon:
            saved = mesh.positions.copy()
            shrink(mesh, edge, 0.5 * epsilon)
            try:
                check_topology(mesh)
            except ValueError:
                mesh.positions[:] = saved
                counts["shrink_skipped"] += 1
                continue
        before_sides, before = sides(mesh), mesh_arrays(mesh)
        snapshot = mesh.copy()
        record = apply_t1(mesh, edge, new_length)
        around = [record.bubble_a, record.bubble_b, record.bubble_c, record.bubble_d]
        if record.refused:
            assert_unchanged(mesh, before)
            if "would be left with" in record.reason:
                assert min(before_sides[record.bubble_a], before_sides[record.bubble_b]) == 3
                counts["sides"] += 1
            elif "would" in record.reason:
                counts["geometry"] += 1
                geometric.append((snapshot, edge))
            else:
                counts["degenerate"] += 1
        else:
            counts["done"] += 1
            counts["done_periodic"] += bool(snapshot.edge_shift[edge].any())
            counts["done_small_bubble"] += bool(before_sides[around].min() <= 4)
        check_topology(mesh)
    return counts, geometric


@pytest.mark.parametrize("shrink_first", [True, False])
def test_any_sequence_of_t1s_keeps_a_valid_network(shrink_first, monkeypatch):
    """Acceptance 5 of issue 2: after 500 random T1 attempts on a jittered 12 x 8 foam every
    vertex has degree 3, V - E + F = 0, areas are positive and sum to the box area within 1e-12
    relative and no two films cross (``check_topology`` asserts all of it after every attempt).

    Refusals must happen and be reported: for 3-sided bubbles (T1s make 3-4-sided bubbles
    common), and, without shrinking, for T1s on long films whose new patch would not be planar.
    Those geometric refusals are not over-cautious: forcing each of them with the local guard
    disabled (in the plain-Python reference T1) yields a network the global checker rejects.
    """
    mesh = honeycomb(12, 8, jitter=0.15, seed=3)
    counts, geometric = random_t1_sequence(
        mesh, np.random.default_rng(2026), 500, shrink_first=shrink_first
    )
    assert counts["done"] > 300
    assert counts["done_periodic"] > 10
    assert counts["done_small_bubble"] > 10
    assert counts["sides"] > 20
    if not shrink_first:
        assert counts["geometry"] > 5
    tails = mesh.half_edge_tail()
    assert np.all(np.bincount(tails, minlength=mesh.n_vertices) == 3)
    assert mesh.n_vertices - mesh.n_edges + mesh.n_bubbles == 0
    final_areas = areas(mesh)
    assert final_areas.min() > 0.0
    assert abs(final_areas.sum() - mesh.box.prod()) < 1e-12 * mesh.box.prod()
    assert find_crossings_reference(mesh) == set()

    monkeypatch.setattr(
        "vertex.topology._local_geometry_problem", lambda *args: (T1_DONE, 0, 0, 0.0)
    )
    for snapshot, edge in geometric:
        assert not apply_t1(snapshot, edge, 0.075, reference=True).refused
        with pytest.raises(ValueError, match="cross|non-positive area"):
            check_topology(snapshot)


@pytest.mark.parametrize("shrink_first", [True, False])
def test_t1_kernel_equals_reference(shrink_first):
    """The numba T1 and the plain-Python reference give the same records and the same arrays,
    bit for bit, along 300 random attempts (performed, refused for sides and for geometry)."""
    fast = honeycomb(12, 8, jitter=0.15, seed=11)
    slow = fast.copy()
    rng = np.random.default_rng(99)
    outcomes = set()
    for _ in range(300):
        edge = int(rng.integers(fast.n_edges))
        if shrink_first and np.hypot(*edge_vector(fast, edge)) > 0.05:
            shrink(fast, edge, 0.025)
            shrink(slow, edge, 0.025)
        record = apply_t1(fast, edge, 0.075)
        assert apply_t1(slow, edge, 0.075, reference=True) == record
        outcomes.add(record.reason.split(" ")[-1] if record.refused else "done")
        for name, array in mesh_arrays(slow).items():
            np.testing.assert_array_equal(getattr(fast, name), array, err_msg=name)
    assert {"done", "2"} <= outcomes  # performed, and refused for a 3-sided bubble


# --------------------------------------------------------------------------- the checker


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_face_walk_kernel_equals_reference(seed):
    mesh = honeycomb(12, 8, jitter=0.3, seed=seed)
    mesh.positions += np.array([-1.0, 2.0]) * mesh.box
    area, n_sides, cycles, offsets, mixed = face_walk_kernel(
        mesh.positions,
        mesh.edge_vertices,
        mesh.edge_shift,
        mesh.half_edge_next,
        mesh.half_edge_face,
        mesh.box,
    )
    ref_area, ref_sides, ref_cycles, ref_offsets = face_walk_reference(mesh)
    np.testing.assert_allclose(area, ref_area, rtol=1e-13, atol=0)
    np.testing.assert_array_equal(n_sides, ref_sides)
    np.testing.assert_array_equal(cycles, ref_cycles)
    np.testing.assert_array_equal(offsets, ref_offsets)
    assert mixed == -1
    assert np.all(n_sides == 6) and np.all(cycles == 1) and not offsets.any()


@pytest.mark.parametrize("jitter", [0.0, 0.3, 0.9])
def test_binned_crossing_search_equals_brute_force(jitter):
    """On valid foams both find nothing; on a foam jittered by 0.9 edge lengths (films cross)
    the binned kernel's pair is one of the brute-force pairs."""
    mesh = honeycomb(8, 6, jitter=jitter, seed=7)
    pair = first_crossing_kernel(mesh.positions, mesh.edge_vertices, mesh.edge_shift, mesh.box)
    crossings = find_crossings_reference(mesh)
    if jitter < 0.5:
        assert pair == (-1, -1) and crossings == set()
    else:
        assert len(crossings) > 5
        assert pair in crossings


@pytest.mark.parametrize("kind", ["angle 90", "periodic"])
def test_check_topology_detects_a_crossing(kind):
    """Push a vertex 1.5 films along one of its films (one crossing the periodic boundary in the
    second case): it ends beyond its neighbour and its films cross others."""
    mesh = honeycomb(8, 6)
    edge = honeycomb_edges_by_kind(mesh)[kind]
    mesh.positions[mesh.edge_vertices[edge, 0]] += 1.5 * edge_vector(mesh, edge)
    with pytest.raises(ValueError, match=r"films \d+ and \d+ cross"):
        check_topology(mesh)
    pair = first_crossing_kernel(mesh.positions, mesh.edge_vertices, mesh.edge_shift, mesh.box)
    assert pair in find_crossings_reference(mesh)


def test_check_topology_detects_a_broken_next_pointer():
    mesh = honeycomb(8, 6)
    nxt = mesh.half_edge_next
    nxt[0], nxt[7] = nxt[7], nxt[0]
    with pytest.raises(ValueError, match=r"half_edge_next\[0\]|half_edge_next\[7\]"):
        check_topology(mesh)


def test_check_topology_detects_a_wrong_offset():
    mesh = honeycomb(8, 6)
    mesh.edge_shift[12] += np.array([1, 0])
    with pytest.raises(ValueError, match="image offsets around bubble"):
        check_topology(mesh)


def test_check_topology_detects_stale_vertex_incidence():
    mesh = honeycomb(8, 6)
    mesh.vertex_half_edges[3, [0, 1]] = mesh.vertex_half_edges[3, [1, 0]]
    check_topology(mesh)  # order within a row does not matter
    mesh.vertex_half_edges[3, 0] = mesh.vertex_half_edges[4, 0]
    with pytest.raises(ValueError, match=r"vertex_half_edges\[3\]"):
        check_topology(mesh)


def test_check_topology_detects_a_double_cover():
    """Halving the box while doubling the x offsets keeps every film, every area and every
    offset sum: only the area sum (twice the box area) reveals that the network covers the
    torus twice."""
    mesh = honeycomb(8, 6)
    mesh.box = mesh.box * np.array([0.5, 1.0])
    mesh.edge_shift[:, 0] *= 2
    assert areas(mesh).min() > 0.99
    with pytest.raises(ValueError, match="sum to 48"):
        check_topology(mesh)
