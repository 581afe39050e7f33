"""Numba kernels of the implicit gas-pressure step (:mod:`vertex.implicit_gas`), counted.

Same conventions as :mod:`vertex.kernels` (arrays and scalars only, outputs preallocated, each
Python entry point adds one to ``kernels.CALLS[name]``). The plain-NumPy twin of the whole solve
is :func:`vertex.implicit_gas.reference_pressure_correction`; a test compares them.

Notation: ``g[h]`` (2E, 2) is dA_k/dr_v, the gradient of the area of bubble k = face(h) with
respect to the head v of half-edge h; ``incoming[v]`` = ``vertex_half_edges[v] ^ 1`` are the
three half-edges ending at v, one per bubble around v. ``mobility_matrix[v]`` (V, 3) holds the
symmetric 2x2 friction Jacobian dv/dF as (xx, xy, yy).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .kernels import CALLS, _half_edge_vector


@njit(cache=True)
def _gas_pressure_implicit(
    edge_vectors,
    edge_vertices,
    half_edge_face,
    half_edge_next,
    areas,
    target_area,
    gas_modulus,
    pressure,
    area_gradient,
    force,
    stiffness,
):
    for f in range(areas.shape[0]):
        pressure[f] = gas_modulus * target_area[f] / areas[f]
    for e in range(edge_vertices.shape[0]):
        tail = edge_vertices[e, 0]
        head = edge_vertices[e, 1]
        jump = pressure[half_edge_face[2 * e]] - pressure[half_edge_face[2 * e + 1]]
        fx = 0.5 * jump * edge_vectors[e, 1]
        fy = -0.5 * jump * edge_vectors[e, 0]
        force[tail, 0] += fx
        force[tail, 1] += fy
        force[head, 0] += fx
        force[head, 1] += fy
        # -P d2A/dr2 stays explicit: its coupling 0.5 |jump| is O(tension / radius), not O(P0).
        coupling = 0.5 * abs(jump)
        stiffness[tail] += coupling
        stiffness[head] += coupling
    # dA/dr at the head of h = 0.5 rot(d_h + d_next), rot(x, y) = (y, -x); the rank-one part of
    # the Hessian (the gas stiffness, O(P0)) is not added: the solve treats it implicitly.
    for h in range(half_edge_next.shape[0]):
        nx, ny = _half_edge_vector(edge_vectors, half_edge_next[h])
        dx, dy = _half_edge_vector(edge_vectors, h)
        area_gradient[h, 0] = 0.5 * (dy + ny)
        area_gradient[h, 1] = -0.5 * (dx + nx)


def gas_pressure_implicit(
    edge_vectors,
    edge_vertices,
    half_edge_face,
    half_edge_next,
    areas,
    target_area,
    gas_modulus,
    pressure,
    area_gradient,
    force,
    stiffness,
) -> None:
    """Pressures (F,), area gradients (2E, 2), the explicit gas force and its non-stiff bound."""
    CALLS["gas_pressure_implicit"] += 1
    _gas_pressure_implicit(
        edge_vectors,
        edge_vertices,
        half_edge_face,
        half_edge_next,
        areas,
        target_area,
        gas_modulus,
        pressure,
        area_gradient,
        force,
        stiffness,
    )


@njit(cache=True)
def _mobility_matrix(force, velocity, mobility, out):
    for i in range(force.shape[0]):
        along = mobility[i]  # d|v|/d|F|: (1/beta) |v| / |F|, 0 for a driven vertex
        norm = np.sqrt(force[i, 0] ** 2 + force[i, 1] ** 2)
        across = along  # linear friction at F = 0: isotropic 1 / (k S)
        if along > 0.0 and norm > 0.0:
            # A rotation of F turns v with it: slope |v| / |F| across F.
            across = np.sqrt(velocity[i, 0] ** 2 + velocity[i, 1] ** 2) / norm
        if along > 0.0 and norm > 0.0:
            ux = force[i, 0] / norm
            uy = force[i, 1] / norm
        else:
            ux = 1.0
            uy = 0.0
        out[i, 0] = along * ux * ux + across * uy * uy
        out[i, 1] = (along - across) * ux * uy
        out[i, 2] = along * uy * uy + across * ux * ux


def mobility_matrix(force, velocity, mobility, out) -> None:
    """The friction Jacobian dv/dF at every vertex, (xx, xy, yy) into ``out`` (V, 3).

    Along F the slope is ``mobility``, across F it is |v|/|F| (the velocity turns with the
    force); the dependence of the friction length S on the direction is neglected, as in the
    stability limit of :mod:`vertex.integrate`. A vertex with zero mobility (driven by L, or at
    rest under the power law) gets zero.
    """
    CALLS["mobility_matrix"] += 1
    _mobility_matrix(force, velocity, mobility, out)


@njit(cache=True)
def _pattern(vertex_half_edges, half_edge_face, n_faces, indptr, indices):
    """CSR pattern (sorted columns) of the bubbles sharing a vertex; returns nnz.

    Rebuilt every step (T1s change it) into small scratch arrays allocated here: O(V), a few
    microseconds, against a solve of tens.
    """
    n_vertices = vertex_half_edges.shape[0]
    # Count the distinct neighbours of every bubble with a marker, then fill, then sort rows.
    marker = np.full(n_faces, -1, dtype=np.int64)
    start = np.zeros(n_faces + 1, dtype=np.int64)
    faces_of = np.empty((n_vertices, 3), dtype=np.int64)
    for v in range(n_vertices):
        for a in range(3):
            faces_of[v, a] = half_edge_face[vertex_half_edges[v, a] ^ 1]
    # bubble -> its vertices, by a counting sort of (face, vertex) pairs
    count = np.zeros(n_faces + 1, dtype=np.int64)
    for v in range(n_vertices):
        for a in range(3):
            count[faces_of[v, a] + 1] += 1
    for f in range(n_faces):
        count[f + 1] += count[f]
    fill = count[:-1].copy()
    vertex_of = np.empty(3 * n_vertices, dtype=np.int64)
    for v in range(n_vertices):
        for a in range(3):
            f = faces_of[v, a]
            vertex_of[fill[f]] = v
            fill[f] += 1
    nnz = 0
    for f in range(n_faces):
        start[f] = nnz
        for s in range(count[f], count[f + 1]):
            v = vertex_of[s]
            for b in range(3):
                g = faces_of[v, b]
                if marker[g] != f:
                    marker[g] = f
                    indices[nnz] = g
                    nnz += 1
        row = indices[start[f] : nnz]
        row.sort()
    start[n_faces] = nnz
    indptr[:] = start
    return nnz


@njit(cache=True)
def _slot(indptr, indices, row, col):
    for s in range(indptr[row], indptr[row + 1]):
        if indices[s] == col:
            return s
    return -1


@njit(cache=True)
def _assemble(
    vertex_half_edges,
    half_edge_face,
    area_gradient,
    mobility_matrix,
    velocity,
    areas,
    pressure,
    dt,
    indptr,
    indices,
    data,
    rhs,
):
    n_faces = areas.shape[0]
    nnz = _pattern(vertex_half_edges, half_edge_face, n_faces, indptr, indices)
    for s in range(nnz):
        data[s] = 0.0
    for f in range(n_faces):
        # Compliance of the ideal gas over the step: dA = -(A / P) dP.
        data[_slot(indptr, indices, f, f)] = areas[f] / (pressure[f] * dt)
        rhs[f] = 0.0
    for v in range(vertex_half_edges.shape[0]):
        mxx = mobility_matrix[v, 0]
        mxy = mobility_matrix[v, 1]
        myy = mobility_matrix[v, 2]
        for a in range(3):
            ha = vertex_half_edges[v, a] ^ 1
            fa = half_edge_face[ha]
            gax = area_gradient[ha, 0]
            gay = area_gradient[ha, 1]
            rhs[fa] -= gax * velocity[v, 0] + gay * velocity[v, 1]
            # (M g_a), then its product with each g_b: the block g_a^T M g_b.
            max_ = mxx * gax + mxy * gay
            may_ = mxy * gax + myy * gay
            for b in range(3):
                hb = vertex_half_edges[v, b] ^ 1
                fb = half_edge_face[hb]
                data[_slot(indptr, indices, fa, fb)] += (
                    max_ * area_gradient[hb, 0] + may_ * area_gradient[hb, 1]
                )
    return nnz


def assemble(
    vertex_half_edges,
    half_edge_face,
    area_gradient,
    mobility_matrix,
    velocity,
    areas,
    pressure,
    dt,
    indptr,
    indices,
    data,
    rhs,
) -> int:
    """The implicit system K dP = rhs in CSR (symmetric); returns its number of entries.

    K = diag(A / (P dt)) + C M C^T, rhs = -C v, C (F, 2V) the area gradients, M the mobility
    matrices, v the explicit velocities. ``indptr`` (F + 1,), ``indices`` and ``data`` (>= 9V + F)
    and ``rhs`` (F,) are filled.
    """
    CALLS["assemble"] += 1
    return _assemble(
        vertex_half_edges,
        half_edge_face,
        area_gradient,
        mobility_matrix,
        velocity,
        areas,
        pressure,
        dt,
        indptr,
        indices,
        data,
        rhs,
    )


@njit(cache=True)
def _correct(vertex_half_edges, half_edge_face, area_gradient, mobility_matrix, jump, velocity):
    speed2 = 0.0
    for v in range(vertex_half_edges.shape[0]):
        fx = 0.0
        fy = 0.0
        for a in range(3):
            h = vertex_half_edges[v, a] ^ 1
            dp = jump[half_edge_face[h]]
            fx += dp * area_gradient[h, 0]
            fy += dp * area_gradient[h, 1]
        velocity[v, 0] += mobility_matrix[v, 0] * fx + mobility_matrix[v, 1] * fy
        velocity[v, 1] += mobility_matrix[v, 1] * fx + mobility_matrix[v, 2] * fy
        s = velocity[v, 0] ** 2 + velocity[v, 1] ** 2
        if s > speed2:
            speed2 = s
    return np.sqrt(speed2)


def correct(
    vertex_half_edges, half_edge_face, area_gradient, mobility_matrix, jump, velocity
) -> float:
    """velocity += M C^T dP in place (the response to the pressure change); returns max |v|."""
    CALLS["correct"] += 1
    return _correct(
        vertex_half_edges, half_edge_face, area_gradient, mobility_matrix, jump, velocity
    )


@njit(cache=True)
def _conjugate_gradient(indptr, indices, data, rhs, x, tolerance, max_iterations, scratch):
    n = rhs.shape[0]
    r = scratch[0]
    z = scratch[1]
    p = scratch[2]
    q = scratch[3]
    inverse_diagonal = scratch[4]
    norm_b = 0.0
    for i in range(n):
        x[i] = 0.0
        r[i] = rhs[i]
        norm_b += rhs[i] * rhs[i]
        inverse_diagonal[i] = 1.0
        for s in range(indptr[i], indptr[i + 1]):
            if indices[s] == i and data[s] > 0.0:
                inverse_diagonal[i] = 1.0 / data[s]
    norm_b = np.sqrt(norm_b)
    if norm_b == 0.0:
        return 0, 0.0
    rz = 0.0
    for i in range(n):
        z[i] = inverse_diagonal[i] * r[i]
        p[i] = z[i]
        rz += r[i] * z[i]
    residual = 1.0
    for iteration in range(1, max_iterations + 1):
        pq = 0.0
        for i in range(n):
            acc = 0.0
            for s in range(indptr[i], indptr[i + 1]):
                acc += data[s] * p[indices[s]]
            q[i] = acc
            pq += p[i] * acc
        alpha = rz / pq
        rr = 0.0
        for i in range(n):
            x[i] += alpha * p[i]
            r[i] -= alpha * q[i]
            rr += r[i] * r[i]
        residual = np.sqrt(rr) / norm_b
        if residual < tolerance:
            return iteration, residual
        rz_new = 0.0
        for i in range(n):
            z[i] = inverse_diagonal[i] * r[i]
            rz_new += r[i] * z[i]
        beta = rz_new / rz
        rz = rz_new
        for i in range(n):
            p[i] = z[i] + beta * p[i]
    return -1, residual


def conjugate_gradient(
    indptr, indices, data, rhs, x, tolerance, max_iterations, scratch
) -> tuple[int, float]:
    """Solve the symmetric positive definite CSR system for x (in place), Jacobi-preconditioned.

    Returns (iterations, relative residual |r| / |rhs|); iterations = -1 when ``tolerance`` was
    not reached in ``max_iterations``. ``scratch`` is (5, n).
    """
    CALLS["conjugate_gradient"] += 1
    return _conjugate_gradient(indptr, indices, data, rhs, x, tolerance, max_iterations, scratch)
