"""Scene files: one TOML file describes the foam, the effects to simulate and the run.

A table under ``effects`` that is absent is an effect that is not simulated. Unknown keys, wrong
types and out-of-range values raise :class:`SceneError` naming the key. Built-in scenes ship in
``compare/scenes`` and are named without a suffix (``default``, ``quick``); anything else is a path.
"""

from __future__ import annotations

import copy
import hashlib
import json
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from .schema import OPTIONAL, SECTIONS, SceneError
from .schema.spec import REQUIRED

__all__ = ["Scene", "SceneError", "load_scene", "builtin_scenes", "parse_override"]

OFF_WORDS = ("off", "none", "false")


def builtin_scenes() -> list[str]:
    """Names of the scenes shipped with the package."""
    folder = resources.files("compare") / "scenes"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def _read_toml(name_or_path: str | Path) -> tuple[dict[str, Any], str]:
    text_name = str(name_or_path)
    if text_name in builtin_scenes():
        source = resources.files("compare") / "scenes" / f"{text_name}.toml"
        return tomllib.loads(source.read_text()), text_name
    path = Path(name_or_path)
    try:
        raw = path.read_text()
    except OSError as error:
        raise SceneError(
            f"scene {text_name!r} is neither a built-in scene ({', '.join(builtin_scenes())}) "
            f"nor a readable file: {error.strerror or error}"
        ) from None
    try:
        return tomllib.loads(raw), str(path)
    except tomllib.TOMLDecodeError as error:
        raise SceneError(f"scene file {text_name!r} is not valid TOML: {error}") from None


