"""The model-neutral window analysis on synthetic trajectories with known answers."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from compare.analysis import measure_window
from compare.result import ModelRun, empty_t1_table


def _run(lb_x, time, v0, lb_t1_times=(), length_scale=1.0):
    traj = pd.DataFrame(
        {
            "time": time,
            "lb_x": lb_x,
            "lb_y": np.zeros_like(time),
            "mean_foam_vx": np.full_like(time, v0),
            "mean_foam_vy": np.zeros_like(time),
            "lb_sides": np.full(time.shape, 14),
            "t1_total": np.zeros(time.shape, int),
            "t1_lb": np.zeros(time.shape, int),
        }
    )
    events = empty_t1_table()
    if lb_t1_times:
        events = pd.DataFrame(
            {
                "time": list(lb_t1_times),
                "edge": 0,
                "bubble_a": 0,
                "bubble_b": 1,
                "bubble_c": 2,
                "bubble_d": 3,
                "involves_lb": True,
            }
        )
    units = {"length": "m", "time": "s", "velocity": "m/s"}
    return ModelRun("vertex", traj, events, v0, units, length_scale, steps=len(time))


def test_plug_flow_with_elastic_lag_is_not_migration():
    time = np.linspace(0, 100, 1001)
    v0 = 0.1
    # LB lags then saturates at 0.4 bubble sizes ahead: the paper's elastic delta, no T1.
    lb_x = v0 * time + 0.4 * (1 - np.exp(-time / 5))
    stats = measure_window(_run(lb_x, time, v0), transient=20)
    assert stats.lb_velocity == pytest.approx(v0, rel=1e-3)
    assert abs(stats.lb_relative_velocity) < 1e-3 * v0
    assert not stats.migrating


def test_migration_needs_displacement_and_recurring_lb_t1s():
    time = np.linspace(0, 100, 1001)
    v0 = 0.1
    lb_x = 1.3 * v0 * time  # 30 % faster than the flow
    moving = _run(lb_x, time, v0, lb_t1_times=(30, 50, 70, 90))
    stats = measure_window(moving, transient=20)
    assert stats.lb_relative_velocity == pytest.approx(0.3 * v0, rel=1e-9)
    assert stats.t1_lb_in_window == 4
    assert stats.migrating
    # The same motion with a single T1 is not "recurring".
    assert not measure_window(_run(lb_x, time, v0, lb_t1_times=(50,)), transient=20).migrating


def test_block_stderr_of_a_noisy_drift_matches_its_noise():
    """The block standard error is the spread of the velocity estimate, over many realisations.

    The LB does a random walk with drift 0.2 and unit steps over T = 3999 samples, so the window
    velocity has standard deviation 1/sqrt(T). With 8 blocks the block estimate s^2 of its
    variance is unbiased with a relative scatter sqrt(2/7) = 0.53 per realisation; over 1000
    realisations the mean of s^2 T is 1 within 0.017 (one sigma), so the tolerance 0.07 is four
    sigma, and a stderr off by 7 % (s^2 by 14 %: n - 1 blocks in place of n) fails. The
    velocity estimates themselves scatter by 1/sqrt(T) within 1/sqrt(2 * 1000) = 2.2 % (one
    sigma; tolerance 0.09) and, normalised by their stderr, are Student-t distributed with 7
    degrees of freedom: 64.9 % of them lie within one stderr of the drift (binomial sigma
    1.5 %; tolerance 0.06).
    """
    rng = np.random.default_rng(3)
    realisations = 1000
    time = np.arange(0.0, 4000.0)
    span = time[-1]
    velocities, stderrs = np.empty(realisations), np.empty(realisations)
    walks = np.cumsum(0.2 + rng.normal(0.0, 1.0, (realisations, time.size - 1)), axis=1)
    for k, walk in enumerate(walks):
        stats = measure_window(_run(np.concatenate([[0.0], walk]), time, 0.2), transient=0.0)
        velocities[k], stderrs[k] = stats.lb_velocity, stats.lb_velocity_stderr
    assert np.mean(stderrs**2) * span == pytest.approx(1.0, abs=0.07)
    assert np.std(velocities, ddof=1) * np.sqrt(span) == pytest.approx(1.0, abs=0.09)
    assert abs(np.mean(velocities) - 0.2) < 4 / np.sqrt(span * realisations)
    covered = np.mean(np.abs(velocities - 0.2) < stderrs)
    assert covered == pytest.approx(0.649, abs=0.06)


def test_too_short_window_is_an_error():
    time = np.linspace(0, 1, 5)
    with pytest.raises(ValueError, match="run.duration"):
        measure_window(_run(time, time, 1.0), transient=0.9)
