"""The plain-NumPy reference of one vertex step (same algorithm as vertex.integrate.Stepper).

Readable and slow: geometry from :class:`vertex.geometry.Geometry`, forces and stiffness from the
terms' NumPy methods, velocities from :meth:`PlateFriction.velocity`. A test checks that one step
of each gives the same positions to 1e-12, and the benchmark reports the speed ratio.
"""

from __future__ import annotations

import numpy as np

from .forces import ForceTerm
from .friction import PlateFriction
from .geometry import Geometry
from .integrate import EMPTY, StepInfo, T1Settings, TimeStepRule, perform_t1s
from .mesh import Mesh
from .t1_rule import NewEdges

__all__ = ["reference_step", "reference_velocities"]


def reference_velocities(
    mesh: Mesh,
    face_first: np.ndarray,
    terms: tuple[ForceTerm, ...],
    friction: PlateFriction,
) -> tuple[Geometry, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Geometry, force (V, 2), stiffness (V,), velocity (V, 2) and mobility (V,) in NumPy."""
    geom = Geometry.from_mesh(mesh, face_first)
    force = np.zeros((mesh.n_vertices, 2))
    stiffness = np.zeros(mesh.n_vertices)
    for term in terms:
        force -= term.gradient(mesh, geom)
        stiffness += term.stiffness(mesh, geom)
    half = np.empty((2 * mesh.n_edges, 2))
    half[0::2] = geom.edge_vectors
    half[1::2] = -geom.edge_vectors
    velocity, mobility = friction.velocity(force, half, mesh.vertex_half_edges)
    return geom, force, stiffness, velocity, mobility


def reference_step(
    mesh: Mesh,
    face_first: np.ndarray,
    terms: tuple[ForceTerm, ...],
    friction: PlateFriction,
    rule: TimeStepRule,
    t1: T1Settings | None = None,
    flow_velocity: float | None = None,
    line_vertices: np.ndarray = EMPTY,
    new_edges: NewEdges | None = None,
) -> StepInfo:
    """Advance ``mesh`` in place by one step, plain NumPy.

    ``new_edges`` is the memory of the "refractory" T1 rule (:mod:`vertex.t1_rule`), updated in
    place; required when ``t1.rule == "refractory"``.
    """
    if t1 is not None and t1.rule == "refractory" and new_edges is None:
        raise ValueError("t1.rule = 'refractory' needs new_edges (a vertex.t1_rule.NewEdges)")
    geom, _, stiffness, velocity, mobility = reference_velocities(mesh, face_first, terms, friction)
    if flow_velocity is not None:
        velocity[line_vertices] = (flow_velocity, 0.0)
        mobility[line_vertices] = 0.0
    speed = np.sqrt((velocity**2).sum(axis=1))
    v_max = float(speed.max())
    dt = rule.dt_max
    rate = float(np.max(mobility * stiffness)) if rule.use_stiffness else 0.0
    if rate > 0:
        dt = min(dt, rule.safety * 2.0 / rate)
    if v_max > 0:
        dt = min(dt, rule.max_displacement * rule.displacement_scale / v_max)
    if rule.fixed_dt is not None:
        dt = rule.fixed_dt
    info = StepInfo(dt, v_max)
    if t1 is not None:
        ends = mesh.edge_vertices
        moved = geom.edge_vectors + (velocity[ends[:, 1]] - velocity[ends[:, 0]]) * dt
        predicted = np.hypot(moved[:, 0], moved[:, 1])
        short = np.flatnonzero(predicted < t1.epsilon)
        lengths = predicted[short]
        if t1.rule == "refractory":
            short, lengths = new_edges.screen(
                short,
                lengths,
                geom.edge_vectors,
                geom.edge_lengths,
                ends,
                velocity,
                line_vertices,
                t1.epsilon,
                t1.new_length,
                t1.refractory_time,
            )
        if short.size:
            info.t1_records = perform_t1s(mesh, face_first, short, lengths, t1)
            done = [r.edge for r in info.t1_records if not getattr(r, "refused", False)]
            if done:
                if flow_velocity is not None and line_vertices.size:
                    mesh.positions[line_vertices, 0] += flow_velocity * dt
                if new_edges is not None:
                    new_edges.protect(done)
                    new_edges.clock += dt
                return info
            for record in info.t1_records:  # as the numba step: refused films are held
                velocity[mesh.edge_vertices[record.edge]] = 0.0
    mesh.positions += velocity * dt
    if new_edges is not None:
        new_edges.clock += dt
    return info
