"""The sweep's counter-based random stream (potts.draws): exact, uniform, uncorrelated."""

import numpy as np
from numba import njit
from scipy import stats

from potts.draws import stream_key, stream_uniform

MASK = 2**64 - 1


def splitmix64_uniform(key: int, counter: int) -> float:
    """SplitMix64 at state key + counter * golden, in Python integers: the published algorithm."""
    state = (key + counter * 0x9E3779B97F4A7C15) & MASK
    state = ((state ^ (state >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    state = ((state ^ (state >> 27)) * 0x94D049BB133111EB) & MASK
    state ^= state >> 31
    return (state >> 11) / 2**53


@njit(cache=True)
def _draws(key, start, count):
    out = np.empty(count)
    for i in range(count):
        out[i] = stream_uniform(key, start + i)
    return out


def test_compiled_and_plain_draws_are_the_published_splitmix64():
    key = stream_key(np.random.default_rng(5))
    counters = [0, 1, 2, 17, 2**31 + 3, 2**40 + 11]
    compiled = [_draws(key, c, 1)[0] for c in counters]
    with np.errstate(over="ignore"):
        plain = [stream_uniform.py_func(key, c) for c in counters]
    reference = [splitmix64_uniform(int(key), c) for c in counters]
    assert compiled == plain == reference


def test_draws_are_uniform_and_serially_uncorrelated():
    draws = _draws(stream_key(np.random.default_rng(1)), 0, 1_000_000)
    assert draws.min() >= 0.0 and draws.max() < 1.0
    # Kolmogorov-Smirnov against U(0, 1); a chi-square on 1000 bins; lag-1 and lag-16 (the
    # look-ahead distance) correlations within 4 standard errors (1e-3).
    assert stats.kstest(draws, "uniform").pvalue > 1e-3
    counts = np.bincount((draws * 1000).astype(int), minlength=1000)
    assert stats.chisquare(counts).pvalue > 1e-3
    for lag in (1, 16):
        assert abs(np.corrcoef(draws[:-lag], draws[lag:])[0, 1]) < 4e-3


def test_bit_fields_of_one_draw_are_independent():
    # The sweep splits a draw into target index (times B), source direction (next 3 bits) and
    # acceptance number (the rest): the three must be independent uniforms.
    draws = _draws(stream_key(np.random.default_rng(2)), 0, 400_000) * 1237  # B = 1237
    index = draws.astype(np.int64)
    fraction = (draws - index) * 8.0
    direction = fraction.astype(np.int64)
    acceptance = fraction - direction
    table = np.histogram2d(direction, acceptance, bins=(8, 10))[0]
    assert stats.chi2_contingency(table).pvalue > 1e-3
    table = np.histogram2d(index % 10, acceptance, bins=(10, 10))[0]
    assert stats.chi2_contingency(table).pvalue > 1e-3
    assert stats.kstest(acceptance, "uniform").pvalue > 1e-3


def test_keys_from_different_seeds_give_unrelated_streams():
    first = _draws(stream_key(np.random.default_rng(3)), 0, 100_000)
    second = _draws(stream_key(np.random.default_rng(4)), 0, 100_000)
    assert abs(np.corrcoef(first, second)[0, 1]) < 0.015
    assert stream_key(np.random.default_rng(3)) == stream_key(np.random.default_rng(3))
