"""Numba kernels of the vertex step, and their counted Python entry points.

Every kernel takes arrays and scalars only and writes into preallocated output arrays (no
allocation in the hot path). The plain-NumPy twins live in :mod:`vertex.reference`; a test checks
that both give the same step to 1e-12.

The Python wrappers (the functions without a leading underscore) add one to ``CALLS[name]`` on
every call. Tests use these counters to prove that an effect absent from the scene is never
evaluated (no flow: no line kernel; no T1: no edge scan; linear friction: no power law).

Conventions: edge ``e`` runs from ``edge_vertices[e, 0]`` to ``edge_vertices[e, 1]`` seen at
``positions[head] + edge_shift[e] * box``; half-edge ``2e`` is that direction, ``2e + 1`` the
reverse; ``half_edge_face[h]`` is the bubble on its left (counter-clockwise cycles).
All quantities are in the model's reduced units (length sqrt(A), force gamma h).
"""

from __future__ import annotations

from collections import Counter

import numpy as np
from numba import njit

CALLS: Counter[str] = Counter()


def reset_calls() -> None:
    """Set every kernel call counter back to zero."""
    CALLS.clear()


# --------------------------------------------------------------------------------------------
# geometry
@njit(cache=True)
def _half_edge_vector(edge_vectors, h):
    e = h >> 1
    if h & 1:
        return -edge_vectors[e, 0], -edge_vectors[e, 1]
    return edge_vectors[e, 0], edge_vectors[e, 1]


@njit(cache=True)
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
    for e in range(n_edges):
        tail = edge_vertices[e, 0]
        head = edge_vertices[e, 1]
        dx = positions[head, 0] + edge_shift[e, 0] * box[0] - positions[tail, 0]
        dy = positions[head, 1] + edge_shift[e, 1] * box[1] - positions[tail, 1]
        edge_vectors[e, 0] = dx
        edge_vectors[e, 1] = dy
        edge_lengths[e] = np.sqrt(dx * dx + dy * dy)
    # Shoelace in a frame anchored at the cycle's first tail: the running sum of half-edge
    # vectors is the unwrapped position, so image offsets are accumulated, never guessed.
    for f in range(face_first.shape[0]):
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


def geometry(
    positions,
    edge_vertices,
    edge_shift,
    box,
    face_first,
    half_edge_next,
    edge_vectors,
    edge_lengths,
    areas,
) -> None:
    """Fill edge vectors (E, 2), edge lengths (E,) and bubble areas (F,) in place."""
    CALLS["geometry"] += 1
    _geometry(
        positions,
        edge_vertices,
        edge_shift,
        box,
        face_first,
        half_edge_next,
        edge_vectors,
        edge_lengths,
        areas,
    )


# --------------------------------------------------------------------------------------------
# force terms: each adds its force (V, 2) and its Gershgorin stiffness bound (V,)
@njit(cache=True)
def _tension(edge_vectors, edge_lengths, edge_vertices, line_tension, force, stiffness):
    for e in range(edge_vertices.shape[0]):
        tail = edge_vertices[e, 0]
        head = edge_vertices[e, 1]
        inv = 1.0 / edge_lengths[e]
        ux = edge_vectors[e, 0] * inv
        uy = edge_vectors[e, 1] * inv
        force[tail, 0] += line_tension * ux
        force[tail, 1] += line_tension * uy
        force[head, 0] -= line_tension * ux
        force[head, 1] -= line_tension * uy
        # Hessian of |r_ij|: diagonal block (I - uu)/l and the same off-diagonal: row sum 2/l.
        bound = 2.0 * line_tension * inv
        stiffness[tail] += bound
        stiffness[head] += bound


def tension(edge_vectors, edge_lengths, edge_vertices, line_tension, force, stiffness) -> None:
    """Add the line-tension force and stiffness bound of every edge (in place)."""
    CALLS["tension"] += 1
    _tension(edge_vectors, edge_lengths, edge_vertices, line_tension, force, stiffness)


