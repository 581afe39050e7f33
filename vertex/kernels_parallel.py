"""The vertex step's kernels on several threads, bit for bit the serial ones (``vertex.threads``).

The serial kernels of :mod:`vertex.kernels` scatter: each edge adds its force to its two ends.
Two threads scattering into the same vertex would race, and a parallel reduction would change
the order of the sums, hence the last bits, hence (the step is chaotic through the T1s) the
trajectory. These kernels gather instead: a vertex reads its three half-edges, a bubble its own
cycle, and each output element is written by one thread only, so nothing races and nothing is
reduced across threads. Each sum is moreover taken in the serial kernel's order, term by
term: a vertex adds its edges' contributions by increasing half-edge index (the serial loop
over edges visits them in that order, tail before head), and a bubble adds its gas gradient
by increasing half-edge index too (a small sort of its cycle, not the cycle order). The
expressions are written exactly as in the serial kernels (numba does not contract to FMA
without ``fastmath``), so every array comes out identical to the serial one whatever the number
of threads, and with it the whole trajectory and its T1 sequence (tests/vertex/test_threads.py).

The two maxima of the time step and the short-edge scan are split into fixed chunks of
elements: a maximum does not depend on the order it is taken in, and the scan's chunks are
concatenated in order, so they too give the serial result.

The kernels are compiled with ``parallel=True`` (numba's threading layer) and called through
:class:`vertex.threaded.ThreadedKernels`, which sets the thread count and adds one to the same
``kernels.CALLS[name]`` as the serial twin, so the tests that prove an absent effect is never
evaluated hold on any number of threads. Units and conventions as in :mod:`vertex.kernels`.
"""

from __future__ import annotations

import os

# libgomp's threads spin while they wait for work (the default, OMP_WAIT_POLICY unset). On a
# loaded machine the spinning thread holds the core that the thread it waits for needs: an
# empty two-thread region measured 28 ms (median of 50, load average 14 on 2 cores) against
# 52 us with passive waiting, and a step has about a dozen regions. Set before numba first
# starts its OpenMP pool (it reads the variable once); a user's own setting is kept.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402
from numba import njit, prange  # noqa: E402

__all__: list[str] = []  # the kernels are called through vertex.threaded.ThreadedKernels

CHUNK = 4096  # elements per chunk of the maxima and the short-edge scan


# --------------------------------------------------------------------------------------------
# helpers (repeated here, not imported: numba keys a cached kernel on its own file only)
@njit(cache=True, inline="always")
def _half_edge_vector(edge_vectors, h):
    e = h >> 1
    if h & 1:
        return -edge_vectors[e, 0], -edge_vectors[e, 1]
    return edge_vectors[e, 0], edge_vectors[e, 1]


@njit(cache=True, inline="always")
def _sorted3(a, b, c):
    if a > b:
        a, b = b, a
    if b > c:
        b, c = c, b
    if a > b:
        a, b = b, a
    return a, b, c


# --------------------------------------------------------------------------------------------
# geometry: per edge, then per bubble (each bubble's shoelace sum walks its cycle as serially)
@njit(cache=True, parallel=True)
def _geometry(
    positions,
    edge_vertices,
    edge_shift,
    box,
    face_first,
    half_edge_next,
    edge_vectors,
    edge_lengths,
    areas,
):
    n_edges = edge_vertices.shape[0]
    for e in prange(n_edges):
        tail = edge_vertices[e, 0]
        head = edge_vertices[e, 1]
        dx = positions[head, 0] + edge_shift[e, 0] * box[0] - positions[tail, 0]
        dy = positions[head, 1] + edge_shift[e, 1] * box[1] - positions[tail, 1]
        edge_vectors[e, 0] = dx
        edge_vectors[e, 1] = dy
        edge_lengths[e] = np.sqrt(dx * dx + dy * dy)
    for f in prange(face_first.shape[0]):
        start = face_first[f]
        h = start
        ax = 0.0
        ay = 0.0
        twice_area = 0.0
        while True:
            dx, dy = _half_edge_vector(edge_vectors, h)
            twice_area += ax * dy - ay * dx
            ax += dx
            ay += dy
            h = half_edge_next[h]
            if h == start:
                break
        areas[f] = 0.5 * twice_area


