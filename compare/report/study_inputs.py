"""Study folders for the report: recognise a ``foam study`` output by its JSON and read it back.

``foam compare SCENE --study DIR`` (repeatable) and the scene key ``compare.studies`` name
folders written by ``foam study box`` (``box_convergence.json``), ``foam study size``
(``size_scan.json`` and ``size_scan.png``), ``foam study matched`` (``matched.json`` and
``matched.png``) or ``foam study prefactor`` (``prefactor.json`` beside a CSV in the accuracy
format: model, knob, setting, observable, value, stderr, error, cpu_seconds). Every folder is
read before any run, so a path that is missing, or holds none of these (or several), stops
``foam compare`` with exit status 2 and nothing written.
"""

from __future__ import annotations

import base64
import csv
import json
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..outputs import ACCURACY_CSV_COLUMNS

__all__ = ["StudyInput", "StudyInputError", "load_study", "STUDY_FILES", "PREFACTOR_COLUMNS"]

# The JSON that names each kind of study, and the figure its command writes beside it.
STUDY_FILES = {
    "box": ("box_convergence.json", "box_convergence.png"),
    "size": ("size_scan.json", "size_scan.png"),
    "matched": ("matched.json", "matched.png"),
    "prefactor": ("prefactor.json", "prefactor.png"),
}
# What each JSON must hold for its section to be drawn (older outputs lacking one are refused).
REQUIRED = {
    "box": ("model", "command", "cpu_seconds", "rows"),
    "size": ("model", "command", "cpu_seconds", "rows", "fit", "reason"),
    "matched": ("command", "cpu_seconds", "rows", "agreements"),
    "prefactor": ("command", "cpu_seconds"),
}
PREFACTOR_COLUMNS = tuple(ACCURACY_CSV_COLUMNS)


PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
TEXT_CHUNKS = {b"tEXt", b"zTXt", b"iTXt"}


class StudyInputError(ValueError):
    """A ``--study`` folder (or ``compare.studies`` entry) that is not a study output."""


@dataclass(frozen=True)
class StudyInput:
    """One ``foam study`` output, read back.

    Attributes
    ----------
    path : Path
        The folder, as given.
    kind : {"box", "size", "matched", "prefactor"}
    summary : dict
        The study's JSON.
    figure : str or None
        Its figure as base64 PNG, None when the folder has none (a box study writes none:
        the section draws it from the JSON).
    rows : list of dict
        The prefactor study's CSV rows (strings, by column); empty for the other kinds.
    """

    path: Path
    kind: str
    summary: dict[str, Any]
    figure: str | None = None
    rows: list[dict[str, str]] = field(default_factory=list)


def without_text_chunks(png: bytes) -> bytes:
    """The PNG without its text chunks (matplotlib writes its web address into "Software").

    The report page must hold no network address, even inside an embedded image; the pixels
    and every other chunk are kept byte for byte. Bytes that are not a PNG are returned as is.
    """
    if not png.startswith(PNG_SIGNATURE):
        return png
    kept, offset = [PNG_SIGNATURE], len(PNG_SIGNATURE)
    while offset + 8 <= len(png):
        (length,) = struct.unpack(">I", png[offset : offset + 4])
        end = offset + 12 + length  # length, type, data, CRC
        if png[offset + 4 : offset + 8] not in TEXT_CHUNKS:
            kept.append(png[offset:end])
        offset = end
    return b"".join(kept)


def _read_csv(path: Path, origin: str) -> list[dict[str, str]]:
    candidates = [path / "prefactor.csv"] if (path / "prefactor.csv").is_file() else []
    candidates = candidates or sorted(path.glob("*.csv"))
    if len(candidates) != 1:
        found = ", ".join(c.name for c in candidates) or "none"
        raise StudyInputError(
            f"{origin} {str(path)!r} is not allowed: a prefactor study needs prefactor.csv "
            f"(or a single CSV) beside prefactor.json; found {found}"
        )
    with candidates[0].open(newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        missing = [c for c in PREFACTOR_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise StudyInputError(
                f"{origin} {str(candidates[0])!r} is not allowed: it lacks the column(s) "
                f"{', '.join(missing)} (expected {', '.join(PREFACTOR_COLUMNS)})"
            )
        return list(reader)


def load_study(path: Path | str, origin: str = "--study") -> StudyInput:
    """Read one study output folder.

    Parameters
    ----------
    path : Path or str
        The folder.
    origin : str
        How the user named it (``--study`` or ``compare.studies``), for the error message.

    Raises
    ------
    StudyInputError
        If ``path`` is not a folder, holds none (or more than one) of the study JSONs of
        :data:`STUDY_FILES`, or its JSON is unreadable or lacks what its section shows; the
        message names the path and what was expected.
    """
    path = Path(path)
    if not path.is_dir():
        raise StudyInputError(f"{origin} {str(path)!r} is not allowed: no such folder")
    kinds = [kind for kind, (name, _) in STUDY_FILES.items() if (path / name).is_file()]
    if len(kinds) != 1:
        expected = ", ".join(name for name, _ in STUDY_FILES.values())
        found = "none of them" if not kinds else "several: " + ", ".join(kinds)
        raise StudyInputError(
            f"{origin} {str(path)!r} is not allowed: a study folder holds one of {expected} "
            f"(the output of `foam study`); it holds {found}"
        )
    kind = kinds[0]
    source = path / STUDY_FILES[kind][0]
    try:
        summary = json.loads(source.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise StudyInputError(f"{origin} {str(source)!r} cannot be read: {error}") from None
    if not isinstance(summary, dict):
        raise StudyInputError(f"{origin} {str(source)!r} is not allowed: not a JSON object")
    missing = [key for key in REQUIRED[kind] if key not in summary]
    if missing:
        raise StudyInputError(
            f"{origin} {str(source)!r} is not allowed: it lacks {', '.join(missing)} (written "
            "by an older foam study?)"
        )
    png = path / STUDY_FILES[kind][1]
    figure = None
    if png.is_file():
        figure = base64.b64encode(without_text_chunks(png.read_bytes())).decode("ascii")
    rows = _read_csv(path, origin) if kind == "prefactor" else []
    return StudyInput(path=path, kind=kind, summary=summary, figure=figure, rows=rows)
