"""The threaded evaluate of the common scene in three passes (``vertex.threads``).

For the terms (line tension, gas pressure), in that order, and plate friction, the steps (b)
and (c) of :mod:`vertex.kernels_parallel` take eleven parallel regions (clear, two of geometry,
tension, five of the gas term, friction) and read the connectivity again in each. Here the
same work is three regions, each over one kind of element:

1. films: vectors and lengths (the geometry kernel's first loop);
2. bubbles: each walks its cycle once for the signed area (the serial shoelace walk), the
   pressure, every |dA/dr| of its half-edges (written per half-edge) and their sum taken by
   increasing half-edge index (the serial kernel's order: a small sort of the cycle);
3. vertices: each gathers, from its three half-edges sorted by index, the tension force and
   bound, then the pressure force and coupling, then the rank-one stiffness, i.e. the serial
   kernels' three passes in their order, and applies the friction law to the force it holds.

Every expression is the serial kernels' own and every sum runs in their order, so the arrays
are the serial ones bit for bit (tests/vertex/test_threads.py); a force starts at 0.0 as the
serial clear leaves it. Units and conventions as in :mod:`vertex.kernels`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .kernels_parallel import CHUNK, _friction_length, _half_edge_vector, _sorted3

__all__: list[str] = []  # called through vertex.threaded.ThreadedKernels

MAX_SIDES = 64  # a longer bubble is summed by repeated selection instead of a sort


@njit(cache=True, parallel=True)
def _films(positions, edge_vertices, edge_shift, box, edge_vectors, edge_lengths):
    for e in prange(edge_vertices.shape[0]):
        tail = edge_vertices[e, 0]
        head = edge_vertices[e, 1]
        dx = positions[head, 0] + edge_shift[e, 0] * box[0] - positions[tail, 0]
        dy = positions[head, 1] + edge_shift[e, 1] * box[1] - positions[tail, 1]
        edge_vectors[e, 0] = dx
        edge_vectors[e, 1] = dy
        edge_lengths[e] = np.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def _bubble(
    f,
    edge_vectors,
    face_first,
    half_edge_next,
    target_area,
    gas_modulus,
    areas,
    pressure,
    half_edge_gradient,
    face_gradient,
    indices,
    values,
):
    start = face_first[f]
    h = start
    ax = 0.0
    ay = 0.0
    twice_area = 0.0
    n = 0
    dx, dy = _half_edge_vector(edge_vectors, h)
    while True:
        twice_area += ax * dy - ay * dx
        ax += dx
        ay += dy
        following = half_edge_next[h]
        nx, ny = _half_edge_vector(edge_vectors, following)
        grad = 0.5 * np.sqrt((dx + nx) ** 2 + (dy + ny) ** 2)
        half_edge_gradient[h] = grad
        if n < MAX_SIDES:  # insertion by half-edge index: the serial summation order
            j = n
            while j > 0 and indices[j - 1] > h:
                indices[j] = indices[j - 1]
                values[j] = values[j - 1]
                j -= 1
            indices[j] = h
            values[j] = grad
        n += 1
        h = following
        if h == start:
            break
        dx, dy = nx, ny  # the next half-edge's vector, read once
    area = 0.5 * twice_area
    areas[f] = area
    p = gas_modulus * target_area[f] / area
    pressure[f] = p
    total = 0.0
    if n <= MAX_SIDES:
        for j in range(n):
            total += values[j]
    else:  # select the next larger index by walking the cycle again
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
                break
            total += half_edge_gradient[smallest]
            last = smallest
    face_gradient[f] = total * (p / area)


@njit(cache=True, parallel=True)
def _bubbles(
    edge_vectors,
    face_first,
    half_edge_next,
    target_area,
    gas_modulus,
    areas,
    pressure,
    half_edge_gradient,
    face_gradient,
):
    n_faces = face_first.shape[0]
    n_chunks = (n_faces + CHUNK - 1) // CHUNK
    for c in prange(n_chunks):
        indices = np.empty(MAX_SIDES, dtype=np.int64)  # the sort buffers, once a chunk
        values = np.empty(MAX_SIDES)
        for f in range(c * CHUNK, min(n_faces, (c + 1) * CHUNK)):
            _bubble(
                f,
                edge_vectors,
                face_first,
                half_edge_next,
                target_area,
                gas_modulus,
                areas,
                pressure,
                half_edge_gradient,
                face_gradient,
                indices,
                values,
            )


@njit(cache=True, parallel=True)
def _vertices(
    edge_vectors,
    edge_lengths,
    vertex_half_edges,
    half_edge_face,
    pressure,
    face_gradient,
    half_edge_gradient,
    line_tension,
    linear,
    coefficient,
    exponent,
    min_length,
    force,
    stiffness,
    velocity,
    mobility,
):
    inverse_exponent = 1.0 / exponent
    for v in prange(vertex_half_edges.shape[0]):
        fx = 0.0
        fy = 0.0
        k = 0.0
        h0, h1, h2 = _sorted3(
            vertex_half_edges[v, 0], vertex_half_edges[v, 1], vertex_half_edges[v, 2]
        )
        for h in (h0, h1, h2):  # line tension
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
        for h in (h0, h1, h2):  # the pressure jump across each edge
            e = h >> 1
            jump = pressure[half_edge_face[2 * e]] - pressure[half_edge_face[2 * e + 1]]
            gx = 0.5 * jump * edge_vectors[e, 1]
            gy = -0.5 * jump * edge_vectors[e, 0]
            fx += gx
            fy += gy
            coupling = 0.5 * abs(jump)
            k += coupling
        t0, t1, t2 = _sorted3(h0 ^ 1, h1 ^ 1, h2 ^ 1)  # rank one, from the incoming half-edges
        for h in (t0, t1, t2):
            k += face_gradient[half_edge_face[h]] * half_edge_gradient[h]
        force[v, 0] = fx
        force[v, 1] = fy
        stiffness[v] = k
        norm = np.sqrt(fx * fx + fy * fy)
        if linear:
            if norm == 0.0:
                length = _friction_length(
                    1.0, 0.0, 1.0, edge_vectors, vertex_half_edges, v, min_length
                )
                velocity[v, 0] = 0.0
                velocity[v, 1] = 0.0
                mobility[v] = 1.0 / (coefficient * length)
                continue
            length = _friction_length(fx, fy, norm, edge_vectors, vertex_half_edges, v, min_length)
            inv = 1.0 / (coefficient * length)
            velocity[v, 0] = fx * inv
            velocity[v, 1] = fy * inv
            mobility[v] = inv
            continue
        if norm == 0.0:
            velocity[v, 0] = 0.0
            velocity[v, 1] = 0.0
            mobility[v] = 0.0
            continue
        length = _friction_length(fx, fy, norm, edge_vectors, vertex_half_edges, v, min_length)
        ratio = norm / (coefficient * length)
        if abs(inverse_exponent - 1.5) < 1e-12:
            speed = ratio * np.sqrt(ratio)
        else:
            speed = ratio**inverse_exponent
        velocity[v, 0] = speed * fx / norm
        velocity[v, 1] = speed * fy / norm
        mobility[v] = inverse_exponent * speed / norm
