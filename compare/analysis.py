"""Model-neutral measurements of a run: LB velocity over the window, its error, plug or migrating.

The same code classifies both models' runs, so the comparison is fair.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from .result import ModelRun

__all__ = ["WindowStats", "measure_window", "net_t1s", "MIGRATION_DISPLACEMENT", "MIGRATION_T1S"]

# A run migrates when, inside the measurement window, the LB gains at least this many small-bubble
# sizes on the foam AND takes part in at least MIGRATION_T1S T1s. Plug flow also shows an elastic
# lead of the LB (the paper's delta, up to ~0.5 bubble size in the prototype of physics-notes);
# it saturates during the transient, so inside the window a plug-flow LB gains almost nothing and
# has no T1. Recurring LB T1s are the paper's mark of migration; the displacement guards against
# a T1 that merely settles the LB's shape.
MIGRATION_DISPLACEMENT = 0.5
MIGRATION_T1S = 2
N_BLOCKS = 8


@dataclass(frozen=True)
class WindowStats:
    """What the measurement window of one run shows (model units).

    Attributes
    ----------
    start, end : float
        Window limits [time].
    lb_velocity : float
        Mean LB velocity along the flow: displacement / duration [length/time].
    lb_velocity_stderr : float
        Standard error from block averages over the window [length/time].
    lb_relative_velocity : float
        ``lb_velocity - v0``.
    mean_foam_velocity : float
        Mean small-bubble velocity along the flow over the window.
    lb_relative_displacement : float
        LB displacement relative to the flow over the window [length].
    t1_in_window, t1_lb_in_window : int
        Net T1 events (all, and involving the LB) inside the window: a T1 undone by a
        flip-back (the model's ``undoes`` column) and the flip-back itself are not counted.
    t1_in_window_raw, t1_lb_in_window_raw : int
        The same, counting every T1 (equal to the net counts when the model has no
        ``undoes`` column, as the Potts model).
    migrating : bool
        The LB keeps moving relative to the foam with recurring LB T1s.
    """

    start: float
    end: float
    lb_velocity: float
    lb_velocity_stderr: float
    lb_relative_velocity: float
    mean_foam_velocity: float
    lb_relative_displacement: float
    t1_in_window: int
    t1_lb_in_window: int
    migrating: bool
    t1_in_window_raw: int = 0
    t1_lb_in_window_raw: int = 0


def _block_velocities(time: np.ndarray, position: np.ndarray, n_blocks: int) -> np.ndarray:
    edges = np.linspace(time[0], time[-1], n_blocks + 1)
    index = np.searchsorted(time, edges)
    index[-1] = len(time) - 1
    index = np.unique(np.clip(index, 0, len(time) - 1))
    dt = np.diff(time[index])
    keep = dt > 0
    return (np.diff(position[index])[keep]) / dt[keep]


def measure_window(run: ModelRun, transient: float) -> WindowStats:
    """Measure the LB's motion between ``transient`` and the end of the window.

    Parameters
    ----------
    run : ModelRun
        A finished run of either model.
    transient : float
        Start of the measurement window [model time].

    Returns
    -------
    WindowStats
    """
    traj = run.trajectory
    end = run.window_end if run.window_end is not None else float(traj["time"].iloc[-1])
    inside = (traj["time"] >= transient) & (traj["time"] <= end)
    window = traj[inside]
    if len(window) < 3:
        raise ValueError(
            f"the measurement window [{transient}, {end}] holds {len(window)} samples; "
            "lengthen run.duration, shorten run.transient or raise run.samples"
        )
    time = window["time"].to_numpy(float)
    lb_x = window["lb_x"].to_numpy(float)
    span = time[-1] - time[0]
    lb_velocity = (lb_x[-1] - lb_x[0]) / span
    blocks = _block_velocities(time, lb_x, N_BLOCKS)
    stderr = float(np.std(blocks, ddof=1) / np.sqrt(len(blocks))) if len(blocks) > 1 else np.nan
    v0 = run.flow_velocity
    if "channel_width" in run.summary_extra:
        # An injection-driven channel compresses the foam, which then moves a few % slower than
        # the injected flux says: measure the LB against the foam it moves through.
        v0 = float(window["mean_foam_vx"].mean())
    relative_displacement = (lb_x[-1] - lb_x[0]) - v0 * span
    events = run.t1_events
    in_window = ((events["time"] >= time[0]) & (events["time"] <= time[-1])).to_numpy()
    involves_lb = events["involves_lb"].astype(bool).to_numpy()
    net = in_window & net_t1s(events)
    t1_lb = int((net & involves_lb).sum())
    migrating = bool(
        relative_displacement > MIGRATION_DISPLACEMENT * run.length_scale and t1_lb >= MIGRATION_T1S
    )
    return WindowStats(
        start=float(time[0]),
        end=float(time[-1]),
        lb_velocity=float(lb_velocity),
        lb_velocity_stderr=stderr,
        lb_relative_velocity=float(lb_velocity - v0),
        mean_foam_velocity=float(window["mean_foam_vx"].mean()),
        lb_relative_displacement=float(relative_displacement),
        t1_in_window=int(net.sum()),
        t1_lb_in_window=t1_lb,
        migrating=migrating,
        t1_in_window_raw=int(in_window.sum()),
        t1_lb_in_window_raw=int((in_window & involves_lb).sum()),
    )


def net_t1s(events: pd.DataFrame) -> np.ndarray:
    """Which rows of a T1 table are net topological changes, bool shape (N,).

    A row ``j`` with ``undoes = i >= 0`` is a flip-back of row ``i``; pairs cancel in time order
    (``j`` and ``i`` both drop out unless ``i`` was already cancelled by an earlier pair: a chain
    A, B, C of undos leaves C, one net change). Without an ``undoes`` column (the Potts model)
    every row counts.
    """
    net = np.ones(len(events), dtype=bool)
    if "undoes" not in events.columns:
        return net
    undoes = events["undoes"].to_numpy(dtype=np.int64)
    for j in np.flatnonzero(undoes >= 0):
        i = undoes[j]
        if not 0 <= i < j:
            raise ValueError(f"t1_events row {j} undoes row {i}: must be an earlier row")
        if net[i]:
            net[i] = net[j] = False
    return net
