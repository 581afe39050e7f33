"""Vertex-steps per second of the full vertex step (forces, friction, dt, T1 scan + T1s, flow).

Run by hand (one core): ``NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_vertex_step.py``.
Foams of 1e3, 1e4 and 1e5 bubbles (hexagonal, vertices displaced by up to 0.2 sqrt(A) with a
seeded generator, one bubble's reference area raised to 20, not relaxed) flowing at v0 = 0.5
reduced (above threshold), P0 = 100, exponent 2/3, with epsilon = 0.2 (inside the scene range) so
that T1s happen from the first steps even in short timings: the T1 path is part of the cost.
The plain-NumPy reference step runs in the same process on the same foams (fewer steps). Also
printed: bytes of state per vertex, the time saved when an effect is absent (no flow / no T1 /
linear friction), and the cost of the step guard (the step with it over the step without it,
interleaved rounds: ``guard cost``; the stepper timed above has no guard).

Two threads (``vertex.threads = 2``) on the largest foam, against one, in interleaved rounds with
a probe of the second core (``benchmarks/second_core.py``): a fixed serial numba loop run as two
chunks on one and on two threads of the same numba pool. The probe's ratio (2 when the second
core is free, 1 when it is taken) is what the machine allowed in that round; the step's speed-up
is given raw and divided by it.
Memory: every array a ``VertexModel`` holds, after some steps, per vertex (and by what each array
is indexed by), and the bytes numpy allocated while the model was built (tracemalloc).

``--json`` prints one JSON object on stdout (the table goes to stderr): what ``foam bench --json``
collects.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import tracemalloc
from datetime import UTC, datetime

import numba
import numpy as np
from numba import njit, prange
from second_core import on_threads, probe

from compare.foam.hexagonal import hexagonal
from vertex import GasPressure, LineTension, Mesh, PlateFriction, T1Settings, TimeStepRule
from vertex.flow import walk_line
from vertex.geometry import face_first_half_edges
from vertex.integrate import Stepper
from vertex.model import VertexModel
from vertex.reference import reference_step
from vertex.step_guard import StepGuard
from vertex.t1_rule import NewEdges
from vertex.threaded import ThreadedKernels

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


def time_fast(mesh: Mesh, steps: int, friction, t1, flow, threads: int = 1) -> tuple[float, int]:
    mesh = mesh.copy()
    first = face_first_half_edges(mesh)
    line = walk_line(mesh, 0.75 * mesh.box[0]) if flow is not None else np.zeros(0, np.int64)
    stepper = Stepper(mesh, TERMS, friction, TimeStepRule(), t1, flow, threads=threads)
    stepper.step(mesh, first, line)  # compile / warm up
    flips = 0
    start = time.perf_counter()
    for _ in range(steps):
        info = stepper.step(mesh, first, line)
        flips += sum(not r.refused for r in info.t1_records)
    return mesh.n_vertices * steps / (time.perf_counter() - start), flips


def time_guard(mesh: Mesh, steps: int, rounds: int = 5) -> dict:
    """The step with and without the step guard (a model's default, ``vertex.step_halvings`` =
    6), ``steps`` of each per round, interleaved in alternating order: each case's best chunk,
    the per-round cost ratio (median and spread), what the guard did, and whether both ended at
    the same state."""
    cases = {}
    for name in ("unguarded", "guarded"):
        copy = mesh.copy()
        first = face_first_half_edges(copy)
        line = walk_line(copy, 0.75 * copy.box[0])
        guard = StepGuard() if name == "guarded" else None
        stepper = Stepper(
            copy, TERMS, PlateFriction(), TimeStepRule(), T1Settings(EPSILON), 0.5, guard=guard
        )
        for _ in range(steps):  # one chunk to warm up: the guard's kernels load at a T1 step
            stepper.step(copy, first, line)
        cases[name] = (stepper, copy, first, line, [])
    t1_steps = 0
    for round_ in range(rounds):
        order = list(cases.items())  # alternated, so neither case always runs first
        for name, (stepper, copy, first, line, times) in order[:: 1 - 2 * (round_ % 2)]:
            start = time.perf_counter()
            for _ in range(steps):
                info = stepper.step(copy, first, line)
                t1_steps += name == "guarded" and any(not r.refused for r in info.t1_records)
            times.append((time.perf_counter() - start) / steps)
    plain, guarded = cases["unguarded"][4], cases["guarded"][4]
    cost = np.array(guarded) / np.array(plain)
    guard = cases["guarded"][0].guard
    return {
        "steps_per_chunk": steps,
        "rounds": rounds,
        "vertex_steps_per_s_unguarded_best": mesh.n_vertices / min(plain),
        "vertex_steps_per_s_guarded_best": mesh.n_vertices / min(guarded),
        "guard_cost_best_chunks": min(guarded) / min(plain),
        "guard_cost_median_round": float(np.median(cost)),
        "guard_cost_per_round": cost.tolist(),
        "steps_with_t1": int(t1_steps),
        "guarded_steps": rounds * steps,
        "full_checks": guard.full_checks,
        "clearance_measures": guard.measures,
        "t1_steps_vouched_by_their_bubbles": guard.patch_checks,
        "rejected": guard.rejected,
        "same_positions": bool(
            np.array_equal(cases["unguarded"][1].positions, cases["guarded"][1].positions)
        ),
    }


def time_numpy(mesh: Mesh, steps: int) -> float:
    mesh = mesh.copy()
    first = face_first_half_edges(mesh)
    line = walk_line(mesh, 0.75 * mesh.box[0])
    new_edges = NewEdges()  # the default T1 rule (refractory) keeps this memory
    start = time.perf_counter()
    for _ in range(steps):
        reference_step(
            mesh,
            first,
            TERMS,
            PlateFriction(),
            TimeStepRule(),
            T1Settings(EPSILON),
            0.5,
            line,
            new_edges,
        )
    return mesh.n_vertices * steps / (time.perf_counter() - start)


# --------------------------------------------------------------------------------------------
# vertex.threads against one thread, with the second core's availability in the same rounds
# (second_core.probe)
@njit(cache=True, parallel=True)
def _empty_region(out):
    for c in prange(out.shape[0]):
        out[c] = 1.0


def _region_latency(threads: int = 2, calls: int = 50) -> float:
    """Median seconds of an empty parallel region: what each of the step's regions adds."""
    out = np.zeros(2)
    return float(np.median([on_threads(threads, _empty_region, out) for _ in range(calls)]))


