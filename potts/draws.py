"""The sweep's random numbers: a counter-based stream, one uniform per copy attempt.

``stream_uniform(key, counter)`` is SplitMix64 (Steele, Lea & Flood, OOPSLA 2014) evaluated at
state ``key + counter * GOLDEN``: the Weyl sequence of its state, scrambled by its finaliser, is a
generator that passes BigCrush, and here any member of the sequence is computed directly from its
number. That is what the sweep needs: it reads the draw of attempt ``i + 16`` at attempt ``i`` to
start loading what that attempt will touch (:func:`potts.visit.visit`), with no buffer of drawn
numbers to carry between calls or to save in a checkpoint.

The key of a call comes from the run's :class:`numpy.random.Generator` (one 64-bit integer per
call of :meth:`potts.sweep.Sweep.run`), so the run's seed still decides every number and a
checkpoint of the Generator's state resumes the stream exactly.

The arithmetic is on ``np.uint64`` throughout, which wraps modulo 2^64 in compiled code and as
NumPy scalars alike, so the plain-Python reference sweep draws the very same numbers (NumPy
warns on the wrapping multiply; the reference runs with that warning silenced).
"""

from __future__ import annotations

import numpy as np
from numba import njit

GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX_1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX_2 = np.uint64(0x94D049BB133111EB)
_SHIFT_30 = np.uint64(30)
_SHIFT_27 = np.uint64(27)
_SHIFT_31 = np.uint64(31)
_SHIFT_11 = np.uint64(11)
_TWO_TO_MINUS_53 = 1.0 / 9007199254740992.0


@njit(cache=True, inline="always")
def stream_uniform(key, counter):
    """Uniform number in [0, 1) on a 2^-53 grid: draw ``counter`` (>= 0) of stream ``key``.

    Parameters
    ----------
    key : np.uint64
        The stream.
    counter : int
        Index of the draw in the stream.
    """
    state = key + np.uint64(counter) * GOLDEN
    state = (state ^ (state >> _SHIFT_30)) * _MIX_1
    state = (state ^ (state >> _SHIFT_27)) * _MIX_2
    state = state ^ (state >> _SHIFT_31)
    return float(state >> _SHIFT_11) * _TWO_TO_MINUS_53


def stream_key(rng: np.random.Generator) -> np.uint64:
    """A fresh stream key drawn from ``rng`` (one 64-bit draw)."""
    return np.uint64(rng.integers(0, 2**64, dtype=np.uint64))
