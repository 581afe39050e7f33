"""A run whose time step collapses ends, named; a relaxation that squeezes a film to a point
is not a relaxed foam (docs/physics-findings.md item 29).

Met in a Voronoi size study (LB of 12 areas, 16 x 11, seed 7): the relaxation's dynamics used
its 200 000 steps refusing the same three T1s ("film 388 would cross film 399"), the polish at
fixed topology then squeezed two films to 4e-10 sqrt(A), and the flow started from there with
dt bound to 2.7e-11 by their stiffness: 1.6e12 steps to the run's end, a sweep worker busy
for ever.
"""

from __future__ import annotations

import numpy as np
import pytest

from vertex import PlateFriction, TimeStepRule, VertexModel, relax
from vertex.geometry import face_first_half_edges
from vertex.integrate import DEGENERATE_FILM
from vertex.model import MAX_PROJECTED_STEPS, STALL_CHECK_STEPS

from .conftest import honeycomb
from .test_flow import T1, TERMS  # the line tests' foam physics: P0 = 100, epsilon 0.05


def _foam_with_lb(max_steps: int):
    mesh = honeycomb(8, 6)
    mesh.large_bubble = 3 * 8 + 3
    mesh.target_area[mesh.large_bubble] = 20.0
    report = relax(mesh, face_first_half_edges(mesh), TERMS, max_steps=max_steps, t1=T1)
    return mesh, report


def test_a_film_squeezed_to_a_point_is_not_a_relaxed_foam():
    # One dynamics step cannot do the T1s an LB of 20 areas needs; at fixed topology L-BFGS
    # then takes the films that should flip to zero length (measured: 1e-13 .. 1e-12).
    _, squeezed = _foam_with_lb(max_steps=1)
    assert squeezed.shortest_film < DEGENERATE_FILM
    assert not squeezed.converged
    assert "squeezed" in squeezed.method
    # With its budget the same foam does its T1s and relaxes, every film a real length.
    _, relaxed = _foam_with_lb(max_steps=200_000)
    assert relaxed.converged
    assert relaxed.shortest_film > 1e3 * DEGENERATE_FILM


def _model(mesh, dt: float) -> VertexModel:
    rule = TimeStepRule(fixed_dt=dt)
    return VertexModel(mesh, TERMS, PlateFriction(2.0 / 3.0), rule, T1, 0.3)


def test_a_run_whose_time_step_collapses_ends_at_the_first_check_and_says_why():
    mesh, _ = _foam_with_lb(max_steps=200_000)
    # dt = 1e-12 over a duration of 1: 1e12 steps, far above MAX_PROJECTED_STEPS.
    model = _model(mesh, 1e-12)
    result = model.run(1.0, 5)
    assert model.state.steps == STALL_CHECK_STEPS
    assert model.invalid_time == pytest.approx(STALL_CHECK_STEPS * 1e-12)
    assert "the time step collapsed" in model.invalid_reason
    assert f"{MAX_PROJECTED_STEPS:.0e}" in model.invalid_reason
    assert any("time step collapsed" in note for note in result.notes)


def test_a_healthy_run_is_not_stopped_and_keeps_its_trajectory(monkeypatch):
    mesh, _ = _foam_with_lb(max_steps=200_000)
    # 2.5 STALL_CHECK_STEPS steps of 4e-5: checked twice, each check projecting <= 2e4 steps.
    checked = _model(mesh, 4e-5)
    result = checked.run(1.0, 6)
    assert checked.invalid_time is None
    assert checked.state.steps == pytest.approx(25_000, abs=1)
    assert result.samples["time"][-1] == pytest.approx(1.0, rel=1e-9)
    # The check only reads the state: a run that never checks has the same trajectory, bit for bit.
    monkeypatch.setattr("vertex.model.STALL_CHECK_STEPS", 10**15)
    unchecked = _model(mesh, 4e-5)
    unchecked.run(1.0, 6)
    assert np.array_equal(checked.mesh.positions, unchecked.mesh.positions)