def vertex_threads(mesh: Mesh, steps: int, rounds: int = 7) -> dict:
    """One thread against two on ``mesh`` (all effects), and the probe, interleaved by round.

    Each round times the probe on 1 and 2 threads, then ``steps`` steps of each stepper; the
    figures are per-round ratios (median and best round) and each case's best chunk.
    """
    if numba.config.NUMBA_NUM_THREADS < 2:
        return {"skipped": "NUMBA_NUM_THREADS < 2: no second thread to measure"}
    cases = {}
    for name, threads in (("1", 1), ("threaded_1", 1), ("2", 2)):
        copy = mesh.copy()
        first = face_first_half_edges(copy)
        line = walk_line(copy, 0.75 * copy.box[0])
        stepper = Stepper(
            copy, TERMS, PlateFriction(), TimeStepRule(), T1Settings(EPSILON), 0.5, threads=threads
        )
        if name == "threaded_1":  # the gathering kernels on one thread: their own overhead
            stepper.kernels = ThreadedKernels(1)
        stepper.step(copy, first, line)  # compile / warm up
        cases[name] = (stepper, copy, first, line)
    probe(1), probe(2), _region_latency()
    per_round = []
    for _ in range(rounds):
        row = {"probe_1": probe(1), "probe_2": probe(2), "region_2": _region_latency()}
        for threads, (stepper, copy, first, line) in cases.items():
            start = time.perf_counter()
            for _ in range(steps):
                stepper.step(copy, first, line)
            row[f"step_{threads}"] = (time.perf_counter() - start) / steps
        per_round.append(row)
    availability = np.array([r["probe_1"] / r["probe_2"] for r in per_round])
    speedup = np.array([r["step_1"] / r["step_2"] for r in per_round])
    best_1 = min(r["step_1"] for r in per_round)
    best_2 = min(r["step_2"] for r in per_round)
    gather_cost = np.array([r["step_threaded_1"] / r["step_1"] for r in per_round])
    same = all(np.array_equal(cases["1"][1].positions, c[1].positions) for c in cases.values())
    return {
        "bubbles": mesh.n_bubbles,
        "vertices": mesh.n_vertices,
        "steps_per_chunk": steps,
        "rounds": rounds,
        "vertex_steps_per_s_1_thread_best": mesh.n_vertices / best_1,
        "vertex_steps_per_s_2_threads_best": mesh.n_vertices / best_2,
        "speedup_best_chunks": best_1 / best_2,
        "speedup_median_round": float(np.median(speedup)),
        "speedup_best_round": float(speedup.max()),
        "second_core_availability_median": float(np.median(availability)),
        "second_core_availability_best": float(availability.max()),
        "speedup_over_availability_median_round": float(np.median(speedup / availability)),
        "threaded_kernels_on_1_thread_cost_median": float(np.median(gather_cost)),
        "parallel_regions_per_step": 6,  # films, bubbles, vertices, dt, T1 scan, move
        "empty_region_2_threads_s_median": float(np.median([r["region_2"] for r in per_round])),
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY", "unset"),
        "threading_layer": numba.threading_layer(),
        "same_positions_after_all_rounds": same,
        "per_round": per_round,
    }


