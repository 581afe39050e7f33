"""Vertex-model adapter: scene (SI) + FoamNetwork -> relaxed, flowing VertexModel -> ModelRun (SI).

Unit conversion goes through :class:`vertex.units.ReducedUnits` (length sqrt(A), force gamma h,
velocity U = (gamma h / (k sqrt(A)))^(1/beta), time sqrt(A)/U, pressure gamma/sqrt(A)).
Only the effects the scene lists become terms; an absent ``effects.friction`` is replaced by linear
friction with k = 1 (an overdamped relaxation dynamics) and said so in the notes.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd

from vertex import (
    LineTension,
    Mesh,
    PlateFriction,
    ReducedUnits,
    T1Settings,
    TimeStepRule,
    VertexModel,
    relax,
)
from vertex.flip_backs import FLIP_BACK_WINDOW, find_flip_backs, most_flips_of_one_edge
from vertex.flow import line_mean_x
from vertex.geometry import bubble_polygons, face_first_half_edges, half_edge_vectors
from vertex.implicit_gas import gas_term
from vertex.integrate import DEGENERATE_FILM

from ..analysis import net_t1s
from ..foam.network import FoamNetwork
from ..relaxed import fingerprint, relaxed_state, source_hash
from ..result import T1_COLUMNS, ModelRun, empty_t1_table
from ..scene import Scene
from ..schema.core import FRICTION, T1, TENSION
from ..settled import SettleRule
from .lb_shape import polygon_shape
from .line_window import APPROACH_RADII, line_approach_time, line_gaps

__all__ = ["run_vertex", "scene_units", "draw_mesh"]


def _get(scene: Scene, section: str, key: str, defaults: dict) -> Any:
    return scene[f"{section}.{key}"] if scene.has(section) else defaults[key].default


def scene_units(scene: Scene) -> ReducedUnits:
    """The reduced units of a scene (schema defaults for absent tension/friction tables)."""
    return ReducedUnits(
        bubble_area=scene["foam.bubble_area"],
        gap=scene["foam.gap"],
        surface_tension=_get(scene, "effects.tension", "surface_tension", TENSION),
        liquid_viscosity=_get(scene, "effects.friction", "liquid_viscosity", FRICTION),
        friction_prefactor=_get(scene, "effects.friction", "prefactor", FRICTION),
        friction_exponent=_get(scene, "effects.friction", "exponent", FRICTION),
    )


def _mesh(network: FoamNetwork) -> Mesh:
    return Mesh(
        network.box,
        network.positions,
        network.edge_vertices,
        network.edge_shift,
        network.half_edge_face,
        network.half_edge_next,
        network.target_area,
        network.large_bubble,
    )


def run_vertex(
    scene: Scene,
    network: FoamNetwork,
    progress: Callable[[float, float], None] | None = None,
    checkpoints: Any = None,
) -> ModelRun:
    """Relax (when ``run.relax``) and run the vertex model on ``network`` as ``scene`` says.

    Parameters
    ----------
    scene : Scene
    network : FoamNetwork
        Lengths in sqrt(foam.bubble_area), the vertex model's length unit.
    progress : callable, optional
        ``progress(elapsed_s, duration_s)``.
    checkpoints : compare.checkpoints.Checkpointer, optional
        Restores a saved run before it starts and saves one after samples (times in s).

    Returns
    -------
    ModelRun
        Trajectory in SI (m, s, m/s, Pa), T1 events with times in s.
    """
    units = scene_units(scene)
    notes: list[str] = []
    terms: list = []
    if scene.has("effects.tension"):
        terms.append(LineTension(1.0))
    if scene.has("effects.pressure"):
        gas_modulus = units.gas_modulus(scene["effects.pressure.reference_pressure"])
        terms.append(gas_term(gas_modulus, scene["effects.pressure.scheme"]))
    min_length = _get(scene, "effects.friction", "min_length", FRICTION)
    if scene.has("effects.friction"):
        friction = PlateFriction(scene["effects.friction.exponent"], 1.0, min_length)
    else:
        friction = PlateFriction(1.0, 1.0, min_length)
        notes.append("no effects.friction: linear friction with k = 1 (overdamped relaxation)")
    t1 = None
    if scene.has("effects.t1"):
        t1 = T1Settings(
            scene["effects.t1.epsilon"],
            scene["effects.t1.new_length_ratio"],
            scene["effects.t1.per_step"],
            scene["effects.t1.rule"],
            scene["effects.t1.refractory_time"],
        )
    epsilon = t1.epsilon if t1 is not None else T1["epsilon"].default
    rule = TimeStepRule(
        safety=scene["vertex.time_step_safety"],
        max_displacement=scene["vertex.max_displacement"],
        displacement_scale=epsilon,
        dt_max=scene["vertex.dt_max"],
    )
    mesh = _mesh(network)
    extra: dict[str, Any] = {"units_si": units.as_dict(), "friction_exponent": friction.exponent}
    if scene["run.relax"] and terms:
        mesh = _relaxed_mesh(mesh, tuple(terms), t1, friction, rule, scene, extra, notes)
    has_flow = scene.has("effects.flow")
    v0_si = scene["effects.flow.velocity"] if has_flow else 0.0
    v0 = v0_si / units.velocity
    model = VertexModel(
        mesh,
        tuple(terms),
        friction,
        rule,
        t1,
        v0 if has_flow else None,
        step_halvings=scene["vertex.step_halvings"],
        t2_max_area=scene["effects.t2.max_area"] if scene.has("effects.t2") else None,
        threads=scene["vertex.threads"],
        contact_distance=(
            scene["effects.film_contact.distance"] if scene.has("effects.film_contact") else None
        ),
        neck=scene["effects.film_contact.neck"] if scene.has("effects.film_contact") else "refuse",
    )
    line_start = line_mean_x(model.mesh, model.state.line_vertices) if has_flow else None
    duration = _duration_seconds(scene, units) / units.time

    def report_progress(elapsed: float, total: float) -> None:
        if progress is not None:
            progress(elapsed * units.time, total * units.time)
        if checkpoints is not None:
            checkpoints.after_sample(model, elapsed * units.time)

    if checkpoints is not None:
        checkpoints.restore(model)

    def finish(result, notes: list[str], extra: dict[str, Any]) -> ModelRun:
        """The ModelRun of ``result`` (the finished run, or the run so far for the rule)."""
        notes.extend(result.notes)
        state = result.state
        trajectory = _trajectory_si(result.samples, units)
        t1_table = _t1_table(result.t1_events, units)
        flip_backs = int(t1_table["flip_back"].sum())
        if flip_backs:
            notes.append(
                f"{flip_backs} of {len(t1_table)} T1s undo the one before within "
                f"{FLIP_BACK_WINDOW} reduced time units (rule = {t1.rule}); the migration verdict "
                "counts net T1s"
            )
        dt_mean = state.dt_sum / max(state.steps, 1)
        extra.update(
            {
                "capillary_number": units.capillary_number(v0_si),
                "v0_reduced": v0,
                "gas_modulus": terms[-1].gas_modulus if scene.has("effects.pressure") else None,
                "pressure_scheme": (
                    scene["effects.pressure.scheme"] if scene.has("effects.pressure") else None
                ),
                "dt_reduced": {"min": state.dt_min, "mean": dt_mean, "max": state.dt_max},
                "dt_seconds": {
                    "min": state.dt_min * units.time,
                    "mean": dt_mean * units.time,
                    "max": state.dt_max * units.time,
                },
                "t1_refused": state.t1_refused,
                "rejected_steps": state.rejected_steps,
                "t2_events": state.t2_total if scene.has("effects.t2") else None,
                "t2_refused": state.t2_refused if scene.has("effects.t2") else None,
                "t2_area_lost": (
                    state.t2_area_lost * units.length**2 if scene.has("effects.t2") else None
                ),
                "t2_target_area_lost": (
                    state.t2_target_area_lost * units.length**2 if scene.has("effects.t2") else None
                ),
                "film_contacts": (
                    state.contact_total if scene.has("effects.film_contact") else None
                ),
                "film_contacts_refused": (
                    state.contact_refused if scene.has("effects.film_contact") else None
                ),
                "film_contact_area_moved": (
                    state.contact_area_moved * units.length**2
                    if scene.has("effects.film_contact")
                    else None
                ),
                "neck_splits": (state.neck_splits if scene.has("effects.film_contact") else None),
                "neck_lobe_area": (
                    state.neck_lobe_area * units.length**2
                    if scene.has("effects.film_contact")
                    else None
                ),
                "step_guard": None
                if model.stepper.guard is None
                else {
                    "halvings": model.stepper.guard.halvings,
                    "full_checks": model.stepper.guard.full_checks,
                    "clearance_measures": model.stepper.guard.measures,
                },
                "step_failure": (
                    None
                    if model.step_failure is None
                    else {
                        **model.step_failure,
                        "time": model.step_failure["time"] * units.time,
                        "dt_floor": model.step_failure["dt_floor"] * units.time,
                    }
                ),
                "t1_flip_backs": flip_backs,
                "t1_net": int(net_t1s(t1_table).sum()),
                "t1_most_flips_of_one_edge": most_flips_of_one_edge(t1_table["edge"].to_numpy()),
                "t1_flip_back_window_s": FLIP_BACK_WINDOW * units.time,
                "t1_rule": t1.rule if t1 is not None else None,
                "line_events": [
                    {"time": e["time"] * units.time, "reason": e["reason"]}
                    for e in result.line_events
                ],
                "large_bubble_reaches_line": (
                    "L re-walked on the far side of the box, run continues"
                ),
                "network_invalid_at": (
                    None if model.invalid_time is None else model.invalid_time * units.time
                ),
            }
        )
        if mesh.large_bubble >= 0:
            # The LB's final shape: a pinned LB is stretched across the flow (threshold_search).
            elongation, angle = polygon_shape(bubble_polygons(model.mesh)[model.mesh.large_bubble])
            extra["lb_elongation"] = elongation
            extra["lb_across_flow"] = bool(abs(math.cos(angle)) < math.sqrt(0.5))
        window_end = None
        if model.invalid_time is not None:
            window_end = float(trajectory["time"].iloc[-1])
        if line_start is not None and scene.has("large_bubble"):
            window_end = _end_before_line(
                scene, model, result, trajectory, units, line_start, v0_si, window_end, notes, extra
            )
        final = model.mesh
        reference_pressure = (
            scene["effects.pressure.reference_pressure"] if scene.has("effects.pressure") else 1.0
        )
        return ModelRun(
            model="vertex",
            trajectory=trajectory,
            t1_events=t1_table,
            flow_velocity=v0_si,
            units={"length": "m", "time": "s", "velocity": "m/s", "pressure": "Pa"},
            length_scale=units.length,
            steps=state.steps,
            window_end=window_end,
            notes=notes,
            summary_extra=extra,
            draw=lambda ax: draw_mesh(ax, final, units.length, reference_pressure),
            state=state,
            centroids=None if result.centroids is None else result.centroids * units.length,
        )

    rule = _settle_rule(scene, units)
    stop = None
    if rule is not None:

        def stop(time: float, partial) -> bool:
            if not rule.due(time * units.time):
                return False
            settled_by[0] = rule.settled(finish(partial(), list(notes), copy.deepcopy(extra)))
            return bool(settled_by[0])

    settled_by = [""]
    record = scene["run.record_centroids"]
    result = model.run(duration, scene["run.samples"], report_progress, stop, record)
    if record and result.centroids is None:
        notes.append(
            "run.record_centroids: no centroids kept, the bubble count changed during the run"
        )
    if model.stopped_at is not None:
        when = model.stopped_at * units.time
        extra["stopped_early_at"] = when
        extra["stopped_early_rule"] = f"{settled_by[0]}: {rule.describe(settled_by[0])}"
        notes.append(
            f"stopped early at t = {when:.4g} s (run.stop_when_settled = "
            f"{scene['run.stop_when_settled']!r}): {extra['stopped_early_rule']}; the LB velocity "
            "is over the shorter window"
        )
    return finish(result, notes, extra)


_MESH_STATE = ("positions", "edge_vertices", "edge_shift", "half_edge_face", "half_edge_next")


def _relaxed_mesh(mesh, terms, t1, friction, rule, scene, extra, notes) -> Mesh:
    """The relaxed foam, computed once per set of inputs (:mod:`compare.relaxed`).

    The relaxation's inputs are the network, the terms, the friction (of which it uses only the
    coefficient and S floor), the step rule, the T1 settings and the two tolerances: not v0.
    ``extra["relax"]["reused"]`` says where the state came from ("computed", "memory", "disk").
    """
    tolerance, max_steps = scene["vertex.relax_tolerance"], scene["vertex.relax_max_steps"]
    stages = scene["vertex.relax_stage_from"], scene["vertex.relax_stage_factor"]
    key = fingerprint(
        "vertex.relax",
        mesh,
        terms,
        t1,
        friction,
        rule,
        tolerance,
        max_steps,
        *stages,
        source_hash("vertex"),
    )

    def compute() -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        report = relax(
            mesh,
            face_first_half_edges(mesh),
            terms,
            tolerance=tolerance,
            max_steps=max_steps,
            t1=t1,
            friction=friction,
            rule=rule,
            threads=scene["vertex.threads"],
            stage_from=stages[0],
            stage_factor=stages[1],
        )
        info = {
            "residual_force_gamma_h": float(report.residual),
            "converged": bool(report.converged),
            "steps": int(report.steps),
            "t1": sum(not r.refused for r in report.t1_records),
            "method": report.method,
            "shortest_film": float(report.shortest_film),
            "degenerate_film": bool(report.shortest_film < DEGENERATE_FILM),
        }
        if report.abandoned is not None:  # a staged growth that did not converge, and why
            info["abandoned"] = {
                "residual_force_gamma_h": float(report.abandoned.residual),
                "steps": int(report.abandoned.steps),
                "method": report.abandoned.method,
            }
        return {name: getattr(mesh, name) for name in _MESH_STATE}, info

    arrays, info, source = relaxed_state(key, compute)
    extra["relax"] = {**info, "reused": source}
    if not info["converged"]:
        residual = info["residual_force_gamma_h"]
        notes.append(f"relaxation stopped at max |F| = {residual:.3g} gamma h")
    state = (arrays[name] for name in _MESH_STATE)
    return Mesh(mesh.box, *state, mesh.target_area, mesh.large_bubble)


def _settle_rule(scene: Scene, units: ReducedUnits) -> SettleRule | None:
    """The settled-verdict rule of ``run.stop_when_settled`` (None when "off"), times in s."""
    mode = scene["run.stop_when_settled"]
    if mode == "off" or not scene.has("effects.flow"):
        return None
    return SettleRule(mode, scene["run.transient"], _duration_seconds(scene, units))


def _t1_table(raw_events: list[dict[str, Any]], units: ReducedUnits) -> pd.DataFrame:
    """The performed T1s in SI, with ``flip_back`` (bool) and ``undoes`` (row of the T1 it
    undoes, -1) from :func:`vertex.flip_backs.find_flip_backs` (window in reduced time)."""
    events = [e for e in raw_events if not e["refused"]]
    if not events:
        table = empty_t1_table()
        table["flip_back"] = pd.Series(dtype=bool)
        table["undoes"] = pd.Series(dtype="int64")
        return table
    table = pd.DataFrame(events)[list(T1_COLUMNS)].reset_index(drop=True)
    undoes = find_flip_backs(
        table["time"].to_numpy(),
        *(table[f"bubble_{x}"].to_numpy() for x in "abcd"),
    )
    table["time"] = table["time"] * units.time
    table["flip_back"] = undoes >= 0
    table["undoes"] = undoes
    return table


def _duration_seconds(scene: Scene, units: ReducedUnits) -> float:
    """run.duration in s (``compare.api`` converts flow lengths first; direct callers may not)."""
    if scene["run.duration_unit"] == "flow_length":
        return scene["run.duration"] * units.length / scene["effects.flow.velocity"]
    return scene["run.duration"]


def _end_before_line(
    scene, model, result, trajectory, units, line_start, v0_si, window_end, notes, extra
) -> float | None:
    """Cut the window before the LB comes within one LB radius of the line L
    (:mod:`compare.adapters.line_window`); record when, and say so."""
    rewalks = [
        {"time": e["time"] * units.time, "x": e["x"] * units.length} for e in result.line_events
    ]
    gaps = line_gaps(
        trajectory,
        float(model.mesh.box[0]) * units.length,
        line_start * units.length,
        v0_si,
        rewalks,
    )
    time = trajectory["time"].to_numpy(float)
    approach = line_approach_time(time, gaps, after=scene["run.transient"])
    extra["lb_reaches_line_at"] = approach
    window = time >= scene["run.transient"]
    # How close the LB came to L after the transient, in LB radii from its edge: the report
    # shows it, since L's imposed velocity reaches further than contact in a small box.
    extra["lb_line_gap_min_radii"] = float(gaps[window].min()) if window.any() else None
    if approach is None:
        return window_end
    before = time[time < approach]
    inside = before[before >= scene["run.transient"]]
    if inside.size < 3:
        notes.append(
            f"the LB came within {APPROACH_RADII:g} LB radius of the line L at t = "
            f"{approach:.4g} s, before the measurement window held 3 samples: the window is "
            "not cut and the run is no evidence (verdict invalid)"
        )
        return window_end
    end = float(inside[-1])
    notes.append(
        f"measurement window ends at t = {end:.4g} s: the LB came within {APPROACH_RADII:g} LB "
        f"radius of the driven line L at t = {approach:.4g} s"
    )
    return end if window_end is None else min(end, window_end)


def _trajectory_si(samples: dict[str, np.ndarray], units: ReducedUnits) -> pd.DataFrame:
    scale = {
        "time": units.time,
        "lb_x": units.length,
        "lb_y": units.length,
        "mean_foam_vx": units.velocity,
        "mean_foam_vy": units.velocity,
        "lb_pressure": units.pressure,
        "mean_pressure": units.pressure,
        "pressure_std": units.pressure,
        "lb_area": units.length**2,
        "total_film_length": units.length,
        "max_vertex_speed": units.velocity,
        "dt": units.time,
    }
    table = pd.DataFrame({k: v * scale.get(k, 1.0) for k, v in samples.items()})
    for column in ("lb_sides", "t1_total", "t1_lb"):
        table[column] = table[column].fillna(-1).astype(int)
    return table


def draw_mesh(ax: Any, mesh: Mesh, length: float = 1.0, reference_pressure: float = 1.0) -> None:
    """Draw the foam wrapped into the box: films, bubbles coloured by pressure, LB outlined.

    Parameters
    ----------
    ax : matplotlib Axes
    length : float
        Metres per reduced length (axes in m).
    reference_pressure : float
        P0 [Pa]: bubbles are coloured by P_k = P0 A_k0 / A_k.
    """
    from matplotlib.collections import LineCollection, PolyCollection

    from vertex.geometry import Geometry

    box = mesh.box
    polygons = bubble_polygons(mesh)
    areas = Geometry.from_mesh(mesh).areas
    pressure = reference_pressure * mesh.target_area / areas
    images = [np.array([i, j]) * box for i in (-1, 0, 1) for j in (-1, 0, 1)]
    shapes, colours, lb_shapes = [], [], []
    for k, poly in enumerate(polygons):
        poly = poly - box * np.floor(poly.mean(axis=0) / box)
        low, high = poly.min(axis=0), poly.max(axis=0)
        # periodic copies only where the bubble sticks out of the box
        for image in images:
            if np.all(high + image > 0) and np.all(low + image < box):
                shapes.append((poly + image) * length)
                colours.append(pressure[k])
                if k == mesh.large_bubble:
                    lb_shapes.append((poly + image) * length)
    faces = PolyCollection(shapes, array=np.array(colours), cmap="coolwarm", edgecolors="none")
    ax.add_collection(faces)
    vectors = half_edge_vectors(mesh)[0::2]
    tails = np.mod(mesh.positions[mesh.edge_vertices[:, 0]], box)
    heads = tails + vectors
    segments = []
    for image in images:
        inside = np.all(np.maximum(tails, heads) + image > 0, axis=1) & np.all(
            np.minimum(tails, heads) + image < box, axis=1
        )
        segments.append(np.stack([tails[inside], heads[inside]], axis=1) + image)
    ax.add_collection(LineCollection(np.concatenate(segments) * length, colors="k", linewidths=0.6))
    for outline in lb_shapes:
        closed = np.vstack([outline, outline[:1]])
        ax.plot(closed[:, 0], closed[:, 1], color="gold", linewidth=2.5)
    ax.set_xlim(0, box[0] * length)
    ax.set_ylim(0, box[1] * length)
    ax.set_aspect("equal")
    ax.figure.colorbar(faces, ax=ax, label="pressure [Pa]", shrink=0.7)
