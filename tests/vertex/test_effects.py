"""Acceptance 9: only listed effects run, proved with the kernels' call counters."""

import numpy as np

from vertex import (
    GasPressure,
    LineTension,
    PlateFriction,
    T1Settings,
    TimeStepRule,
    VertexModel,
    kernels,
)

from .conftest import honeycomb, perturbed


def _run(terms, friction, t1=None, flow=None):
    mesh = perturbed(honeycomb(6, 4), 0.02, seed=1)
    kernels.reset_calls()
    model = VertexModel(mesh, terms, friction, TimeStepRule(), t1, flow)
    result = model.run(0.5, 5)
    return dict(kernels.CALLS), result


def test_without_flow_no_line_is_built_or_driven():
    calls, result = _run((LineTension(), GasPressure(100.0)), PlateFriction())
    assert result.state.line_vertices.size == 0
    assert calls.get("drive_line", 0) == 0
    assert calls["geometry"] > 10
    assert "no line L built" in " ".join(result.notes)


def test_without_t1_edges_are_never_scanned():
    calls, _ = _run((LineTension(), GasPressure(100.0)), PlateFriction(), flow=0.1)
    assert calls.get("short_edges", 0) == 0
    assert calls["drive_line"] > 10
    with_t1, result = _run((LineTension(), GasPressure(100.0)), PlateFriction(), T1Settings(), 0.1)
    assert with_t1["short_edges"] == result.steps  # the scan runs once per step when listed


def test_linear_friction_never_calls_the_power_law():
    calls, _ = _run((LineTension(), GasPressure(100.0)), PlateFriction(1.0))
    assert calls.get("power_friction", 0) == 0
    assert calls["linear_friction"] > 10
    calls, _ = _run((LineTension(), GasPressure(100.0)), PlateFriction(2.0 / 3.0))
    assert calls.get("linear_friction", 0) == 0


def test_absent_force_term_is_never_evaluated():
    calls, result = _run((LineTension(),), PlateFriction())
    assert calls.get("gas_pressure", 0) == 0
    assert calls["tension"] > 10
    assert np.all(np.isnan(result.samples["mean_pressure"]))
