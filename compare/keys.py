"""The scene-key reference, generated from :mod:`compare.schema` (the one source).

``foam keys`` prints it as text, Markdown (the documentation's key reference is this Markdown)
or JSON; ``foam scenes --show NAME`` prints a scene resolved with its defaults as TOML.

Examples
--------
>>> from compare.keys import key_rows
>>> row = next(r for r in key_rows("effects.t1") if r.name == "epsilon")
>>> row.units, row.role
('sqrt(bubble_area)', 'accuracy')
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from .schema import OPTIONAL, SECTIONS, SceneError
from .schema.sections import SECTION_DOCS, WITHOUT
from .schema.spec import REQUIRED, ROLES

__all__ = [
    "KeyRow",
    "key_rows",
    "select_sections",
    "format_value",
    "render_text",
    "render_markdown",
    "render_json",
    "scene_toml",
    "write_key_reference",
    "FORMATS",
]

FORMATS = ("text", "markdown", "json")


@dataclass(frozen=True)
class KeyRow:
    """One scene key as the reference shows it.

    Attributes
    ----------
    section : str
        Dotted section name (``"effects.t1"``).
    name : str
        Key name inside the section.
    type : str
        Value type (``"int"``, ``"float"``, ``"bool"``, ``"str"``, ``"pair"``, ``"list"``,
        ``"strings"``).
    default : object
        Default value (``None`` when the key is required).
    units : str
        Units, empty for dimensionless keys.
    allowed : str
        The allowed values, in the words of the scene checker's error messages.
    role : str
        One of :data:`compare.schema.spec.ROLES`.
    doc : str
        One line saying what the key means.
    """

    section: str
    name: str
    type: str
    default: Any
    units: str
    allowed: str
    role: str
    doc: str

    @property
    def dotted(self) -> str:
        """``section.name``, as ``--set`` takes it."""
        return f"{self.section}.{self.name}"


def select_sections(section: str | None = None) -> list[str]:
    """Section names matching ``section``: all, one, or every one under a prefix (``effects``).

    Raises
    ------
    SceneError
        When no section matches; the message lists the sections.
    """
    if section is None:
        return list(SECTIONS)
    chosen = [s for s in SECTIONS if s == section or s.startswith(section + ".")]
    if not chosen:
        raise SceneError(
            f"section {section!r} is not allowed: expected one of "
            + ", ".join(SECTIONS)
            + " (or 'effects' for all effects)"
        )
    return chosen


def key_rows(section: str | None = None) -> list[KeyRow]:
    """Every key of the schema (or of the selected sections), in schema order."""
    return [
        KeyRow(
            section=name,
            name=key,
            type=spec.kind,
            default=None if spec.default is REQUIRED else spec.default,
            units=spec.units,
            allowed=spec.allowed(),
            role=spec.role,
            doc=spec.doc,
        )
        for name in select_sections(section)
        for key, spec in SECTIONS[name].items()
    ]


def format_value(value: Any) -> str:
    """A value as TOML writes it (``true``, ``"hexagonal"``, ``[0.3, 0.5]``, ``1e-05``)."""
    if value is None:
        return "(required)"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    return repr(value)


def _section_heading(name: str) -> str:
    optional = " (optional)" if name in OPTIONAL else ""
    return f"[{name}]{optional}: {SECTION_DOCS.get(name, '')}"


def render_text(section: str | None = None) -> str:
    """The reference as plain text for a terminal: one block per section, two lines per key."""
    lines = ["Roles of the keys:", *(f"  {role:<10} {text}" for role, text in ROLES.items()), ""]
    for name in select_sections(section):
        lines.append(_section_heading(name))
        if name in WITHOUT:
            lines.append(f"  off (--set {name}=off): {WITHOUT[name]}")
        for row in key_rows(name):
            units = f" [{row.units}]" if row.units else ""
            lines.append(f"  {row.name} = {format_value(row.default)}{units}")
            lines.append(f"      {row.doc}  ({row.role}; {row.allowed})")
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def _md(text: str) -> str:
    """Escape the characters Markdown would read as markup inside a table cell."""
    for char in "\\`*_|<":
        text = text.replace(char, "\\" + char)
    return text


def _code(text: str) -> str:
    return f"`{text}`" if text else ""


MARKDOWN_COLUMNS = ("key", "default", "units", "role", "type and allowed values", "meaning")


def render_markdown(section: str | None = None, heading_level: int = 2) -> str:
    """The reference as Markdown: a table of roles, then one table per section.

    This is the documentation's scene-key reference (``docs/site`` builds it with
    :func:`write_key_reference`); ``foam keys --format markdown`` prints the same text.
    """
    hashes = "#" * heading_level
    lines = [
        "| role | what changing such a key does |",
        "|---|---|",
        *(f"| {role} | {_md(text)} |" for role, text in ROLES.items()),
        "",
    ]
    for name in select_sections(section):
        lines += [f"{hashes} `[{name}]`", "", _md(SECTION_DOCS.get(name, "")) + "."]
        if name in WITHOUT:
            lines += [
                "",
                f"Optional: leave the table out or pass `--set {name}=off`. "
                f"Without it: {_md(WITHOUT[name])}.",
            ]
        lines += ["", "| " + " | ".join(MARKDOWN_COLUMNS) + " |", "|---" * 6 + "|"]
        for row in key_rows(name):
            cells = (
                _code(row.name),
                _code(format_value(row.default)),
                _code(row.units),
                row.role,
                _md(row.allowed),
                _md(row.doc),
            )
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def render_json(section: str | None = None) -> str:
    """The reference as JSON: roles, then sections with their keys (defaults as values)."""
    sections = [
        {
            "name": name,
            "doc": SECTION_DOCS.get(name, ""),
            "optional": name in OPTIONAL,
            "without": WITHOUT.get(name),
            "keys": [asdict(row) for row in key_rows(name)],
        }
        for name in select_sections(section)
    ]
    return json.dumps({"roles": ROLES, "sections": sections}, indent=2) + "\n"


RENDERERS = {"text": render_text, "markdown": render_markdown, "json": render_json}


def write_key_reference(path: str | Path, title: str = "Scene keys") -> Path:
    """Write the Markdown key reference (a page of the documentation) to ``path``.

    The page is written only when its text changes, so that a documentation build that
    regenerates it does not rebuild every page.
    """
    path = Path(path)
    intro = (
        f"# {title}\n\n"
        "Every key a scene file may hold, generated from `compare/schema/` (the same text as "
        "`foam keys --format markdown`). A key absent from a scene takes its default; "
        "`--set section.key=value` overrides one on the command line. Units in "
        "`sqrt(bubble_area)` are multiples of the small-bubble size.\n\n"
    )
    text = intro + render_markdown(heading_level=2)
    if not path.exists() or path.read_text() != text:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return path


def scene_toml(scene: Any) -> str:
    """A resolved :class:`compare.scene.Scene` as a TOML file with every key and its units.

    Optional sections the scene leaves out are listed as comments saying what that means.
    Reading the text back with :func:`compare.scene.load_scene` gives the same scene.
    """
    lines = [f"# scene {scene.source!r} resolved with its defaults (foam scenes --show)"]
    for name in SECTIONS:
        if not scene.has(name):
            lines += ["", f"# [{name}] is off: {WITHOUT.get(name, 'not simulated')}"]
            continue
        lines += ["", f"[{name}]"]
        for key, value in scene.section(name).items():
            spec = SECTIONS[name][key]
            note = f"  # {spec.units}" if spec.units else ""
            lines.append(f"{key} = {format_value(value)}{note}")
    return "\n".join(lines) + "\n"
