"""The local spawn pool of :func:`compare.sweep.run_many`, optionally kept across its calls.

A command runs many batches: a threshold search classifies a few velocities, fits, and asks for
the next few. A fresh pool per batch makes every worker import the models and load the numba
kernels from the disk cache again (about 0.7 CPU s per vertex worker) and forget the relaxed
states it holds in memory (:mod:`compare.relaxed`). Inside :func:`kept_pool` the batches share
one pool instead; outside it every batch has its own, as before.

Neither changes a result: a run is a function of its scene alone (a relaxed state reused from
memory is the one the relaxation computes, bit for bit), and the handling of a worker that dies
is the same. When a worker process dies every run then in flight fails with BrokenProcessPool;
those runs are retried one at a time, each alone in a fresh one-worker pool, and only a run
that kills that worker too is reported as failed. The broken pool is replaced for the runs that
were not started yet (and, in a kept pool, for the later batches).

Examples
--------
>>> from compare.sweep import run_many
>>> with kept_pool():  # doctest: +SKIP
...     first = run_many(specs_a, workers=2)
...     second = run_many(specs_b, workers=2)  # the same two worker processes
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import ALL_COMPLETED, FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import Any, TypeVar

__all__ = ["LocalPool", "kept_pool", "pool_outcomes", "interrupt_workers", "WORKER_DIED"]

WORKER_DIED = "the worker process died while running it (crash, out of memory, or killed)"

Item = TypeVar("Item")
# ("ok", summary, seconds) or ("error", message, traceback_text)
Outcome = tuple[str, Any, Any]


class LocalPool:
    """A ``spawn`` process pool of at most ``workers`` processes, started on first use.

    ``fork`` would copy this process's threads (tqdm's monitor, numba's and LLVM's state, a
    dask client) into the children mid-flight, which can deadlock; ``spawn`` starts clean
    interpreters. Processes start only as runs need them (Python >= 3.9 for spawn).

    Parameters
    ----------
    workers : int
        Most processes, and most runs in flight (>= 1).
    """

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._executor: ProcessPoolExecutor | None = None

    def executor(self) -> ProcessPoolExecutor:
        """The running pool, started now if there is none (or the last one was discarded)."""
        if self._executor is None:
            context = multiprocessing.get_context("spawn")
            self._executor = ProcessPoolExecutor(max_workers=self.workers, mp_context=context)
            _LIVE.add(self)
        return self._executor

    def discard(self) -> None:
        """Drop the queued runs, wait for the running ones and end the processes."""
        if self._executor is not None:
            executor, self._executor = self._executor, None
            executor.shutdown(wait=True, cancel_futures=True)
        _LIVE.discard(self)

    def process_ids(self) -> list[int]:
        """The worker processes now alive (none before the first run or after discard)."""
        # ProcessPoolExecutor has no public list of its processes before Python 3.14.
        processes = getattr(self._executor, "_processes", None) or {}
        return [pid for pid, process in list(processes.items()) if process.is_alive()]


_LIVE: set[LocalPool] = set()  # every pool with processes, for interrupt_workers


def interrupt_workers() -> None:
    """Send SIGINT to every worker of this process's pools, as a terminal's Ctrl-C does.

    For SIGTERM, which reaches this process only: a worker then stops its run like on Ctrl-C
    (its ``finally`` blocks remove its temporary files) instead of finishing it, or outliving
    this process when it is killed.
    """
    for pool in list(_LIVE):
        for pid in pool.process_ids():
            try:
                os.kill(pid, signal.SIGINT)
            except ProcessLookupError:  # it ended meanwhile
                pass


_KEPT: list[LocalPool] = []  # the pool of the outermost kept_pool() block, once started


@contextmanager
def kept_pool() -> Iterator[None]:
    """Let every local-pool batch inside the block share one pool, ended when the block ends.

    Nested blocks share the outer one's pool. A batch asking for another number of workers
    than the kept pool has replaces it. The workers keep the environment of the moment they
    started; :func:`compare.sweep.run_many` passes the relaxed-state folder with each run.
    """
    if _KEPT:
        yield
        return
    _KEPT.append(LocalPool(0))  # a placeholder: the first batch sets the size
    try:
        yield
    finally:
        _KEPT.pop().discard()  # on Ctrl-C too: queued runs are dropped, no process is left


def _pool_for(workers: int) -> tuple[LocalPool, bool]:
    """The pool a batch of ``workers`` uses, and whether the batch owns it (must end it)."""
    if not _KEPT:
        return LocalPool(workers), True
    if _KEPT[0].workers != workers:
        _KEPT[0].discard()
        _KEPT[0] = LocalPool(workers)
    return _KEPT[0], False


def _broke(future: Future) -> bool:
    return isinstance(future.exception(), BrokenProcessPool)


def _outcome(future: Future) -> Outcome:
    """The worker's outcome, or the error of a worker that could not be reached."""
    try:
        return future.result()
    except Exception as error:  # unpicklable arguments or result, ...
        return "error", f"{type(error).__name__}: {error}", ""


