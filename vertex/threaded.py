"""The kernel set the vertex step calls on several threads (``vertex.threads``).

:class:`ThreadedKernels` has the same entry points as the serial module :mod:`vertex.kernels`
that the :class:`~vertex.integrate.Stepper` calls (``time_step``, ``short_edges``, ``move``)
and one ``evaluate`` for the geometry, force terms and friction; the numba kernels behind it
are in :mod:`vertex.kernels_parallel`, which says why their results are the serial ones bit for
bit. The common scene (line tension, then gas pressure, plate friction) is evaluated by the
three fused passes of :mod:`vertex.kernels_fused` instead (same arrays, fewer regions). Each
entry point sets numba's thread count for its call and puts the caller's back.
"""

from __future__ import annotations

import numba
import numpy as np

from .kernels import CALLS
from .kernels_fused import _bubbles, _films, _vertices
from .kernels_parallel import (
    _clear,
    _gas_pressure,
    _geometry,
    _linear_friction,
    _move,
    _power_friction,
    _short_edges,
    _tension,
    _time_step,
)

__all__ = ["ThreadedKernels", "available_threads"]


def available_threads() -> int:
    """Most threads numba's pool can run in this process (``NUMBA_NUM_THREADS``, default CPUs)."""
    return int(numba.config.NUMBA_NUM_THREADS)


class ThreadedKernels:
    """The kernel set the :class:`~vertex.integrate.Stepper` calls when ``threads > 1``.

    It has the serial module's ``time_step``, ``short_edges`` and ``move`` (same arguments, same
    results) and one ``evaluate`` for steps (b) and (c): geometry, the listed force terms and the
    friction law. A term or friction law it does not know is evaluated by its own (serial)
    ``accumulate`` / ``apply``, so a new term is correct before it has a threaded kernel.

    Parameters
    ----------
    threads : int
        Threads to use, >= 1; more than :func:`available_threads` runs on that many (the
        result does not depend on the count).
    """

    def __init__(self, threads: int) -> None:
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
            raise ValueError(f"threads = {threads!r} is not allowed: expected an int >= 1")
        self.threads = min(int(threads), available_threads())

    def _enter(self) -> int:
        previous = numba.get_num_threads()
        numba.set_num_threads(self.threads)
        return previous

    def evaluate(self, mesh, face_first, terms, friction, work) -> None:
        """Fill ``work`` (forces, stiffness, velocities, mobilities) as the serial evaluate."""
        from .forces import GasPressure, LineTension  # late: forces imports the serial kernels
        from .friction import PlateFriction

        if (
            len(terms) == 2
            and type(terms[0]) is LineTension
            and type(terms[1]) is GasPressure
            and type(friction) is PlateFriction
        ):
            self._evaluate_fused(mesh, face_first, terms, friction, work)
            return
        previous = self._enter()
        try:
            _clear(work.force, work.stiffness)
            CALLS["geometry"] += 1
            _geometry(
                mesh.positions,
                mesh.edge_vertices,
                mesh.edge_shift,
                mesh.box,
                face_first,
                mesh.half_edge_next,
                work.edge_vectors,
                work.edge_lengths,
                work.areas,
            )
            for term in terms:
                if type(term) is LineTension:
                    CALLS["tension"] += 1
                    _tension(
                        work.edge_vectors,
                        work.edge_lengths,
                        mesh.vertex_half_edges,
                        term.line_tension,
                        work.force,
                        work.stiffness,
                    )
                elif type(term) is GasPressure:
                    CALLS["gas_pressure"] += 1
                    _gas_pressure(
                        work.edge_vectors,
                        mesh.vertex_half_edges,
                        mesh.half_edge_face,
                        mesh.half_edge_next,
                        face_first,
                        work.areas,
                        mesh.target_area,
                        term.gas_modulus,
                        work.pressure,
                        work.face_gradient,
                        work.half_edge_gradient,
                        work.force,
                        work.stiffness,
                    )
                else:
                    term.accumulate(mesh, work)
            if type(friction) is not PlateFriction:
                friction.apply(mesh, work)
            elif friction.is_linear:
                CALLS["linear_friction"] += 1
                _linear_friction(
                    work.force,
                    work.edge_vectors,
                    mesh.vertex_half_edges,
                    friction.coefficient,
                    friction.min_length,
                    work.velocity,
                    work.mobility,
                )
            else:
                CALLS["power_friction"] += 1
                _power_friction(
                    work.force,
                    work.edge_vectors,
                    mesh.vertex_half_edges,
                    friction.coefficient,
                    friction.exponent,
                    friction.min_length,
                    work.velocity,
                    work.mobility,
                )
        finally:
            numba.set_num_threads(previous)

    def _evaluate_fused(self, mesh, face_first, terms, friction, work) -> None:
        """Line tension, gas pressure and plate friction in three passes (vertex.kernels_fused)."""
        for name in ("geometry", "tension", "gas_pressure"):
            CALLS[name] += 1
        CALLS["linear_friction" if friction.is_linear else "power_friction"] += 1
        previous = self._enter()
        try:
            _films(
                mesh.positions,
                mesh.edge_vertices,
                mesh.edge_shift,
                mesh.box,
                work.edge_vectors,
                work.edge_lengths,
            )
            _bubbles(
                work.edge_vectors,
                face_first,
                mesh.half_edge_next,
                mesh.target_area,
                terms[1].gas_modulus,
                work.areas,
                work.pressure,
                work.half_edge_gradient,
                work.face_gradient,
            )
            _vertices(
                work.edge_vectors,
                work.edge_lengths,
                mesh.vertex_half_edges,
                mesh.half_edge_face,
                work.pressure,
                work.face_gradient,
                work.half_edge_gradient,
                terms[0].line_tension,
                friction.is_linear,
                friction.coefficient,
                friction.exponent,
                friction.min_length,
                work.force,
                work.stiffness,
                work.velocity,
                work.mobility,
            )
        finally:
            numba.set_num_threads(previous)

    def time_step(self, velocity, mobility, stiffness, safety, max_move, dt_max):
        """As :func:`vertex.kernels.time_step`: (dt, v_max)."""
        CALLS["time_step"] += 1
        previous = self._enter()
        try:
            return _time_step(velocity, mobility, stiffness, safety, max_move, dt_max)
        finally:
            numba.set_num_threads(previous)

    def short_edges(self, edge_vectors, edge_vertices, velocity, dt, epsilon, found, predicted):
        """As :func:`vertex.kernels.short_edges`: the count, ``found`` in edge order.

        ``found`` and ``predicted`` need one slot per edge (the workspace's do); shorter ones
        go to the serial kernel.
        """
        if found.shape[0] < edge_vertices.shape[0] or predicted.shape[0] < found.shape[0]:
            from . import kernels

            return kernels.short_edges(
                edge_vectors, edge_vertices, velocity, dt, epsilon, found, predicted
            )
        CALLS["short_edges"] += 1
        previous = self._enter()
        try:
            return _short_edges(
                edge_vectors, edge_vertices, velocity, dt, epsilon, found, predicted
            )
        finally:
            numba.set_num_threads(previous)

    def move(self, positions, velocity, dt) -> None:
        """As :func:`vertex.kernels.move`: positions += velocity * dt."""
        CALLS["move"] += 1
        previous = self._enter()
        try:
            _move(positions, velocity, dt)
        finally:
            numba.set_num_threads(previous)
