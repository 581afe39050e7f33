"""The fused threaded passes (vertex/kernels_fused.py) equal the serial kernels bit for bit,
also for a bubble with more sides than the sort buffer holds (summed by repeated selection).

tests/vertex/test_threads.py runs whole trajectories through them; here one evaluate is taken
apart, with the buffer shrunk below a hexagon's six sides in the kernels' Python form.
"""

from __future__ import annotations

import numpy as np
import pytest

from vertex import GasPressure, LineTension, PlateFriction, TimeStepRule, kernels_fused
from vertex.geometry import face_first_half_edges
from vertex.integrate import Stepper
from vertex.threaded import ThreadedKernels

from .test_topology import honeycomb

TERMS = (LineTension(1.0), GasPressure(30.0))
OUTPUTS = ("edge_vectors", "edge_lengths", "areas", "pressure", "force", "stiffness")


def _evaluated(mesh, kernel_set, friction):
    first = face_first_half_edges(mesh)
    stepper = Stepper(mesh, TERMS, friction, TimeStepRule())
    stepper.kernels = kernel_set
    stepper.evaluate(mesh, first)
    return stepper.work


@pytest.mark.parametrize("exponent", [2.0 / 3.0, 1.0])
def test_fused_evaluate_is_the_serial_one(exponent):
    mesh = honeycomb(8, 6, jitter=0.2, seed=5)
    friction = PlateFriction(exponent)
    serial = _evaluated(mesh, Stepper(mesh, TERMS, friction, TimeStepRule()).kernels, friction)
    fused = _evaluated(mesh, ThreadedKernels(2), friction)
    for name in (*OUTPUTS, "velocity", "mobility"):
        np.testing.assert_array_equal(getattr(fused, name), getattr(serial, name), name)


def test_a_bubble_longer_than_the_sort_buffer_sums_in_the_same_order(monkeypatch):
    """MAX_SIDES = 4 < 6: every hexagon takes the repeated-selection branch; the face
    gradients are the serial ones bit for bit (the Python form of the kernel, same order)."""
    mesh = honeycomb(6, 4, jitter=0.2, seed=6)
    friction = PlateFriction()
    serial = _evaluated(mesh, Stepper(mesh, TERMS, friction, TimeStepRule()).kernels, friction)
    work = _evaluated(mesh, ThreadedKernels(1), friction)
    first = face_first_half_edges(mesh)
    areas, pressure = np.empty_like(work.areas), np.empty_like(work.pressure)
    half, face = np.empty_like(work.half_edge_gradient), np.empty_like(work.face_gradient)
    monkeypatch.setattr(kernels_fused, "MAX_SIDES", 4)
    indices, values = np.empty(4, dtype=np.int64), np.empty(4)
    for f in range(mesh.n_bubbles):
        kernels_fused._bubble.py_func(
            f,
            serial.edge_vectors,
            first,
            mesh.half_edge_next,
            mesh.target_area,
            TERMS[1].gas_modulus,
            areas,
            pressure,
            half,
            face,
            indices,
            values,
        )
    np.testing.assert_array_equal(areas, serial.areas)
    np.testing.assert_array_equal(pressure, serial.pressure)
    np.testing.assert_array_equal(half, serial.half_edge_gradient)
    np.testing.assert_array_equal(face, serial.face_gradient)
