"""The second core's availability, measured in the same rounds as a two-thread benchmark.

A fixed serial numba loop (a dependent chain of square roots: latency-bound, no memory
traffic, not foldable) runs as two chunks on one and on two threads of numba's pool. The ratio
of the two times is what the machine allowed in that round: 2 when the second core is free,
1 when another tenant has it. ``bench_vertex_step.py`` and ``potts_limits.py`` time it beside
their one- and two-thread chunks and divide the speed-up by it.

Needs ``NUMBA_NUM_THREADS >= 2`` (numba's pool must hold a second thread).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numba
import numpy as np
from numba import njit, prange


@njit(cache=True)
def _spin(n, seed):
    x = seed
    for i in range(n):  # a dependent chain: latency-bound, no memory traffic, not foldable
        x = np.sqrt(x + 1.0 + i * 1e-12)
    return x


@njit(cache=True, parallel=True)
def spin_chunks(out, n):
    """Run the loop of ``n`` steps once per entry of ``out``, in parallel; results in ``out``."""
    for c in prange(out.shape[0]):
        out[c] = _spin(n, out[c])


def on_threads(threads: int, function: Callable, *args) -> float:
    """Seconds one call of ``function(*args)`` takes on ``threads`` threads of numba's pool.

    Parameters
    ----------
    threads : int
        Threads of numba's pool for the call (<= ``NUMBA_NUM_THREADS``).
    function : callable
        A numba function with parallel regions (other calls are timed too, on one core).
    *args
        Its arguments.

    Returns
    -------
    float
        Wall seconds [s]; the pool's previous thread count is restored.
    """
    previous = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        start = time.perf_counter()
        function(*args)
        return time.perf_counter() - start
    finally:
        numba.set_num_threads(previous)


def probe(threads: int, n: int = 2_000_000) -> float:
    """Seconds for two chunks of the fixed serial loop (about 40 ms each) on ``threads`` threads.

    Parameters
    ----------
    threads : int
        1 or 2: the two chunks one after the other, or one on each thread.
    n : int
        Steps of the loop per chunk.

    Returns
    -------
    float
        Wall seconds [s]. ``probe(1) / probe(2)`` is the second core's availability: 2 when it
        is free, 1 when it is taken.
    """
    return on_threads(threads, spin_chunks, np.ones(2), n)
