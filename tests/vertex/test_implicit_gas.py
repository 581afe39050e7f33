"""The implicit gas step (vertex.implicit_gas): kernels equal the dense NumPy reference, the stiff
mode is stable far beyond the explicit limit, and the step tends to the explicit one as dt -> 0."""

import numpy as np
import pytest

from vertex import (
    GasPressure,
    LineTension,
    PlateFriction,
    T1Settings,
    TimeStepRule,
    gas_kernels,
    kernels,
)
from vertex.flow import walk_line
from vertex.geometry import Geometry, face_first_half_edges
from vertex.implicit_gas import ImplicitGasPressure, gas_term, reference_pressure_correction
from vertex.integrate import Stepper, relax
from vertex.reference import reference_velocities

from .conftest import honeycomb, perturbed

STIFF = 1.0e4  # reduced P0 [gamma / sqrt(A)]: ~ 8e4 Pa for the quick scene's bubbles


def _foam(seed=5):
    mesh = perturbed(honeycomb(8, 6), 0.08, seed=seed)
    mesh.target_area[20] = 3.0
    return mesh


@pytest.mark.parametrize("exponent", [2.0 / 3.0, 1.0])
def test_numba_solve_equals_dense_numpy_reference(exponent):
    mesh = _foam()
    first = face_first_half_edges(mesh)
    line = walk_line(mesh, 10.0)
    terms = (LineTension(1.0), ImplicitGasPressure(STIFF))
    friction = PlateFriction(exponent)
    stepper = Stepper(mesh, terms, friction, TimeStepRule(), None, flow_velocity=0.3)
    kernels.reset_calls()
    for _ in range(4):
        before = mesh.copy()
        info = stepper.step(mesh, first, line)
        jump, velocity = reference_pressure_correction(
            before, first, terms, friction, info.dt, line, 0.3
        )
        # dP is O(P0 dA / A): compared relative to its size (CG to a residual of 1e-12).
        scale = np.abs(jump).max()
        assert np.abs(terms[1].buffers["jump"] - jump).max() < 1e-9 * scale
        assert np.abs(stepper.work.velocity - velocity).max() < 1e-9 * np.abs(velocity).max()
        assert np.allclose(stepper.work.velocity[line], (0.3, 0.0))  # L stays driven
    assert kernels.CALLS["gas_pressure"] == 0  # the explicit gas kernel is not used
    assert kernels.CALLS["conjugate_gradient"] >= 4
    assert terms[1].buffers["fallbacks"] == 0


def test_implicit_term_has_the_explicit_force_and_drops_only_the_gas_stiffness():
    mesh = _foam()
    explicit, implicit = GasPressure(STIFF), ImplicitGasPressure(STIFF)
    # Near equilibrium pressure jumps are O(tension / radius): relax first.
    relax(mesh, face_first_half_edges(mesh), (LineTension(1.0), implicit), 1e-6)
    geom = Geometry.from_mesh(mesh)
    stepper = Stepper(mesh, (implicit,), PlateFriction(), TimeStepRule())
    stepper.evaluate(mesh, face_first_half_edges(mesh))
    assert np.allclose(stepper.work.force, -explicit.gradient(mesh, geom), rtol=0, atol=1e-9)
    assert np.allclose(stepper.work.stiffness, implicit.stiffness(mesh, geom), atol=1e-9)
    # The dropped rank-one term is O(P0): the explicit bound is > 100x the one kept.
    assert explicit.stiffness(mesh, geom).min() > 100 * implicit.stiffness(mesh, geom).max()
    with pytest.raises(ValueError, match="scheme = 'semi' is not allowed"):
        gas_term(1.0, "semi")


def _area_error_history(term, rule, steps):
    """max |A - A_eq| / A_eq over steps from a foam with mismatched areas, linear friction."""
    mesh = perturbed(honeycomb(6, 4), 0.05, seed=3)
    first = face_first_half_edges(mesh)
    stepper = Stepper(mesh, (LineTension(1.0), term), PlateFriction(1.0), rule)
    history = []
    for _ in range(steps):
        stepper.step(mesh, first)
        history.append(np.abs(stepper.work.areas / mesh.target_area - 1.0).max())
    return np.array(history), mesh


def test_stiff_gas_mode_is_stable_at_a_dt_far_beyond_the_explicit_limit():
    # Explicitly the gas mode needs dt < 2 / (mu K) with K ~ 3 P0 |g| sum|g| ~ 5e4 here; a
    # fixed dt = 0.01 is ~ 500x that limit. The explicit step blows up (areas go negative or
    # the error grows), the implicit one relaxes the area error towards the equilibrium
    # (~1/P0 = 1e-4 off the target, as the ideal gas leaves it with tension).
    rule = TimeStepRule(fixed_dt=0.01)
    implicit, mesh = _area_error_history(ImplicitGasPressure(STIFF), rule, 60)
    assert implicit[0] > 1e-3
    assert implicit[-1] < 1e-3 * implicit[0] + 5e-4
    assert np.isfinite(mesh.positions).all()
    with np.errstate(all="ignore"):
        explicit, _ = _area_error_history(GasPressure(STIFF), rule, 60)
    assert not np.all(np.isfinite(explicit)) or explicit[-1] > 10 * explicit[0]


