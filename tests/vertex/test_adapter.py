"""compare.adapters.vertex: a hand-built network, a scene in SI, a ModelRun back in SI."""

import matplotlib
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np
import pytest

from compare.adapters.vertex import run_vertex, scene_units
from compare.foam.network import FoamNetwork
from compare.result import REQUIRED_TRAJECTORY
from compare.scene import load_scene

from .conftest import honeycomb

matplotlib.use("Agg")


def _network(nx=8, ny=6, lb_ratio=3.0):
    mesh = honeycomb(nx, ny)
    lb = (ny // 2) * nx + 2
    target = mesh.target_area.copy()
    target[lb] = lb_ratio
    return FoamNetwork(
        mesh.box,
        mesh.positions,
        mesh.edge_vertices,
        mesh.edge_shift,
        mesh.half_edge_face,
        mesh.half_edge_next,
        target,
        lb,
    )


def test_plug_flow_run_in_si_units():
    scene = load_scene(
        "quick",
        [
            "foam.nx=8",
            "foam.ny=6",
            "effects.flow.velocity=0.005",
            "run.duration=0.3",
            "run.transient=0.1",
            "run.samples=40",
            "run.duration_unit='model_time'",
            "vertex.relax_tolerance=1e-7",
        ],
    )
    run = run_vertex(scene, _network())
    units = scene_units(scene)
    assert set(REQUIRED_TRAJECTORY) <= set(run.trajectory.columns)
    assert run.flow_velocity == 0.005
    assert run.summary_extra["capillary_number"] == pytest.approx(1e-3 * 0.005 / 0.025)
    assert run.summary_extra["v0_reduced"] == pytest.approx(0.005 / units.velocity)
    assert run.summary_extra["relax"]["converged"]
    window = run.trajectory[run.trajectory["time"] > 0.1]
    # below threshold the small bubbles move with L: mean foam velocity = v0 in m/s
    assert window["mean_foam_vx"].mean() == pytest.approx(0.005, rel=0.02)
    assert run.trajectory["time"].iloc[-1] == pytest.approx(0.3, rel=0.01)
    lb_area = run.trajectory["lb_area"].iloc[-1]
    assert lb_area == pytest.approx(3.0 * 1e-5, rel=0.05)
    figure = plt.figure()
    run.draw(figure.add_subplot())
    assert len(figure.axes[0].collections) >= 2


def test_scene_without_flow_or_t1():
    scene = load_scene(
        "quick",
        [
            "foam.nx=8",
            "foam.ny=6",
            "effects.flow=off",
            "effects.t1=off",
            "run.duration=0.05",
            "run.transient=0.0",
            "run.samples=10",
            "run.relax=false",
            "run.duration_unit='model_time'",
        ],
    )
    run = run_vertex(scene, _network())
    assert run.flow_velocity == 0.0
    assert len(run.t1_events) == 0
    assert any("no line L" in note for note in run.notes)
    assert np.all(np.diff(run.trajectory["lb_area"]) > 0)  # the LB inflates towards 3 A


def test_duration_in_flow_lengths_is_converted():
    # 2 flow lengths at v0 = 0.01 m/s with sqrt(A) = 3.16 mm last 2 * 0.316 s = 0.632 s.
    scene = load_scene(
        "quick",
        [
            "foam.nx=8",
            "foam.ny=6",
            "effects.flow.velocity=0.01",
            "run.duration=2.0",
            "run.transient=0.5",
            "run.samples=10",
            "run.duration_unit='flow_length'",
            "vertex.relax_tolerance=1e-6",
        ],
    )
    run = run_vertex(scene, _network())
    assert run.trajectory["time"].iloc[-1] == pytest.approx(2.0 * 1e-5**0.5 / 0.01, rel=0.01)
