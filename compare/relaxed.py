"""One relaxation per foam: the relaxed initial state, cached by what determines it.

Every run of a threshold search on one foam (same foam keys, LB and seed, any v0) starts from
the same relaxed network: the vertex relaxation uses linear friction and no flow, the Potts
annealing (``potts.relax_mcs``) runs without the drive, so neither depends on v0. Measured on
the `quick` vertex scene, the relaxation is 35 % of a run's CPU time.

The key is a SHA-256 of exactly the inputs of the relaxation (the network's arrays, the force
terms, friction, step rule, T1 settings and tolerances for the vertex model; the labels, the
undriven parameters, the random generator's state and the MCS for the Potts model; see
:func:`fingerprint`) and of the source code of the model package that relaxes, so a state is
reused only where the relaxation would have computed it bit for bit (``tests/compare/
test_relaxed.py`` runs both ways and compares every sample).

Two levels: a dictionary in this process (a sweep worker keeps its foams), and ``<key>.npz``
files in a folder, written to a temporary name and renamed into place (atomic), read back only
when the file holds its own key. :func:`compare.sweep.run_many` points the folder at
``relaxed/`` inside its run cache (the environment variable :data:`FOLDER_ENV`, which spawned
workers inherit); without a run cache only the dictionary is used. ``$FOAMFLOW_RELAXED_REUSE=0``
(:data:`REUSE_ENV`) turns both levels off, every run relaxing its own foam: the baseline
``benchmarks/bench_time_to_answer.py`` measures the lever against.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
import tempfile
import zipfile
from collections import OrderedDict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "fingerprint",
    "source_hash",
    "relaxed_state",
    "cache_folder",
    "FOLDER_ENV",
    "REUSE_ENV",
]

FOLDER_ENV = "FOAMFLOW_RELAXED_CACHE"
REUSE_ENV = "FOAMFLOW_RELAXED_REUSE"
FORMAT = 1
# States kept in memory per process: a default-scene vertex foam is ~60 kB, a Potts lattice of
# the default scene ~0.7 MB; a threshold search holds a few seeds per LB size.
MEMORY_STATES = 32

_MEMORY: OrderedDict[str, tuple[dict[str, np.ndarray], dict[str, Any]]] = OrderedDict()


def _feed(digest: Any, value: Any) -> None:
    """Add ``value`` to ``digest`` with its type, shape and every byte (no repr truncation)."""
    if isinstance(value, np.ndarray):
        array = np.ascontiguousarray(value)
        digest.update(f"ndarray {array.dtype.str} {array.shape}|".encode())
        digest.update(array.tobytes())
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        digest.update(f"dataclass {type(value).__module__}.{type(value).__qualname__}|".encode())
        for item in dataclasses.fields(value):
            digest.update(f"{item.name}=".encode())
            _feed(digest, getattr(value, item.name))
    elif isinstance(value, dict):
        digest.update(f"dict {len(value)}|".encode())
        for key in sorted(value, key=str):
            _feed(digest, str(key))
            _feed(digest, value[key])
    elif isinstance(value, (list, tuple)):
        digest.update(f"{type(value).__name__} {len(value)}|".encode())
        for item in value:
            _feed(digest, item)
    elif value is None or isinstance(value, (bool, int, float, str, np.generic)):
        # repr of a float is exact (shortest round-trip form).
        digest.update(f"{type(value).__name__} {value!r}|".encode())
    else:
        raise TypeError(f"cannot fingerprint a {type(value).__name__}: {value!r}")


def fingerprint(*parts: Any) -> str:
    """SHA-256 (hex) of ``parts``: arrays by dtype, shape and bytes, dataclasses field by field.

    Raises
    ------
    TypeError
        For an object it cannot hash exactly (it never falls back to ``repr``).
    """
    digest = hashlib.sha256(f"relaxed-state {FORMAT}|".encode())
    for part in parts:
        _feed(digest, part)
    return digest.hexdigest()


@cache
def source_hash(package: str) -> str:
    """SHA-256 of the ``.py`` files of an imported package (its relaxation code, hex)."""
    import importlib

    root = Path(importlib.import_module(package).__file__).parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def cache_folder() -> Path | None:
    """The folder of ``<key>.npz`` relaxed states (``$FOAMFLOW_RELAXED_CACHE``), or None."""
    folder = os.environ.get(FOLDER_ENV, "")
    return Path(folder) if folder else None


@contextmanager
def folder_set(folder: Path | None) -> Iterator[None]:
    """Point :data:`FOLDER_ENV` at ``folder`` (None: leave it) for the duration, then restore."""
    if folder is None:
        yield
        return
    before = os.environ.get(FOLDER_ENV)
    os.environ[FOLDER_ENV] = str(folder)
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(FOLDER_ENV, None)
        else:
            os.environ[FOLDER_ENV] = before


def _read(path: Path, key: str) -> tuple[dict[str, np.ndarray], dict[str, Any]] | None:
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):  # missing, truncated
        return None
    header = arrays.pop("__header__", None)
    if header is None:
        return None
    try:
        meta = json.loads(str(header))
    except json.JSONDecodeError:
        return None
    if meta.get("key") != key or meta.get("format") != FORMAT:
        return None
    return arrays, meta["info"]


def _write(folder: Path, key: str, arrays: dict[str, np.ndarray], info: dict[str, Any]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    header = json.dumps({"key": key, "format": FORMAT, "info": info})
    np.savez(buffer, __header__=np.array(header), **arrays)
    handle, temporary = tempfile.mkstemp(dir=folder, prefix=f".{key[:16]}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(buffer.getvalue())
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, folder / f"{key}.npz")  # same folder: atomic
    finally:
        Path(temporary).unlink(missing_ok=True)


def relaxed_state(
    key: str, relax: Callable[[], tuple[dict[str, np.ndarray], dict[str, Any]]]
) -> tuple[dict[str, np.ndarray], dict[str, Any], str]:
    """The relaxed state for ``key``: from memory, from the folder, or ``relax()`` (then kept).

    Parameters
    ----------
    key : str
        :func:`fingerprint` of every input of the relaxation.
    relax : callable
        ``relax() -> (arrays, info)``: the state as named arrays and a JSON-ready report.

    Returns
    -------
    arrays : dict of str -> ndarray
        Copies (the caller may change them in place).
    info : dict
    source : {"memory", "disk", "computed"}
        Where the state came from.
    """
    if os.environ.get(REUSE_ENV, "1") == "0":  # the no-levers baseline: relax every run
        arrays, info = relax()
        return arrays, dict(info), "computed"
    folder = cache_folder()
    source = "memory"
    found = _MEMORY.get(key)
    if found is None and folder is not None:
        found = _read(folder / f"{key}.npz", key)
        source = "disk"
    if found is None:
        found = relax()
        source = "computed"
        if folder is not None:
            try:
                _write(folder, key, *found)
            except OSError:  # a read-only or full disk costs only the reuse
                pass
    _MEMORY[key] = found
    _MEMORY.move_to_end(key)
    while len(_MEMORY) > MEMORY_STATES:
        _MEMORY.popitem(last=False)
    arrays, info = found
    return {name: array.copy() for name, array in arrays.items()}, dict(info), source


def clear_memory() -> None:
    """Forget the states kept in this process (tests)."""
    _MEMORY.clear()
