"""The accuracy knobs of ``foam accuracy``: which scene keys have a ladder, and its settings.

A knob is a scene key of role ``accuracy`` (``foam keys``), or one of the two ``statistics``
keys a result's cost also depends on (``run.duration``, and for the Potts model the number of
seeds), with a default ladder from the coarsest setting to the most accurate and the
resolution h of each setting (h -> 0 towards the exact answer). ``foam.box`` scales foam.nx
and foam.ny together. Physics keys are refused, naming the key and why.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from .scene import Scene, SceneError

__all__ = ["Knob", "KNOBS", "QUICK_LADDERS", "QUICK_DEFAULT", "knobs_for", "parse_knob"]


@dataclass(frozen=True)
class Knob:
    """One accuracy knob and its default ladder.

    Attributes
    ----------
    name : str
        What ``--knob`` calls it: a scene key, or ``foam.box`` (foam.nx and foam.ny together).
    models : tuple of str
        The models it applies to.
    ladder : tuple of float
        Default settings, coarsest first, the most accurate last (absolute values, or factors
        of the scene's value when ``relative``).
    relative : bool
        Settings are factors of the scene's own value (box side, run length).
    integer : bool
        Settings are whole numbers.
    paired : bool
        A setting's runs pair block by block with the reference's (same window, same seeds),
        so the error bar of a difference comes from paired blocks (:func:`paired_stderr`);
        not for the run length (other windows) or the number of seeds.
    resolution : callable
        ``resolution(setting) -> h``, positive, going to 0 towards the exact answer.
    what : str
        One line for the report: what refining it means.
    """

    name: str
    models: tuple[str, ...]
    ladder: tuple[float, ...]
    resolution: Callable[[float], float]
    what: str
    relative: bool = False
    integer: bool = False
    paired: bool = True

    def settings(self, scene: Scene, ladder: tuple[float, ...] | None = None) -> list[float]:
        """The ladder in scene units (factors applied)."""
        values = list(ladder or self.ladder)
        if self.relative:
            values = [v * self.base(scene) for v in values]
        return [int(round(v)) for v in values] if self.integer else [float(v) for v in values]

    def base(self, scene: Scene) -> float:
        """The scene's own value of the knob."""
        return float(scene["foam.nx"] if self.name == "foam.box" else scene[self.name])

    def overrides(self, scene: Scene, setting: float) -> list[str]:
        """Scene overrides that put the knob at ``setting``."""
        if self.name == "foam.box":
            factor = setting / scene["foam.nx"]
            ny = max(2, round(scene["foam.ny"] * factor))
            if scene["foam.kind"] == "hexagonal":
                ny += ny % 2
            return [f"foam.nx={int(setting)}", f"foam.ny={ny}"]
        if self.name == "compare.seeds_per_velocity":
            return [f"compare.seeds_per_velocity={int(setting)}"]
        if self.name == "potts.tile_visit_mcs" and scene["potts.tile_size"] == 0:
            # The visit length only exists on a tiled sweep: tiles three bubbles wide.
            side = max(8, round(3 * math.sqrt(scene["potts.pixels_per_bubble"])))
            return [f"potts.tile_size={side}", f"potts.tile_visit_mcs={setting!r}"]
        value = int(setting) if self.integer else float(setting)
        return [f"{self.name}={value!r}"]


def _inverse(x: float) -> float:
    return 1.0 / x


KNOBS: dict[str, Knob] = {
    k.name: k
    for k in (
        Knob(
            "vertex.time_step_safety",
            ("vertex",),
            (0.8, 0.4, 0.2, 0.1, 0.05, 0.025),
            float,
            "dt as a fraction of the stability limit; h = the fraction",
        ),
        Knob(
            "vertex.max_displacement",
            ("vertex",),
            (0.8, 0.4, 0.2, 0.1, 0.05),
            float,
            "largest vertex move per step [epsilon]; h = the cap",
        ),
        Knob(
            "effects.t1.new_length_ratio",
            ("vertex",),
            (3.0, 2.0, 1.5, 1.25, 1.125),
            lambda r: r - 1.0,
            "epsilon'/epsilon after a T1, towards a zero-length exchange; h = ratio - 1",
        ),
        Knob(
            "effects.pressure.reference_pressure",
            ("vertex",),
            (0.5, 1.0, 2.0, 4.0, 8.0),
            _inverse,
            "gas stiffness P0 towards the incompressible limit; h = 1 / P0",
            relative=True,
        ),
        Knob(
            "potts.pixels_per_bubble",
            ("potts",),
            (25, 49, 100, 196, 400),
            lambda n: n**-0.5,
            "lattice sites per small bubble; h = 1 / sqrt(sites per bubble)",
            integer=True,
        ),
        Knob(
            "potts.neighbour_order",
            ("potts",),
            (1, 2, 3, 4, 5, 6),
            _inverse,
            "boundary-energy stencil order (isotropy of the tension); h = 1 / order",
            integer=True,
        ),
        Knob(
            "potts.tile_visit_mcs",
            ("potts",),
            (1.0, 0.5, 0.25, 0.125),
            float,
            "MCS a tile runs per visit (tiles 3 bubbles wide if the scene has none); h = visit",
        ),
        Knob(
            "foam.box",
            ("vertex", "potts"),
            (1.0, 1.41421356, 2.0, 2.82842712),
            _inverse,
            "box side (nx, ny together, LB area fixed), factors of the scene's; h = 1 / nx",
            relative=True,
            integer=True,
        ),
        Knob(
            "run.duration",
            ("vertex", "potts"),
            (0.5, 1.0, 2.0, 4.0),
            _inverse,
            "length of the run (the window is duration - transient); h = 1 / duration",
            relative=True,
            paired=False,
        ),
        Knob(
            "compare.seeds_per_velocity",
            ("potts",),
            (1, 2, 4, 8),
            _inverse,
            "seeds averaged per setting (foam.seed, foam.seed + 1, ...); h = 1 / seeds",
            integer=True,
            paired=False,
        ),
    )
}
# The ladders of --quick: four settings, the most expensive ones left out.
QUICK_LADDERS: dict[str, tuple[float, ...]] = {
    "vertex.time_step_safety": (0.8, 0.4, 0.2, 0.1),
    "vertex.max_displacement": (0.8, 0.4, 0.2, 0.1),
    "effects.t1.new_length_ratio": (3.0, 2.0, 1.5, 1.25),
    "effects.pressure.reference_pressure": (0.5, 1.0, 2.0, 4.0),
    "potts.pixels_per_bubble": (25, 49, 100, 196),
    "potts.neighbour_order": (1, 2, 4, 6),
    "potts.tile_visit_mcs": (1.0, 0.5, 0.25, 0.125),
    "foam.box": (1.0, 1.25, 1.5, 2.0),
    "run.duration": (0.5, 1.0, 1.5, 2.0),
    "compare.seeds_per_velocity": (1, 2, 3, 4),
}
# What --quick studies when no --knob is given (the ladders the acceptance names).
QUICK_DEFAULT = {
    "vertex": ("vertex.time_step_safety", "foam.box"),
    "potts": ("potts.pixels_per_bubble", "foam.box"),
}


def knobs_for(model: str) -> list[str]:
    """Names of the knobs that apply to ``model``."""
    return [name for name, knob in KNOBS.items() if model in knob.models]


def parse_knob(text: str, model: str, scene: Scene) -> tuple[Knob, list[float] | None]:
    """``NAME`` or ``NAME=v1,v2,...`` (settings coarsest first) -> the knob and its settings.

    Raises
    ------
    SceneError
        Naming the knob: an unknown name, a physics key, a knob of the other model, fewer than
        4 settings, or a setting the scene schema refuses.
    """
    name, _, given = text.partition("=")
    name = name.strip()
    allowed = ", ".join(knobs_for(model))
    if name not in KNOBS or model not in KNOBS[name].models:
        role = _key_role(name)
        why = {
            "physics": "it is physics, not numerics: changing it changes the answer, there is "
            "no exact setting to converge to",
            "": "no such knob",
        }.get(role, f"it has role {role!r} and no ladder here")
        if name in KNOBS:
            why = f"it is a knob of the {' and '.join(KNOBS[name].models)} model"
        raise SceneError(
            f"--knob {name!r} is not allowed for the {model} model ({why}): expected one of "
            f"{allowed}"
        )
    knob = KNOBS[name]
    if not given:
        return knob, None
    try:
        settings = [float(v) for v in given.split(",") if v.strip()]
    except ValueError:
        raise SceneError(
            f"--knob {text!r}: settings of {name} must be numbers separated by commas"
        ) from None
    if len(settings) < 4:
        raise SceneError(
            f"--knob {text!r}: {name} needs at least 4 settings (coarsest first), got "
            f"{len(settings)}"
        )
    for setting in settings:
        value = setting * knob.base(scene) if knob.relative else setting
        try:
            scene.with_overrides(knob.overrides(scene, round(value) if knob.integer else value))
        except SceneError as error:
            raise SceneError(
                f"--knob {name}: setting {setting:g} is not allowed: {error}"
            ) from None
    return knob, settings


def _key_role(name: str) -> str:
    """The schema role of a scene key ('' when there is no such key)."""
    from .schema import SECTIONS

    section, _, key = name.rpartition(".")
    spec = SECTIONS.get(section, {}).get(key)
    return spec.role if spec is not None else ""
