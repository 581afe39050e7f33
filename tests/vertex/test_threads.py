"""The step on several threads (``vertex.threads``) reproduces the serial step bit for bit.

The threaded kernels gather per vertex and per bubble in the serial kernels' summation order
(vertex/kernels_parallel.py), so the claim tested is equality, not closeness: after many steps
with T1s the positions agree to 1e-12 of the box (the issue's criterion) and are in fact
identical, and the T1 sequence is the same. The foams are larger than the kernels' chunk of 4096
elements, so the chunked maxima and the chunked short-edge scan are split.
"""

from __future__ import annotations

import numpy as np
import pytest

from vertex import GasPressure, LineTension, PlateFriction, T1Settings, TimeStepRule, kernels
from vertex.flow import walk_line
from vertex.geometry import face_first_half_edges
from vertex.integrate import Stepper
from vertex.kernels_parallel import CHUNK, _sum_by_index
from vertex.reference import reference_velocities
from vertex.threaded import ThreadedKernels

from .conftest import perturbed, voronoi_foam

TERMS = (LineTension(1.0), GasPressure(100.0))


@pytest.fixture(scope="module")
def foam():
    mesh = perturbed(voronoi_foam(2500, seed=3), 0.05, seed=4)
    mesh.target_area[1234] = 20.0  # a large bubble pushing its neighbours: T1s from the start
    assert mesh.n_vertices > CHUNK and mesh.n_edges > CHUNK
    return mesh


def _run(mesh, threads, friction, steps):
    mesh = mesh.copy()
    first = face_first_half_edges(mesh)
    line = walk_line(mesh, 0.5 * mesh.box[0])
    # epsilon 0.15 (three times the default): T1s in every few steps of a short run
    t1 = T1Settings(0.15, 1.5, "one", rule="refractory")
    stepper = Stepper(mesh, TERMS, friction, TimeStepRule(), t1, 0.5, threads=threads)
    flips, dts = [], []
    for _ in range(steps):
        info = stepper.step(mesh, first, line)
        dts.append(info.dt)
        flips += [(r.edge, r.refused) for r in info.t1_records]
    return mesh, flips, dts


@pytest.mark.parametrize("exponent", [2.0 / 3.0, 1.0])
def test_two_threads_give_the_serial_trajectory_and_t1_sequence(foam, exponent):
    serial, serial_flips, serial_dt = _run(foam, 1, PlateFriction(exponent), 120)
    threaded, threaded_flips, threaded_dt = _run(foam, 2, PlateFriction(exponent), 120)
    assert sum(not refused for _, refused in serial_flips) >= 3  # the T1 path was exercised
    assert threaded_flips == serial_flips
    assert threaded_dt == serial_dt
    assert np.array_equal(threaded.half_edge_next, serial.half_edge_next)
    drift = np.max(np.abs(threaded.positions - serial.positions)) / np.max(foam.box)
    assert drift < 1e-12
    assert np.array_equal(threaded.positions, serial.positions)  # the stronger claim: identical


@pytest.mark.parametrize("exponent", [2.0 / 3.0, 1.0])
def test_threaded_evaluate_equals_the_numpy_reference(foam, exponent):
    mesh = foam.copy()
    first = face_first_half_edges(mesh)
    friction = PlateFriction(exponent)
    stepper = Stepper(mesh, TERMS, friction, TimeStepRule(), threads=2)
    stepper.evaluate(mesh, first)
    geom, force, stiffness, velocity, mobility = reference_velocities(mesh, first, TERMS, friction)
    work = stepper.work
    assert np.max(np.abs(work.areas - geom.areas)) < 1e-12
    assert np.max(np.abs(work.force - force)) < 1e-9 * np.max(np.abs(force))
    assert np.max(np.abs(work.stiffness - stiffness)) < 1e-9 * np.max(stiffness)
    assert np.max(np.abs(work.velocity - velocity)) < 1e-9 * np.max(np.abs(velocity))
    assert np.max(np.abs(work.mobility - mobility)) < 1e-9 * np.max(mobility)


def test_threaded_short_edge_scan_keeps_the_serial_order_across_chunks(foam):
    mesh = foam.copy()
    first = face_first_half_edges(mesh)
    stepper = Stepper(mesh, TERMS, PlateFriction(), TimeStepRule(), threads=2)
    stepper.evaluate(mesh, first)
    work = stepper.work
    n = mesh.n_edges
    serial_found, serial_len = np.zeros(n, np.int64), np.zeros(n)
    threaded_found, threaded_len = np.zeros(n, np.int64), np.zeros(n)
    args = (work.edge_vectors, mesh.edge_vertices, work.velocity, 1e-3, 0.45)
    count = kernels.short_edges(*args, serial_found, serial_len)
    assert count == ThreadedKernels(2).short_edges(*args, threaded_found, threaded_len)
    assert np.any(serial_found[:count] >= CHUNK) and np.any(serial_found[:count] < CHUNK)
    assert np.array_equal(threaded_found[:count], serial_found[:count])
    assert np.array_equal(threaded_len[:count], serial_len[:count])


def test_cycle_sum_is_taken_by_increasing_index_even_past_the_buffer():
    # A 200-side cycle visiting its half-edges in shuffled order; the buffer holds 64, so the
    # selection path runs. The result must be the left-to-right sum in index order, bit for bit.
    rng = np.random.default_rng(11)
    members = rng.permutation(np.arange(0, 400, 2))
    following = np.full(400, -1, dtype=np.int64)
    following[members] = np.roll(members, -1)
    values = rng.lognormal(0.0, 3.0, 400)  # widely spread, so the order changes the last bits
    expected = 0.0
    for h in np.sort(members):
        expected += values[h]
    shuffled = 0.0
    for h in members:
        shuffled += values[h]
    assert shuffled != expected  # the order matters here, so the test can fail
    for size in (64, 256):
        buffer = np.empty(size, dtype=np.int64)
        assert _sum_by_index(int(members[0]), following, values, buffer) == expected


def test_threads_run_only_the_listed_effects(foam):
    # No T1, no flow, linear friction: the threaded step never scans edges nor calls the power
    # law, as the serial one (test_effects.py).
    mesh = foam.copy()
    first = face_first_half_edges(mesh)
    kernels.reset_calls()
    stepper = Stepper(mesh, (LineTension(1.0),), PlateFriction(1.0), TimeStepRule(), threads=2)
    for _ in range(3):
        stepper.step(mesh, first)
    assert kernels.CALLS["short_edges"] == 0
    assert kernels.CALLS["power_friction"] == 0
    assert kernels.CALLS["gas_pressure"] == 0
    assert kernels.CALLS["linear_friction"] == 3 and kernels.CALLS["tension"] == 3


def test_bad_thread_counts_are_refused():
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="threads"):
            ThreadedKernels(bad)