def _round(
    pool: LocalPool,
    items: list[Item],
    task: Callable[..., Outcome],
    arguments: Callable[[Item], tuple],
    suspects: list[Item],
    not_started: list[Item],
) -> Iterator[tuple[Item, Outcome]]:
    """Run ``items`` on ``pool`` with at most ``pool.workers`` runs in flight.

    When a worker process dies the pool is broken and every run in it fails with
    BrokenProcessPool, the innocent ones too. Keeping only ``workers`` runs in flight narrows the
    suspects to those, which are put in ``suspects``; runs never submitted go to ``not_started``.
    A broken pool, or one abandoned mid-round (Ctrl-C, the caller stopping), is discarded so
    that no later batch inherits its dead or busy workers.
    """
    executor = pool.executor()
    waiting = deque(items)
    in_flight: dict[Future, Item] = {}
    healthy = False
    try:
        while waiting or in_flight:
            broken = False
            try:
                while waiting and len(in_flight) < pool.workers:
                    future = executor.submit(task, *arguments(waiting[0]))
                    in_flight[future] = waiting.popleft()
            except BrokenProcessPool:  # a worker died since the last wait
                broken = True
            finished, _ = wait(in_flight, return_when=ALL_COMPLETED if broken else FIRST_COMPLETED)
            if not broken and any(_broke(future) for future in finished):
                broken = True
                finished, _ = wait(in_flight)  # the pool fails the other runs in flight at once
            for future in finished:
                item = in_flight.pop(future)
                if _broke(future):
                    suspects.append(item)
                else:
                    yield item, _outcome(future)
            if broken:
                not_started.extend(waiting)
                return
        healthy = True
    finally:
        if not healthy:
            pool.discard()


def pool_outcomes(
    items: list[Item],
    task: Callable[..., Outcome],
    arguments: Callable[[Item], tuple],
    workers: int,
) -> Iterator[tuple[Item, Outcome]]:
    """``(item, task(*arguments(item)))`` for every item, in the order they finish.

    Parameters
    ----------
    items : list
        The runs.
    task : callable
        A picklable top-level function, run in a worker; it returns an :data:`Outcome` and
        never raises (a raised exception becomes an ``"error"`` outcome in the worker).
    arguments : callable
        ``arguments(item)``: the arguments of ``task`` for one item (evaluated here).
    workers : int
        Most runs in flight. Inside :func:`kept_pool` the kept pool is used (and kept).

    Yields
    ------
    item, outcome
        A run whose worker died twice (in the batch's pool, then alone in a fresh one) has the
        outcome ``("error", "BrokenProcessPool: " + WORKER_DIED, "")``.
    """
    pool, owned = _pool_for(workers)
    try:
        queue = items
        while queue:
            suspects: list[Item] = []
            not_started: list[Item] = []
            yield from _round(pool, queue, task, arguments, suspects, not_started)
            for item in suspects:
                # Alone in its own pool, a run that kills its worker again is the culprit.
                alone, died = LocalPool(1), []
                try:
                    yield from _round(alone, [item], task, arguments, died, [])
                finally:
                    alone.discard()
                if died:
                    yield item, ("error", f"BrokenProcessPool: {WORKER_DIED}", "")
            queue = not_started
    finally:
        if owned:
            pool.discard()