def _flatten_sections(data: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Map nested TOML tables to ``{"effects.flow": {...}, "foam": {...}}``."""
    out: dict[str, dict[str, Any]] = {}
    for name, value in data.items():
        if name == "effects":
            if not isinstance(value, Mapping):
                raise SceneError(f"effects = {value!r} is not allowed: expected a table of effects")
            for effect, table in value.items():
                full = f"effects.{effect}"
                if full not in SECTIONS:
                    raise SceneError(_unknown_section(full))
                if not isinstance(table, Mapping):
                    raise SceneError(f"{full} = {table!r} is not allowed: expected a table")
                out[full] = dict(table)
            continue
        if name not in SECTIONS:
            raise SceneError(_unknown_section(name))
        if not isinstance(value, Mapping):
            raise SceneError(f"{name} = {value!r} is not allowed: expected a table")
        out[name] = dict(value)
    return out


def _unknown_section(name: str) -> str:
    return f"unknown scene section [{name}]: allowed sections are " + ", ".join(
        f"[{s}]" for s in SECTIONS
    )


def parse_override(text: str) -> tuple[str, str, Any]:
    """Split ``"section.key=value"`` into (section, key, value); value parsed as TOML.

    ``effects.NAME=off`` removes an effect; ``large_bubble=off`` removes the large bubble.
    """
    if "=" not in text:
        raise SceneError(f"--set {text!r} is not allowed: expected section.key=value")
    target, raw = text.split("=", 1)
    target, raw = target.strip(), raw.strip()
    if target in SECTIONS and raw.lower() in OFF_WORDS:
        if target not in OPTIONAL:
            raise SceneError(f"--set {text!r}: section [{target}] cannot be switched off")
        return target, "", None
    if "." not in target:
        raise SceneError(f"--set {text!r} is not allowed: expected section.key=value")
    section, key = target.rsplit(".", 1)
    if section not in SECTIONS:
        raise SceneError(_unknown_section(section))
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare word is a string
    return section, key, value


@dataclass(frozen=True)
class Scene:
    """A fully resolved scene: every key present, checked and converted.

    Attributes
    ----------
    data : dict
        ``{section: {key: value}}`` with dotted section names (``"effects.flow"``).
    source : str
        The built-in name or the file path the scene came from.
    """

    data: Mapping[str, Mapping[str, Any]]
    source: str = "<dict>"

    def __getitem__(self, dotted: str) -> Any:
        section, key = dotted.rsplit(".", 1)
        return self.data[section][key]

    def has(self, section: str) -> bool:
        """True when the section (an effect, or the large bubble) is part of the scene."""
        return section in self.data

    def section(self, name: str) -> dict[str, Any]:
        """A copy of one section's keys."""
        return dict(self.data[name])

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (effects as a sub-table), as a scene file would hold it."""
        out: dict[str, Any] = {}
        for name, table in self.data.items():
            if name.startswith("effects."):
                out.setdefault("effects", {})[name.split(".", 1)[1]] = dict(table)
            else:
                out[name] = dict(table)
        return out

    def content_hash(self) -> str:
        """SHA-256 of the resolved content: the cache key of a run."""
        blob = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()

    def with_overrides(self, overrides: Iterable[str]) -> Scene:
        """A new scene with ``section.key=value`` overrides applied and re-checked."""
        return resolve(_apply(self.to_dict(), overrides), self.source)


def _apply(raw: dict[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    sections = _flatten_sections(raw)
    for text in overrides:
        section, key, value = parse_override(text)
        if key == "":
            sections.pop(section, None)
        else:
            sections.setdefault(section, {})[key] = value
    nested: dict[str, Any] = {}
    for name, table in sections.items():
        if name.startswith("effects."):
            nested.setdefault("effects", {})[name.split(".", 1)[1]] = table
        else:
            nested[name] = table
    return nested


def resolve(raw: Mapping[str, Any], source: str = "<dict>") -> Scene:
    """Check a nested scene dict against the schema and fill in defaults."""
    sections = _flatten_sections(copy.deepcopy(dict(raw)))
    data: dict[str, dict[str, Any]] = {}
    for name, keys in SECTIONS.items():
        if name in OPTIONAL and name not in sections:
            continue
        given = sections.get(name, {})
        for key in given:
            if key not in keys:
                raise SceneError(
                    f"unknown key {name}.{key}: allowed keys in [{name}] are " + ", ".join(keys)
                )
        table: dict[str, Any] = {}
        for key, spec in keys.items():
            full = f"{name}.{key}"
            if key in given:
                table[key] = spec.check(full, given[key])
            elif spec.default is REQUIRED:
                raise SceneError(f"{full} is required: {spec.allowed()}")
            else:
                table[key] = copy.deepcopy(spec.default)
        data[name] = table
    scene = Scene(data, source)
    _cross_check(scene)
    return scene


def _cross_check(scene: Scene) -> None:
    """Checks that involve several keys."""
    nx, ny = scene["foam.nx"], scene["foam.ny"]
    if scene["foam.kind"] == "hexagonal" and ny % 2:
        raise SceneError(
            f"foam.ny = {ny} is not allowed: a periodic hexagonal foam needs an even ny"
        )
    if scene["run.transient"] >= scene["run.duration"]:
        raise SceneError(
            f"run.transient = {scene['run.transient']!r} is not allowed: "
            f"must be < run.duration = {scene['run.duration']!r}"
        )
    if scene["run.duration_unit"] == "flow_length" and (
        not scene.has("effects.flow") or scene["effects.flow.velocity"] <= 0
    ):
        raise SceneError(
            "run.duration_unit = 'flow_length' is not allowed without a flow: it needs "
            "effects.flow.velocity > 0 (use 'model_time')"
        )
    if scene.has("large_bubble"):
        ratio = scene["large_bubble.area_ratio"]
        limit = nx * ny / 2
        if ratio > limit:
            raise SceneError(
                f"large_bubble.area_ratio = {ratio!r} is not allowed: the LB must fit in the box "
                f"with room to move, at most half of its nx*ny = {nx * ny} bubbles ({limit:g})"
            )
        for axis, value in zip("xy", scene["large_bubble.position"], strict=True):
            if not 0.0 <= value < 1.0:
                raise SceneError(
                    f"large_bubble.position = {scene['large_bubble.position']!r} is not allowed: "
                    f"{axis} = {value!r} must be a fraction of the box in [0, 1)"
                )
    for check in EXTRA_CHECKS:
        check(scene)


# Model adapters append functions Scene -> None that raise SceneError (e.g. Potts resolution).
EXTRA_CHECKS: list = []


def load_scene(name_or_path: str | Path, overrides: Iterable[str] = ()) -> Scene:
    """Load a built-in scene by name or a TOML file by path, apply overrides, check everything.

    Parameters
    ----------
    name_or_path : str or Path
        ``"default"``, ``"quick"``, ... or a path to a ``.toml`` file.
    overrides : iterable of str
        ``"section.key=value"`` strings, as given to ``--set``.

    Raises
    ------
    SceneError
        With a message naming the offending key, its value and what is allowed.
    """
    raw, source = _read_toml(name_or_path)
    return resolve(_apply(raw, overrides), source)
