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
    rng = np.random.default_rng(3)
    time = np.arange(0.0, 4000.0)
    steps = 0.2 + rng.normal(0.0, 1.0, time.size - 1)
    lb_x = np.concatenate([[0.0], np.cumsum(steps)])
    stats = measure_window(_run(lb_x, time, 0.2), transient=0.0)
    # Velocity of a random walk with unit steps over T: stderr = 1/sqrt(T).
    assert stats.lb_velocity_stderr == pytest.approx(1 / np.sqrt(time[-1]), rel=0.6)
    assert abs(stats.lb_relative_velocity) < 4 / np.sqrt(time[-1])


def test_too_short_window_is_an_error():
    time = np.linspace(0, 1, 5)
    with pytest.raises(ValueError, match="run.duration"):
        measure_window(_run(time, time, 1.0), transient=0.9)
