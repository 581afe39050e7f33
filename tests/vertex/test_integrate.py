"""The step: numba equals NumPy; the stability rule against a cap alone and a fixed dt."""

import numpy as np
import pytest

from vertex import GasPressure, LineTension, PlateFriction, T1Settings, TimeStepRule
from vertex.flow import walk_line
from vertex.geometry import face_first_half_edges
from vertex.integrate import Stepper
from vertex.reference import reference_step

from .conftest import honeycomb, perturbed

TERMS = (LineTension(1.0), GasPressure(100.0))


@pytest.mark.parametrize("exponent", [2.0 / 3.0, 1.0])
def test_numba_step_equals_numpy_reference(exponent):
    mesh = perturbed(honeycomb(8, 6), 0.08, seed=5)
    mesh.target_area[20] = 3.0  # strong forces; epsilon 0.45 so T1s happen in the compared steps
    other = mesh.copy()
    first, other_first = face_first_half_edges(mesh), face_first_half_edges(other)
    line = walk_line(mesh, 10.0)
    friction, rule = PlateFriction(exponent), TimeStepRule()
    t1 = T1Settings(0.45, 1.2, "all", rule="paper")  # the refractory rule: test_flip_backs.py
    stepper = Stepper(mesh, TERMS, friction, rule, t1, flow_velocity=0.3)
    flips = 0
    for _ in range(150):
        fast = stepper.step(mesh, first, line)
        slow = reference_step(other, other_first, TERMS, friction, rule, t1, 0.3, line)
        assert fast.dt == pytest.approx(slow.dt, rel=1e-12)
        assert [r.edge for r in fast.t1_records] == [r.edge for r in slow.t1_records]
        flips += sum(not r.refused for r in fast.t1_records)
        assert np.max(np.abs(mesh.positions - other.positions)) < 1e-12
    assert np.array_equal(mesh.half_edge_next, other.half_edge_next)
    assert flips >= 1


def _max_force_history(rule, steps=3000):
    mesh = perturbed(honeycomb(6, 4), 0.02, seed=1)
    stepper = Stepper(mesh, TERMS, PlateFriction(2.0 / 3.0), rule)
    first = face_first_half_edges(mesh)
    history = []
    for _ in range(steps):
        stepper.step(mesh, first)
        history.append(np.abs(stepper.work.force).max())
    return np.array(history)


def test_cap_alone_oscillates_and_fixed_dt_blows_up_but_the_rule_relaxes():
    # physics-notes section 1, reproduced on a 6x4 honeycomb perturbed by 0.02, P0 = 100,
    # exponent 2/3, at rest. Measured: cap only (dt = 0.1 eps / v_max) locks into a two-step
    # oscillation, max |F| alternating 0.873 / 0.162 after 3000 steps; fixed dt = 0.004 throws
    # max |F| from 2.7 up to 54 and it stays ~17; the stiffness rule decays to 8.6e-4.
    cap = _max_force_history(TimeStepRule(use_stiffness=False, dt_max=10.0))
    assert cap[-200:].min() < 0.3 and cap[-200:].max() > 0.8  # still alternating
    assert np.all(np.abs(np.diff(cap[-10:])) > 0.5)
    fixed = _max_force_history(TimeStepRule(fixed_dt=0.004))
    assert fixed.max() > 10 * fixed[0]
    rule = _max_force_history(TimeStepRule())
    assert rule[-1] < 2e-3
    assert np.all(np.diff(rule[100:]) <= 1e-12)  # monotonic decay, no oscillation


def test_time_step_rule_rejects_bad_values():
    with pytest.raises(ValueError, match="safety = 2"):
        TimeStepRule(safety=2)
    with pytest.raises(ValueError, match="dt_max = -1"):
        TimeStepRule(dt_max=-1)
