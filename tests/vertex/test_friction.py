"""The friction law: prescribed force -> velocity, for exponents 2/3 and 1, and the S -> 0 floor."""

from dataclasses import dataclass

import numpy as np
import pytest

from vertex import kernels
from vertex.friction import PlateFriction
from vertex.geometry import Workspace, face_first_half_edges
from vertex.integrate import Stepper, TimeStepRule

from .conftest import HEX_SIDE, honeycomb


@dataclass(frozen=True)
class PushOneVertex:
    """A test-only force term: a constant force on one vertex (no energy needed)."""

    vertex: int
    force: tuple[float, float]

    def accumulate(self, mesh, work):
        work.force[self.vertex] += self.force
        work.stiffness[self.vertex] += 0.0


@pytest.mark.parametrize("exponent", [2.0 / 3.0, 1.0])
def test_prescribed_force_moves_vertex_at_friction_law_velocity(exponent):
    # Acceptance 4. A honeycomb vertex with edges at 90, 210, 330 deg pushed along x sweeps
    # S = 0.5 l (1 + 1/2 + 1/2) = l, so |v| = (F / (k l))^(1/exponent).
    mesh = honeycomb(4, 4)
    vertex = next(
        v
        for v in range(mesh.n_vertices)
        if np.any(np.isclose(_out_vectors(mesh, v)[:, 0], 0))
        and _out_vectors(mesh, v)[:, 1].max() > 0.5
    )
    push = 0.3
    stepper = Stepper(
        mesh,
        (PushOneVertex(vertex, (push, 0.0)),),
        PlateFriction(exponent, coefficient=2.0, min_length=0.05),
        TimeStepRule(dt_max=0.01),
    )
    before = mesh.positions.copy()
    info = stepper.step(mesh, face_first_half_edges(mesh))
    velocity = (mesh.positions - before) / info.dt
    expected = (push / (2.0 * HEX_SIDE)) ** (1.0 / exponent)
    assert velocity[vertex, 0] == pytest.approx(expected, rel=1e-12)
    assert abs(velocity[vertex, 1]) < 1e-12
    others = np.delete(velocity, vertex, axis=0)
    assert np.all(others == 0.0)


def _out_vectors(mesh, vertex):
    out = []
    for h in mesh.vertex_half_edges[vertex]:
        e = h >> 1
        d = (
            mesh.positions[mesh.edge_vertices[e, 1]]
            + mesh.edge_shift[e] * mesh.box
            - mesh.positions[mesh.edge_vertices[e, 0]]
        )
        out.append(-d if h & 1 else d)
    return np.array(out)


def _single_vertex_velocity(edge_vectors, force, friction):
    work_force = np.array([force])
    velocity = np.zeros((1, 2))
    mobility = np.zeros(1)
    rows = np.array([[0, 2, 4]])
    if friction.is_linear:
        kernels.linear_friction(
            work_force, edge_vectors, rows, 1.0, friction.min_length, velocity, mobility
        )
    else:
        kernels.power_friction(
            work_force,
            edge_vectors,
            rows,
            1.0,
            friction.exponent,
            friction.min_length,
            velocity,
            mobility,
        )
    return velocity[0], mobility[0]


@pytest.mark.parametrize("exponent", [2.0 / 3.0, 1.0])
def test_degenerate_vertex_uses_min_length_and_regular_vertex_does_not(exponent):
    friction = PlateFriction(exponent, 1.0, min_length=0.05)
    force = (0.2, 0.0)
    # All three edges parallel to the force: S = 0, the unregularised velocity is infinite.
    parallel = np.array([[0.5, 0.0], [-0.3, 0.0], [0.7, 0.0]])
    velocity, mobility = _single_vertex_velocity(parallel, force, friction)
    expected = (0.2 / 0.05) ** (1.0 / exponent)
    assert np.isfinite(velocity).all()
    assert velocity[0] == pytest.approx(expected, rel=1e-12)
    assert mobility == pytest.approx(expected / (exponent * 0.2), rel=1e-12)
    # A regular vertex (S = 0.5 * sum |d x u| = 0.6 > min_length) follows the plain law.
    regular = np.array([[0.0, 0.4], [0.35, -0.2], [-0.35, -0.2]])
    velocity, _ = _single_vertex_velocity(regular, force, friction)
    swept = 0.5 * (0.4 + 0.2 + 0.2)
    assert velocity[0] == pytest.approx((0.2 / swept) ** (1.0 / exponent), rel=1e-12)


def test_numpy_friction_equals_kernel():
    mesh = honeycomb(4, 4)
    rng = np.random.default_rng(2)
    work = Workspace.for_mesh(mesh)
    work.edge_vectors[:] = (
        mesh.positions[mesh.edge_vertices[:, 1]]
        + mesh.edge_shift * mesh.box
        - mesh.positions[mesh.edge_vertices[:, 0]]
    )
    work.force[:] = rng.normal(size=work.force.shape)
    half = np.empty((2 * mesh.n_edges, 2))
    half[0::2], half[1::2] = work.edge_vectors, -work.edge_vectors
    for exponent in (2.0 / 3.0, 1.0):
        friction = PlateFriction(exponent, 1.5, 0.05)
        friction.apply(mesh, work)
        velocity, mobility = friction.velocity(work.force, half, mesh.vertex_half_edges)
        assert np.allclose(work.velocity, velocity, rtol=1e-13, atol=0)
        assert np.allclose(work.mobility, mobility, rtol=1e-13, atol=0)


def test_bad_friction_parameters_are_named():
    with pytest.raises(ValueError, match="exponent = 1.5"):
        PlateFriction(1.5)
    with pytest.raises(ValueError, match="min_length = 0"):
        PlateFriction(2 / 3, 1.0, 0)
