"""The step guard on T1 steps (vertex.step_guard): the T1s' bubbles vouch for the step, and a
rejected T1 step is undone from the rows it could change.

Asserted: the patch check gives each valid bubble's clearance exactly as the full clearance
kernel and refuses a bubble whose sides cross or whose area is not positive (including a
crossing with every vertex far from the other side, which a clearance alone cannot see); the
row snapshot of a T1 restores every array bit for bit; with T1s and rejections the budgeted
guard decides exactly as a full check of every step, and no T1 step needs the full check.
"""

from __future__ import annotations

import numpy as np
import pytest

from vertex import GasPressure, LineTension, PlateFriction, T1Settings, TimeStepRule
from vertex.geometry import edge_vectors, face_first_half_edges
from vertex.integrate import Stepper, perform_t1s
from vertex.mesh import Mesh
from vertex.step_guard import StepGuard, StepSnapshot, clearance, patch_clearance_kernel
from vertex.topology import check_topology

from .test_topology import honeycomb

ARRAYS = ("positions", "edge_vertices", "edge_shift", "half_edge_next", "half_edge_face")


def _patch(mesh: Mesh, first: np.ndarray, faces) -> float:
    points = np.empty((256, 2))
    return float(
        patch_clearance_kernel(
            mesh.positions,
            mesh.edge_vertices,
            mesh.edge_shift,
            mesh.box,
            mesh.half_edge_next,
            first,
            np.asarray(faces, dtype=np.int64),
            points,
        )
    )


@pytest.mark.parametrize("seed", [0, 1])
def test_the_patch_check_of_all_bubbles_is_the_clearance(seed):
    """Walked from the positions, over every bubble: the clearance kernel's value, bit for bit
    (same points, same pairs, same order); one bubble at a time, its minimum is never below."""
    mesh = honeycomb(6, 4, jitter=0.15, seed=seed)
    first = face_first_half_edges(mesh)
    every = _patch(mesh, first, range(mesh.n_bubbles))
    assert every == clearance(edge_vectors(mesh), mesh, first)
    assert min(_patch(mesh, first, [f]) for f in range(mesh.n_bubbles)) == every


def test_the_patch_check_refuses_crossing_sides_and_inverted_bubbles():
    """A vertex pushed through the opposite side of its hexagon (sides cross), and a bubble
    whose vertices are mirrored (negative area): -1, which sends the step to the full check."""
    mesh = honeycomb(6, 4, jitter=0.0)
    first = face_first_half_edges(mesh)
    face = 7
    h = first[face]
    cycle = []
    while True:
        cycle.append(h)
        h = mesh.half_edge_next[h]
        if h == first[face]:
            break
    tails = [int(mesh.edge_vertices[h >> 1, h & 1]) for h in cycle]
    assert _patch(mesh, first, [face]) > 0.5  # a regular hexagon: about its short diagonal / 2
    crossed = mesh.copy()
    opposite = (crossed.positions[tails[3]] + crossed.positions[tails[4]]) / 2
    # 1.5x past the opposite side's midpoint: two sides cross, no vertex lies on a side.
    crossed.positions[tails[0]] += 1.5 * (opposite - crossed.positions[tails[0]])
    assert _patch(crossed, first, [face]) == -1.0
    inverted = mesh.copy()
    inverted.positions[:, 0] *= -1.0
    inverted.box = mesh.box.copy()
    assert _patch(inverted, first, [face]) == -1.0


def test_a_t1_is_undone_bit_for_bit_from_its_rows():
    """Every T1 the kernel accepts on a jittered foam, undone from the rows ``take_t1`` kept:
    each array equal to the copy from before, and the incidence and face starts too."""
    mesh = honeycomb(8, 6, jitter=0.2, seed=4)
    first = face_first_half_edges(mesh)
    settings = T1Settings(0.2, 1.5, per_step="one", rule="paper")
    done = 0
    for edge in range(0, mesh.n_edges, 3):
        before = mesh.copy()
        incidence, starts = mesh.vertex_half_edges.copy(), first.copy()
        velocity = np.zeros_like(mesh.positions)
        snapshot = StepSnapshot()
        snapshot.clear()
        records = perform_t1s(
            mesh,
            first,
            np.array([edge]),
            np.array([0.0]),
            settings,
            before=lambda e, s=snapshot: s.take_t1(mesh, first, e),
        )
        done += not records[0].refused
        snapshot.put_back(mesh, first, velocity)
        for name in ARRAYS:
            np.testing.assert_array_equal(getattr(mesh, name), getattr(before, name), name)
        np.testing.assert_array_equal(mesh.vertex_half_edges, incidence)
        np.testing.assert_array_equal(first, starts)
    assert done > 20  # measured: most of the 48 edges tried flip


