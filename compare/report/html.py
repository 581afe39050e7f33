"""HTML pieces of the report page: inline CSS, no scripts, no links: it opens without a network."""

from __future__ import annotations

from collections.abc import Iterable
from html import escape

from .tables import Table

__all__ = ["page", "figure", "unavailable_figure", "table", "paragraph", "definition_list"]

STYLE = """
body { font-family: sans-serif; max-width: 72rem; margin: 1.5rem auto; padding: 0 1rem;
       color: #222; line-height: 1.4; }
h1 { font-size: 1.5rem; } h2 { font-size: 1.2rem; margin-top: 2rem; }
dl.header { display: grid; grid-template-columns: max-content auto; gap: 0.2rem 1rem; }
dl.header dt { font-weight: bold; } dl.header dd { margin: 0; font-family: monospace; }
figure { margin: 1rem 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9rem; color: #444; }
table { border-collapse: collapse; margin: 0.5rem 0 1rem; font-size: 0.9rem; }
th, td { border: 1px solid #ccc; padding: 0.25rem 0.5rem; text-align: left; }
th { background: #f2f2f2; }
caption { text-align: left; font-weight: bold; padding-bottom: 0.3rem; }
.missing { color: #8a4b00; font-style: italic; }
.agreement { background: #f5f8ff; border-left: 4px solid #1f4e9c; padding: 0.5rem 1rem; }
"""


def page(title: str, body: Iterable[str]) -> str:
    """A complete HTML5 document around the already-escaped ``body`` pieces."""
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{escape(title)}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n"
        f"<h1>{escape(title)}</h1>\n" + "\n".join(body) + "\n</body>\n</html>\n"
    )


def _notes(notes: Iterable[str]) -> str:
    items = "".join(f'<li class="missing">{escape(note)}</li>' for note in notes)
    return f"<ul>{items}</ul>" if items else ""


def figure(identifier: str, png_base64: str, caption: str, notes: Iterable[str] = ()) -> str:
    """A ``<figure>`` holding a base64 PNG, its caption and the notes on what it left out."""
    return (
        f'<figure id="{escape(identifier)}">'
        f'<img src="data:image/png;base64,{png_base64}" alt="{escape(identifier)}">'
        f"<figcaption>{escape(caption)}{_notes(notes)}</figcaption></figure>"
    )


def unavailable_figure(identifier: str, reason: str, caption: str) -> str:
    """The figure's place on the page when it cannot be drawn: "not available: <reason>"."""
    return (
        f'<figure id="{escape(identifier)}"><p class="missing">not available: '
        f"{escape(reason)}</p><figcaption>{escape(caption)}</figcaption></figure>"
    )


def table(identifier: str, content: Table, caption: str) -> str:
    """A ``<table>`` with a header row and one row per entry of ``content.rows``."""
    head = "".join(f"<th>{escape(column)}</th>" for column in content.columns)
    rows = "".join(
        "<tr>" + "".join(f"<td>{escape(cell)}</td>" for cell in row) + "</tr>"
        for row in content.rows
    )
    return (
        f'<table id="{escape(identifier)}"><caption>{escape(caption)}</caption>'
        f"<thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>"
    )


def paragraph(text: str, identifier: str | None = None, css_class: str | None = None) -> str:
    """A ``<p>`` of escaped text."""
    attributes = f' id="{escape(identifier)}"' if identifier else ""
    attributes += f' class="{escape(css_class)}"' if css_class else ""
    return f"<p{attributes}>{escape(text)}</p>"


def definition_list(items: Iterable[tuple[str, str]], css_class: str = "header") -> str:
    """A ``<dl>`` of (term, value) pairs: the page header."""
    body = "".join(f"<dt>{escape(term)}</dt><dd>{escape(value)}</dd>" for term, value in items)
    return f'<dl class="{escape(css_class)}">{body}</dl>'
