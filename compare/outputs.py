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

__all__ = ["atomic_directory", "write_json", "OutputExists"]


class OutputExists(FileExistsError):
    """The output folder exists and the user did not ask to replace it."""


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
    destination.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{destination.name}.", dir=destination.parent))
    try:
        yield work
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    old = None
    if destination.exists():
        old = destination.with_name(f".{destination.name}.old-{os.getpid()}")
        destination.rename(old)
    work.rename(destination)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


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
