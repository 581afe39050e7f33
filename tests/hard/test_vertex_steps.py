"""Vertex hard cases built on a small network rather than a scene (catalogue.toml holds those):
several films shorter than epsilon in one step, and a three-sided bubble next to a T1.

Each: the invariants at every step (degree 3, V - E + F = 0, positive areas summing to the box,
no crossing films: ``check_topology``), no NaN, and agreement with a safer setting.
"""

from __future__ import annotations

import numpy as np

from tests.vertex.test_topology import honeycomb, neighbour_pairs, shrink, sides
from vertex import GasPressure, LineTension, PlateFriction, T1Settings, TimeStepRule, VertexModel
from vertex.geometry import face_first_half_edges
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
