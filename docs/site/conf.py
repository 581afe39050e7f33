"""Sphinx configuration of the foamflow documentation (``make docs`` builds docs/_build/html)."""

from __future__ import annotations

import re
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT))  # document the source tree this file belongs to

from compare.keys import write_key_reference  # noqa: E402

# The scene-key page is generated from compare/schema/ at every build (never edited by hand,
# not committed): the same text as `foam keys --format markdown`.
write_key_reference(HERE / "keys.md")

project = "foamflow"
author = "the foamflow developers"
copyright = "2026, the foamflow developers"  # noqa: A001 (Sphinx's name)
extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
root_doc = "index"

# numpydoc: the docstrings' Attributes sections list the members; no autosummary stubs.
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the numpydoc Parameters sections carry the types and units

myst_heading_anchors = 3
html_theme = "alabaster"
html_title = "foamflow"

# The docstrings write norms in plain text, |F| or |v_i|, which reST would read as
# substitution references: escape those bars, except inside ``literals``, `roles` and
# ``.. math::`` blocks, where they are LaTeX or code.
_LITERAL = re.compile(r"(``.*?``|`[^`]*`)")


def _escape_bars(line: str) -> str:
    parts = _LITERAL.split(line)
    return "".join(p if i % 2 else p.replace("|", r"\|") for i, p in enumerate(parts))


def escape_plain_text_bars(app, what, name, obj, options, lines: list[str]) -> None:
    """``autodoc-process-docstring`` hook: escape ``|`` outside literals and math blocks."""
    math_indent = None
    for i, line in enumerate(lines):
        indent = len(line) - len(line.lstrip())
        if math_indent is not None and (not line.strip() or indent > math_indent):
            continue  # inside a math block (its content is indented under the directive)
        math_indent = None
        if line.lstrip().startswith(".. math::"):
            math_indent = indent  # its argument (".. math:: |v| = ...") is LaTeX too
            continue
        lines[i] = _escape_bars(line)


def setup(app) -> None:
    app.connect("autodoc-process-docstring", escape_plain_text_bars)
