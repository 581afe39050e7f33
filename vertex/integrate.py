r"""Explicit time stepping (the paper's scheme), its stability limit, T1 handling and relaxation.

One step (paper, section "Temporal evolution"): (a) the line L moves by v0 dt; (b) areas and
pressures are updated; (c) velocities follow from the friction law; (d) if the move would make an
edge shorter than epsilon a T1 is performed (one per step by default) and the free vertices do not
move this step, else (d') every vertex moves by v dt.

Stability limit (derivation)
----------------------------
Write the dynamics as dr/dt = v(F(r)), F = -grad E. Linearised about the current state,
d(dr)/dt = -M H dr with H the Hessian of E (2V x 2V) and M the block-diagonal mobility, M_i =
dv_i/dF_i. For the power law |v| = (|F| / (k S))^(1/beta) along F, the slope along F is
(1/beta) |v|/|F| and across F (a rotation of the direction) |v|/|F|, so ||M_i|| = mu_i =
(1/beta) |v_i| / |F_i| (the direction dependence of S is neglected); for linear friction mu_i =
1 / (k S_i). Explicit Euler multiplies a mode by (1 - dt lambda), lambda an eigenvalue of M H, so
it is stable when dt < 2 / lambda_max. M H is similar to M^(1/2) H M^(1/2) and Gershgorin's
theorem on block rows bounds lambda_max <= max_i mu_i K_i with K_i = sum_j ||H_ij||:

- line tension: d2|r_ij|/dr_i^2 = (I - u u^T) / l_ij and the off-diagonal block is its negative,
  so the row sum is K_i = 2 line_tension sum_j 1 / l_ij;
- gas: E = -G sum_k A_k0 ln A_k has Hessian sum_k (P_k / A_k) g_k g_k^T - P_k d2A_k/dr^2 with
  g_k = dA_k/dr; the rank-one part gives, for vertex i, sum_k (P_k / A_k) |g_ik| sum_{j in k}
  |g_jk| (|g_ik| = 0.5 |r_next - r_prev| ~ l, so this is ~ h P0 sum_k l^2/A_k); d2A/dr_a dr_b is
  0.5 times a rotation by 90 deg between consecutive vertices of a bubble, so the second part
  couples the two ends of an edge by 0.5 |P_left - P_right|.

Hence dt = min(safety 2 / max_i(mu_i K_i), max_displacement epsilon / v_max, dt_max).
The stiffness term is what bounds the gas mode (h P0): a displacement cap alone lets a vertex at
rest oscillate (physics-notes section 1), and a fixed dt fails when T1s raise mu K (v ~ F^(3/2)
makes mu grow with F). The cap keeps T1 detection exact (no edge can cross zero in one step) and
dt_max bounds the step when the foam is at rest (mu -> 0 with the power law).

Driven vertices of L have mobility zero (their velocity is imposed) and do not limit dt except
through the cap.

The gas term's rank-one part (~ h P0) is what makes stiff gases expensive (dt ~ 1/P0). With
``effects.pressure.scheme = "implicit"`` (:mod:`vertex.implicit_gas`) that part is solved for
instead: the term leaves it out of K, so dt is set by the tension, the non-stiff gas coupling
and the cap, and the term replaces the explicit velocities by the implicit ones (one sparse
solve) before the T1 scan and the move.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any

import numpy as np
from scipy.optimize import minimize

from . import kernels
from .forces import ForceTerm
from .friction import PlateFriction
from .geometry import Workspace
from .growth import growth_stages
from .mesh import Mesh
from .step_guard import StepGuard, StepSnapshot, max_speed_of
from .t1_rule import NewEdges

__all__ = [
    "TimeStepRule",
    "T1Settings",
    "Stepper",
    "StepInfo",
    "RelaxReport",
    "relax",
    "relax_with_line_fixed",
    "repair_after_t1",
]

EMPTY = np.zeros(0, dtype=np.int64)
# A relaxed film shorter than this [sqrt(A)] is a point (item 29): the relaxation did not converge.
DEGENERATE_FILM = 1e-6
IMPLICIT_COARSE_TOLERANCE = 1e-5  # relax's dynamics stage with an implicit gas [gamma h]


@dataclass(frozen=True)
class TimeStepRule:
    """How dt is chosen.

    Parameters
    ----------
    safety : float
        Fraction of the stability limit 2 / max(mu K), in (0, 1].
    max_displacement : float
        Largest move per step as a fraction of ``displacement_scale``.
    displacement_scale : float
        epsilon [sqrt(A)] (the T1 length; 0.05 when the scene has no T1).
    dt_max : float
        Upper bound of dt [reduced time].
    use_stiffness : bool
        False drops the stiffness limit (the "cap only" rule): for demonstrating its failure only.
    fixed_dt : float or None
        A constant dt instead of the rule: for demonstrating its failure only.
    """

    safety: float = 0.5
    max_displacement: float = 0.1
    displacement_scale: float = 0.05
    dt_max: float = 0.05
    use_stiffness: bool = True
    fixed_dt: float | None = None

    def __post_init__(self) -> None:
        for name in ("safety", "max_displacement", "displacement_scale", "dt_max"):
            value = getattr(self, name)
            if not value > 0:
                raise ValueError(f"{name} = {value!r} is not allowed: must be > 0")
        if self.safety > 1:
            raise ValueError(f"safety = {self.safety!r} is not allowed: must be <= 1")

    def choose(self, work: Workspace, kernel_set: Any = kernels) -> tuple[float, float]:
        """(dt, v_max) for the velocities, mobilities and stiffnesses in ``work``.

        ``kernel_set`` is the :class:`Stepper`'s (``vertex.kernels`` or its threaded twin).
        """
        safety = self.safety if self.use_stiffness else 0.0
        dt, v_max = kernel_set.time_step(
            work.velocity,
            work.mobility,
            work.stiffness if self.use_stiffness else work.mobility * 0.0,
            max(safety, 1e-300),
            self.max_displacement * self.displacement_scale,
            self.dt_max,
        )
        if self.fixed_dt is not None:
            return self.fixed_dt, v_max
        return dt, v_max


@dataclass(frozen=True)
class T1Settings:
    """When and how T1s happen.

    Parameters
    ----------
    epsilon : float
        An edge that would become shorter than this undergoes a T1 [sqrt(A)].
    new_length_ratio : float
        epsilon' / epsilon, the length of the new edge (>= 1).
    per_step : {"one", "all"}
        One T1 per step (the paper) or every non-adjacent short edge.
    rule : {"paper", "refractory"}
        "paper": any edge that would become shorter than epsilon flips. "refractory": only a
        shrinking edge flips, and a new edge may not flip again before it has grown past
        epsilon' or ``refractory_time`` has passed (:mod:`vertex.t1_rule`, which says why).
    refractory_time : float
        [reduced time], > 0; used by the "refractory" rule only.
    """

    epsilon: float = 0.05
    new_length_ratio: float = 1.5
    per_step: str = "one"
    rule: str = "refractory"
    refractory_time: float = 0.1

    def __post_init__(self) -> None:
        if not self.epsilon > 0:
            raise ValueError(f"epsilon = {self.epsilon!r} is not allowed: must be > 0")
        if not self.new_length_ratio >= 1:
            raise ValueError(
                f"new_length_ratio = {self.new_length_ratio!r} is not allowed: must be >= 1"
            )
        if self.per_step not in ("one", "all"):
            raise ValueError(f"per_step = {self.per_step!r} is not allowed: 'one' or 'all'")
        if self.rule not in ("paper", "refractory"):
            raise ValueError(f"rule = {self.rule!r} is not allowed: 'paper' or 'refractory'")
        if not self.refractory_time > 0:
            raise ValueError(
                f"refractory_time = {self.refractory_time!r} is not allowed: must be > 0"
            )

    @property
    def new_length(self) -> float:
        return self.new_length_ratio * self.epsilon


@dataclass
class StepInfo:
    """What one step did: dt [reduced time], v_max [U], and the T1 records (applied or refused).

    ``halvings`` is how often dt was halved before the step was kept (0 without a guard);
    ``failure`` (a :class:`vertex.step_guard.StepFailure`) is set when even the floor failed and
    the mesh was left as it was before the step.
    """

    dt: float
    v_max: float
    t1_records: list[Any] = field(default_factory=list)
    halvings: int = 0
    failure: Any = None


def repair_after_t1(mesh: Mesh, face_first: np.ndarray, record: Any) -> None:
    """Keep ``vertex_half_edges`` and ``face_first`` valid after ``apply_t1`` on ``record.edge``.

    A T1 only reattaches edges between the two ends u, v of the flipped edge, so the half-edges
    leaving u or v are the same six before and after: they are redistributed by their new tails.
    A bubble whose first half-edge moved to another bubble gets a new one.
    """
    u, v = mesh.edge_vertices[record.edge]
    pool = np.unique(np.concatenate([mesh.vertex_half_edges[u], mesh.vertex_half_edges[v]]))
    edge = pool >> 1
    tails = np.where(pool & 1, mesh.edge_vertices[edge, 1], mesh.edge_vertices[edge, 0])
    if np.count_nonzero(tails == u) == 3 and np.count_nonzero(tails == v) == 3:
        mesh.vertex_half_edges[u] = pool[tails == u]
        mesh.vertex_half_edges[v] = pool[tails == v]
    else:  # an implementation that renumbers more than u, v: fall back to a full rebuild
        mesh.rebuild_incidence()
    for face in (record.bubble_a, record.bubble_b, record.bubble_c, record.bubble_d):
        if face >= 0 and mesh.half_edge_face[face_first[face]] != face:
            face_first[face] = int(np.flatnonzero(mesh.half_edge_face == face)[0])


def perform_t1s(
    mesh: Mesh,
    face_first: np.ndarray,
    candidates: np.ndarray,
    lengths: np.ndarray,
    settings: T1Settings,
    before: Callable[[int], None] | None = None,
) -> list[Any]:
    """Apply T1s to the short ``candidates`` (shortest first); returns every record.

    With ``per_step == "one"`` at most one T1 is applied; refused T1s (a bubble would be left with
    fewer than three sides) are recorded and the next candidate is tried. With ``"all"`` every
    candidate that shares no vertex with an already flipped edge is applied. ``before(edge)``,
    if given, is called just before each T1 is tried (the step guard keeps what it can change).
    """
    from .topology import apply_t1  # written alongside; imported late so vertex imports stay light

    order = np.argsort(lengths, kind="stable")
    touched: set[int] = set()
    records = []
    for edge in candidates[order]:
        ends = {int(mesh.edge_vertices[edge, 0]), int(mesh.edge_vertices[edge, 1])}
        if touched & ends:
            continue
        if before is not None:
            before(int(edge))
        # A T1 removes only this edge from the two bubbles beside it, so the next half-edge of
        # each stays in its bubble: an O(1) way to keep face_first valid.
        for half in (2 * int(edge), 2 * int(edge) + 1):
            face = mesh.half_edge_face[half]
            if face_first[face] == half:
                face_first[face] = mesh.half_edge_next[half]
        record = apply_t1(mesh, int(edge), settings.new_length)
        records.append(record)
        if getattr(record, "refused", False):
            continue
        repair_after_t1(mesh, face_first, record)
        touched |= ends
        if settings.per_step == "one":
            break
    return records


class Stepper:
    """The step for a fixed set of terms, a friction law and optional T1s and flow.

    Explicit (the paper's) unless a term answers the step implicitly
    (:class:`vertex.implicit_gas.ImplicitGasPressure`): that term then replaces the explicit
    velocities by its own after the rule chose dt, and may shorten dt to keep the cap.

    Parameters
    ----------
    terms : tuple of ForceTerm
        Only these are evaluated.
    friction : PlateFriction
    rule : TimeStepRule
    t1 : T1Settings or None
        None: edge lengths are never scanned.
    flow_velocity : float or None
        v0 [U] of the line L; None: no line is driven.
    guard : StepGuard or None
        Checks each step before it is kept and retries it with dt halved
        (:mod:`vertex.step_guard`); None: every step is kept unchecked.
    threads : int
        Threads of the step's kernels (``vertex.threads``); the trajectory is the same bit for
        bit whatever the count (:mod:`vertex.kernels_parallel`).
    """

    def __init__(
        self,
        mesh: Mesh,
        terms: tuple[ForceTerm, ...],
        friction: PlateFriction,
        rule: TimeStepRule,
        t1: T1Settings | None = None,
        flow_velocity: float | None = None,
        *,
        guard: StepGuard | None = None,
        threads: int = 1,
    ) -> None:
        self.terms = tuple(terms)
        self.friction = friction
        self.rule = rule
        self.t1 = t1
        self.flow_velocity = flow_velocity
        self.work = Workspace.for_mesh(mesh)
        # A term that answers the step implicitly (vertex.implicit_gas): it corrects the
        # velocities once dt is known, and its stiffness leaves out what it solves for.
        self.implicit = next((t for t in self.terms if hasattr(t, "correct_velocities")), None)
        # The refractory rule's memory of new edges (None: the paper's rule keeps none).
        self.new_edges = NewEdges() if t1 is not None and t1.rule == "refractory" else None
        # --- threads hook (vertex.threads): the kernel set the step calls, the serial module
        # or the same kernels on several threads, bit-identical (vertex/kernels_parallel.py).
        self.kernels: Any = kernels
        if threads != 1:
            from .threaded import ThreadedKernels

            self.kernels = ThreadedKernels(threads)
        # --- end of the threads hook
        self.guard = guard
        if guard is not None:
            guard.threads = int(threads)
        self._saved = StepSnapshot()

    def resize(self, mesh: Mesh, edge_map: np.ndarray | None = None) -> None:
        """After a T2 changed the sizes: new workspace, the refractory memory renumbered by
        ``edge_map`` (old edge id -> new, -1 removed), the guard's clearance measured again."""
        self.work = Workspace.for_mesh(mesh)
        self._saved = StepSnapshot()
        if self.guard is not None:
            self.guard.forget()
        if self.new_edges is not None and edge_map is not None and self.new_edges.edges.size:
            renamed = edge_map[self.new_edges.edges]
            alive = renamed >= 0
            self.new_edges.edges = renamed[alive]
            self.new_edges.born = self.new_edges.born[alive]

    def evaluate(self, mesh: Mesh, face_first: np.ndarray) -> None:
        """Steps (b) and (c): geometry, forces and stiffness of the listed terms, velocities."""
        work = self.work
        if self.kernels is not kernels:  # threads hook
            self.kernels.evaluate(mesh, face_first, self.terms, self.friction, work)
            return
        kernels.clear(work.force, work.stiffness)
        kernels.geometry(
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
        for term in self.terms:
            term.accumulate(mesh, work)
        self.friction.apply(mesh, work)

    def step(
        self, mesh: Mesh, face_first: np.ndarray, line_vertices: np.ndarray = EMPTY
    ) -> StepInfo:
        """Advance ``mesh`` by one step in place (the line L held in ``line_vertices``).

        With a :class:`vertex.step_guard.StepGuard` (``self.guard``), a step that would leave a
        non-positive area or crossing films is undone and retried with dt halved, up to the
        guard's floor; if even the floor fails the mesh is left as it was before the step and
        ``info.failure`` says why (the caller stops the run).
        """
        self.evaluate(mesh, face_first)
        work = self.work
        if self.flow_velocity is not None:
            kernels.drive_line(line_vertices, self.flow_velocity, work.velocity, work.mobility)
        dt, v_max = self.rule.choose(work, self.kernels)
        if self.guard is None:
            return self._try_step(mesh, face_first, line_vertices, dt, v_max)
        return self._guarded_step(mesh, face_first, line_vertices, dt, v_max)

    def _guarded_step(
        self,
        mesh: Mesh,
        face_first: np.ndarray,
        line_vertices: np.ndarray,
        dt: float,
        v_max: float,
    ) -> StepInfo:
        """:meth:`_try_step` under the guard: reject, restore and halve dt until it is accepted."""
        guard, work = self.guard, self.work
        saved = self._saved
        saved.clear()  # taken lazily by _try_step before it changes what a rejection restores
        for attempt in range(guard.halvings + 1):
            info = self._try_step(mesh, face_first, line_vertices, dt, v_max)
            info.halvings = attempt
            if info.failure is None:
                return info
            guard.rejected += 1
            failure = info.failure
            saved.put_back(mesh, face_first, work.velocity)
            dt *= 0.5
        info = StepInfo(dt * 2.0, v_max, halvings=guard.halvings, failure=failure)
        return info

    def _try_step(
        self,
        mesh: Mesh,
        face_first: np.ndarray,
        line_vertices: np.ndarray,
        dt: float,
        v_max: float,
    ) -> StepInfo:
        """Steps (d) or (d') with this dt, from the evaluated state in ``self.work``.

        Under a guard the result is checked before it stands: ``info.failure`` is set (and the
        caller restores the state) when it broke an invariant.
        """
        work, guard = self.work, self.guard
        if self.implicit is not None:
            if guard is not None:
                self._saved.take(mesh, work.velocity)  # before the velocities are rewritten
            # The implicit gas corrects the explicit velocities for this dt (each retry of the
            # guard starts again from the explicit ones, restored with the state).
            dt, v_max = self.implicit.correct_velocities(
                mesh,
                work,
                dt,
                self.rule.max_displacement * self.rule.displacement_scale,
                fixed=self.rule.fixed_dt is not None,
            )
        info = StepInfo(dt, v_max)
        count = 0
        if self.t1 is not None:
            count = self.kernels.short_edges(
                work.edge_vectors,
                mesh.edge_vertices,
                work.velocity,
                dt,
                self.t1.epsilon,
                work.found,
                work.predicted,
            )
            found, predicted = work.found[:count], work.predicted[:count]
            if guard is not None and count:
                # The refractory rule's hold below and a refused T1 change these velocities.
                candidate_ends = mesh.edge_vertices[found].ravel()
                self._saved.take_rows("velocity", work.velocity, candidate_ends)
            if self.new_edges is not None:
                found, predicted = self.new_edges.screen(
                    found,
                    predicted,
                    work.edge_vectors,
                    work.edge_lengths,
                    mesh.edge_vertices,
                    work.velocity,
                    line_vertices,
                    self.t1.epsilon,
                    self.t1.new_length,
                    self.t1.refractory_time,
                )
            if found.size:
                line_reach = 0.0  # 2 D of the line's move in a T1 step (step_guard docstring)
                if self.flow_velocity is not None and line_vertices.size:
                    line_reach = 2.0 * abs(self.flow_velocity) * dt
                if guard is not None:
                    guard.before_t1(mesh, face_first, work.edge_vectors, line_reach)
                before = None if guard is None else partial(self._saved.take_t1, mesh, face_first)
                info.t1_records = perform_t1s(
                    mesh, face_first, found, predicted, self.t1, before=before
                )
                done = [r.edge for r in info.t1_records if not getattr(r, "refused", False)]
                if done:
                    # (d): the T1 replaces the move of the free vertices; L still moves (a).
                    if self.flow_velocity is not None and line_vertices.size:
                        if guard is not None:
                            self._saved.take_rows("positions", mesh.positions, line_vertices)
                        mesh.positions[line_vertices, 0] += self.flow_velocity * dt
                    if guard is not None and not guard.vouches_t1(
                        mesh, face_first, done, line_reach
                    ):
                        info.failure = guard.inspect(mesh)  # the T1s' bubbles could not vouch
                        if info.failure is not None:
                            return info
                    if self.new_edges is not None:
                        self.new_edges.protect(done)
                        self.new_edges.clock += dt
                    return info
                # Every candidate was refused (a bubble would keep < 3 sides): hold the ends of
                # those edges this step, so a film that may not flip never shrinks past epsilon
                # towards zero length and inversion; the rest of the foam moves on.
                for record in info.t1_records:
                    work.velocity[mesh.edge_vertices[record.edge]] = 0.0
        checked = False
        if guard is not None:
            # The rule's v_max is max |v| but for the velocities changed since: the implicit
            # gas rewrites all (the guard then takes the maximum itself); the refractory hold
            # can raise the speed of a candidate's end, a refused T1 stops some.
            speed = None
            if self.implicit is None:
                speed = v_max
                if count:
                    speed = max(v_max, float(max_speed_of(work.velocity, candidate_ends)))
            checked = not guard.vouches(
                mesh, face_first, work.edge_vectors, work.velocity, dt, speed
            )
        if checked:
            self._saved.take(mesh, work.velocity)
        self.kernels.move(mesh.positions, work.velocity, dt)
        if checked:
            info.failure = guard.inspect(mesh)
            if info.failure is not None:
                return info
        if self.new_edges is not None:
            self.new_edges.clock += dt
        return info


@dataclass
class RelaxReport:
    """Outcome of a relaxation: residual max |F| [gamma h], steps, T1 records, converged flag.

    ``abandoned`` is the attempt :func:`relax` did not keep (a staged growth that did not
    converge, or the one-stage retry that did worse), None when there was one attempt.
    """

    residual: float
    steps: int
    t1_records: list[Any]
    converged: bool
    method: str
    abandoned: RelaxReport | None = None  # a staged attempt that did not converge (relax)
    shortest_film: float = np.inf  # [sqrt(A)]; below DEGENERATE_FILM the foam is not relaxed


def _minimise(
    mesh: Mesh,
    face_first: np.ndarray,
    stepper: Stepper,
    free: np.ndarray,
    tolerance: float,
    max_iterations: int,
) -> float:
    """L-BFGS on E over the free vertices' coordinates; returns the residual max |F|."""
    start = mesh.positions.copy()
    work = stepper.work

    def energy_and_gradient(flat: np.ndarray) -> tuple[float, np.ndarray]:
        mesh.positions[free] = flat.reshape(-1, 2)
        stepper.evaluate(mesh, face_first)
        if np.any(work.areas <= 0):
            return np.inf, np.zeros_like(flat)
        energy = 0.0
        for term in stepper.terms:
            energy += _energy_from_work(term, mesh, work)
        return energy, -work.force[free].ravel()

    result = minimize(
        energy_and_gradient,
        mesh.positions[free].ravel(),
        jac=True,
        method="L-BFGS-B",
        options={
            "maxiter": max_iterations,
            "maxcor": 30,
            "ftol": 0.0,
            "gtol": tolerance / 4.0,
            "maxls": 60,
        },
    )
    mesh.positions[free] = result.x.reshape(-1, 2)
    stepper.evaluate(mesh, face_first)
    if np.any(work.areas <= 0):
        mesh.positions[:] = start
        stepper.evaluate(mesh, face_first)
    residual = float(np.max(np.linalg.norm(work.force[free], axis=1)))
    if residual >= tolerance:
        # Near 1e-6 the energy changes fall below its rounding error (E ~ 1e2, dE ~ F^2/K), so
        # L-BFGS's line search stalls; Newton-Krylov on F = 0 needs forces only.
        residual = _newton_polish(mesh, face_first, stepper, free, tolerance, residual)
    return residual


def _newton_polish(
    mesh: Mesh,
    face_first: np.ndarray,
    stepper: Stepper,
    free: np.ndarray,
    tolerance: float,
    residual: float,
) -> float:
    from scipy.optimize import NoConvergence, newton_krylov

    work = stepper.work
    start = mesh.positions.copy()

    def force(flat: np.ndarray) -> np.ndarray:
        mesh.positions[free] = flat.reshape(-1, 2)
        stepper.evaluate(mesh, face_first)
        return work.force[free].ravel().copy()

    try:
        solution = newton_krylov(
            force, mesh.positions[free].ravel(), f_tol=tolerance / 4.0, maxiter=50
        )
    except (NoConvergence, ValueError, FloatingPointError) as failure:
        solution = (
            failure.args[0] if failure.args and isinstance(failure.args[0], np.ndarray) else None
        )
    if solution is None:
        mesh.positions[:] = start
        stepper.evaluate(mesh, face_first)
        return residual
    force(solution)
    polished = float(np.max(np.linalg.norm(work.force[free], axis=1)))
    if polished > residual or np.any(work.areas <= 0):
        mesh.positions[:] = start
        stepper.evaluate(mesh, face_first)
        return residual
    return polished


def _energy_from_work(term: ForceTerm, mesh: Mesh, work: Workspace) -> float:
    from .forces import GasPressure, LineTension

    if isinstance(term, LineTension):
        return term.line_tension * float(work.edge_lengths.sum())
    if isinstance(term, GasPressure):
        return -term.gas_modulus * float(np.sum(mesh.target_area * np.log(work.areas)))
    raise TypeError(f"no energy for term {term!r}")


def relax(
    mesh: Mesh,
    face_first: np.ndarray,
    terms: tuple[ForceTerm, ...],
    tolerance: float = 1e-9,
    max_steps: int = 200_000,
    t1: T1Settings | None = None,
    friction: PlateFriction | None = None,
    rule: TimeStepRule | None = None,
    fixed_vertices: np.ndarray = EMPTY,
    coarse_tolerance: float = 1e-2,
    threads: int = 1,
    stage_from: float = np.inf,
    stage_factor: float = 1.25,
) -> RelaxReport:
    """Relax ``mesh`` in place to mechanical equilibrium, max |F| < ``tolerance`` [gamma h].

    Only the equilibrium matters here, not the path, so two documented shortcuts are taken:
    (1) the dynamics uses linear friction (the power law's v ~ F^(3/2) makes the approach to
    equilibrium arbitrarily slow) with the stable step rule and T1s when ``t1`` is given (by the
    paper's rule, whatever ``t1.rule``), until max |F| < ``coarse_tolerance`` (the large bubble's
    inflation needs these T1s; with an implicit gas term down to at most
    :data:`IMPLICIT_COARSE_TOLERANCE`); (2) L-BFGS on E then polishes to ``tolerance`` at fixed
    topology, with Newton-Krylov after it, restarted while each attempt halves max |F|
    (:func:`_polish`).
    If the polished foam has an edge shorter than epsilon, a T1 is done and both stages repeat.

    A bubble whose target area exceeds its area more than ``stage_from`` times (an inflated
    large bubble) is first grown in stages (:func:`vertex.growth.growth_stages`): its target
    rises by ``stage_factor`` per stage up to its target, and each stage runs the dynamics to
    ``coarse_tolerance`` with the refractory T1 rule (the paper's chatters under a stiff gas:
    8539 T1s in 60 000 steps at an LB of 60 areas, P0 = 2917 Pa, against 32). The relaxation
    above then follows, with the refractory rule too, and an edge left shorter than epsilon at
    rest is kept (it flips once it shrinks in the flow). The stages share ``max_steps``. When the
    staged relaxation does not converge, the foam as it was is relaxed again in one stage (as with
    ``stage_from = inf``, with ``max_steps`` of its own) and the better of the two kept; the
    report's ``abandoned`` holds the other (an LB of 100 areas in the default 24 x 14 box: staged
    it stretches across the box's short side onto its own image, one stage relaxes it round;
    docs/physics-findings.md, item 22).

    Parameters
    ----------
    fixed_vertices : int64 array
        Vertices held in place (the line L for the paper's "closest equilibrium").
    friction : PlateFriction, optional
        Only its coefficient and min_length are used (the exponent is set to 1).
    threads : int
        Threads of the step's kernels (the result does not depend on it).
    stage_from : float
        Ratio target / area above which a bubble is grown in stages, > 1; ``inf`` (the
        default): never.
    stage_factor : float
        Growth of its target area per stage, > 1.
    """
    if not tolerance > 0:
        raise ValueError(f"tolerance = {tolerance!r} is not allowed: must be > 0")
    if not stage_from > 1:
        raise ValueError(f"stage_from = {stage_from!r} is not allowed: must be > 1 (inf: never)")
    if not (stage_factor > 1 and np.isfinite(stage_factor)):
        raise ValueError(f"stage_factor = {stage_factor!r} is not allowed: must be finite and > 1")
    stage_tolerance = max(coarse_tolerance, tolerance)  # growth stages: not the implicit's
    if any(hasattr(term, "correct_velocities") for term in terms):
        # An implicit gas (vertex.implicit_gas): the dynamics is not bound by the gas stiffness
        # but L-BFGS is (the energy's Hessian holds it): 1e-2 left quick at P0 = 1e5 Pa to 35 s
        # of L-BFGS, unconverged; 1e-5 converged in 2 s (1859 steps).
        coarse_tolerance = min(coarse_tolerance, IMPLICIT_COARSE_TOLERANCE)
    base = friction or PlateFriction()
    linear = PlateFriction(1.0, base.coefficient, base.min_length)
    if t1 is not None and t1.rule != "paper":
        # Only the equilibrium matters here: the paper's rule flips an edge left shorter than
        # epsilon at rest (the refractory rule waits for it to shrink, which it never does at
        # equilibrium), and both rules then start the flow from the same relaxed foam.
        t1 = replace(t1, rule="paper")

    def fresh_stepper(settings: T1Settings | None = t1) -> Stepper:
        return Stepper(
            mesh,
            terms,
            linear,
            rule or TimeStepRule(),
            settings,
            flow_velocity=0.0 if fixed_vertices.size else None,
            threads=threads,
        )

    stepper = fresh_stepper()
    free = np.setdiff1d(np.arange(mesh.n_vertices), fixed_vertices)
    stages: list[np.ndarray] = []
    if np.isfinite(stage_from):  # else the work arrays stay as they were: the same foam as ever
        stepper.evaluate(mesh, face_first)
        stages = growth_stages(mesh.target_area, stepper.work.areas, stage_from, stage_factor)

    def attempt(attempt_stepper: Stepper, grower: Stepper | None, stage_list: list) -> RelaxReport:
        return _relax_attempt(
            mesh,
            face_first,
            attempt_stepper,
            grower,
            stage_list,
            free,
            fixed_vertices,
            tolerance,
            coarse_tolerance,
            stage_tolerance,
            max_steps,
            t1,
        )

    if not stages:
        return attempt(stepper, None, [])
    start = _topology_copy(mesh, face_first)
    grower = fresh_stepper(None if t1 is None else replace(t1, rule="refractory"))
    staged = attempt(stepper, grower, stages)
    if staged.converged:
        return staged
    # The staged path can end where no equilibrium is: in the default 24 x 14 box an LB of 100
    # areas (30 % of the box) grown in stages stretches along the short side until it meets its
    # own periodic image through one bubble, whose film between two neighbours then shrinks to
    # zero under a T1 that must be refused (the LB would touch itself); in one stage the LB grows
    # round and relaxes (docs/physics-findings.md, item 22). So the foam as it was is relaxed in
    # one stage, with its own max_steps, as with stage_from = inf, and the better result kept.
    staged_state = _topology_copy(mesh, face_first)
    _restore_topology(mesh, face_first, start)
    single = attempt(fresh_stepper(), None, [])
    abandoned = (
        f"{len(stages)} growth stages stopped at max |F| = {staged.residual:.3g} gamma h after "
        f"{staged.steps} steps"
    )
    if single.converged or single.residual <= staged.residual:
        return replace(
            single, method=f"{single.method} (one stage after {abandoned})", abandoned=staged
        )
    _restore_topology(mesh, face_first, staged_state)
    return replace(staged, method=f"{staged.method} (one stage stopped too)", abandoned=single)


_TOPOLOGY = (
    "positions",
    "edge_vertices",
    "edge_shift",
    "half_edge_face",
    "half_edge_next",
    "vertex_half_edges",
)


def _topology_copy(mesh: Mesh, face_first: np.ndarray) -> dict[str, np.ndarray]:
    state = {name: getattr(mesh, name).copy() for name in _TOPOLOGY}
    state["face_first"] = face_first.copy()
    return state


def _restore_topology(mesh: Mesh, face_first: np.ndarray, state: dict[str, np.ndarray]) -> None:
    for name in _TOPOLOGY:  # T1s keep every array's shape (no T2 in a relaxation)
        getattr(mesh, name)[...] = state[name]
    face_first[:] = state["face_first"]


def _relax_attempt(
    mesh: Mesh,
    face_first: np.ndarray,
    stepper: Stepper,
    grower: Stepper | None,
    stages: list[np.ndarray],
    free: np.ndarray,
    fixed_vertices: np.ndarray,
    tolerance: float,
    coarse_tolerance: float,
    stage_tolerance: float,
    max_steps: int,
    t1: T1Settings | None,
) -> RelaxReport:
    """One relaxation of :func:`relax`: the growth ``stages`` (none: one stage) by ``grower``
    (the refractory T1 rule), then the finish."""
    records: list[Any] = []
    steps = 0
    residual = np.inf
    if stages:
        assert grower is not None
        final_target = mesh.target_area.copy()
        try:
            # The final targets too: grown by the paper's rule, the last stage chattered (5672
            # T1s in 40 000 steps at an LB of 60); the paper's rule then starts near rest.
            for stage in [*stages, final_target.copy()]:
                mesh.target_area[:] = stage
                done, residual = _dynamics(
                    grower,
                    mesh,
                    face_first,
                    fixed_vertices,
                    free,
                    stage_tolerance,
                    max_steps - steps,
                    records,
                )
                steps += done
        finally:
            mesh.target_area[:] = final_target
    # After a staged growth the refractory rule finishes too: the paper's, which flips an edge
    # short at rest, chattered at the end of one (358 T1s in 5000 steps at an LB of 60, an edge
    # whose equilibrium length is below epsilon in both of its topologies).
    finisher = grower if stages and grower is not None else stepper
    for _ in range(20):
        done, residual = _dynamics(
            finisher,
            mesh,
            face_first,
            fixed_vertices,
            free,
            max(coarse_tolerance, tolerance),
            max_steps - steps,
            records,
        )
        steps += done
        if residual < tolerance:
            break
        residual = _polish(mesh, face_first, finisher, free, tolerance)
        if t1 is None or stages or np.min(finisher.work.edge_lengths) >= t1.epsilon:
            break
    method = (f"{len(stages)} growth stages + " if stages else "") + (
        "linear-friction dynamics + L-BFGS + Newton-Krylov"
    )
    shortest = float(np.min(finisher.work.edge_lengths))
    if shortest < DEGENERATE_FILM:
        # The fixed-topology polish squeezes a film whose T1 the dynamics could not do (refused,
        # or no steps left) to a point: a four-fold vertex, not a foam; the flow would start with
        # dt bound to ~1e-11 by that film's stiffness (docs/physics-findings.md item 29).
        method += f" (a film squeezed to {shortest:.3g} sqrt(A): its T1 was not done)"
    converged = bool(residual < tolerance and shortest >= DEGENERATE_FILM)
    return RelaxReport(residual, steps, records, converged, method, shortest_film=shortest)


def _polish(
    mesh: Mesh,
    face_first: np.ndarray,
    stepper: Stepper,
    free: np.ndarray,
    tolerance: float,
    attempts: int = 5,
) -> float:
    """:func:`_minimise` again from where it stopped while each attempt at least halves max |F|
    and it is above ``tolerance``; returns the residual [gamma h].

    A restart drops L-BFGS's curvature pairs, gathered far from the minimum, and gives
    Newton-Krylov a new start: an LB of 60 areas in 35 x 24 (P0 = 2917 Pa) stopped at 1.2e-8
    gamma h after the first attempt and reached 2.5e-10 in the second (0.6 CPU s).
    """
    residual = _minimise(mesh, face_first, stepper, free, tolerance, 20_000)
    for _ in range(attempts - 1):
        if residual < tolerance:
            break
        before = mesh.positions.copy()
        again = _minimise(mesh, face_first, stepper, free, tolerance, 20_000)
        if not again < 0.5 * residual:
            if again > residual:  # L-BFGS lowers E, not max |F|: keep the better foam
                mesh.positions[:] = before
                stepper.evaluate(mesh, face_first)
            return min(again, residual)
        residual = again
    return residual


def _dynamics(
    stepper: Stepper,
    mesh: Mesh,
    face_first: np.ndarray,
    fixed_vertices: np.ndarray,
    free: np.ndarray,
    tolerance: float,
    budget: int,
    records: list[Any],
) -> tuple[int, float]:
    """Steps until max |F| over ``free`` < ``tolerance`` after a step without T1, or ``budget``
    steps; the T1 records are appended to ``records``. Returns (steps, residual [gamma h])."""
    residual = np.inf
    steps = 0
    while steps < budget:
        info = stepper.step(mesh, face_first, fixed_vertices)
        steps += 1
        records.extend(info.t1_records)
        residual = float(np.max(np.linalg.norm(stepper.work.force[free], axis=1)))
        if residual < tolerance and not info.t1_records:
            break
    return steps, residual


def relax_with_line_fixed(
    mesh: Mesh,
    face_first: np.ndarray,
    terms: tuple[ForceTerm, ...],
    line_vertices: np.ndarray,
    tolerance: float = 1e-9,
    **options: Any,
) -> RelaxReport:
    """The paper's "closest equilibrium": relax with the vertices of L held in place."""
    return relax(
        mesh, face_first, terms, tolerance, fixed_vertices=np.asarray(line_vertices), **options
    )
