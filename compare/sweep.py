"""Many runs at once: a local process pool or a dask.distributed cluster, cached and resumable.

Every multi-run job (thresholds, velocity curves, LB size scans) goes through :func:`run_many`.
Each run is a :class:`RunSpec` (a resolved scene and a model). Its result, the JSON-ready summary
of :func:`compare.api.run`, is cached under :attr:`RunSpec.key`, a content hash of the resolved
scene, the model and the foamflow version, as soon as the run finishes. A sweep that is killed and
started again recomputes only the runs that had not finished; a repeated sweep computes nothing.

Backends
--------
``workers=1``
    In this process, one run after the other (tests, debugging, profiling).
``workers=N`` (default: ``os.cpu_count()``)
    A ``concurrent.futures.ProcessPoolExecutor`` with the ``spawn`` start method. ``fork`` would
    copy this process's threads (tqdm's monitor, numba's and LLVM's state, a dask client) into the
    children mid-flight, which can deadlock; ``spawn`` starts clean interpreters, which pay the
    imports once and then load numba's on-disk cache (kernels are ``cache=True``). A worker that
    dies (segfault, out of memory) breaks the whole pool; the runs then in flight are retried one
    at a time so that only the run that kills its worker again is reported as failed
    (:mod:`compare.worker_pool`). Each call starts its own pool, unless it runs inside
    :func:`kept_pool` (every ``foam`` command does): then the calls share one pool, whose
    workers keep their loaded kernels and in-memory relaxed states from batch to batch.
``scheduler="tcp://host:port"`` (or a ``distributed.Client`` or a cluster object)
    dask.distributed, an optional dependency (``pip install 'foamflow[sweep]'``); ``workers`` is
    then ignored, the cluster decides. Results come back to this process, which writes the cache,
    so workers need no shared file system.

Scenes travel to workers as plain dicts (``scene.to_dict()``) and are rebuilt there with
:func:`compare.scene.resolve`; the runner must be a picklable top-level function.

Examples
--------
>>> from compare.scene import load_scene
>>> specs = [RunSpec(load_scene("quick", [f"effects.flow.velocity={v}"]), "vertex")
...          for v in (0.01, 0.02, 0.04)]
>>> summaries = run_many(specs, workers=2, cache_dir="results/cache")  # doctest: +SKIP
>>> summaries.stats.computed, summaries.stats.cached  # doctest: +SKIP
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import os
import pickle
import time
import traceback
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from hashlib import sha256
from importlib import metadata
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from . import relaxed
from .cache import CacheStatus, RunCache, json_ready
from .scene import Scene, resolve
from .worker_pool import WORKER_DIED, kept_pool, pool_outcomes

__all__ = [
    "RunSpec",
    "run_many",
    "default_runner",
    "SweepResults",
    "SweepStats",
    "SweepError",
    "SweepConfigError",
    "RunFailure",
    "failed_summary",
    "CorruptCacheWarning",
    "default_cache_dir",
    "add_sweep_arguments",
    "kept_pool",
    "WORKER_DIED",
]

Runner = Callable[[dict[str, Any], str], dict[str, Any]]
# (spec, ("ok", summary, seconds)) or (spec, ("error", message, traceback_text))
Outcome = tuple[str, Any, Any]


def failed_summary(failure: RunFailure) -> dict[str, Any]:
    """The entry of a failed run in the results of ``run_many(..., on_failure="report")``.

    ``verdict`` is "failed" and ``migrating`` False, so a threshold search that skips runs
    whose verdict is not "plug" or "migrating" treats it as no evidence.
    """
    return {
        "model": failure.model,
        "scene_source": failure.scene_source,
        "key": failure.key,
        "failed": True,
        "verdict": "failed",
        "invalid_reason": f"the run failed: {failure.message}",
        "migrating": False,
        "error": failure.message,
    }


def _version() -> str:
    try:
        return metadata.version("foamflow")
    except metadata.PackageNotFoundError:  # running from a source tree
        return "0+unknown"


class SweepConfigError(ValueError):
    """A sweep asked for something impossible (bad ``workers``, dask missing, bad runner)."""


@dataclass(frozen=True)
class RunFailure:
    """One run that raised: which one, and what it said."""

    key: str
    model: str
    scene_source: str
    message: str
    traceback: str = ""

    def __str__(self) -> str:
        return f"run {self.key[:12]} ({self.model}, {self.scene_source}): {self.message}"


class SweepError(RuntimeError):
    """Some runs failed; every other run finished and is cached.

    Attributes
    ----------
    failures : list of RunFailure
    stats : SweepStats
    """

    def __init__(self, failures: list[RunFailure], stats: SweepStats) -> None:
        self.failures = failures
        self.stats = stats
        lines = "\n".join(f"  {failure}" for failure in failures)
        super().__init__(
            f"{len(failures)} of {stats.total} runs failed "
            f"({stats.computed} computed, {stats.cached} from the cache):\n{lines}"
        )


class CorruptCacheWarning(UserWarning):
    """A cache file could not be read; its run is recomputed and the file rewritten."""


@dataclass
class SweepStats:
    """What a sweep did. ``total`` counts distinct runs (duplicated specs run once).

    Attributes
    ----------
    total, computed, cached, failed : int
        Distinct runs; runs executed now; runs read from the cache; runs that raised.
    corrupt : list of str
        Cache files that were unreadable (or described another run) and were recomputed.
    run_seconds : float
        Wall-clock seconds spent inside the runner, summed over the computed runs (s).
    failures : list of RunFailure
        The runs that raised, or whose worker died twice (once, then alone on a retry).
    """

    total: int = 0
    computed: int = 0
    cached: int = 0
    failed: int = 0
    corrupt: list[str] = field(default_factory=list)
    run_seconds: float = 0.0
    failures: list[RunFailure] = field(default_factory=list)


class SweepResults(list):
    """The summaries in the order of the specs (a plain list), plus ``stats``: a SweepStats."""

    def __init__(self, summaries: Iterable[dict[str, Any]], stats: SweepStats) -> None:
        super().__init__(summaries)
        self.stats = stats


@dataclass(frozen=True)
class RunSpec:
    """One run to do: a resolved scene and the model to run on it.

    Attributes
    ----------
    scene : Scene
        Fully resolved (every default filled in), so equal content means an equal key.
    model : str
        ``"vertex"`` or ``"potts"`` for the default runner; a custom runner may accept others.
    """

    scene: Scene
    model: str

    def __post_init__(self) -> None:
        if not isinstance(self.scene, Scene):
            raise SweepConfigError(
                f"RunSpec scene = {self.scene!r} is not allowed: expected a resolved "
                "compare.scene.Scene (use load_scene or resolve)"
            )
        if not isinstance(self.model, str) or not self.model:
            raise SweepConfigError(
                f"RunSpec model = {self.model!r} is not allowed: expected a model name "
                "such as 'vertex' or 'potts'"
            )

    @cached_property
    def key(self) -> str:
        """SHA-256 of the scene's content hash, the model and the foamflow version (hex)."""
        text = f"{self.scene.content_hash()}\n{self.model}\nfoamflow {_version()}"
        return sha256(text.encode()).hexdigest()

    def __hash__(self) -> int:
        return hash(self.key)


