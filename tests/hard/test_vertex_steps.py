"""Vertex hard cases built on a small network rather than a scene (catalogue.toml holds those):
several films shorter than epsilon in one step, a three-sided bubble next to a T1, and films
nearly parallel to the flow (the friction floor).

Each: the invariants at every step (degree 3, V - E + F = 0, positive areas summing to the box,
no crossing films: ``check_topology``), no NaN, and agreement with a safer setting.
"""

from __future__ import annotations

import numpy as np

from tests.vertex.test_topology import edge_vector, honeycomb, neighbour_pairs, shrink, sides
from vertex import GasPressure, LineTension, PlateFriction, T1Settings, TimeStepRule, VertexModel
from vertex.friction import friction_length
from vertex.geometry import face_areas, face_first_half_edges, half_edge_vectors
from vertex.integrate import Stepper
from vertex.step_guard import StepGuard
from vertex.topology import apply_t1, check_topology, edge_lengths, non_adjacent

TERMS = (LineTension(1.0), GasPressure(10.0))
TRIANGLE = 20


def _several_short(per_step: str, safety: float = 0.5):
    mesh = honeycomb(8, 6, jitter=0.02, seed=0)
    chosen = non_adjacent(mesh, np.arange(0, mesh.n_edges, 17))[:4]
    for edge in chosen:
        shrink(mesh, int(edge), 0.03)  # below epsilon = 0.05
    rule = TimeStepRule(safety=safety)
    t1 = T1Settings(0.05, 1.5, per_step=per_step, rule="paper")
    stepper = Stepper(mesh, TERMS, PlateFriction(), rule, t1, None, guard=StepGuard())
    return mesh, stepper, chosen


def test_several_films_shorter_than_epsilon_in_one_step():
    """Four films below epsilon at once: with ``per_step = "all"`` the first step flips all
    four; with the paper's one per step they flip in four steps. (The new films, 0.075 in a
    foam at equilibrium, are squeezed back and flip back: measured 8 T1s either way, "all" in
    steps 1 and 4, "one" in steps 1-4 and 7-10.) Both keep the invariants at every step and
    end with the same neighbours, film lengths within 5e-4 after 400 steps (measured 1.1e-4;
    6e-6 after 1500: the two settle towards the same foam)."""
    results = {}
    for per_step in ("all", "one"):
        mesh, stepper, chosen = _several_short(per_step)
        first = face_first_half_edges(mesh)
        flips = []
        for _ in range(400):
            info = stepper.step(mesh, first)
            assert info.failure is None
            check_topology(mesh)
            assert np.isfinite(mesh.positions).all()
            flips.append(sum(not r.refused for r in info.t1_records))
        results[per_step] = (mesh, flips, chosen)
    mesh_all, flips_all, chosen = results["all"]
    mesh_one, flips_one, _ = results["one"]
    assert flips_all[0] == len(chosen) == 4
    assert flips_one[:4] == [1, 1, 1, 1]
    assert sum(flips_all) == sum(flips_one)
    assert neighbour_pairs(mesh_all) == neighbour_pairs(mesh_one)
    np.testing.assert_allclose(edge_lengths(mesh_all), edge_lengths(mesh_one), atol=5e-4)


def _triangle_beside_a_short_film():
    """Bubble 20 of a jittered 8 x 6 honeycomb made three-sided by three T1s, and the film
    leaving one of its corners (not one of its own) shrunk below epsilon: the next step flips
    it, next to the triangle, which gains a side."""
    mesh = honeycomb(8, 6, jitter=0.1, seed=4)
    while sides(mesh)[TRIANGLE] > 3:
        own = np.flatnonzero(
            (mesh.half_edge_face[0::2] == TRIANGLE) | (mesh.half_edge_face[1::2] == TRIANGLE)
        )
        edge = int(own[np.argmax(edge_lengths(mesh)[own])])
        shrink(mesh, edge, 0.05)
        assert not apply_t1(mesh, edge, 0.075).refused
    half = int(np.flatnonzero(mesh.half_edge_face == TRIANGLE)[0])
    corner = int(mesh.edge_vertices[half >> 1, half & 1])
    rows = mesh.vertex_half_edges[corner]
    outward = [int(h) >> 1 for h in rows if TRIANGLE not in mesh.half_edge_face[[h, h ^ 1]]]
    assert len(outward) == 1
    shrink(mesh, outward[0], 0.03)
    return mesh, outward[0]


def _triangle_run(safety: float):
    mesh, film = _triangle_beside_a_short_film()
    model = VertexModel(
        mesh,
        TERMS,
        PlateFriction(),
        TimeStepRule(safety=safety),
        T1Settings(0.05, 1.5, rule="paper"),
        flow_velocity=0.2,
    )
    problems = []

    def check(elapsed, duration):
        try:
            check_topology(model.mesh)
        except ValueError as error:
            problems.append(str(error))

    result = model.run(1.0, 21, check)
    return model, result, problems, film


