"""``foam keys`` and the documentation's key reference say what the schema says, key for key.

The reference is generated from ``compare/schema/``; these tests read the printed text back
(as a user or Sphinx would) and compare it with the schema, so a renderer that drops a key, a
unit, a default or a role fails here.
"""

from __future__ import annotations

import json
import re
import tomllib

import pytest

from compare.cli import main
from compare.keys import write_key_reference
from compare.scene import load_scene, resolve
from compare.schema import OPTIONAL, SECTIONS
from compare.schema.sections import SECTION_DOCS, WITHOUT
from compare.schema.spec import ROLES

ALL_KEYS = {(section, key) for section, table in SECTIONS.items() for key in table}


def foam(capsys, *args: str) -> str:
    assert main(list(args)) == 0
    return capsys.readouterr().out


def test_every_key_has_a_role_and_every_section_a_description():
    missing = [f"{s}.{k}" for s, k in sorted(ALL_KEYS) if SECTIONS[s][k].role not in ROLES]
    assert missing == [], f"give these keys a role= from {list(ROLES)}: {missing}"
    assert set(SECTION_DOCS) == set(SECTIONS)
    assert set(WITHOUT) == set(OPTIONAL)  # each optional section says what turning it off does


def test_json_lists_every_schema_key_with_its_units_default_and_role(capsys):
    data = json.loads(foam(capsys, "keys", "--format", "json"))
    rows = {(s["name"], k["name"]): k for s in data["sections"] for k in s["keys"]}
    assert set(rows) == ALL_KEYS
    for (section, key), row in rows.items():
        spec = SECTIONS[section][key]
        assert (row["units"], row["role"], row["type"]) == (spec.units, spec.role, spec.kind)
        assert row["default"] == spec.default
    assert data["roles"] == ROLES


def test_text_lists_every_key_under_its_section_with_units(capsys):
    text = foam(capsys, "keys")
    section, seen = None, {}
    for line in text.splitlines():
        if heading := re.match(r"\[([\w.]+)\]", line):
            section = heading.group(1)
        elif key := re.match(r"  (\w+) = (.*?)(?: \[(.+)\])?$", line):
            seen[(section, key.group(1))] = key.group(3) or ""
    assert set(seen) == ALL_KEYS
    assert {k: u for k, u in seen.items() if u} == {
        (s, k): SECTIONS[s][k].units for s, k in ALL_KEYS if SECTIONS[s][k].units
    }


def test_one_section_and_the_effects_prefix(capsys):
    effects = json.loads(foam(capsys, "keys", "effects", "--format", "json"))
    assert [s["name"] for s in effects["sections"]] == [s for s in SECTIONS if s[:8] == "effects."]
    assert "[potts]" in foam(capsys, "keys", "potts") and "[foam]" not in foam(
        capsys, "keys", "potts"
    )


def test_unknown_section_exits_2_naming_it(capsys):
    assert main(["keys", "vortex"]) == 2
    err = capsys.readouterr().err
    assert "'vortex'" in err and "vertex" in err


def _cells(line: str) -> list[str]:
    """Cells of a Markdown table row, escapes and code spans undone."""
    cells = re.split(r"(?<!\\)\|", line.strip())[1:-1]
    return [re.sub(r"\\(.)", r"\1", c.strip()).strip("`") for c in cells]


def parse_markdown_reference(text: str) -> dict[tuple[str, str], dict[str, str]]:
    """``{(section, key): {column: cell}}`` from the reference's per-section tables."""
    rows, section, columns = {}, None, []
    for line in text.splitlines():
        if heading := re.match(r"#+ `\[([\w.]+)\]`", line):
            section = heading.group(1)
        elif line.startswith("| key |"):
            columns = _cells(line)
        elif line.startswith("| `") and section:
            cells = dict(zip(columns, _cells(line), strict=True))
            rows[(section, cells["key"])] = cells
    return rows


@pytest.fixture(scope="module")
def docs_reference(tmp_path_factory):
    """The key-reference page as the documentation build writes it (docs/site/conf.py)."""
    return write_key_reference(tmp_path_factory.mktemp("docs") / "keys.md").read_text()


def test_docs_key_reference_matches_the_schema(docs_reference):
    rows = parse_markdown_reference(docs_reference)
    assert set(rows) == ALL_KEYS
    for (section, key), cells in rows.items():
        spec = SECTIONS[section][key]
        assert tomllib.loads(f"v = {cells['default']}")["v"] == spec.default, (section, key)
        assert (cells["units"], cells["role"], cells["meaning"]) == (
            spec.units,
            spec.role,
            spec.doc,
        )
        assert cells["type and allowed values"] == spec.allowed()


def test_docs_page_is_the_text_of_foam_keys_markdown(capsys, docs_reference):
    assert docs_reference.endswith(foam(capsys, "keys", "--format", "markdown"))


@pytest.mark.parametrize("name", ["quick", "default"])
def test_scenes_show_prints_a_scene_that_reads_back_the_same(capsys, name):
    text = foam(capsys, "scenes", "--show", name)
    assert resolve(tomllib.loads(text)).content_hash() == load_scene(name).content_hash()
    assert "bubble_area = 1e-05  # m^2" in text  # defaults filled in, with their units


def test_scenes_show_says_what_an_absent_effect_means(tmp_path, capsys):
    scene = tmp_path / "no_t1.toml"
    scene.write_text('[foam]\nkind = "hexagonal"\n[effects.flow]\nvelocity = 0.02\n')
    text = foam(capsys, "scenes", "--show", str(scene))
    assert f"# [effects.t1] is off: {WITHOUT['effects.t1']}" in text
    assert "[effects.t1]\n" not in text
