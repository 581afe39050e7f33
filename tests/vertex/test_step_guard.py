"""The step guard (vertex.step_guard): a step is kept only if it leaves a valid network.

Asserted: the clearance kernel equals its NumPy reference and equals the global vertex-film
distance (the locality argument of the module docstring); a step too long for the network is
rejected, retried with dt halved and the network stays valid (without the guard the same step
breaks it); the budget decides exactly as a full check of every step; a plain quick run keeps
its trajectory bit for bit.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from vertex import GasPressure, LineTension, PlateFriction, TimeStepRule
from vertex.geometry import edge_vectors, face_first_half_edges
from vertex.integrate import Stepper
from vertex.step_guard import StepGuard, clearance, clearance_reference, network_problem
from vertex.topology import check_topology
from vertex.topology_kernels import wrapped_segments

from .test_topology import honeycomb


def _global_clearance(mesh) -> float:
    """Brute force: every vertex against every film not incident to it, images -1..1."""
    points, _ = wrapped_segments(mesh.positions, mesh.edge_vertices, mesh.edge_shift, mesh.box)
    wrapped = np.mod(mesh.positions, mesh.box)
    a, b = points[:, :2], points[:, 2:]
    best = np.inf
    for v in range(mesh.n_vertices):
        others = np.flatnonzero(~np.any(mesh.edge_vertices == v, axis=1))
        for kx in (-1, 0, 1):
            for ky in (-1, 0, 1):
                p = wrapped[v] + np.array([kx, ky]) * mesh.box
                ab = b[others] - a[others]
                s = np.clip(np.sum((p - a[others]) * ab, axis=1) / np.sum(ab * ab, axis=1), 0, 1)
                d = np.hypot(*(a[others] + s[:, None] * ab - p).T)
                best = min(best, float(d.min()))
    return best


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_clearance_kernel_equals_reference_and_the_global_distance(seed):
    mesh = honeycomb(6, 4, jitter=0.15, seed=seed)
    first = face_first_half_edges(mesh)
    fast = clearance(edge_vectors(mesh), mesh, first)
    assert fast == pytest.approx(clearance_reference(mesh, first), rel=1e-12)
    # Only the bubbles around each vertex are searched; the global search finds nothing nearer.
    assert fast == pytest.approx(_global_clearance(mesh), rel=1e-12)
    assert 0 < fast < 1


def _stepper(mesh, guard, fixed_dt):
    rule = TimeStepRule(fixed_dt=fixed_dt)
    terms = (LineTension(1.0), GasPressure(10.0))
    return Stepper(mesh, terms, PlateFriction(1.0, 1.0, 0.05), rule, None, None, guard=guard)


def test_a_step_too_long_is_rejected_halved_and_the_network_stays_valid():
    """A fixed dt of 0.2 on a strongly jittered foam moves vertices through films: unguarded,
    the network breaks within a few steps; guarded, every kept step leaves it valid, dt is
    halved where needed, and the rejections are counted."""
    start = honeycomb(6, 4, jitter=0.3, seed=3)
    unguarded = start.copy()
    stepper = _stepper(unguarded, None, 0.2)
    first = face_first_half_edges(unguarded)
    broke = False
    for _ in range(20):
        stepper.step(unguarded, first)
        if network_problem(unguarded) is not None:
            broke = True
            break
    assert broke, "the case must be one the guard is needed for"

    mesh = start.copy()
    guard = StepGuard(halvings=8)
    stepper = _stepper(mesh, guard, 0.2)
    first = face_first_half_edges(mesh)
    kept = []
    for _ in range(20):
        info = stepper.step(mesh, first)
        assert info.failure is None
        check_topology(mesh)
        kept.append(info.dt)
    assert guard.rejected > 0
    assert min(kept) < 0.2 and all(d in [0.2 / 2**k for k in range(9)] for d in kept)


def test_the_floor_failing_leaves_the_state_before_the_step():
    """With no halving allowed the breaking step is not kept: the mesh is as before it."""
    mesh = honeycomb(6, 4, jitter=0.3, seed=3)
    stepper = _stepper(mesh, StepGuard(halvings=0), 0.2)
    first = face_first_half_edges(mesh)
    for _ in range(20):
        before = mesh.positions.copy()
        info = stepper.step(mesh, first)
        if info.failure is not None:
            np.testing.assert_array_equal(mesh.positions, before)
            check_topology(mesh)
            assert info.failure.invariant in ("positive area", "no crossing films")
            assert info.failure.bubbles and str(info.failure.bubbles[0]) in info.failure.message
            return
    pytest.fail("the floor never failed: the case does not test the stop")


def test_the_budget_decides_as_a_full_check_of_every_step():
    """Clearance budget on or off (``always``): same kept steps, same rejections, same mesh."""
    outcomes = []
    for always in (False, True):
        mesh = honeycomb(6, 4, jitter=0.3, seed=3)
        guard = StepGuard(halvings=8, always=always)
        stepper = _stepper(mesh, guard, 0.05)
        first = face_first_half_edges(mesh)
        dts = [stepper.step(mesh, first).dt for _ in range(60)]
        outcomes.append((dts, guard.rejected, mesh.positions.copy(), guard.full_checks))
    (dts, rejected, positions, checks), (dts_all, rejected_all, positions_all, _) = outcomes
    assert dts == dts_all and rejected == rejected_all
    assert rejected > 0  # measured: 7 rejections in 60 steps of dt 0.05
    np.testing.assert_array_equal(positions, positions_all)
    assert checks < 60  # the budget vouched for some steps


# SHA-256 of the trajectory (columns sorted, float64 bytes) of quick shortened to 1.5 flow
# lengths, from main at 7273be1 before the guard existed (10136 steps, 1 T1).
QUICK_SHORT = ["run.duration=1.5", "run.transient=0.5", "run.samples=15"]
QUICK_SHORT_SHA = "0d292d2e1a808756472b4bcc5ee7803e04292773dd36b5c6ab33bfa735dd11b9"


def _trajectory_sha(run) -> str:
    columns = sorted(run.trajectory.columns)
    data = np.ascontiguousarray(run.trajectory[columns].to_numpy(float))
    return hashlib.sha256(data.tobytes()).hexdigest()


def test_a_plain_quick_run_keeps_its_trajectory_bit_for_bit(monkeypatch):
    """No rejection, so the guard changes nothing: the guarded run equals the unguarded one,
    and (on the platform the hash was taken on) the trajectory from before the guard."""
    from compare import api
    from compare.foam.build import build_foam
    from compare.scene import load_scene
    from vertex import model as vertex_model

    scene = load_scene("quick", QUICK_SHORT)
    timed, _ = api.model_time_scene(scene, "vertex")
    guarded = api._adapter("vertex")(timed, build_foam(scene))
    assert guarded.summary_extra["rejected_steps"] == 0
    built = vertex_model.VertexModel.__init__

    def unguarded(self, *args, **kwargs):
        built(self, *args, **{**kwargs, "step_halvings": None})

    monkeypatch.setattr(vertex_model.VertexModel, "__init__", unguarded)
    plain = api._adapter("vertex")(timed, build_foam(scene))
    assert plain.steps == guarded.steps
    assert _trajectory_sha(plain) == _trajectory_sha(guarded)
    if _trajectory_sha(plain) != QUICK_SHORT_SHA:
        pytest.skip("another platform's floats: the stored hash does not apply")
    assert _trajectory_sha(guarded) == QUICK_SHORT_SHA
