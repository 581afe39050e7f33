"""Runs whose verdict is settled stop early (``run.stop_when_settled``, a speed key).

The verdict of a run (:func:`compare.analysis.measure_window`) is read over the window
[run.transient, end]: migrating when the LB gains more than ``MIGRATION_DISPLACEMENT`` = 0.5
small-bubble sizes d on the foam *and* takes part in at least ``MIGRATION_T1S`` = 2 net T1s.
At each check the adapter builds the run so far with the same code that builds the finished
run, and this module reads the same verdict over the window so far [transient, t]:

``window closed`` (exact)
    The vertex window ends before the LB comes within one LB radius of the driven line L
    (:mod:`compare.adapters.line_window`). Once that approach time is known, later samples
    cannot enter the window: the verdict is final, whatever it is.
``migrating`` (both modes)
    The LB has already gained ``MARGIN`` times the displacement and the net LB T1s the
    verdict needs (1 d and 4 T1s). The full window's verdict could only turn to plug if the
    LB then fell back by more than 0.5 d against the flow, or two of its T1s were undone.
    A migrating LB is the leading bubble of a moving chain of T1s; a plug LB's elastic lead
    (the paper's delta) is below 0.5 d, so falling back by more would take reverse T1s
    against the imposed flow. Measured error rate: docs/physics-findings.md, item 18.
``plug`` (mode ``both`` only)
    After half the window, no migration, and the displacement extrapolated to the end of the
    window at the upper bound of the LB's relative velocity (mean + ``PLUG_ERRORS`` block
    standard errors, or 0) stays below 0.5 d / ``MARGIN`` (0.25 d): the same margin of 2 as
    the migrating rule, the other way. This one can be wrong: a pinned LB that unpins late
    (the ensemble's jittered foams do), or a creeping Potts LB that speeds up (its velocity
    is not constant, the extrapolation assumes it is); its error rate is measured, not
    bounded (docs/physics-findings.md, item 18: without the margin, 2 of 13 plug stops of
    a quick Potts search were wrong).

A stopped run says so: ``stopped_early_at`` (model time), ``stopped_early_rule`` (which of the
above) in its summary; its LB velocity and stderr are over the shorter window, so the velocity
curve's runs never stop early (:func:`compare.experiments.velocity_curve`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .analysis import MIGRATION_DISPLACEMENT, MIGRATION_T1S, measure_window
from .result import ModelRun

__all__ = ["SettleRule", "prefix", "MODES", "MARGIN", "PLUG_ERRORS", "CHECKS"]

MODES = ("off", "migrating", "both")
# Twice what the verdict needs before a migrating run is called settled.
MARGIN = 2.0
# Upper bound of the LB's relative velocity for the plug rule, in block standard errors.
PLUG_ERRORS = 2.0
# The verdict is read about this many times per window, and not before MIN_WINDOW_FRACTION of
# it has passed. Each read builds the run so far: at 40 reads a `quick` Potts run whose rule
# never fires cost 14 % more CPU (0.99 against 0.87 s), a vertex run 5-10 %; 12 reads cut
# that by 3x and stop a settled run at most 1/12 of the window later.
CHECKS = 12
MIN_WINDOW_FRACTION = 0.25
PLUG_WINDOW_FRACTION = 0.5


@dataclass
class SettleRule:
    """When a run may stop: the mode, the window [transient, end] and the check spacing.

    Parameters
    ----------
    mode : {"migrating", "both"}
        "migrating": the exact window-closed rule and the migrating rule; "both": also plug.
    transient, end : float
        Start of the window and end of the full run [model time].
    margin, plug_errors : float
        :data:`MARGIN` and :data:`PLUG_ERRORS` (other values only to measure the rule).
    """

    mode: str
    transient: float
    end: float
    margin: float = MARGIN
    plug_errors: float = PLUG_ERRORS
    _next: float = 0.0

    def __post_init__(self) -> None:
        if self.mode not in MODES[1:]:
            raise ValueError(
                f"run.stop_when_settled = {self.mode!r} is not allowed: expected one of {MODES}"
            )
        span = self.end - self.transient
        self._step = span / CHECKS
        self._next = self.transient + MIN_WINDOW_FRACTION * span

    def due(self, time: float) -> bool:
        """Whether to read the verdict at ``time`` [model time] (then the next check is set)."""
        if time < self._next:
            return False
        self._next = time + self._step
        return True

    def settled(self, partial: ModelRun) -> str:
        """Which rule settles the run so far ("" when none does): "window closed", "migrating",
        "plug"."""
        from .api import validity

        if partial.summary_extra.get("lb_reaches_line_at") is not None:
            return "window closed"
        try:
            stats = measure_window(partial, self.transient)
        except ValueError:  # fewer than 3 samples in the window so far
            return ""
        if validity(partial, stats)[0]:
            return ""  # an invalid-looking window is left to the full run to judge
        size = partial.length_scale
        if (
            stats.lb_relative_displacement > self.margin * MIGRATION_DISPLACEMENT * size
            and stats.t1_lb_in_window >= self.margin * MIGRATION_T1S
        ):
            return "migrating"
        span = self.end - self.transient
        if self.mode == "both" and stats.end - self.transient >= PLUG_WINDOW_FRACTION * span:
            stderr = (
                stats.lb_velocity_stderr
                if stats.lb_velocity_stderr == stats.lb_velocity_stderr
                else 0.0
            )
            upper = max(stats.lb_relative_velocity + self.plug_errors * stderr, 0.0)
            reach = stats.lb_relative_displacement + upper * (self.end - stats.end)
            if not stats.migrating and reach < MIGRATION_DISPLACEMENT * size / self.margin:
                return "plug"
        return ""

    def describe(self, rule: str) -> str:
        """One line for the run's notes and summary."""
        return {
            "window closed": "the window already ends before the LB reaches the line L: the "
            "verdict is final",
            "migrating": f"the LB gained > {self.margin * MIGRATION_DISPLACEMENT:g} d on the foam "
            f"with >= {self.margin * MIGRATION_T1S:g} net LB T1s ({self.margin:g}x what migration "
            "needs)",
            "plug": f"after {PLUG_WINDOW_FRACTION:g} of the window, the displacement at the LB's "
            f"relative velocity + {self.plug_errors:g} stderr cannot reach "
            f"{MIGRATION_DISPLACEMENT / self.margin:g} d by its end ({self.margin:g}x short of "
            "what migration needs)",
        }[rule]


def prefix(model_run: ModelRun, cut: float) -> ModelRun:
    """A finished run cut at model time ``cut``: what the adapter builds at ``cut`` during it.

    The trajectory and T1 rows up to ``cut``; the line-approach time and the invalid markers
    only when they fall before it. Used to measure the rule on full runs
    (``benchmarks/early_stop_check.py``) and to test that a run stopped by the rule is the
    prefix of the full run.
    """
    traj = model_run.trajectory
    events = model_run.t1_events
    extra = dict(model_run.summary_extra)
    window_end = model_run.window_end
    reach = extra.get("lb_reaches_line_at")
    if reach is not None and reach > cut:
        extra["lb_reaches_line_at"] = None
        window_end = None
    for key in ("network_invalid_at", "lattice_invalid_at"):
        if extra.get(key) is not None and extra[key] > cut:
            extra[key] = None
            window_end = None
    if window_end is not None and window_end > cut:
        window_end = None
    return dataclasses.replace(
        model_run,
        trajectory=traj[traj["time"] <= cut].reset_index(drop=True),
        t1_events=events[events["time"] <= cut].reset_index(drop=True),
        window_end=window_end,
        summary_extra=extra,
    )