def _stepper(mesh, guard):
    terms = (LineTension(1.0), GasPressure(10.0))
    t1 = T1Settings(0.25, 1.5)  # the refractory rule (the default): its hold is undone too
    rule = TimeStepRule(fixed_dt=0.1)
    return Stepper(mesh, terms, PlateFriction(1.0, 1.0, 0.05), rule, t1, 0.3, guard=guard)


def test_with_t1s_the_budget_decides_as_a_full_check_of_every_step(monkeypatch):
    """T1s, a driven line and rejections (fixed dt 0.1 on a strongly jittered foam, until the
    floor fails: measured 72 rejections, 57 T1 steps, the same as before the T1s' bubbles were
    used): the budgeted guard keeps the same steps as the guard that checks every step in full
    and ends at the same state bit for bit; every undone try, T1s included, leaves exactly the
    state the step started from."""
    from vertex.flow import walk_line
    from vertex.integrate import Stepper as StepperClass

    start_state: dict[str, np.ndarray] = {}
    undone = {"tries": 0, "t1": 0}
    guarded_step, put_back = StepperClass._guarded_step, StepSnapshot.put_back

    def remember(self, mesh, face_first, *args):
        start_state.update({name: getattr(mesh, name).copy() for name in ARRAYS})
        start_state["velocity"] = self.work.velocity.copy()
        start_state["face_first"] = face_first.copy()
        return guarded_step(self, mesh, face_first, *args)

    def compare(self, mesh, face_first, velocity):
        undone["t1"] += any(name == "half_edge_next" for name, _, _ in self.entries)
        put_back(self, mesh, face_first, velocity)
        undone["tries"] += 1
        for name in ARRAYS:
            np.testing.assert_array_equal(getattr(mesh, name), start_state[name], name)
        np.testing.assert_array_equal(velocity, start_state["velocity"])
        np.testing.assert_array_equal(face_first, start_state["face_first"])

    monkeypatch.setattr(StepperClass, "_guarded_step", remember)
    monkeypatch.setattr(StepSnapshot, "put_back", compare)
    outcomes = []
    for always in (False, True):
        mesh = honeycomb(6, 4, jitter=0.3, seed=3)
        first = face_first_half_edges(mesh)
        line = walk_line(mesh, 0.5 * mesh.box[0])
        guard = StepGuard(halvings=8, always=always)
        stepper = _stepper(mesh, guard)
        infos = []
        while len(infos) < 80 and (not infos or infos[-1].failure is None):
            infos.append(stepper.step(mesh, first, line))
        check_topology(mesh)
        t1_steps = sum(any(not r.refused for r in info.t1_records) for info in infos)
        outcomes.append(([i.dt for i in infos], guard, mesh.positions.copy(), t1_steps))
    (dts, guard, positions, t1_steps), (dts_all, guard_all, positions_all, _) = outcomes
    assert dts == dts_all and guard.rejected == guard_all.rejected
    np.testing.assert_array_equal(positions, positions_all)
    assert guard.rejected > 0 and t1_steps > 0
    assert undone["tries"] == 2 * guard.rejected and undone["t1"] > 0
    assert 0 < guard.patch_checks <= t1_steps  # some T1 steps were vouched by their bubbles
    assert guard.full_checks < guard_all.full_checks


def test_the_threaded_clearance_is_the_serial_value():
    """Two chunks of bubbles on two threads: the minimum of the chunks' minima is the serial
    clearance bit for bit."""
    from vertex.clearance import CHUNK, clearance_kernel_parallel

    mesh = honeycomb(72, 60, jitter=0.2, seed=8)
    assert mesh.n_bubbles > CHUNK
    first = face_first_half_edges(mesh)
    vectors = edge_vectors(mesh)
    parallel = float(clearance_kernel_parallel(vectors, mesh.half_edge_next, first))
    assert parallel == clearance(vectors, mesh, first) > 0


def test_the_guard_decides_the_same_on_two_threads():
    """The T1 case above on two threads (fused kernels, threaded clearance): the same kept
    steps, rejections, budget and final state, bit for bit."""
    from vertex.flow import walk_line

    outcomes = []
    for threads in (1, 2):
        mesh = honeycomb(6, 4, jitter=0.3, seed=3)
        first = face_first_half_edges(mesh)
        line = walk_line(mesh, 0.5 * mesh.box[0])
        guard = StepGuard(halvings=8)
        stepper = _stepper(mesh, guard)
        if threads > 1:
            from vertex.threaded import ThreadedKernels

            stepper.kernels, guard.threads = ThreadedKernels(threads), threads
        dts = [stepper.step(mesh, first, line).dt for _ in range(40)]
        counters = (guard.rejected, guard.measures, guard.patch_checks, guard.full_checks)
        outcomes.append((dts, counters, guard.budget, mesh.positions.copy()))
    (dts, counters, budget, positions), (dts_2, counters_2, budget_2, positions_2) = outcomes
    assert dts == dts_2 and counters == counters_2 and budget == budget_2
    assert counters[0] > 0  # rejections happened
    np.testing.assert_array_equal(positions, positions_2)
