"""Checkpoints of one ``foam run``: written atomically during the run, read back by ``--resume``.

A checkpointed run works in ``<out>.partial/``, a visible folder beside its output folder:

- ``resume.json`` (written first): the resolved scene, its content hash, the model, the package
  version and the checkpoint interval, so ``foam run --resume <out>.partial`` needs nothing else;
- ``checkpoint.pkl``: the model's own checkpoint (arrays, counters, random-generator state) and
  what the adapter had gathered (Potts: the samples so far), replaced atomically (temporary file,
  fsync, rename) every ``--checkpoint-every`` scene time units, at the first sample after each
  multiple.

The checkpoint is a pickle: resume only folders you wrote. A resumed run rebuilds the foam and the
model from the scene (deterministic: the same relaxation), restores the checkpoint and continues;
its summary (wall times aside), trajectory and T1 events are those of the run that was not
interrupted, bit for bit. When the run completes, the results are written into the partial folder,
which is renamed to ``<out>``, and the checkpoint files are removed.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .outputs import OutputExists, make_folder, write_atomically
from .scene import SceneError

__all__ = [
    "Checkpointer",
    "CheckpointError",
    "RESUME_FILE",
    "CHECKPOINT_FILE",
    "PARTIAL_SUFFIX",
    "partial_folder",
    "read_resume",
    "resume_record",
    "checkpointed_directory",
]

RESUME_FILE = "resume.json"
CHECKPOINT_FILE = "checkpoint.pkl"
PARTIAL_SUFFIX = ".partial"
FORMAT = 1


class CheckpointError(SceneError):
    """A resume folder that cannot be continued here (another scene, model or version; damaged):
    bad input, exit status 2."""


def partial_folder(out: Path) -> Path:
    """The folder a checkpointed run works in: ``<out>.partial`` beside ``out``."""
    out = Path(out)
    return out.with_name(out.name + PARTIAL_SUFFIX)


def resume_record(scene: Any, model: str, version: str, every: float) -> dict[str, Any]:
    """What ``resume.json`` holds: enough to rebuild the run and to refuse another one."""
    return {
        "format": FORMAT,
        "model": model,
        "version": version,
        "checkpoint_every": every,
        "scene_source": scene.source,
        "scene_hash": scene.content_hash(),
        "scene": scene.to_dict(),
    }


def read_resume(folder: Path) -> dict[str, Any]:
    """``resume.json`` of a resume folder (``<out>.partial``, or ``<out>`` whose partial exists).

    Raises
    ------
    CheckpointError
        When the folder holds no ``resume.json`` or it cannot be read.
    """
    folder = Path(folder)
    if not (folder / RESUME_FILE).is_file() and partial_folder(folder).is_dir():
        folder = partial_folder(folder)
    path = folder / RESUME_FILE
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise CheckpointError(
            f"--resume {str(folder)!r} is not allowed: expected the folder of a run started with "
            f"--checkpoint-every, holding {RESUME_FILE} ({error})"
        ) from None
    missing = [k for k in ("format", "model", "version", "scene", "scene_hash") if k not in data]
    if missing or data["format"] != FORMAT:
        raise CheckpointError(f"--resume {str(path)!r}: not a foamflow resume file of format 1")
    data["folder"] = str(folder)
    return data


@dataclass
class Checkpointer:
    """Saves the model every ``every`` model-time units and restores a saved checkpoint.

    Parameters
    ----------
    folder : Path
        Where ``checkpoint.pkl`` is written.
    every : float
        Interval between checkpoints [model time: s for vertex, MCS for Potts], > 0.
    header : dict
        ``model``, ``version``, ``scene_hash``: stored with each checkpoint, checked on resume.
    """

    folder: Path
    every: float
    header: dict[str, Any]
    saved: int = 0
    _next: float = field(default=0.0, repr=False)
    _resumed: dict[str, Any] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if not (self.every > 0 and math.isfinite(self.every)):
            raise CheckpointError(
                f"a checkpoint interval of {self.every!r} (model time) is not allowed: expected a "
                "finite number > 0 (--checkpoint-every)"
            )
        self._next = self.every
        path = self.folder / CHECKPOINT_FILE
        if path.exists():
            try:
                data = pickle.loads(path.read_bytes())
            except Exception as error:  # a damaged file: say so, never continue from it
                raise CheckpointError(f"checkpoint {str(path)!r} cannot be read: {error}") from None
            for key, value in self.header.items():
                if data.get("header", {}).get(key) != value:
                    raise CheckpointError(
                        f"checkpoint {str(path)!r} is from another run: its {key} is "
                        f"{data.get('header', {}).get(key)!r}, this run's {value!r}"
                    )
            self._resumed = data
            self._next = (math.floor(data["time"] / self.every) + 1) * self.every

    def restore(self, model: Any) -> dict[str, Any] | None:
        """Restore the saved checkpoint into ``model`` (built from the same scene).

        Returns
        -------
        dict or None
            What the adapter stored beside the model's checkpoint, None for a fresh run.
        """
        if self._resumed is None:
            return None
        model.restore(self._resumed["model"])
        return self._resumed["adapter"]

    def after_sample(self, model: Any, time: float, adapter: dict[str, Any] | None = None) -> None:
        """Save ``model.checkpoint()`` if ``time`` [model time since the flow began] has reached
        the next multiple of ``every``; ``adapter`` holds what the adapter needs to go on."""
        if time < self._next:
            return
        data = {
            "header": dict(self.header),
            "time": float(time),
            "model": model.checkpoint(),
            "adapter": adapter or {},
        }
        write_atomically(self.folder / CHECKPOINT_FILE, pickle.dumps(data, protocol=5))
        self.saved += 1
        self._next = (math.floor(time / self.every) + 1) * self.every


@contextmanager
def checkpointed_directory(
    destination: Path,
    record: dict[str, Any],
    force: bool = False,
    resume: Path | None = None,
    discard_on: tuple[type[BaseException], ...] = (),
) -> Iterator[Path]:
    """Yield the partial folder of a checkpointed run; on success it becomes ``destination``.

    Parameters
    ----------
    destination : Path
        Final folder.
    record : dict
        :func:`resume_record` of the run, written to ``resume.json`` of a fresh partial folder.
    force : bool
        Replace an existing ``destination`` (once the new one is complete) and start afresh
        over an existing partial folder.
    resume : Path, optional
        The partial folder of the run being resumed.
    discard_on : tuple of exception types
        Errors that resuming would only repeat (a run that stopped): the partial folder is
        removed. On any other error (a kill, an interrupt, a full disk) it is kept to resume.

    Raises
    ------
    OutputExists
        When ``destination`` exists and ``force`` is false, when a fresh run would overwrite
        a killed run's checkpoints without ``force``, or when the folder cannot be created.
    """
    destination = Path(destination)
    if destination.exists() and not force:
        raise OutputExists(
            f"--out {str(destination)!r} already exists: choose another folder or pass --force"
        )
    partial = partial_folder(destination) if resume is None else Path(resume)
    created: list[Path] = []
    if resume is None:
        if partial.exists() and not force:
            raise OutputExists(
                f"{str(partial)!r} holds the checkpoints of an unfinished run: continue it with "
                f"`foam run --resume {partial}`, or pass --force to start again"
            )
        shutil.rmtree(partial, ignore_errors=True)
        created = make_folder(partial)
        write_atomically(partial / RESUME_FILE, (json.dumps(record, indent=2) + "\n").encode())
    try:
        yield partial
    except discard_on as error:
        if isinstance(error, CheckpointError):
            raise  # a checkpoint that cannot be continued here: keep the folder as it is
        shutil.rmtree(partial, ignore_errors=True)
        for folder in reversed(created[:-1]):
            _remove_if_empty(folder)
        raise
    old = None
    if destination.exists():
        old = destination.with_name(f".{destination.name}.old-{os.getpid()}")
        destination.rename(old)
    partial.rename(destination)
    for name in (CHECKPOINT_FILE, RESUME_FILE):
        (destination / name).unlink(missing_ok=True)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _remove_if_empty(folder: Path) -> None:
    try:
        folder.rmdir()
    except OSError:
        pass