def default_runner(scene: dict[str, Any], model: str) -> dict[str, Any]:
    """Rebuild the scene from its dict and run one model on it: ``compare.api.run(...).summary``.

    The summary's ``scene_source`` is ``"<dict>"``: the source name is not part of the run's
    content (two files with the same content share one cached result).
    """
    from .api import run

    return run(resolve(scene), model).summary


def _execute(runner: Runner, scene: dict[str, Any], model: str) -> Outcome:
    """Run in a worker; a raised exception becomes a value, so every failure reaches the parent."""
    start = time.perf_counter()
    try:
        summary = runner(scene, model)
        if not isinstance(summary, Mapping):
            raise TypeError(f"the runner returned {type(summary).__name__}, expected a dict")
        summary = json_ready(summary)
    except Exception as error:
        return "error", f"{type(error).__name__}: {error}", traceback.format_exc()
    return "ok", summary, time.perf_counter() - start


def _outcome(future: Any) -> Outcome:
    """The worker's outcome, or the error of a worker that died or could not be reached."""
    try:
        return future.result()
    except Exception as error:  # BrokenProcessPool, KilledWorker, unpicklable arguments, ...
        return "error", f"{type(error).__name__}: {error}", ""


def _in_process(todo: list[RunSpec], runner: Runner) -> Iterator[tuple[RunSpec, Outcome]]:
    for spec in todo:
        yield spec, _execute(runner, spec.scene.to_dict(), spec.model)


def _check_picklable(runner: Runner) -> None:
    try:
        pickle.dumps(runner)
    except Exception as error:
        raise SweepConfigError(
            f"runner = {runner!r} is not allowed with workers > 1: it must be a picklable "
            f"top-level function ({error})"
        ) from None


def _execute_in_folder(
    folder: str | None, runner: Runner, scene: dict[str, Any], model: str
) -> Outcome:
    """:func:`_execute` with the relaxed-state folder of this batch (a kept worker may have
    started in an earlier batch, under another folder)."""
    if folder is None:
        os.environ.pop(relaxed.FOLDER_ENV, None)
    else:
        os.environ[relaxed.FOLDER_ENV] = folder
    return _execute(runner, scene, model)