# --------------------------------------------------------------------------------------------
# force terms, gathered per vertex
@njit(cache=True, parallel=True)
def _tension(edge_vectors, edge_lengths, vertex_half_edges, line_tension, force, stiffness):
    for v in prange(vertex_half_edges.shape[0]):
        fx = force[v, 0]
        fy = force[v, 1]
        k = stiffness[v]
        h0, h1, h2 = _sorted3(
            vertex_half_edges[v, 0], vertex_half_edges[v, 1], vertex_half_edges[v, 2]
        )
        for h in (h0, h1, h2):
            e = h >> 1
            inv = 1.0 / edge_lengths[e]
            ux = edge_vectors[e, 0] * inv
            uy = edge_vectors[e, 1] * inv
            if h & 1:  # v is the edge's head
                fx -= line_tension * ux
                fy -= line_tension * uy
            else:
                fx += line_tension * ux
                fy += line_tension * uy
            bound = 2.0 * line_tension * inv
            k += bound
        force[v, 0] = fx
        force[v, 1] = fy
        stiffness[v] = k


@njit(cache=True, parallel=True)
def _pressures(areas, target_area, gas_modulus, pressure):
    for f in prange(areas.shape[0]):
        pressure[f] = gas_modulus * target_area[f] / areas[f]


@njit(cache=True, parallel=True)
def _pressure_forces(edge_vectors, vertex_half_edges, half_edge_face, pressure, force, stiffness):
    # the pressure jump across each of the vertex's edges (both ends get the same force)
    for v in prange(vertex_half_edges.shape[0]):
        fx_v = force[v, 0]
        fy_v = force[v, 1]
        k = stiffness[v]
        h0, h1, h2 = _sorted3(
            vertex_half_edges[v, 0], vertex_half_edges[v, 1], vertex_half_edges[v, 2]
        )
        for h in (h0, h1, h2):
            e = h >> 1
            jump = pressure[half_edge_face[2 * e]] - pressure[half_edge_face[2 * e + 1]]
            fx = 0.5 * jump * edge_vectors[e, 1]
            fy = -0.5 * jump * edge_vectors[e, 0]
            fx_v += fx
            fy_v += fy
            coupling = 0.5 * abs(jump)
            k += coupling
        force[v, 0] = fx_v
        force[v, 1] = fy_v
        stiffness[v] = k


@njit(cache=True, parallel=True)
def _half_edge_gradients(edge_vectors, half_edge_next, half_edge_gradient):
    for h in prange(half_edge_next.shape[0]):
        nx, ny = _half_edge_vector(edge_vectors, half_edge_next[h])
        dx, dy = _half_edge_vector(edge_vectors, h)
        half_edge_gradient[h] = 0.5 * np.sqrt((dx + nx) ** 2 + (dy + ny) ** 2)


@njit(cache=True)
def _sum_by_index(start, half_edge_next, values, buffer):
    """Sum of ``values[h]`` over a cycle, by increasing h (a cycle's order is not sorted)."""
    h = start
    n = 0
    while True:
        if n == buffer.shape[0]:
            break
        j = n
        while j > 0 and buffer[j - 1] > h:
            buffer[j] = buffer[j - 1]
            j -= 1
        buffer[j] = h
        n += 1
        h = half_edge_next[h]
        if h == start:
            total = 0.0
            for j in range(n):
                total += values[buffer[j]]
            return total
    # A cycle longer than the buffer: select the next larger index by walking it again.
    total = 0.0
    last = -1
    while True:
        smallest = -1
        h = start
        while True:
            if h > last and (smallest < 0 or h < smallest):
                smallest = h
            h = half_edge_next[h]
            if h == start:
                break
        if smallest < 0:
            return total
        total += values[smallest]
        last = smallest


