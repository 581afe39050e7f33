"""The line L, plug flow below threshold (acceptance 6), migration above it (7), dt halving (8).

Foam: 12 x 8 honeycomb (P0 = 100 reduced, epsilon 0.05, epsilon' 0.075, exponent 2/3) with one
bubble's reference area set to 7 and relaxed (it stays a 6-sided, stretched hexagon: no T1 is
needed at this ratio). Smaller than the prototype's 24 x 14 with an LB of 20, to stay fast.

Measured on this foam over 24 flow lengths, split in thirds (relative LB velocity / v0, LB T1s):
v0 = 0.3: (0.044, 2), (0.000, 0), (0.000, 0): the early T1s are the start-up transient and the
LB then moves with the foam: plug flow. v0 = 0.6: (0.128, 7), (0.086, 3), (0.135, 15) and
v0 = 1.0: (0.147, 8), (0.165, 12), (0.133, 8): steady migration. So the threshold lies between
0.3 and 0.6 here; windows of a few flow lengths would have called v0 = 0.3 migrating. On the
prototype's 24 x 14 foam with an LB of 20 (14-sided after 12 T1s while inflating, as in the
prototype) this implementation gives plug flow at v0 = 0.5 and 0.7 and migration at 0.85
(+0.47) and 1.0 (+0.61) over 40 flow lengths: a threshold between 0.7 and 0.85, well above the
prototype's 0.1 - 0.15, which came from windows of 6 flow lengths that include the transient.
"""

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
from vertex.flow import walk_line
from vertex.geometry import face_first_half_edges, half_edge_vectors

from .conftest import honeycomb

TERMS = (LineTension(1.0), GasPressure(100.0))
T1 = T1Settings(0.05, 1.5, "one")


@pytest.fixture(scope="module")
def foam_with_lb():
    mesh = honeycomb(12, 8)
    mesh.large_bubble = 4 * 12 + 3
    mesh.target_area[mesh.large_bubble] = 7.0
    relax(mesh, face_first_half_edges(mesh), TERMS, tolerance=1e-7, t1=T1)
    return mesh


def _window(mesh, v0, safety=0.5, lengths=8.0):
    model = VertexModel(mesh, TERMS, PlateFriction(2.0 / 3.0), TimeStepRule(safety=safety), T1, v0)
    result = model.run(lengths / v0, 120)
    s = result.samples
    start = np.searchsorted(s["time"], s["time"][-1] / 3)  # after the transient
    span = s["time"][-1] - s["time"][start]
    lb_velocity = (s["lb_x"][-1] - s["lb_x"][start]) / span
    lb_t1 = s["t1_lb"][-1] - s["t1_lb"][start]
    return lb_velocity, lb_t1, result


def test_walk_is_a_connected_loop_wrapping_once_in_y():
    """L on an 8 x 6 honeycomb: a simple loop of edges that climbs the box once, not across it.

    Walking up the honeycomb along x = const takes one vertical and one slanted film per row of
    hexagons: 2 ny = 12 distinct vertices, each step rising, the net x step zero, and every
    vertex within half a hexagon width (sqrt(3) a / 2) of x_L.
    """
    mesh = honeycomb(8, 6)
    line = walk_line(mesh, 5.0)
    vectors = half_edge_vectors(mesh)
    assert len(line) == 2 * 6 and np.unique(line).size == len(line)
    travel = np.zeros(2)
    for a, b in zip(line, np.roll(line, -1), strict=True):
        steps = [h for h in mesh.vertex_half_edges[a] if mesh.half_edge_tail()[h ^ 1] == b]
        assert len(steps) == 1, f"L vertices {a} and {b} are not joined by one edge"
        assert vectors[steps[0], 1] > 0.0, "L climbs at every step"
        travel += vectors[steps[0]]
    assert travel[1] == pytest.approx(mesh.box[1], rel=1e-12)
    assert abs(travel[0]) < 1e-12 * mesh.box[0]
    half_width = 0.5 * np.sqrt(3.0) * np.sqrt(2.0 / (3.0 * np.sqrt(3.0)))
    assert np.all(np.abs(mesh.positions[line, 0] - 5.0) <= half_width + 1e-12)


def test_plug_flow_below_threshold(foam_with_lb):
    # Acceptance 6: LB moves at v0 within 1 % after the transient, no LB T1 in the window.
    lb_velocity, lb_t1, result = _window(foam_with_lb, 0.05, lengths=6.0)
    assert lb_velocity == pytest.approx(0.05, rel=0.01)
    assert lb_t1 == 0
    foam = np.nanmean(result.samples["mean_foam_vx"][40:])
    assert foam == pytest.approx(0.05, rel=0.01)


def test_migration_above_threshold_grows_with_v0(foam_with_lb):
    # Acceptance 7: faster than v0 with recurring LB T1s; the relative velocity grows with v0.
    # Measured: (v_LB - v0)/v0 = 0.111 at v0 = 0.6 (18 LB T1s in the window), 0.149 at 1.0 (20).
    relative = []
    for v0 in (0.6, 1.0):
        lb_velocity, lb_t1, _ = _window(foam_with_lb, v0, lengths=24.0)
        assert lb_velocity > 1.05 * v0
        assert lb_t1 >= 5
        relative.append((lb_velocity - v0) / v0)
    assert relative[1] > relative[0]


def test_halving_the_time_step_changes_relative_velocity_little(foam_with_lb):
    # Acceptance 8 at v0 = 0.6 (the stiffness limit sets dt here, so safety halves dt).
    # Measured: 0.1107 v0 with safety 0.5 and with 0.25 (mean dt 5.5e-4 and 2.8e-4). At v0 = 1.0
    # the change is 2.1 % (0.1492 -> 0.1460): T1 sequences start to differ there.
    full, _, run_full = _window(foam_with_lb, 0.6, safety=0.5, lengths=24.0)
    half, _, run_half = _window(foam_with_lb, 0.6, safety=0.25, lengths=24.0)
    assert run_half.state.dt_sum / run_half.steps < 0.6 * run_full.state.dt_sum / run_full.steps
    assert abs(half - full) < 0.02 * abs(full - 0.6)
