"""The implicit gas pressure (effects.pressure.scheme = "implicit") on the quick scene.

(a) At moderate P0 (1000 and 1e4 Pa) it agrees with the explicit step from the same relaxed
foam. Tolerances from dt: both schemes are first order; the explicit dt is 30x (1000 Pa) and
220x (1e4 Pa) smaller than the implicit one (mean dt 6.9e-4 / 7.1e-5 against 1.6e-2 reduced,
the implicit step bound by the displacement cap), so the difference is the implicit step's own
O(dt) error. Measured over 1.5 (1000 Pa) and 1 (1e4 Pa) flow lengths: LB velocity 5.7e-4 and
1.3e-3 v0, mean foam velocity 5.2e-4 and 3.3e-4 v0, bubble areas 3e-6 and 1.6e-6 relative;
halving the cap (dt / 1.8) brings each velocity closer to the explicit one (3.8e-4 and 5.0e-4
v0 for the LB), as a first-order error does. The Richardson estimate of the implicit's error at
its dt, diff(dt, dt/1.8) * 1.8 / 0.8, is 1.9e-3 v0 for the LB at 1e4 Pa; the tolerances are
about 2.5x the largest estimate: 5e-3 v0 (LB), 2e-3 v0 (foam), 2e-5 (areas). 5e-3 v0 is 25x
below the migration signal of a catalogue window (0.125 v0).

(b) At P0 = 1e5 Pa the areas follow the ideal gas: the box holds sum(A0) compressed by
c = box / sum(A0) (the LB's inflation raised sum(A0) from 96 to 102), and each bubble departs
from c A0 by -(P_k - P_mean) / P_mean, the Laplace pressure over P0. The Laplace pressures
barely depend on P0, so that departure is 100x smaller at 1e5 Pa than at 1000 Pa (measured, the
largest over the bubbles and 30 samples of 1.5 flow lengths: 2.05e-2 and 2.45e-4, 84x; the two
foams' T1s differ, hence the 30 % allowed).
"""

import numpy as np
import pytest

from compare.adapters.vertex import _mesh, scene_units
from compare.foam.build import build_foam
from compare.scene import load_scene
from vertex import LineTension, PlateFriction, T1Settings, TimeStepRule, VertexModel, relax
from vertex.geometry import face_areas, face_first_half_edges
from vertex.implicit_gas import gas_term

LB_TOLERANCE = 5e-3  # [v0]
FOAM_TOLERANCE = 2e-3  # [v0]
AREA_TOLERANCE = 2e-5  # relative, every bubble

T1 = T1Settings(0.05, 1.5)
FRICTION = PlateFriction(2.0 / 3.0, 1.0, 0.05)


def _relaxed(p0):
    scene = load_scene("quick", [])
    units = scene_units(scene)
    modulus = units.gas_modulus(p0)
    mesh = _mesh(build_foam(scene))
    # The equilibrium does not depend on the scheme (tests/vertex/test_implicit_gas.py); the
    # implicit relaxation is the fast one at high P0.
    terms = (LineTension(1.0), gas_term(modulus, "implicit"))
    relax(mesh, face_first_half_edges(mesh), terms, 1e-9, t1=T1, friction=FRICTION)
    return mesh, modulus, 0.03 / units.velocity


def _flow(mesh, modulus, v0, scheme, flow_lengths, max_displacement=0.1, every_sample=None):
    terms = (LineTension(1.0), gas_term(modulus, scheme))
    model = VertexModel(
        mesh, terms, FRICTION, TimeStepRule(max_displacement=max_displacement), T1, v0
    )
    progress = None if every_sample is None else (lambda *_: every_sample(model))
    samples = model.run(flow_lengths / v0, 31, progress).samples
    elapsed = samples["time"][-1] - samples["time"][0]
    lb_velocity = (samples["lb_x"][-1] - samples["lb_x"][0]) / elapsed / v0
    foam_velocity = float(np.mean(samples["mean_foam_vx"][1:])) / v0
    return lb_velocity, foam_velocity, face_areas(model.mesh, model.state.face_first), model


@pytest.mark.parametrize(("p0", "flow_lengths"), [(1000.0, 1.5), (1.0e4, 1.0)])
def test_implicit_gas_agrees_with_the_explicit_step_at_moderate_p0(p0, flow_lengths):
    mesh, modulus, v0 = _relaxed(p0)
    lb_e, foam_e, areas_e, explicit = _flow(mesh, modulus, v0, "explicit", flow_lengths)
    lb_i, foam_i, areas_i, implicit = _flow(mesh, modulus, v0, "implicit", flow_lengths)
    lb_h, foam_h, _, _ = _flow(mesh, modulus, v0, "implicit", flow_lengths, 0.05)
    assert implicit.state.steps * 20 < explicit.state.steps  # what the scheme is for
    assert abs(lb_i - lb_e) < LB_TOLERANCE
    assert abs(foam_i - foam_e) < FOAM_TOLERANCE
    assert np.max(np.abs(areas_i / areas_e - 1.0)) < AREA_TOLERANCE
    # First order: a shorter implicit step is closer to the (much shorter) explicit one.
    assert abs(lb_h - lb_e) < abs(lb_i - lb_e)
    assert abs(foam_h - foam_e) < abs(foam_i - foam_e)


def _departure(mesh):
    """max_k |A_k / (c A0_k) - 1|, c = box area / sum(A0): the ideal gas's departure."""
    areas = face_areas(mesh)
    compression = float(np.prod(mesh.box)) / float(mesh.target_area.sum())
    return float(np.max(np.abs(areas / (compression * mesh.target_area) - 1.0)))


def test_stiff_gas_areas_follow_the_ideal_gas_during_the_flow():
    departures = {}
    for p0 in (1000.0, 1.0e5):
        mesh, modulus, v0 = _relaxed(p0)
        seen = []
        _, foam, areas, model = _flow(
            mesh,
            modulus,
            v0,
            "implicit",
            1.5,
            every_sample=lambda m, seen=seen: seen.append(_departure(m.mesh)),
        )
        assert len(seen) == 30 and np.all(areas > 0)
        assert areas.sum() == pytest.approx(float(np.prod(mesh.box)), rel=1e-12)
        assert abs(foam - 1.0) < 0.05  # the imposed flux is carried
        departures[p0] = max(seen)
    # The Laplace pressures are the same at both P0 (geometry within 0.2 %): 1/P0 within 30 %.
    ratio = departures[1000.0] / departures[1.0e5]
    assert 70 < ratio < 130, departures
    assert departures[1.0e5] < 1e-3
