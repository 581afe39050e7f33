"""Writing results atomically: a run's files appear all together or not at all.

Files are written into a hidden temporary folder beside the destination, which is renamed into
place at the end. An existing destination is never overwritten unless asked (``force``), and even
then it is only removed after the new results are complete.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

# The columns every accuracy-format CSV starts with (`foam accuracy`, `foam study prefactor`),
# and what the report's study reader requires of them.
ACCURACY_CSV_COLUMNS = [
    "model",
    "knob",
    "setting",
    "observable",
    "value",
    "stderr",
    "error",
    "cpu_seconds",
]

__all__ = ["atomic_directory", "write_json", "write_atomically", "make_folder", "OutputExists"]


class OutputExists(FileExistsError):
    """The output folder exists and the user did not ask to replace it, or it cannot be created
    (bad input either way: the command exits 2 before any work is done)."""


def make_folder(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; return those created, outermost first.

    Raises
    ------
    OutputExists
        When a folder cannot be created (a parent is a file, or not writable); nothing is left.
    """
    folder = Path(folder)
    missing = [p for p in (folder, *folder.parents) if not p.exists()][::-1]
    try:
        for path in missing:
            path.mkdir()
    except OSError as error:
        for path in reversed(missing):
            try:
                path.rmdir()
            except OSError:
                pass
        raise OutputExists(
            f"--out {str(folder)!r} cannot be written: {error.strerror or error} "
            f"({error.filename or folder})"
        ) from None
    return missing


def write_atomically(path: Path, payload: bytes) -> None:
    """Replace ``path`` by ``payload``: a kill at any moment leaves the old file or the new one."""
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(temporary, "wb") as handle:
        handle.write(payload)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temporary, path)


def _clean(value: Any) -> Any:
    """JSON cannot hold NaN or numpy scalars: convert them."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "item") and callable(value.item):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write ``data`` as indented JSON (NaN written as null)."""
    path.write_text(json.dumps(_clean(data), indent=2, sort_keys=False) + "\n")


@contextmanager
def atomic_directory(destination: Path, force: bool = False) -> Iterator[Path]:
    """Yield a temporary folder; on success it becomes ``destination``, on error it vanishes.

    Parameters
    ----------
    destination : Path
        Final folder.
    force : bool
        Replace an existing ``destination`` (only once the new one is complete).

    Raises
    ------
    OutputExists
        When ``destination`` exists and ``force`` is false (checked before any work is done).
    """
    destination = Path(destination)
    if destination.exists() and not force:
        raise OutputExists(
            f"--out {str(destination)!r} already exists: choose another folder or pass --force"
        )
    created = make_folder(destination.parent)
    try:
        work = Path(tempfile.mkdtemp(prefix=f".{destination.name}.", dir=destination.parent))
    except OSError as error:
        _remove_empty(created)
        raise OutputExists(
            f"--out {str(destination)!r} cannot be written: {error.strerror or error}"
        ) from None
    try:
        yield work
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        _remove_empty(created)
        raise
    old = None
    if destination.exists():
        old = destination.with_name(f".{destination.name}.old-{os.getpid()}")
        destination.rename(old)
    work.rename(destination)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _remove_empty(folders: list[Path]) -> None:
    """Remove the folders this command created (innermost first), if still empty."""
    for folder in reversed(folders):
        try:
            folder.rmdir()
        except OSError:
            pass


def write_figure(path: Path, draw: Callable[[Any], None], title: str) -> None:
    """Draw with ``draw(ax)`` on a fresh figure and save it as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 6), dpi=110)
    draw(ax)
    ax.set_title(title)
    ax.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
