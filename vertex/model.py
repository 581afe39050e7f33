"""VertexModel: the driver. Step, then T1s, then L upkeep, then sampling, in that visible order.

The flowing line L is placed half a box away from the large bubble (LB). Two things can break it:

- a T1 on an edge touching L: L is re-walked at its current mean x (recorded as ``"t1"``);
- the LB reaching L (its centroid within its radius + 0.5 of L's mean x, or an LB vertex on L):
  L is re-walked on the far side of the box from the LB and the run goes on (recorded as
  ``"large_bubble"``), so the driven line never cuts through the LB unnoticed.

All state lives in :class:`VertexState` as plain arrays and scalars (a checkpoint can save it).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import kernels
from .film_contact import ContactWatch, contact_pairs, resolve_contact
from .flow import line_mean_x, periodic_offset, walk_line
from .forces import ForceTerm, GasPressure
from .friction import PlateFriction
from .geometry import face_areas, face_first_half_edges
from .integrate import EMPTY, Stepper, T1Settings, TimeStepRule
from .measure import Sampler
from .mesh import Mesh
from .step_guard import DEFAULT_HALVINGS, StepGuard

__all__ = ["VertexState", "VertexResult", "VertexModel", "STALL_CHECK_STEPS", "MAX_PROJECTED_STEPS"]

# A run whose time step collapses never ends: a film squeezed to ~1e-10 sqrt(A) whose T1 is
# refused ("would cross") binds dt through its stiffness (2 gamma h / l) to ~1e-11, where 10 flow
# lengths are 1e12 steps (a Voronoi foam's LB of 12 areas, docs/physics-findings.md item 29).
# Every STALL_CHECK_STEPS steps the run projects its remaining steps from their mean dt and ends,
# invalid and named, above MAX_PROJECTED_STEPS (days of CPU; a healthy run projects ~1e3-1e5).
# Constants, not scene keys: the trajectory of a run that does not stall is unchanged.
STALL_CHECK_STEPS = 10_000
MAX_PROJECTED_STEPS = 1.0e8


@dataclass
class VertexState:
    """Everything that changes during a run.

    Attributes
    ----------
    mesh : Mesh
        Positions [sqrt(A)] and connectivity.
    face_first : ndarray of int64, shape (F,)
        One half-edge of each bubble (where its area walk starts).
    line_vertices : ndarray of int64
        The driven line L (empty without flow).
    time : float
        [reduced time]. steps, t1_total, t1_lb, t1_refused, line_rewalks: counters;
        rejected_steps: tries of a step undone by the step guard (each halving counts one);
        t2_total, t2_refused: T2s done and refused (``effects.t2``); contact_total,
        contact_refused: closed corners reconnected and refused (``effects.film_contact``);
        neck_splits: bubbles split at a neck pinched shut (``effects.film_contact.neck``).
    t2_area_lost, t2_target_area_lost : float
        Summed area and reference area of the bubbles removed by T2s [sqrt(A)^2].
    contact_area_moved : float
        Summed largest area change of one bubble per film contact [sqrt(A)^2].
    neck_lobe_area : float
        Summed area of the smaller parts the neck splits made [sqrt(A)^2] (gas kept, not lost).
    dt_min, dt_max, dt_sum : float
        Time-step statistics [reduced time].
    """

    mesh: Mesh
    face_first: np.ndarray
    line_vertices: np.ndarray = field(default_factory=lambda: EMPTY.copy())
    time: float = 0.0
    steps: int = 0
    t1_total: int = 0
    t1_lb: int = 0
    t1_refused: int = 0
    line_rewalks: int = 0
    rejected_steps: int = 0
    t2_total: int = 0
    t2_refused: int = 0
    t2_area_lost: float = 0.0
    t2_target_area_lost: float = 0.0
    contact_total: int = 0
    contact_refused: int = 0
    contact_area_moved: float = 0.0
    neck_splits: int = 0
    neck_lobe_area: float = 0.0
    dt_min: float = np.inf
    dt_max: float = 0.0
    dt_sum: float = 0.0


@dataclass
class VertexResult:
    """The output of :meth:`VertexModel.run`.

    Attributes
    ----------
    samples : dict of str -> ndarray
        One array per column of :data:`vertex.measure.COLUMNS`, one entry per sample.
    t1_events : list of dict
        ``time, edge, bubble_a..d, involves_lb, refused, reason`` per T1.
    line_events : list of dict
        ``time, reason ("t1" | "large_bubble"), x`` each time L was re-walked.
    notes : list of str
    state : VertexState
    centroids : ndarray, shape (n_samples, F, 2), or None
        Every bubble's unwrapped centroid at every sample, with ``run(record_centroids=True)``
        and no change of the bubble count during the run; else None.
    """

    samples: dict[str, np.ndarray]
    t1_events: list[dict[str, Any]]
    line_events: list[dict[str, Any]]
    notes: list[str]
    state: VertexState
    centroids: np.ndarray | None = None

    @property
    def steps(self) -> int:
        return self.state.steps


class VertexModel:
    """A vertex-model foam with a fixed list of force terms and optional T1s and flow.

    Parameters
    ----------
    mesh : Mesh
        Initial foam in reduced units (copied).
    terms : tuple of ForceTerm
        The listed effects (LineTension, GasPressure); only these are evaluated.
    friction : PlateFriction
    rule : TimeStepRule
    t1 : T1Settings or None
        None: no topology changes, edge lengths never scanned.
    flow_velocity : float or None
        v0 [U]; None: no line L is built.
    line_position : float or None
        x of L [sqrt(A)]; default half a box from the LB centroid (or mid-box without LB).
    step_halvings : int or None
        A step that would leave a non-positive area or crossing films is retried with dt halved
        up to this many times before the run stops (:mod:`vertex.step_guard`); None: steps are
        not checked (the network is then checked only at the samples).
    t2_max_area : float or None
        ``effects.t2``: a bubble of at most three sides whose area falls below this
        [sqrt(A)^2] is removed (:mod:`vertex.t2`); None: never (nothing is scanned).
    contact_distance : float or None
        ``effects.film_contact``: a vertex closer than this [sqrt(A)] to a film of a bubble it
        borders, one corner away, has that corner reconnected (:mod:`vertex.film_contact`);
        None: never (nothing is scanned).
    neck : str
        ``effects.film_contact.neck``: ``"refuse"`` (a neck with no corner to reconnect is
        refused) or ``"split"`` (the pinched bubble splits in two, :mod:`vertex.neck`).
    threads : int
        Threads of the step's kernels; the trajectory does not depend on it.
    """

    def __init__(
        self,
        mesh: Mesh,
        terms: tuple[ForceTerm, ...],
        friction: PlateFriction,
        rule: TimeStepRule,
        t1: T1Settings | None = None,
        flow_velocity: float | None = None,
        line_position: float | None = None,
        step_halvings: int | None = DEFAULT_HALVINGS,
        t2_max_area: float | None = None,
        threads: int = 1,
        contact_distance: float | None = None,
        neck: str = "refuse",
    ) -> None:
        if flow_velocity is not None and not np.isfinite(flow_velocity):
            raise ValueError(f"flow_velocity = {flow_velocity!r} is not allowed: must be finite")
        mesh = mesh.copy()
        self.terms = tuple(terms)
        self.has_pressure = any(isinstance(t, GasPressure) for t in self.terms)
        guard = None if step_halvings is None else StepGuard(step_halvings)
        self.stepper = Stepper(
            mesh, self.terms, friction, rule, t1, flow_velocity, guard=guard, threads=threads
        )
        self.state = VertexState(mesh, face_first_half_edges(mesh))
        self.t1_events: list[dict[str, Any]] = []
        self._refusals_logged: set[int] = set()
        self.invalid_time: float | None = None  # reduced time the network broke, if it did
        self.invalid_reason = ""
        self.step_failure: dict[str, Any] | None = None  # the step the guard could not save
        if t2_max_area is not None and not t2_max_area > 0:
            raise ValueError(f"t2_max_area = {t2_max_area!r} is not allowed: must be > 0")
        self.t2_max_area = t2_max_area
        self.t2_events: list[dict[str, Any]] = []
        self._t2_refused: set[int] = set()  # refused since the last topology change
        self.contact = None if contact_distance is None else ContactWatch(contact_distance)
        if neck not in ("refuse", "split"):
            raise ValueError(f"neck = {neck!r} is not allowed: 'refuse' or 'split'")
        self.neck = neck
        self.contact_events: list[dict[str, Any]] = []
        # (vertex, film) -> lasting, refused since the last topology change (logged once)
        self._contacts_refused: dict[tuple[int, int], bool] = {}
        # film -> the pair of bubbles it separated before the last contact reconnected it
        # (vertex.film_contact.BACK_ORDER for a reconnection back)
        self._contact_pairs: dict[int, tuple[int, int]] = {}
        self.stopped_at: float | None = None  # reduced time a caller's stop rule ended the run
        self.line_events: list[dict[str, Any]] = []
        # The run in progress (sample times, sampler, next sample): a checkpoint taken during
        # a run (from its progress callback) carries it, so the resumed run samples as the
        # uninterrupted one would.
        self._plan: dict[str, Any] | None = None
        if flow_velocity is not None:
            if line_position is None:
                line_position = self._far_from_large_bubble()
            self.state.line_vertices = walk_line(mesh, line_position)

    @property
    def mesh(self) -> Mesh:
        return self.state.mesh

    # Mesh arrays and VertexState fields a checkpoint carries; everything else is derived.
    _MESH_ARRAYS = ("positions", "edge_vertices", "edge_shift", "half_edge_face", "half_edge_next")
    _STATE_SCALARS = (
        "time",
        "steps",
        "t1_total",
        "t1_lb",
        "t1_refused",
        "line_rewalks",
        "rejected_steps",
        "t2_total",
        "t2_refused",
        "t2_area_lost",
        "t2_target_area_lost",
        "contact_total",
        "contact_refused",
        "contact_area_moved",
        "neck_splits",
        "neck_lobe_area",
        "dt_min",
        "dt_max",
        "dt_sum",
    )

    def checkpoint(self) -> dict[str, Any]:
        """Everything needed to resume this run bit-identically, as arrays and plain values.

        The model's parameters (terms, friction, step rule, T1 settings, v0) are not included:
        a checkpoint is restored into a model built from the same scene. The vertex model has no
        random generator; its dynamics are deterministic.
        """
        state, mesh = self.state, self.mesh
        data: dict[str, Any] = {name: getattr(mesh, name).copy() for name in self._MESH_ARRAYS}
        data["target_area"] = mesh.target_area.copy()
        data["large_bubble"] = mesh.large_bubble
        data["face_first"] = state.face_first.copy()
        data["line_vertices"] = state.line_vertices.copy()
        data.update({name: getattr(state, name) for name in self._STATE_SCALARS})
        data["t1_events"] = [dict(event) for event in self.t1_events]
        data["line_events"] = [dict(event) for event in self.line_events]
        data["t2_events"] = [dict(event) for event in self.t2_events]
        data["t2_refused_bubbles"] = sorted(self._t2_refused)
        data["contact_events"] = [dict(event) for event in self.contact_events]
        data["contacts_refused"] = [[*k, v] for k, v in sorted(self._contacts_refused.items())]
        data["contact_pairs"] = [[k, *v] for k, v in sorted(self._contact_pairs.items())]
        if self.contact is not None:
            data["contact_watch"] = {"budget": self.contact.budget, "scans": self.contact.scans}
        data["refusals_logged"] = sorted(self._refusals_logged)
        data["invalid_time"] = self.invalid_time
        data["invalid_reason"] = self.invalid_reason
        data["step_failure"] = copy.deepcopy(self.step_failure)
        guard = self.stepper.guard
        if guard is not None:  # its budget too, so the resumed run checks the same steps
            data["step_guard"] = {
                "budget": guard.budget,
                "rejected": guard.rejected,
                "full_checks": guard.full_checks,
                "measures": guard.measures,
            }
        new_edges = self.stepper.new_edges
        if new_edges is not None:  # the refractory T1 rule's memory
            data["new_edges"] = new_edges.edges.copy()
            data["new_edges_born"] = new_edges.born.copy()
            data["new_edges_clock"] = new_edges.clock
        data["run_plan"] = self._plan_copy(self._plan)
        return data

    @staticmethod
    def _plan_copy(plan: dict[str, Any] | None) -> dict[str, Any] | None:
        if plan is None:
            return None
        sampler = copy.deepcopy(vars(plan["sampler"]))
        return {**plan, "times": plan["times"].copy(), "sampler": sampler}

    def restore(self, data: dict[str, Any]) -> None:
        """Continue from :meth:`checkpoint` output (of a model built with the same parameters).

        Raises
        ------
        ValueError
            When the checkpoint's network has other sizes than this model's.
        """
        mesh, state = self.mesh, self.state
        resized = False
        for name in self._MESH_ARRAYS:
            if data[name].shape != getattr(mesh, name).shape:
                if self.t2_max_area is None:
                    raise ValueError(
                        f"checkpoint {name} has shape {data[name].shape}, this model "
                        f"{getattr(mesh, name).shape}: restore into a model of the same scene"
                    )
                resized = True  # T2s removed bubbles before the checkpoint
        for name in (*self._MESH_ARRAYS, "target_area"):
            if resized:
                setattr(mesh, name, np.array(data[name]))
            else:  # in place: the stepper's workspace was sized for these arrays
                np.copyto(getattr(mesh, name), data[name])
        if resized:
            self.stepper.resize(mesh)
        mesh.large_bubble = int(data["large_bubble"])
        mesh.rebuild_incidence()
        state.face_first = np.array(data["face_first"], dtype=np.int64)
        state.line_vertices = np.array(data["line_vertices"], dtype=np.int64)
        for name in self._STATE_SCALARS:
            # .get: checkpoints written before a counter existed resume with it at zero
            setattr(state, name, type(getattr(state, name))(data.get(name, 0)))
        self.t1_events = [dict(event) for event in data["t1_events"]]
        self.line_events = [dict(event) for event in data["line_events"]]
        self.t2_events = [dict(event) for event in data.get("t2_events", [])]
        self._t2_refused = set(int(b) for b in data.get("t2_refused_bubbles", []))
        self.contact_events = [dict(event) for event in data.get("contact_events", [])]
        self._contacts_refused = {
            (int(v), int(f)): bool(lasting) for v, f, lasting in data.get("contacts_refused", [])
        }
        self._contact_pairs = {
            int(e): (int(b), int(d)) for e, b, d in data.get("contact_pairs", [])
        }
        if self.contact is not None and data.get("contact_watch") is not None:
            self.contact.budget = float(data["contact_watch"]["budget"])
            self.contact.scans = int(data["contact_watch"]["scans"])
        self._refusals_logged = set(int(e) for e in data["refusals_logged"])
        self.invalid_time = data["invalid_time"]
        self.invalid_reason = str(data["invalid_reason"])
        self.step_failure = copy.deepcopy(data.get("step_failure"))
        guard = self.stepper.guard
        if guard is not None and data.get("step_guard") is not None:
            saved = data["step_guard"]
            guard.budget = float(saved["budget"])
            guard.rejected = int(saved["rejected"])
            guard.full_checks = int(saved["full_checks"])
            guard.measures = int(saved["measures"])
        new_edges = self.stepper.new_edges
        if new_edges is not None:
            new_edges.edges = np.array(data.get("new_edges", []), dtype=np.int64)
            new_edges.born = np.array(data.get("new_edges_born", []), dtype=float)
            new_edges.clock = float(data.get("new_edges_clock", state.time))
        self._plan = None
        if data.get("run_plan") is not None:
            plan = dict(data["run_plan"])
            sampler = Sampler.__new__(Sampler)
            sampler.__dict__.update(copy.deepcopy(plan["sampler"]))
            self._plan = {**plan, "times": plan["times"].copy(), "sampler": sampler}
            self._plan["restored"] = True

    def _lb_centroid(self) -> np.ndarray:
        self.stepper.evaluate(self.mesh, self.state.face_first)
        out = np.zeros((self.mesh.n_bubbles, 2))
        work = self.stepper.work
        kernels.centroids(
            self.mesh.positions,
            self.mesh.edge_vertices,
            work.edge_vectors,
            self.mesh.half_edge_next,
            self.state.face_first,
            out,
        )
        return out[self.mesh.large_bubble]

    def _far_from_large_bubble(self) -> float:
        if self.mesh.large_bubble < 0:
            return 0.5 * float(self.mesh.box[0])
        return float(self._lb_centroid()[0] + 0.5 * self.mesh.box[0])

    def _rewalk(self, x_line: float, reason: str) -> None:
        self.state.line_vertices = walk_line(self.mesh, x_line)
        self.state.line_rewalks += 1
        self.line_events.append({"time": self.state.time, "reason": reason, "x": x_line})

    def _lb_on_line(self) -> bool:
        lb = self.mesh.large_bubble
        halves = np.flatnonzero(self.mesh.half_edge_face == lb)
        tails = self.mesh.half_edge_tail()[halves]
        return bool(np.isin(tails, self.state.line_vertices).any())

    def _check_large_bubble(self, lb_centroid: np.ndarray, lb_area: float) -> None:
        line_x = line_mean_x(self.mesh, self.state.line_vertices)
        gap = periodic_offset(float(lb_centroid[0]), line_x, float(self.mesh.box[0]))
        radius = np.sqrt(max(lb_area, 0.0) / np.pi)
        if abs(gap) < radius + 0.5 or self._lb_on_line():
            self._rewalk(float(lb_centroid[0] + 0.5 * self.mesh.box[0]), "large_bubble")

    def _record_t1s(self, records: list[Any]) -> None:
        state = self.state
        lb = self.mesh.large_bubble
        for record in records:
            bubbles = (record.bubble_a, record.bubble_b, record.bubble_c, record.bubble_d)
            refused = bool(getattr(record, "refused", False))
            if refused and int(record.edge) in self._refusals_logged:
                # The same film refused again before any T1 happened: counted, not re-logged,
                # so a pinned short film cannot fill memory with one row per step.
                state.t1_refused += 1
                continue
            if refused:
                self._refusals_logged.add(int(record.edge))
            involves_lb = lb >= 0 and lb in bubbles
            self.t1_events.append(
                {
                    "time": state.time,
                    "edge": int(record.edge),
                    "bubble_a": int(record.bubble_a),
                    "bubble_b": int(record.bubble_b),
                    "bubble_c": int(record.bubble_c),
                    "bubble_d": int(record.bubble_d),
                    "involves_lb": bool(involves_lb),
                    "refused": refused,
                    "reason": str(getattr(record, "reason", "")),
                }
            )
            if refused:
                state.t1_refused += 1
                continue
            self._refusals_logged.clear()  # the topology changed: a refusal may mean news again
            state.t1_total += 1
            state.t1_lb += int(involves_lb)
            if state.line_vertices.size:
                ends = self.mesh.edge_vertices[record.edge]
                if np.isin(ends, state.line_vertices).any():
                    self._rewalk(line_mean_x(self.mesh, state.line_vertices), "t1")

    def run(
        self,
        duration: float,
        n_samples: int,
        progress: Callable[[float, float], None] | None = None,
        stop: Callable[[float, Callable[[], VertexResult]], bool] | None = None,
        record_centroids: bool = False,
    ) -> VertexResult:
        """Advance by ``duration`` [reduced time], sampling ``n_samples`` rows (both ends included).

        After :meth:`restore` of a checkpoint taken during a run (from ``progress``), call it
        with that run's ``duration`` and ``n_samples``: it continues from the checkpoint, with
        the uninterrupted run's sample times, and returns all of that run's samples.

        Parameters
        ----------
        progress : callable, optional
            ``progress(elapsed, duration)`` after each sample.
        stop : callable, optional
            ``stop(time, partial) -> bool`` after each sample (``partial()`` builds the result
            so far): True ends the run there, at ``stopped_at`` [reduced time]. The caller's
            rule decides (compare's settled-verdict rule); the model only obeys.
        record_centroids : bool
            Keep every bubble's unwrapped centroid at every sample (``VertexResult.centroids``).
        """
        if not duration > 0:
            raise ValueError(f"duration = {duration!r} is not allowed: must be > 0")
        if n_samples < 2:
            raise ValueError(f"n_samples = {n_samples!r} is not allowed: must be >= 2")
        state, stepper = self.state, self.stepper
        plan = self._plan if self._plan is not None and self._plan.get("restored") else None
        if plan is not None and (plan["duration"], plan["n_samples"]) != (duration, n_samples):
            raise ValueError(
                f"run({duration!r}, {n_samples!r}) is not allowed after restoring a checkpoint "
                f"taken during run({plan['duration']!r}, {plan['n_samples']!r}): resume that run"
            )
        if plan is None:
            start = state.time
            times = start + duration * np.arange(n_samples) / (n_samples - 1)
            sampler = Sampler(self.mesh, n_samples, keep_centroids=record_centroids)
            self._sample(sampler, 0.0)
            plan = {"duration": duration, "n_samples": n_samples, "start": start, "restored": False}
            plan.update(times=times, sampler=sampler, next_sample=1)
            self._plan = plan
        start, times, sampler = plan["start"], plan["times"], plan["sampler"]
        next_sample = plan["next_sample"]
        stall_check_time, stall_check_steps = state.time, state.steps
        while next_sample < n_samples:
            info = stepper.step(self.mesh, state.face_first, state.line_vertices)
            state.rejected_steps += info.halvings + (info.failure is not None)
            if info.failure is not None:
                # Even dt / 2^k broke the network: it was left as before the step; stop here.
                self._stop_at_failed_step(info)
                break
            state.time += info.dt
            state.steps += 1
            if state.steps % STALL_CHECK_STEPS == 0:
                steps = state.steps - stall_check_steps  # fewer after a restored checkpoint
                if self._stalled(state.time - stall_check_time, steps, float(times[-1]), info):
                    break
                stall_check_time, stall_check_steps = state.time, state.steps
            state.dt_min = min(state.dt_min, info.dt)
            state.dt_max = max(state.dt_max, info.dt)
            state.dt_sum += info.dt
            if info.t1_records:
                self._record_t1s(info.t1_records)
                if any(not getattr(r, "refused", False) for r in info.t1_records):
                    self._t2_refused.clear()
            if self.contact is not None:
                self._film_contact(info, sampler)
            if self.t2_max_area is not None:
                self._t2(sampler)
            if state.time >= times[next_sample]:
                problem = self._broken_network()
                if problem:
                    # Never silently wrong: the run ends at the last valid sample and says why.
                    self.invalid_time = state.time
                    self.invalid_reason = problem
                    break
                self._sample(sampler, info.dt)
                next_sample += 1
                plan["next_sample"] = next_sample
                if progress is not None:
                    progress(state.time - start, duration)
                if stop is not None and stop(state.time, lambda: self._result(sampler, [])):
                    self.stopped_at = state.time
                    break
        self._plan = None
        return self._result(sampler, self._notes())

    def _result(self, sampler: Sampler, notes: list[str]) -> VertexResult:
        return VertexResult(
            sampler.table(),
            list(self.t1_events),
            list(self.line_events),
            notes,
            self.state,
            sampler.centroid_history(),
        )

    def _t2(self, sampler: Sampler) -> None:
        """``effects.t2``: remove one squeezed three-sided bubble, renumbering what refers to
        vertices, edges and bubbles (the areas are those of the step's start: one step late)."""
        from .t2 import apply_t2, t2_candidates

        state, mesh = self.state, self.mesh
        work = self.stepper.work
        found = t2_candidates(mesh, work.areas, self.t2_max_area)
        found = [int(b) for b in found[np.argsort(work.areas[found])] if b not in self._t2_refused]
        if not found:
            return
        record = apply_t2(mesh, found[0])
        event = {
            "time": state.time,
            "bubble": record.bubble,
            "area": record.area,
            "target_area": record.target_area,
            "refused": record.refused,
            "reason": record.reason,
        }
        if record.refused:
            state.t2_refused += 1
            self._t2_refused.add(record.bubble)
            self.t2_events.append(event)
            return
        self.t2_events.append(event)
        self._t2_refused.clear()
        self._refusals_logged.clear()
        self._contact_pairs.clear()  # films and bubbles are renumbered
        state.t2_total += 1
        state.t2_area_lost += record.area
        state.t2_target_area_lost += record.target_area
        state.face_first = face_first_half_edges(mesh)
        self.stepper.resize(mesh, record.edge_map)
        sampler.drop_bubbles(record.bubble_map >= 0)
        if state.line_vertices.size:
            line = record.vertex_map[state.line_vertices]
            state.line_vertices = line[line >= 0]
            if line.size != state.line_vertices.size or record.merged in line:
                self._rewalk(line_mean_x(mesh, state.line_vertices), "t2")

    def _film_contact(self, info: Any, sampler: Sampler) -> None:
        """``effects.film_contact``: reconnect at most one closed corner after a kept step
        (:mod:`vertex.film_contact`), scanning only when the clearance may be below the
        contact distance."""
        watch, state, mesh = self.contact, self.state, self.mesh
        if any(not getattr(r, "refused", False) for r in info.t1_records):
            watch.forget()  # a T1 moved two vertices by epsilon: the bound no longer holds
        if not watch.due(self.stepper.work.velocity, info.dt):
            return
        watch.scans += 1
        vertex_half, side_half, gap, clearance = contact_pairs(
            mesh, state.face_first, watch.distance
        )
        watch.budget = clearance
        t1 = self.stepper.t1
        short_films = (0.0, 0.0) if t1 is None else (t1.epsilon, t1.new_length)
        for k in range(vertex_half.size):
            key = (
                int(mesh.edge_vertices[vertex_half[k] >> 1, vertex_half[k] & 1]),
                int(side_half[k] >> 1),
            )
            if self._contacts_refused.get(key, False):
                continue  # refused for a topological reason and nothing changed since
            record = resolve_contact(
                mesh,
                int(vertex_half[k]),
                int(side_half[k]),
                gap[k],
                *short_films,
                contact_distance=watch.distance,
                neck=self.neck,
                previous=self._contact_pairs,
            )
            event = {
                "time": state.time,
                "bubble": record.bubble,
                "vertex": record.vertex,
                "film": record.film,
                "edge": record.edge,
                "distance": record.distance,
                "area_moved": record.area_moved,
                "kind": record.kind,
                "back": record.back,
                "refused": record.refused,
                "reason": record.reason,
            }
            if record.refused:
                if key not in self._contacts_refused:  # counted and logged once
                    state.contact_refused += 1
                    self.contact_events.append(event)
                self._contacts_refused[key] = record.lasting
                continue
            self.contact_events.append(event)
            if len(record.pair) == 2:
                self._contact_pairs[record.edge] = (int(record.pair[0]), int(record.pair[1]))
            self._contacts_refused.clear()
            self._refusals_logged.clear()
            self._t2_refused.clear()
            state.contact_total += 1
            state.contact_area_moved += record.area_moved
            if record.kind == "split":
                self._after_split(record, sampler)
            else:
                np.copyto(state.face_first, face_first_half_edges(mesh))
            watch.forget()
            if self.stepper.guard is not None:
                self.stepper.guard.forget()
            ends = mesh.edge_vertices[record.edge]
            if state.line_vertices.size and np.isin(ends, state.line_vertices).any():
                self._rewalk(line_mean_x(mesh, state.line_vertices), "film_contact")
            return  # one per step, like a T1: the next scan sees the new network

    def _after_split(self, record: Any, sampler: Sampler) -> None:
        """A neck split added a bubble, two vertices and three films (appended: no id of
        anything else changes): resize what holds per-bubble or per-edge arrays."""
        state, mesh = self.state, self.mesh
        state.face_first = face_first_half_edges(mesh)
        self.stepper.resize(mesh, None)
        sampler.add_bubble(mesh, state.face_first, record.bubble)
        state.neck_splits += 1
        state.neck_lobe_area += float(face_areas(mesh)[[record.bubble, record.new_bubble]].min())

    def _stop_at_failed_step(self, info: Any) -> None:
        failure, state = info.failure, self.state
        self.invalid_time = state.time
        self.invalid_reason = (
            f"step {state.steps + 1} broke the invariant '{failure.invariant}' even at the "
            f"floor dt = {info.dt:.3g} (dt / 2^{info.halvings}): {failure.message}; the "
            "network was left as it was before that step"
        )
        self.step_failure = {
            "step": state.steps + 1,
            "time": state.time,
            "invariant": failure.invariant,
            "films": list(failure.films),
            "bubbles": list(failure.bubbles),
            "dt_floor": info.dt,
            "halvings": info.halvings,
        }

    def _stalled(self, advanced: float, steps: int, end_time: float, info: Any) -> bool:
        """Whether the last ``steps`` steps (:data:`STALL_CHECK_STEPS`, fewer after a restored
        checkpoint), which advanced the run by ``advanced`` [reduced time], project more than
        :data:`MAX_PROJECTED_STEPS` to ``end_time``; if so the run ends here as invalid, with the
        shortest film named."""
        state = self.state
        mean_dt = advanced / steps
        remaining = end_time - state.time
        if not remaining > 0 or (mean_dt > 0 and remaining / mean_dt <= MAX_PROJECTED_STEPS):
            return False
        lengths = self.stepper.work.edge_lengths
        film = int(np.argmin(lengths))
        refused = [r for r in info.t1_records if getattr(r, "refused", False)]
        why = f"; its T1 refused: {refused[0].reason}" if refused else ""
        self.invalid_time = state.time
        self.invalid_reason = (
            f"the time step collapsed: the last {steps} steps averaged dt = "
            f"{mean_dt:.3g}, {remaining / max(mean_dt, 1e-300):.3g} steps to the run's end (more "
            f"than {MAX_PROJECTED_STEPS:.0e}); the shortest film, {film}, is "
            f"{float(lengths[film]):.3g} sqrt(A) long{why}"
        )
        return True

    def _broken_network(self) -> str:
        """Why the network is no longer a valid foam (crossing films, ...), or ''."""
        from .topology import check_topology

        try:
            check_topology(self.mesh)
        except ValueError as error:
            return str(error)
        return ""

    def _sample(self, sampler: Sampler, dt: float) -> None:
        state, stepper = self.state, self.stepper
        stepper.evaluate(self.mesh, state.face_first)
        work = stepper.work
        if state.line_vertices.size and stepper.flow_velocity is not None:
            kernels.drive_line(
                state.line_vertices, stepper.flow_velocity, work.velocity, work.mobility
            )
        sampler.sample(
            self.mesh,
            state.face_first,
            work,
            state.time,
            state.t1_total,
            state.t1_lb,
            dt,
            self.has_pressure,
        )
        lb = self.mesh.large_bubble
        if state.line_vertices.size and lb >= 0:
            self._check_large_bubble(sampler.unwrapped[lb], float(work.areas[lb]))

    def _notes(self) -> list[str]:
        state = self.state
        notes = []
        if self.stepper.flow_velocity is None:
            notes.append("no effects.flow: pure relaxation, no line L built")
        else:
            by_t1 = sum(e["reason"] == "t1" for e in self.line_events)
            by_lb = sum(e["reason"] == "large_bubble" for e in self.line_events)
            notes.append(
                f"line L: {state.line_vertices.size} vertices; re-walked {by_t1} times after a T1 "
                f"on one of its edges and {by_lb} times because the LB reached it (then L is "
                "re-walked on the far side of the box from the LB and the run continues)"
            )
        if self.stepper.t1 is None:
            notes.append("no effects.t1: topology fixed, edge lengths never scanned")
        if state.t1_refused:
            notes.append(f"{state.t1_refused} T1s refused (a bubble would keep < 3 sides)")
        if state.rejected_steps:
            notes.append(
                f"{state.rejected_steps} step tries rejected by the step guard (a bubble's area "
                "would not stay positive or films would cross) and retried with dt halved"
            )
        if self.t2_max_area is not None:
            notes.append(
                f"effects.t2: {state.t2_total} three-sided bubbles squeezed below "
                f"{self.t2_max_area:g} A removed (area lost {state.t2_area_lost:.3g} A, reference "
                f"area {state.t2_target_area_lost:.3g} A); {state.t2_refused} refused"
            )
        if self.contact is not None:
            notes.append(
                f"effects.film_contact: {state.contact_total} bubble corners closed onto their "
                f"own film (a vertex within {self.contact.distance:g} sqrt(A)) reconnected, "
                f"largest area change per event summed {state.contact_area_moved:.3g} A; "
                f"{state.contact_refused} refused; neck = {self.neck}: {state.neck_splits} "
                f"bubbles split at a neck (smaller parts {state.neck_lobe_area:.3g} A in all)"
            )
        if self.invalid_time is not None:
            notes.append(
                f"the network became invalid at t = {self.invalid_time:.6g} (reduced): "
                f"{self.invalid_reason}; the run and its measurement window end at the last "
                "valid sample"
            )
        return notes
