"""Vertex-steps per second of the full vertex step (forces, friction, dt, T1 scan + T1s, flow).

Run by hand (one core): ``NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_vertex_step.py``.
Foams of 1e3, 1e4 and 1e5 bubbles (hexagonal, vertices displaced by up to 0.2 sqrt(A) with a
seeded generator, one bubble's reference area raised to 20, not relaxed) flowing at v0 = 0.5
reduced (above threshold), P0 = 100, exponent 2/3, with epsilon = 0.2 (inside the scene range) so
that T1s happen from the first steps even in short timings: the T1 path is part of the cost.
The plain-NumPy reference step runs in the same process on the same foams (fewer steps). Also
printed: bytes of state per vertex and the time saved when an effect is absent (no flow / no T1 /
linear friction).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from compare.foam.hexagonal import hexagonal
from vertex import GasPressure, LineTension, Mesh, PlateFriction, T1Settings, TimeStepRule
from vertex.flow import walk_line
from vertex.geometry import face_first_half_edges
from vertex.integrate import Stepper
from vertex.reference import reference_step

TERMS = (LineTension(1.0), GasPressure(100.0))
SIZES = ((40, 26, 300, 10), (126, 80, 60, 3), (400, 250, 8, 1))  # nx, ny, fast steps, numpy steps


EPSILON = 0.2


def foam(nx: int, ny: int) -> Mesh:
    net = hexagonal(nx, ny)
    rng = np.random.default_rng(7)
    positions = net.positions + rng.uniform(-0.2, 0.2, net.positions.shape)
    target = net.target_area.copy()
    lb = (ny // 2) * nx + nx // 4
    target[lb] = 20.0
    return Mesh(
        net.box,
        positions,
        net.edge_vertices,
        net.edge_shift,
        net.half_edge_face,
        net.half_edge_next,
        target,
        lb,
    )


def time_fast(mesh: Mesh, steps: int, friction, t1, flow) -> tuple[float, int]:
    mesh = mesh.copy()
    first = face_first_half_edges(mesh)
    line = walk_line(mesh, 0.75 * mesh.box[0]) if flow is not None else np.zeros(0, np.int64)
    stepper = Stepper(mesh, TERMS, friction, TimeStepRule(), t1, flow)
    stepper.step(mesh, first, line)  # compile / warm up
    flips = 0
    start = time.perf_counter()
    for _ in range(steps):
        info = stepper.step(mesh, first, line)
        flips += sum(not r.refused for r in info.t1_records)
    return mesh.n_vertices * steps / (time.perf_counter() - start), flips


def time_numpy(mesh: Mesh, steps: int) -> float:
    mesh = mesh.copy()
    first = face_first_half_edges(mesh)
    line = walk_line(mesh, 0.75 * mesh.box[0])
    start = time.perf_counter()
    for _ in range(steps):
        reference_step(
            mesh, first, TERMS, PlateFriction(), TimeStepRule(), T1Settings(EPSILON), 0.5, line
        )
    return mesh.n_vertices * steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the 1e5-bubble foam")
    sizes = SIZES[:2] if parser.parse_args().quick else SIZES
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs")
    print(f"NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', 'unset')} (kernels are serial)")
    header = "bubbles  vertices  numba v-steps/s  numpy v-steps/s  ratio  T1s  bytes/vertex"
    print(header)
    absent = {}
    for nx, ny, steps, numpy_steps in sizes:
        mesh = foam(nx, ny)
        fast, flips = time_fast(mesh, steps, PlateFriction(), T1Settings(EPSILON), 0.5)
        slow = time_numpy(mesh, numpy_steps)
        stepper = Stepper(mesh, TERMS, PlateFriction(), TimeStepRule(), T1Settings(EPSILON), 0.5)
        arrays = [mesh.positions, mesh.edge_vertices, mesh.edge_shift, mesh.half_edge_face]
        arrays += [mesh.half_edge_next, mesh.target_area, mesh.vertex_half_edges]
        state = sum(a.nbytes for a in arrays) + stepper.work.nbytes()
        print(
            f"{mesh.n_bubbles:7d}  {mesh.n_vertices:8d}  {fast:15.3g}  {slow:15.3g}  "
            f"{fast / slow:5.0f}  {flips:3d}  {state / mesh.n_vertices:12.0f}"
        )
        if nx == SIZES[1][0]:
            absent = {
                "no flow": time_fast(mesh, steps, PlateFriction(), T1Settings(EPSILON), None)[0],
                "no t1": time_fast(mesh, steps, PlateFriction(), None, 0.5)[0],
                "linear friction": time_fast(
                    mesh, steps, PlateFriction(1.0), T1Settings(EPSILON), 0.5
                )[0],
                "all effects": fast,
            }
    print("effects absent (1e4 bubbles), vertex-steps/s and time per step saved:")
    for name, rate in absent.items():
        saved = 1.0 - absent["all effects"] / rate
        print(f"  {name:16s} {rate:10.3g}  saved {100 * saved:5.1f} %")


if __name__ == "__main__":
    main()