# --------------------------------------------------------------------------------------------
# memory: every array the model holds
def _arrays(obj, seen: set[int], found: list[np.ndarray]) -> None:
    if id(obj) in seen:
        return
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        found.append(obj)
    elif isinstance(obj, dict):
        for value in obj.values():
            _arrays(value, seen, found)
    elif isinstance(obj, (list, tuple, set)):
        for value in obj:
            _arrays(value, seen, found)
    elif type(obj).__module__.startswith("vertex.") and isinstance(vars(obj), dict):
        # the model's own objects (mesh, state, stepper, workspace, rule memory), not modules
        for value in vars(obj).values():
            _arrays(value, seen, found)


def vertex_memory(mesh: Mesh, threads: int = 1) -> dict:
    """Bytes per vertex of every array a flowing ``VertexModel`` holds after 20 steps."""
    tracemalloc.start()
    model = VertexModel(
        mesh, TERMS, PlateFriction(), TimeStepRule(), T1Settings(EPSILON), 0.5, threads=threads
    )
    built, _ = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    for _ in range(20):
        model.stepper.step(model.mesh, model.state.face_first, model.state.line_vertices)
    found: list[np.ndarray] = []
    _arrays(model, set(), found)
    owners = {}
    for array in found:  # a view counts once, with the array that owns its memory
        base = array if array.base is None else array.base
        owners[id(base)] = base
    n_v, n_e, n_f = mesh.n_vertices, mesh.n_edges, mesh.n_bubbles
    by_length = {"vertex": 0, "edge": 0, "half_edge": 0, "bubble": 0, "other": 0}
    for array in owners.values():
        length = array.shape[0] if array.ndim else 0
        kind = {n_v: "vertex", n_e: "edge", 2 * n_e: "half_edge", n_f: "bubble"}.get(length)
        by_length[kind or "other"] += array.nbytes
    total = sum(by_length.values())
    return {
        "vertices": n_v,
        "arrays": len(owners),
        "bytes_per_vertex": total / n_v,
        "bytes_per_vertex_by_index": {k: v / n_v for k, v in by_length.items()},
        "bytes_allocated_building_model_per_vertex": built / n_v,
        "limit_bytes_per_vertex": 1024,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the 1e5-bubble foam")
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    args = parser.parse_args()
    sizes = SIZES[:2] if args.quick else SIZES
    say = (lambda text: print(text, file=sys.stderr)) if args.json else print
    say(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs")
    say(f"NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', 'unset')}")
    say("bubbles  vertices  numba v-steps/s  numpy v-steps/s  ratio  T1s  bytes/vertex  guard cost")
    report: dict = {
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "cpus": os.cpu_count(),
        "load_average": list(os.getloadavg()),
        "numba_threads": numba.config.NUMBA_NUM_THREADS,
        "sizes": [],
    }
    absent = {}
    for nx, ny, steps, numpy_steps in sizes:
        mesh = foam(nx, ny)
        fast, flips = time_fast(mesh, steps, PlateFriction(), T1Settings(EPSILON), 0.5)
        slow = time_numpy(mesh, numpy_steps)
        memory = vertex_memory(mesh)
        guarded = time_guard(mesh, max(3, steps // 2))
        say(
            f"{mesh.n_bubbles:7d}  {mesh.n_vertices:8d}  {fast:15.3g}  {slow:15.3g}  "
            f"{fast / slow:5.0f}  {flips:3d}  {memory['bytes_per_vertex']:12.0f}  "
            f"{guarded['guard_cost_median_round']:10.3f}"
        )
        report["sizes"].append(
            {
                "bubbles": mesh.n_bubbles,
                "vertices": mesh.n_vertices,
                "vertex_steps_per_s": fast,
                "numpy_vertex_steps_per_s": slow,
                "ratio_to_numpy": fast / slow,
                "t1s": flips,
                "memory": memory,
                "guard": guarded,
            }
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
    say("effects absent (1e4 bubbles), vertex-steps/s and time per step saved:")
    report["effects_absent"] = {}
    for name, rate in absent.items():
        saved = 1.0 - absent["all effects"] / rate
        say(f"  {name:16s} {rate:10.3g}  saved {100 * saved:5.1f} %")
        report["effects_absent"][name] = {"vertex_steps_per_s": rate, "saved": saved}
    nx, ny = sizes[-1][:2]
    threads = vertex_threads(foam(nx, ny), 3 if nx >= 400 else 20)
    report["threads"] = threads
    if "skipped" in threads:
        say(f"two threads: {threads['skipped']}")
    else:
        say(
            f"two threads on {threads['bubbles']} bubbles: {threads['speedup_median_round']:.2f}x "
            f"(median round; best chunks {threads['speedup_best_chunks']:.2f}x), second core "
            f"available {threads['second_core_availability_median']:.2f}x (probe, median), "
            f"speed-up / availability {threads['speedup_over_availability_median_round']:.2f}; "
            f"threaded kernels on 1 thread cost "
            f"{threads['threaded_kernels_on_1_thread_cost_median']:.2f}x the serial; "
            f"same positions: {threads['same_positions_after_all_rounds']}"
        )
    if args.json:
        print(json.dumps(report))


if __name__ == "__main__":
    main()