def test_three_sided_bubbles_next_to_a_t1():
    """The T1 beside the triangle is done first (the triangle gains a side); the invariants
    hold at every sample, the run reaches its end, and the T1 sequence (films and bubbles) is
    the same at half the time step."""
    model, result, problems, film = _triangle_run(0.5)
    assert problems == []
    assert result.state.time >= 1.0 and model.invalid_time is None
    done = [e for e in model.t1_events if not e["refused"]]
    assert done and done[0]["edge"] == film
    assert TRIANGLE in (done[0]["bubble_c"], done[0]["bubble_d"])  # it gains the new film
    assert sides(model.mesh).min() >= 3
    safer, _, problems_safer, _ = _triangle_run(0.25)
    assert problems_safer == []
    key = [(e["edge"], e["bubble_a"], e["bubble_b"]) for e in done]
    assert key == [
        (e["edge"], e["bubble_a"], e["bubble_b"]) for e in safer.t1_events if not e["refused"]
    ]


def _films_along_the_flow(factor: float = 20.0):
    """An 8 x 6 honeycomb turned by 90 degrees and squashed across the flow by ``factor``:
    every film lies within 5 degrees of x (the flow direction), so each vertex's three films
    sweep almost no plate area when it moves along x. Reference areas are the squashed areas
    (the gas starts balanced; only the tension drives)."""
    mesh = honeycomb(8, 6)
    box_x, box_y = mesh.box
    x, y = mesh.positions[:, 0].copy(), mesh.positions[:, 1].copy()
    mesh.box = np.array([box_y, box_x / factor])
    mesh.positions = np.ascontiguousarray(np.stack([box_y - y, x / factor], axis=1))
    mesh.edge_shift = np.ascontiguousarray(
        np.stack([-mesh.edge_shift[:, 1], mesh.edge_shift[:, 0]], axis=1)
    )
    mesh.target_area = face_areas(mesh)
    return mesh


EPSILON_FLAT = 0.02  # the squashed bubbles are 0.054 high: a T1's new film (1.5 epsilon) must fit


def _floor_run(safety: float):
    mesh = _films_along_the_flow()
    model = VertexModel(
        mesh,
        (LineTension(1.0), GasPressure(10.0)),
        PlateFriction(),
        TimeStepRule(safety=safety, displacement_scale=EPSILON_FLAT),
        T1Settings(epsilon=EPSILON_FLAT),
        flow_velocity=0.2,
    )
    problems = []

    def check(elapsed, duration):
        try:
            check_topology(model.mesh)
        except ValueError as error:
            problems.append(str(error))
        if not np.isfinite(model.mesh.positions).all():
            problems.append("non-finite positions")

    result = model.run(0.1, 21, check)
    return model, result, problems


def test_films_nearly_parallel_to_the_flow_are_held_by_the_friction_floor():
    """Three films within 5 degrees of the flow at every vertex: the swept length S of the
    friction law is below the floor min_length = 0.05 everywhere (measured 0.027), so the
    first velocities are exactly (|F| / (k min_length))^(3/2) along F (about 89 U), not the
    (0.05 / 0.027)^(3/2) = 2.5 times faster ones of the bare S, and the step stays finite.

    Driven at 0.2 U for 0.1 reduced time (2925 steps, 102 T1s; the squeezed foam needs
    epsilon = 0.02, see ``EPSILON_FLAT``) the invariants hold at every sample and no step is
    left unsaved. Against half the time step (5024 steps, 96 T1s): the total film length
    agrees within 0.21 % over the first 8 samples and within 2.1 % at every sample once the
    T1 sequences part (measured); asserted 0.5 % and 3 %, T1 counts within 10 %."""
    mesh = _films_along_the_flow()
    vectors = np.array([edge_vector(mesh, e) for e in range(mesh.n_edges)])
    tilt = np.degrees(np.arctan2(np.abs(vectors[:, 1]), np.abs(vectors[:, 0])))
    assert tilt.max() < 5.0
    friction = PlateFriction()
    stepper = Stepper(mesh, (LineTension(1.0), GasPressure(10.0)), friction, TimeStepRule())
    stepper.evaluate(mesh, face_first_half_edges(mesh))
    work = stepper.work
    swept = friction_length(work.force, half_edge_vectors(mesh), mesh.vertex_half_edges)
    force = np.linalg.norm(work.force, axis=1)
    assert swept.max() < 0.6 * friction.min_length  # the floor holds every vertex
    expected = (force / friction.min_length) ** (1.0 / friction.exponent)
    np.testing.assert_allclose(np.linalg.norm(work.velocity, axis=1), expected, rtol=1e-12)
    assert np.isfinite(work.velocity).all() and np.isfinite(work.mobility).all()

    model, result, problems = _floor_run(0.5)
    assert problems == [] and model.invalid_time is None and model.state.rejected_steps == 0
    assert result.state.time >= 0.1 and result.state.dt_min > 0.0
    assert np.isfinite(result.samples["max_vertex_speed"]).all()
    safer, safer_result, problems_safer = _floor_run(0.25)
    assert problems_safer == [] and safer.invalid_time is None
    ours = result.samples["total_film_length"]
    theirs = safer_result.samples["total_film_length"]
    np.testing.assert_allclose(ours[:8], theirs[:8], rtol=5e-3)
    np.testing.assert_allclose(ours, theirs, rtol=3e-2)
    assert abs(model.state.t1_total - safer.state.t1_total) <= 0.1 * safer.state.t1_total