@njit(cache=True, parallel=True)
def _face_gradients(face_first, half_edge_next, half_edge_gradient, pressure, areas, face_gradient):
    n_faces = face_first.shape[0]
    n_chunks = (n_faces + CHUNK - 1) // CHUNK
    for c in prange(n_chunks):
        buffer = np.empty(64, dtype=np.int64)
        for f in range(c * CHUNK, min(n_faces, (c + 1) * CHUNK)):
            total = _sum_by_index(face_first[f], half_edge_next, half_edge_gradient, buffer)
            face_gradient[f] = total * (pressure[f] / areas[f])


@njit(cache=True, parallel=True)
def _rank_one(vertex_half_edges, half_edge_face, face_gradient, half_edge_gradient, stiffness):
    # at v from the half-edges whose head is v: the twins of its own three
    for v in prange(vertex_half_edges.shape[0]):
        k = stiffness[v]
        h0, h1, h2 = _sorted3(
            vertex_half_edges[v, 0] ^ 1, vertex_half_edges[v, 1] ^ 1, vertex_half_edges[v, 2] ^ 1
        )
        for h in (h0, h1, h2):
            k += face_gradient[half_edge_face[h]] * half_edge_gradient[h]
        stiffness[v] = k


def _gas_pressure(
    edge_vectors,
    vertex_half_edges,
    half_edge_face,
    half_edge_next,
    face_first,
    areas,
    target_area,
    gas_modulus,
    pressure,
    face_gradient,
    half_edge_gradient,
    force,
    stiffness,
):
    # Five kernels, not one with five parallel loops: numba compiled the fused form 4x slower.
    _pressures(areas, target_area, gas_modulus, pressure)
    _pressure_forces(edge_vectors, vertex_half_edges, half_edge_face, pressure, force, stiffness)
    _half_edge_gradients(edge_vectors, half_edge_next, half_edge_gradient)
    _face_gradients(face_first, half_edge_next, half_edge_gradient, pressure, areas, face_gradient)
    _rank_one(vertex_half_edges, half_edge_face, face_gradient, half_edge_gradient, stiffness)


# --------------------------------------------------------------------------------------------
# plate friction, per vertex (the serial kernels' bodies)
@njit(cache=True, inline="always")
def _friction_length(force_x, force_y, norm, edge_vectors, vertex_half_edges, vertex, min_length):
    ux = force_x / norm
    uy = force_y / norm
    swept = 0.0
    for k in range(3):
        dx, dy = _half_edge_vector(edge_vectors, vertex_half_edges[vertex, k])
        swept += 0.5 * abs(dx * uy - dy * ux)
    return max(swept, min_length)


@njit(cache=True, parallel=True)
def _power_friction(
    force, edge_vectors, vertex_half_edges, coefficient, exponent, min_length, velocity, mobility
):
    inverse_exponent = 1.0 / exponent
    for i in prange(force.shape[0]):
        fx = force[i, 0]
        fy = force[i, 1]
        norm = np.sqrt(fx * fx + fy * fy)
        if norm == 0.0:
            velocity[i, 0] = 0.0
            velocity[i, 1] = 0.0
            mobility[i] = 0.0
            continue
        length = _friction_length(fx, fy, norm, edge_vectors, vertex_half_edges, i, min_length)
        ratio = norm / (coefficient * length)
        if abs(inverse_exponent - 1.5) < 1e-12:
            speed = ratio * np.sqrt(ratio)
        else:
            speed = ratio**inverse_exponent
        velocity[i, 0] = speed * fx / norm
        velocity[i, 1] = speed * fy / norm
        mobility[i] = inverse_exponent * speed / norm


