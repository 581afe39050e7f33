"""Validation: the LB instability over long windows (plug below threshold, migration above).

Small configuration by default (12 x 8, LB of 7); ``FOAMFLOW_VALIDATE=full`` runs the
prototype's 24 x 14 foam with an LB of 20 (about a minute). The run is split in thirds; the first
third holds the start-up transient (the early LB T1s of physics-notes section 1).
Measured numbers are in the docstring of test_flow.py.
"""

import os

import numpy as np
import pytest

from vertex import (
    GasPressure,
    LineTension,
    PlateFriction,
    T1Settings,
    TimeStepRule,
    VertexModel,
    relax,
)
from vertex.geometry import bubble_sides, face_first_half_edges

from .conftest import honeycomb

TERMS = (LineTension(1.0), GasPressure(100.0))
T1 = T1Settings(0.05, 1.5, "one")
FULL = os.environ.get("FOAMFLOW_VALIDATE") == "full"
# nx, ny, LB area, plug v0, migrating v0, flow lengths
CONFIG = (24, 14, 20.0, 0.7, 0.85, 40.0) if FULL else (12, 8, 7.0, 0.3, 0.6, 24.0)


def _thirds(mesh, v0, lengths):
    model = VertexModel(mesh, TERMS, PlateFriction(), TimeStepRule(), T1, v0)
    samples = model.run(lengths / v0, 121).samples
    out = []
    for a, b in ((0, 40), (40, 80), (80, 120)):
        span = samples["time"][b] - samples["time"][a]
        relative = (samples["lb_x"][b] - samples["lb_x"][a]) / span / v0 - 1.0
        out.append((relative, samples["t1_lb"][b] - samples["t1_lb"][a]))
    return out


@pytest.mark.validate
def test_plug_flow_below_and_steady_migration_above_threshold():
    nx, ny, area, plug_v0, migrating_v0, lengths = CONFIG
    mesh = honeycomb(nx, ny)
    mesh.large_bubble = (ny // 2) * nx + nx // 4
    mesh.target_area[mesh.large_bubble] = area
    report = relax(mesh, face_first_half_edges(mesh), TERMS, tolerance=1e-7, t1=T1)
    assert report.converged
    if FULL:  # the prototype's inflation: 14 T1s and a 14-sided LB; measured here 12 and 14
        assert bubble_sides(mesh)[mesh.large_bubble] >= 12
    plug = _thirds(mesh, plug_v0, lengths)
    for relative, lb_t1 in plug[1:]:
        assert lb_t1 == 0
        assert abs(relative) < 0.01
    migrating = _thirds(mesh, migrating_v0, lengths)
    for relative, lb_t1 in migrating:
        assert lb_t1 >= 2  # recurring, not only the start-up transient
        assert relative > 0.05
    assert np.mean([r for r, _ in migrating]) > 0.08