def _process_pool(
    todo: list[RunSpec], runner: Runner, workers: int
) -> Iterator[tuple[RunSpec, Outcome]]:
    folder = relaxed.cache_folder()
    folder_text = None if folder is None else str(folder)
    return pool_outcomes(
        todo,
        _execute_in_folder,
        lambda spec: (folder_text, runner, spec.scene.to_dict(), spec.model),
        workers,
    )


def _dask_client(distributed: Any, scheduler: Any) -> tuple[Any, bool]:
    """A client for ``scheduler`` and whether we own it (and must close it)."""
    if isinstance(scheduler, distributed.Client):
        return scheduler, False
    if isinstance(scheduler, str) or hasattr(scheduler, "scheduler_address"):  # address, cluster
        try:
            return distributed.Client(scheduler, set_as_default=False), True
        except OSError as error:  # includes the connection timeout
            raise SweepConfigError(
                f"--scheduler {scheduler!r}: could not reach a dask scheduler there ({error})"
            ) from None
    raise SweepConfigError(
        f"--scheduler {scheduler!r} is not allowed: expected an address such as "
        "'tcp://127.0.0.1:8786', a distributed.Client or a dask cluster"
    )


def _dask(todo: list[RunSpec], runner: Runner, scheduler: Any) -> Iterator[tuple[RunSpec, Outcome]]:
    try:
        import distributed
    except ImportError as error:
        raise SweepConfigError(
            f"--scheduler {scheduler!r} needs dask.distributed, which is not installed "
            f"({error}); install it with: pip install 'foamflow[sweep]', or drop --scheduler "
            "to use the local process pool"
        ) from None
    client, owned = _dask_client(distributed, scheduler)
    futures = []
    try:
        by_key = {}
        for spec in todo:
            # pure=False: a run that failed before must really run again when resubmitted.
            future = client.submit(_execute, runner, spec.scene.to_dict(), spec.model, pure=False)
            by_key[future.key] = spec
            futures.append(future)
        for future in distributed.as_completed(futures, loop=client.loop):
            yield by_key[future.key], _outcome(future)
    finally:
        pending = [future for future in futures if not future.done()]
        with contextlib.suppress(Exception):  # the connection may be what failed
            if pending:
                client.cancel(pending)
        if owned:
            client.close()


def _check_workers(workers: int | None) -> int:
    if workers is None:
        return os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SweepConfigError(
            f"--workers {workers!r} is not allowed: expected a whole number >= 1 "
            "(1 runs in this process; omit it for all cores)"
        )
    return workers


def run_many(
    specs: Iterable[RunSpec],
    workers: int | None = None,
    scheduler: Any = None,
    cache_dir: str | os.PathLike[str] | None = None,
    runner: Runner | None = None,
    progress: bool | None = None,
    on_failure: str = "raise",
) -> SweepResults:
    """Run every spec (in parallel), reusing cached results; summaries in the order of ``specs``.

    Parameters
    ----------
    specs : iterable of RunSpec
        The runs. Specs with the same key run once and share the result.
    workers : int, optional
        Processes of the local pool; None means ``os.cpu_count()``, 1 means in this process.
        Ignored when ``scheduler`` is given.
    scheduler : str or distributed.Client or cluster, optional
        Run on dask.distributed instead (address like ``"tcp://127.0.0.1:8786"``).
    cache_dir : str or Path, optional
        Folder of cached results (``<key>.json``). None: no cache, everything is computed.
    runner : callable, optional
        Top-level function ``(scene_dict, model) -> summary dict``; default :func:`default_runner`.
    progress : bool, optional
        Show a tqdm bar of runs done and left (cached runs count as done at once), the cached
        and failed counts and the v0 of the last finished run. None: only on a terminal.
    on_failure : {"raise", "report"}
        What a failed run does once every other run has finished (and been cached): raise a
        :class:`SweepError`, or stand in the results as :func:`failed_summary` (``verdict``
        "failed"), listed in ``stats.failures``. A run whose worker process dies is retried
        once, alone in a fresh pool; it fails only if it kills that worker too.

    Returns
    -------
    SweepResults
        A list of summary dicts (as they read back from JSON: NaN is None, tuples are lists), one
        per spec, with ``.stats`` (a :class:`SweepStats`). A run already complete in the cache
        is never overwritten (:meth:`RunCache.store`): its cached summary is the one returned.

    Raises
    ------
    SweepError
        With ``on_failure="raise"``, after every run has finished, when some of them failed.
    SweepConfigError
        For a bad ``workers``, ``scheduler`` or ``runner``, or dask not installed.
    """
    if on_failure not in ("raise", "report"):
        raise SweepConfigError(
            f"on_failure = {on_failure!r} is not allowed: expected 'raise' or 'report'"
        )
    specs = list(specs)
    for spec in specs:
        if not isinstance(spec, RunSpec):
            raise SweepConfigError(f"specs item {spec!r} is not allowed: expected a RunSpec")
    workers = _check_workers(workers)
    runner = default_runner if runner is None else runner
    if not callable(runner):
        raise SweepConfigError(f"runner = {runner!r} is not allowed: expected a function")
    cache = None if cache_dir is None else RunCache(cache_dir)
    unique: dict[str, RunSpec] = {}
    for spec in specs:
        unique.setdefault(spec.key, spec)
    stats = SweepStats(total=len(unique))
    done: dict[str, dict[str, Any]] = {}
    if cache is not None:
        for key, spec in unique.items():
            summary, status = cache.load(key, spec.scene.to_dict(), spec.model)
            if status is CacheStatus.HIT:
                done[key] = summary
            elif status in (CacheStatus.CORRUPT, CacheStatus.MISMATCH):
                stats.corrupt.append(str(cache.path(key)))
        stats.cached = len(done)
        if stats.corrupt:
            warnings.warn(
                f"{len(stats.corrupt)} cache file(s) unreadable or describing another run, "
                "recomputing them: " + ", ".join(Path(p).name for p in stats.corrupt),
                CorruptCacheWarning,
                stacklevel=2,
            )
    todo = [spec for key, spec in unique.items() if key not in done]
    # Runs of one foam share its relaxed state through a folder beside the run files
    # (compare.relaxed); spawned workers inherit the variable.
    with relaxed.folder_set(None if cache is None else cache.folder / "relaxed"):
        failures = _compute(todo, runner, workers, scheduler, cache, stats, done, progress)
    if failures and on_failure == "raise":
        raise SweepError(failures, stats)
    return SweepResults((copy.deepcopy(done[spec.key]) for spec in specs), stats)