@njit(cache=True, parallel=True)
def _linear_friction(
    force, edge_vectors, vertex_half_edges, coefficient, min_length, velocity, mobility
):
    for i in prange(force.shape[0]):
        fx = force[i, 0]
        fy = force[i, 1]
        norm = np.sqrt(fx * fx + fy * fy)
        if norm == 0.0:
            length = _friction_length(1.0, 0.0, 1.0, edge_vectors, vertex_half_edges, i, min_length)
            velocity[i, 0] = 0.0
            velocity[i, 1] = 0.0
            mobility[i] = 1.0 / (coefficient * length)
            continue
        length = _friction_length(fx, fy, norm, edge_vectors, vertex_half_edges, i, min_length)
        inv = 1.0 / (coefficient * length)
        velocity[i, 0] = fx * inv
        velocity[i, 1] = fy * inv
        mobility[i] = inv


# --------------------------------------------------------------------------------------------
# time step, T1 scan, move, clear
@njit(cache=True, parallel=True)
def _time_step(velocity, mobility, stiffness, safety, max_move, dt_max):
    n = velocity.shape[0]
    n_chunks = (n + CHUNK - 1) // CHUNK
    rates = np.zeros(n_chunks)
    speeds = np.zeros(n_chunks)
    for c in prange(n_chunks):
        rate = 0.0
        speed2 = 0.0
        for i in range(c * CHUNK, min(n, (c + 1) * CHUNK)):
            r = mobility[i] * stiffness[i]
            if r > rate:
                rate = r
            s = velocity[i, 0] ** 2 + velocity[i, 1] ** 2
            if s > speed2:
                speed2 = s
        rates[c] = rate
        speeds[c] = speed2
    rate = 0.0
    speed2 = 0.0
    for c in range(n_chunks):  # max is exact in any order: the serial kernel's value
        if rates[c] > rate:
            rate = rates[c]
        if speeds[c] > speed2:
            speed2 = speeds[c]
    dt = dt_max
    if rate > 0.0:
        dt = min(dt, safety * 2.0 / rate)
    if speed2 > 0.0:
        dt = min(dt, max_move / np.sqrt(speed2))
    return dt, np.sqrt(speed2)


@njit(cache=True, parallel=True)
def _short_edges(edge_vectors, edge_vertices, velocity, dt, epsilon, found, predicted):
    n = edge_vertices.shape[0]
    n_chunks = (n + CHUNK - 1) // CHUNK
    counts = np.zeros(n_chunks, dtype=np.int64)
    eps2 = epsilon * epsilon
    # Each chunk writes its short edges from its own first slot (found has one slot per edge),
    # then the chunks are packed in order: the serial kernel's list.
    for c in prange(n_chunks):
        k = c * CHUNK
        for e in range(c * CHUNK, min(n, (c + 1) * CHUNK)):
            tail = edge_vertices[e, 0]
            head = edge_vertices[e, 1]
            dx = edge_vectors[e, 0] + (velocity[head, 0] - velocity[tail, 0]) * dt
            dy = edge_vectors[e, 1] + (velocity[head, 1] - velocity[tail, 1]) * dt
            length2 = dx * dx + dy * dy
            if length2 < eps2:
                found[k] = e
                predicted[k] = np.sqrt(length2)
                k += 1
        counts[c] = k - c * CHUNK
    count = 0
    for c in range(n_chunks):
        for j in range(c * CHUNK, c * CHUNK + counts[c]):
            found[count] = found[j]
            predicted[count] = predicted[j]
            count += 1
    return count


@njit(cache=True, parallel=True)
def _move(positions, velocity, dt):
    for i in prange(positions.shape[0]):
        positions[i, 0] += velocity[i, 0] * dt
        positions[i, 1] += velocity[i, 1] * dt


@njit(cache=True, parallel=True)
def _clear(force, stiffness):
    for i in prange(force.shape[0]):
        force[i, 0] = 0.0
        force[i, 1] = 0.0
        stiffness[i] = 0.0