@njit(cache=True)
def _gas_pressure(
    edge_vectors,
    edge_vertices,
    half_edge_face,
    half_edge_next,
    areas,
    target_area,
    gas_modulus,
    pressure,
    face_gradient,
    half_edge_gradient,
    force,
    stiffness,
):
    n_faces = areas.shape[0]
    for f in range(n_faces):
        pressure[f] = gas_modulus * target_area[f] / areas[f]
        face_gradient[f] = 0.0
    n_edges = edge_vertices.shape[0]
    for e in range(n_edges):
        tail = edge_vertices[e, 0]
        head = edge_vertices[e, 1]
        jump = pressure[half_edge_face[2 * e]] - pressure[half_edge_face[2 * e + 1]]
        fx = 0.5 * jump * edge_vectors[e, 1]
        fy = -0.5 * jump * edge_vectors[e, 0]
        force[tail, 0] += fx
        force[tail, 1] += fy
        force[head, 0] += fx
        force[head, 1] += fy
        # -P d2A/dr_a dr_b couples the two ends by 0.5 |P_left - P_right| (antisymmetric blocks).
        coupling = 0.5 * abs(jump)
        stiffness[tail] += coupling
        stiffness[head] += coupling
    # |dA_f/dr_v| = 0.5 |d_in + d_out| at the vertex between half-edge h and next(h).
    for h in range(2 * n_edges):
        nx, ny = _half_edge_vector(edge_vectors, half_edge_next[h])
        dx, dy = _half_edge_vector(edge_vectors, h)
        grad = 0.5 * np.sqrt((dx + nx) ** 2 + (dy + ny) ** 2)
        half_edge_gradient[h] = grad
        face_gradient[half_edge_face[h]] += grad
    # Rank-one term (G A0 / A^2) grad A grad A^T: its row sum at v is c |g_v| sum_w |g_w|.
    for f in range(n_faces):
        face_gradient[f] *= pressure[f] / areas[f]
    for h in range(2 * n_edges):
        e = h >> 1
        vertex = edge_vertices[e, 0] if h & 1 else edge_vertices[e, 1]
        stiffness[vertex] += face_gradient[half_edge_face[h]] * half_edge_gradient[h]


def gas_pressure(
    edge_vectors,
    edge_vertices,
    half_edge_face,
    half_edge_next,
    areas,
    target_area,
    gas_modulus,
    pressure,
    face_gradient,
    half_edge_gradient,
    force,
    stiffness,
) -> None:
    """Set bubble pressures (F,) and add the gas-pressure force and stiffness bound (in place).

    ``face_gradient`` (F,) and ``half_edge_gradient`` (2E,) are scratch buffers.
    """
    CALLS["gas_pressure"] += 1
    _gas_pressure(
        edge_vectors,
        edge_vertices,
        half_edge_face,
        half_edge_next,
        areas,
        target_area,
        gas_modulus,
        pressure,
        face_gradient,
        half_edge_gradient,
        force,
        stiffness,
    )


# --------------------------------------------------------------------------------------------
# plate friction: velocity (V, 2) and mobility dv/dF (V,) from the net force
@njit(cache=True)
def _friction_length(force_x, force_y, norm, edge_vectors, vertex_half_edges, vertex, min_length):
    ux = force_x / norm
    uy = force_y / norm
    swept = 0.0
    for k in range(3):
        dx, dy = _half_edge_vector(edge_vectors, vertex_half_edges[vertex, k])
        swept += 0.5 * abs(dx * uy - dy * ux)
    return max(swept, min_length)


@njit(cache=True)
def _power_friction(
    force,
    edge_vectors,
    vertex_half_edges,
    coefficient,
    exponent,
    min_length,
    velocity,
    mobility,
):
    inverse_exponent = 1.0 / exponent
    for i in range(force.shape[0]):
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
        if abs(inverse_exponent - 1.5) < 1e-12:  # the paper: r sqrt(r) is cheaper than pow
            speed = ratio * np.sqrt(ratio)
        else:
            speed = ratio**inverse_exponent
        velocity[i, 0] = speed * fx / norm
        velocity[i, 1] = speed * fy / norm
        mobility[i] = inverse_exponent * speed / norm


def power_friction(
    force, edge_vectors, vertex_half_edges, coefficient, exponent, min_length, velocity, mobility
) -> None:
    """Velocities of the power-law friction |v| = (|F| / (k S))^(1/exponent), in place."""
    CALLS["power_friction"] += 1
    _power_friction(
        force,
        edge_vectors,
        vertex_half_edges,
        coefficient,
        exponent,
        min_length,
        velocity,
        mobility,
    )


@njit(cache=True)
def _linear_friction(
    force, edge_vectors, vertex_half_edges, coefficient, min_length, velocity, mobility
):
    for i in range(force.shape[0]):
        fx = force[i, 0]
        fy = force[i, 1]
        norm = np.sqrt(fx * fx + fy * fy)
        if norm == 0.0:
            # No force, no direction: take the mobility along x (S varies little with direction
            # at a regular vertex, and time_step_safety absorbs the difference).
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


def linear_friction(
    force, edge_vectors, vertex_half_edges, coefficient, min_length, velocity, mobility
) -> None:
    """Velocities of the linear friction v = F / (k S), in place (never calls a power)."""
    CALLS["linear_friction"] += 1
    _linear_friction(
        force, edge_vectors, vertex_half_edges, coefficient, min_length, velocity, mobility
    )