def _compute(
    todo: list[RunSpec],
    runner: Runner,
    workers: int,
    scheduler: Any,
    cache: RunCache | None,
    stats: SweepStats,
    done: dict[str, dict[str, Any]],
    progress: bool | None,
) -> list[RunFailure]:
    """Run ``todo`` on the chosen backend, filling ``done`` and ``stats``; the failures."""
    failures: list[RunFailure] = []
    if not todo:
        outcomes: Iterator[tuple[RunSpec, Outcome]] = iter(())
    elif scheduler is not None:
        outcomes = _dask(todo, runner, scheduler)
    elif workers == 1 or len(todo) == 1:
        outcomes = _in_process(todo, runner)
    else:
        _check_picklable(runner)
        outcomes = _process_pool(todo, runner, workers)
    with tqdm(
        total=stats.total,
        initial=stats.cached,
        unit="run",
        desc="runs",
        disable=None if progress is None else not progress,
        # tqdm's default adds a rate printed as 5.2f (12345.67run/s): the ETA says enough.
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} "
        "[{elapsed}<{remaining}{postfix}]",
    ) as bar:
        for spec, (status, value, detail) in outcomes:
            if status == "ok":
                if cache is not None:
                    value = cache.store(spec.key, spec.scene.to_dict(), spec.model, value)
                done[spec.key] = value
                stats.computed += 1
                stats.run_seconds += detail
            else:
                failure = RunFailure(spec.key, spec.model, spec.scene.source, value, detail)
                failures.append(failure)
                stats.failures.append(failure)
                done[spec.key] = failed_summary(failure)
                stats.failed += 1
            v0 = spec.scene["effects.flow.velocity"] if spec.scene.has("effects.flow") else 0.0
            bar.set_postfix(cached=stats.cached, failed=stats.failed, v0=v0, refresh=False)
            bar.update(1)  # redraws with the postfix just set
    return failures


def default_cache_dir() -> Path:
    """``$FOAMFLOW_CACHE``, else ``$XDG_CACHE_HOME/foamflow/runs`` (``~/.cache/...``)."""
    if os.environ.get("FOAMFLOW_CACHE"):
        return Path(os.environ["FOAMFLOW_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "foamflow" / "runs"


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: expected a whole number >= 1")
    return value


def add_sweep_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--workers``, ``--scheduler``, ``--cache-dir`` and ``--no-cache`` to a CLI command.

    Pass them on as ``run_many(specs, workers=args.workers, scheduler=args.scheduler,
    cache_dir=None if args.no_cache else args.cache_dir)``.
    """
    parser.add_argument(
        "--workers", type=_positive_int, default=None, help="local processes (default: all cores)"
    )
    parser.add_argument(
        "--scheduler", default=None, help="dask.distributed scheduler address (tcp://host:port)"
    )
    parser.add_argument(
        "--cache-dir",
        type=Path,
        default=default_cache_dir(),
        help="folder of cached run results (default: %(default)s)",
    )
    parser.add_argument("--no-cache", action="store_true", help="compute every run again")