def test_implicit_velocities_tend_to_the_explicit_ones_linearly_in_dt():
    # Backward Euler in the pressure differs from the explicit step by O(dt): dv ~ dt M C^T D C v.
    mesh = _foam()
    first = face_first_half_edges(mesh)
    line = walk_line(mesh, 10.0)
    terms = (LineTension(1.0), ImplicitGasPressure(100.0))
    friction = PlateFriction()
    _, _, _, explicit, _ = reference_velocities(mesh, first, terms, friction)
    explicit[line] = (0.3, 0.0)
    differences = []
    for dt in (1e-6, 1e-7):
        _, velocity = reference_pressure_correction(mesh, first, terms, friction, dt, line, 0.3)
        differences.append(np.abs(velocity - explicit).max())
    assert differences[0] > 0
    assert differences[0] / differences[1] == pytest.approx(10.0, rel=0.05)


def test_relax_with_an_implicit_gas_reaches_the_explicit_equilibrium():
    # Only the equilibrium matters in relax: the implicit and explicit gas must give the same
    # relaxed foam (same energy minimum) to the relaxation tolerance.
    results = []
    for term in (GasPressure(100.0), ImplicitGasPressure(100.0)):
        mesh = perturbed(honeycomb(6, 4), 0.05, seed=2)
        report = relax(mesh, face_first_half_edges(mesh), (LineTension(1.0), term), 1e-9)
        assert report.converged
        results.append(mesh.positions.copy())
    # An equilibrium is defined up to a translation of the whole foam (1.4e-5 here).
    shift = results[0] - results[1]
    assert np.abs(shift - shift.mean(axis=0)).max() < 1e-7


def test_mobility_matrix_kernel_equals_numpy():
    from vertex.implicit_gas import _friction_jacobians

    rng = np.random.default_rng(1)
    force = rng.normal(size=(50, 2))
    force[3] = 0.0
    velocity = force * rng.uniform(0.5, 2.0, size=(50, 1))
    mobility = rng.uniform(0.1, 1.0, size=50)
    mobility[7] = 0.0
    out = np.zeros((50, 3))
    gas_kernels.mobility_matrix(force, velocity, mobility, out)
    blocks = _friction_jacobians(force, velocity, mobility)
    assert np.allclose(out[:, 0], blocks[:, 0, 0], atol=1e-14)
    assert np.allclose(out[:, 1], blocks[:, 0, 1], atol=1e-14)
    assert np.allclose(out[:, 2], blocks[:, 1, 1], atol=1e-14)
    assert np.all(out[7] == 0.0)


def test_t1_settings_still_apply_with_the_implicit_gas():
    # The T1 scan uses the implicit velocities: a T1 happens and no edge jumps below zero.
    mesh = _foam()
    first = face_first_half_edges(mesh)
    line = walk_line(mesh, 10.0)
    t1 = T1Settings(0.45, 1.2, "all", rule="paper")
    stepper = Stepper(
        mesh,
        (LineTension(1.0), ImplicitGasPressure(STIFF)),
        PlateFriction(),
        TimeStepRule(),
        t1,
        flow_velocity=0.3,
    )
    flips = 0
    for _ in range(150):
        info = stepper.step(mesh, first, line)
        flips += sum(not r.refused for r in info.t1_records)
        assert np.all(stepper.work.areas > 0)
    assert flips >= 1


def test_conjugate_gradient_kernel_equals_a_dense_solve_and_says_when_it_stops_short():
    rng = np.random.default_rng(4)
    n = 40
    dense = rng.normal(size=(n, n)) * (rng.random((n, n)) < 0.1)
    dense = dense @ dense.T + np.diag(rng.uniform(0.01, 1.0, n))  # SPD, sparse-ish
    rows, cols = np.nonzero(dense)
    indptr = np.searchsorted(rows, np.arange(n + 1)).astype(np.int64)
    rhs = rng.normal(size=n)
    x, scratch = np.zeros(n), np.zeros((5, n))
    iterations, residual = gas_kernels.conjugate_gradient(
        indptr, cols.astype(np.int64), dense[rows, cols], rhs, x, 1e-12, 2 * n, scratch
    )
    assert 0 < iterations <= 2 * n and residual < 1e-12
    exact = np.linalg.solve(dense, rhs)
    assert np.abs(x - exact).max() < 1e-8 * np.abs(exact).max()
    iterations, residual = gas_kernels.conjugate_gradient(
        indptr, cols.astype(np.int64), dense[rows, cols], rhs, x, 1e-12, 2, scratch
    )
    assert iterations == -1 and residual > 1e-12