# --------------------------------------------------------------------------------------------
# flow, time step, T1 scan, move
@njit(cache=True)
def _drive_line(line_vertices, flow_velocity, velocity, mobility):
    for k in range(line_vertices.shape[0]):
        i = line_vertices[k]
        velocity[i, 0] = flow_velocity
        velocity[i, 1] = 0.0
        mobility[i] = 0.0  # a driven vertex does not respond to forces


def drive_line(line_vertices, flow_velocity, velocity, mobility) -> None:
    """Impose v = (v0, 0) on the vertices of the line L (in place)."""
    CALLS["drive_line"] += 1
    _drive_line(line_vertices, flow_velocity, velocity, mobility)


@njit(cache=True)
def _time_step(velocity, mobility, stiffness, safety, max_move, dt_max):
    rate = 0.0
    speed2 = 0.0
    for i in range(velocity.shape[0]):
        r = mobility[i] * stiffness[i]
        if r > rate:
            rate = r
        s = velocity[i, 0] ** 2 + velocity[i, 1] ** 2
        if s > speed2:
            speed2 = s
    dt = dt_max
    if rate > 0.0:
        dt = min(dt, safety * 2.0 / rate)
    if speed2 > 0.0:
        dt = min(dt, max_move / np.sqrt(speed2))
    return dt, np.sqrt(speed2)


def time_step(velocity, mobility, stiffness, safety, max_move, dt_max) -> tuple[float, float]:
    """dt = min(safety 2 / max(mu K), max_move / v_max, dt_max); returns (dt, v_max)."""
    CALLS["time_step"] += 1
    return _time_step(velocity, mobility, stiffness, safety, max_move, dt_max)


@njit(cache=True)
def _short_edges(edge_vectors, edge_vertices, velocity, dt, epsilon, found, predicted):
    count = 0
    eps2 = epsilon * epsilon
    for e in range(edge_vertices.shape[0]):
        tail = edge_vertices[e, 0]
        head = edge_vertices[e, 1]
        dx = edge_vectors[e, 0] + (velocity[head, 0] - velocity[tail, 0]) * dt
        dy = edge_vectors[e, 1] + (velocity[head, 1] - velocity[tail, 1]) * dt
        length2 = dx * dx + dy * dy
        if length2 < eps2 and count < found.shape[0]:
            found[count] = e
            predicted[count] = np.sqrt(length2)
            count += 1
    return count


def short_edges(edge_vectors, edge_vertices, velocity, dt, epsilon, found, predicted) -> int:
    """Edges whose length after the move ``v dt`` would be below epsilon; returns their count.

    The first ``count`` entries of ``found`` (edge ids) and ``predicted`` (lengths) are filled.
    """
    CALLS["short_edges"] += 1
    return _short_edges(edge_vectors, edge_vertices, velocity, dt, epsilon, found, predicted)


@njit(cache=True)
def _move(positions, velocity, dt):
    for i in range(positions.shape[0]):
        positions[i, 0] += velocity[i, 0] * dt
        positions[i, 1] += velocity[i, 1] * dt


def move(positions, velocity, dt) -> None:
    """positions += velocity * dt (in place)."""
    CALLS["move"] += 1
    _move(positions, velocity, dt)


@njit(cache=True)
def _clear(force, stiffness):
    for i in range(force.shape[0]):
        force[i, 0] = 0.0
        force[i, 1] = 0.0
        stiffness[i] = 0.0


def clear(force, stiffness) -> None:
    """Zero the force (V, 2) and stiffness (V,) accumulators."""
    _clear(force, stiffness)


# --------------------------------------------------------------------------------------------
# measurement
@njit(cache=True)
def _centroids(positions, edge_vertices, edge_vectors, half_edge_next, face_first, centroids):
    for f in range(face_first.shape[0]):
        start = face_first[f]
        e = start >> 1
        anchor = edge_vertices[e, 1] if start & 1 else edge_vertices[e, 0]
        ax = 0.0
        ay = 0.0
        twice_area = 0.0
        cx = 0.0
        cy = 0.0
        h = start
        while True:
            dx, dy = _half_edge_vector(edge_vectors, h)
            bx = ax + dx
            by = ay + dy
            cross = ax * by - bx * ay
            twice_area += cross
            cx += (ax + bx) * cross
            cy += (ay + by) * cross
            ax = bx
            ay = by
            h = half_edge_next[h]
            if h == start:
                break
        centroids[f, 0] = positions[anchor, 0] + cx / (3.0 * twice_area)
        centroids[f, 1] = positions[anchor, 1] + cy / (3.0 * twice_area)


def centroids(positions, edge_vertices, edge_vectors, half_edge_next, face_first, out) -> None:
    """Area-weighted centroid of every bubble, unwrapped from its first tail, into out (F, 2)."""
    CALLS["centroids"] += 1
    _centroids(positions, edge_vertices, edge_vectors, half_edge_next, face_first, out)
