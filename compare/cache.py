"""A folder of finished runs, one JSON file per run, named by the run's content key.

A file is written to a temporary name in the same folder and then renamed with ``os.replace``,
which is atomic on POSIX and Windows: a reader (or a sweep restarted after a kill) sees either the
whole file or none. A file that cannot be parsed, or that does not hold what its name promises (the
same key, scene and model), is never trusted: it counts as missing and the run is recomputed.

A record that is already complete (it loads as this very run) is never replaced: the first
complete result of a run wins, so a sweep that computed the same run at the same time (or a
run that returned less) cannot overwrite it. The new file is linked into place with ``os.link``,
which fails rather than replace; only a corrupt or mismatched file is replaced.

Leftover ``.*.tmp`` files come from a process killed while writing; they are harmless and are not
removed automatically, because another sweep sharing the folder may be writing them right now.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Mapping
from enum import Enum
from pathlib import Path
from typing import Any

__all__ = ["RunCache", "CacheStatus", "json_ready"]

FORMAT = 1


class CacheStatus(Enum):
    """What :meth:`RunCache.load` found."""

    HIT = "hit"
    MISSING = "missing"
    CORRUPT = "corrupt"  # unreadable or not a cache record
    MISMATCH = "mismatch"  # a valid record, but for another scene or model


def _plain(value: Any) -> Any:
    """Convert numpy scalars/arrays and tuples to JSON types; non-finite floats become None."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist") and callable(value.tolist):  # numpy scalar or array
        return _plain(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def json_ready(value: Any) -> Any:
    """The value as it reads back from JSON, so a fresh result equals its cached copy exactly.

    Raises
    ------
    TypeError
        When the value holds something JSON cannot represent (an object, a DataFrame, ...).
    """
    return json.loads(json.dumps(_plain(value), allow_nan=False))


class RunCache:
    """One JSON file per finished run in ``folder`` (created when missing).

    Parameters
    ----------
    folder : str or Path
        Where the ``<key>.json`` files live.
    """

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.folder = Path(folder)
        if self.folder.exists() and not self.folder.is_dir():
            raise NotADirectoryError(
                f"cache_dir = {str(self.folder)!r} is not allowed: it exists and is not a folder"
            )
        self.folder.mkdir(parents=True, exist_ok=True)

    def path(self, key: str) -> Path:
        """The file holding run ``key``."""
        return self.folder / f"{key}.json"

    def load(
        self, key: str, scene: Mapping[str, Any], model: str
    ) -> tuple[dict[str, Any] | None, CacheStatus]:
        """The cached summary of run ``key`` if the file exists and describes this very run.

        Parameters
        ----------
        key : str
            The run's content key (file name without ``.json``).
        scene : dict
            The run's nested scene dict; the record must hold the same one.
        model : str
            The run's model; the record must name the same one.

        Returns
        -------
        summary : dict or None
            None unless the status is ``HIT``.
        status : CacheStatus
        """
        try:
            text = self.path(key).read_text()
        except FileNotFoundError:
            return None, CacheStatus.MISSING
        try:
            record = json.loads(text)
        except (json.JSONDecodeError, UnicodeDecodeError):
            return None, CacheStatus.CORRUPT
        if not isinstance(record, dict) or not isinstance(record.get("summary"), dict):
            return None, CacheStatus.CORRUPT
        same = (
            record.get("format") == FORMAT
            and record.get("key") == key
            and record.get("model") == model
            and record.get("scene") == json_ready(scene)
        )
        if not same:
            return None, CacheStatus.MISMATCH
        return record["summary"], CacheStatus.HIT

    def store(
        self, key: str, scene: Mapping[str, Any], model: str, summary: Mapping[str, Any]
    ) -> dict[str, Any]:
        """Write run ``key`` atomically, unless the folder already holds its complete record.

        Returns
        -------
        dict
            The summary the cache now holds for this run: ``summary``, or the record that was
            there first (which is kept).
        """
        record = {
            "format": FORMAT,
            "key": key,
            "model": model,
            "scene": json_ready(scene),
            "summary": json_ready(summary),
        }
        text = json.dumps(record, indent=1, allow_nan=False) + "\n"
        # Same folder so the rename never crosses file systems (which would not be atomic).
        handle, temporary = tempfile.mkstemp(dir=self.folder, prefix=f".{key[:16]}.", suffix=".tmp")
        try:
            with os.fdopen(handle, "w") as stream:
                stream.write(text)
                stream.flush()
                os.fsync(stream.fileno())
            while True:
                try:
                    os.link(temporary, self.path(key))  # never replaces an existing file
                    return record["summary"]
                except FileExistsError:
                    kept, status = self.load(key, scene, model)
                    if status is CacheStatus.HIT:
                        return kept
                    # A corrupt or mismatched file: replace it, then check nobody raced us.
                    self.path(key).unlink(missing_ok=True)
                except OSError:  # no hard links on this file system: check, then replace
                    kept, status = self.load(key, scene, model)
                    if status is CacheStatus.HIT:
                        return kept
                    os.replace(temporary, self.path(key))
                    return record["summary"]
        finally:
            Path(temporary).unlink(missing_ok=True)
