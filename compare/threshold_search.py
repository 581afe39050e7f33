"""The threshold as a measurement: runs chosen where they shrink the interval of p(v0) = 1/2.

A search keeps every run (an ensemble member at some v0 that migrated or not), fits the
migration probability (:mod:`compare.probability`) and asks for the next velocities until the
95 % interval of the threshold is narrower than the requested precision or the run budget is
spent::

    result = measure_threshold(classify_many, (0.02, 0.08), precision=0.1, max_runs=60,
                               replicas=4, batch_levels=2)

How the next velocities are chosen. While no run migrates, the search steps up from the
largest v0 by factors of ``growth``; while every run migrates, it steps down, never below
``velocity_floor`` (see below). Then the profile
likelihood of the threshold, read as a posterior density exp(l_profile(ln v_th) - l_max), says
where the threshold can still be; the next ``batch_levels`` velocities are its quantiles at
(k + 1/2) / batch_levels. For separated runs (a step) the posterior is flat over the gap
between the highest plug and the lowest migrating run, so this is k-section of the gap; for a
smooth p(v0) it puts the runs around p = 1/2, where a Bernoulli trial carries the most
information about the location (Fisher information phi(z)^2 / [Phi(z) Phi(-z)], largest at
z = 0). Each velocity is run ``replicas`` times (seeds foam.seed + 0, 1, ...): p(v0) is then
read off directly at each level in the report.

The velocity floor. A model whose run length is fixed in flow lengths (the Potts model) pays
~1/v0 for a run, so a foam that migrates at every v0 (a fluidised Potts foam at T = 4,
docs/physics-findings.md item 27) would send the downward steps to ever slower runs. Levels
below ``velocity_floor`` are replaced by the floor itself; once the floor has been run and every
valid run still migrates, or once the fitted threshold lies below the floor, the search stops and
reports no threshold, with a reason that says so (:attr:`MeasuredThreshold.floor_reason`). The
posterior quantiles are clipped to the floor as well. A search that neither comes down to the
floor nor fits a threshold below it runs and reports exactly as without one.

Runs whose summary says ``verdict = "invalid"`` (a broken network, a flux not reached, a foam
that did not relax) or ``"failed"`` (a worker that died twice) are kept and shown but are no
evidence: they enter neither the fit nor the counts.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .probability import ProbitFit, fit_migration_probability
from .threshold import RunEvidence

__all__ = ["MeasuredThreshold", "measure_threshold", "is_valid", "is_pinned"]

Z_95 = 1.959963984540054


def is_valid(run: RunEvidence) -> bool:
    """A run counts as evidence unless its summary called it invalid or it failed."""
    return run.details.get("verdict", "") not in ("invalid", "failed")


def is_pinned(run: RunEvidence) -> bool:
    """A plug run whose LB is held elongated across the flow (pinned), not a small-v0 plug.

    Recognised from the LB's shape over the window: ``lb_elongation`` (long over short axis of
    its second moments) above 1.5 with the long axis within 45 degrees of the cross-flow
    direction, and no LB T1 in the window.
    """
    elongation = run.details.get("lb_elongation")
    cross = run.details.get("lb_across_flow")
    if run.migrating or elongation is None or cross is None:
        return False
    return bool(elongation > 1.5 and cross and not run.details.get("t1_lb_in_window"))


@dataclass(frozen=True)
class MeasuredThreshold:
    """A migration threshold measured from an ensemble of runs.

    Attributes
    ----------
    fit : ProbitFit
        The fitted p(v0) with the threshold's 95 % interval, its width and goodness of fit.
    runs : tuple of RunEvidence
        Every run, in the order asked (invalid ones included, see :func:`is_valid`).
    precision : float
        The requested relative half-width of the interval.
    converged : bool
        The interval reached the precision within the budget.
    first_bracket : tuple of float
        The velocities the search started from [velocity].
    velocity_floor : float
        The lowest v0 the search may ask for, 0 for none [velocity].
    floor_reason : str
        Non-empty when the floor decided the outcome: every valid run migrated down to the floor,
        or the fitted threshold lies below it. No threshold is then reported.
    """

    fit: ProbitFit
    runs: tuple[RunEvidence, ...]
    precision: float
    converged: bool
    first_bracket: tuple[float, float]
    velocity_floor: float = 0.0
    floor_reason: str = ""

    @property
    def floor_reached(self) -> bool:
        """True when the velocity floor stopped the search (see ``floor_reason``)."""
        return bool(self.floor_reason)

    @property
    def measured(self) -> bool:
        return self.fit.measured and not self.floor_reached

    @property
    def reason(self) -> str:
        """Why no threshold is reported (empty when it is)."""
        return self.floor_reason or self.fit.reason

    @property
    def v_threshold(self) -> float:
        """p = 1/2 when measured, else NaN [velocity]."""
        return self.fit.v_threshold if self.measured else math.nan

    @property
    def interval(self) -> tuple[float, float]:
        return self.fit.interval

    @property
    def relative_uncertainty(self) -> float:
        """sqrt(hi / lo) - 1 of the 95 % interval."""
        return self.fit.relative_half_width

    @property
    def log_sigma(self) -> float:
        """Standard error of ln v_th read off the 95 % interval (its half-width / 1.96)."""
        lo, hi = self.interval
        if not self.measured:
            return math.nan
        return math.log(hi / lo) / (2.0 * Z_95)

    @property
    def monotone(self) -> bool:
        """False when the runs reject a monotone probit (goodness-of-fit p < 0.05)."""
        return not (math.isfinite(self.fit.p_value) and self.fit.p_value < 0.05)

    @property
    def valid_runs(self) -> list[RunEvidence]:
        return [run for run in self.runs if is_valid(run)]

    @property
    def invalid_runs(self) -> int:
        return len(self.runs) - len(self.valid_runs)

    @property
    def pinned_runs(self) -> int:
        return sum(is_pinned(run) for run in self.valid_runs)

    @property
    def bracket(self) -> tuple[float, float]:
        """(lo, hi): the largest v0 where no run migrated below the smallest v0 where every run
        did; NaN where the runs give none. Shown beside the fitted interval."""
        levels = self.fit.levels
        all_moving = [lv["v0"] for lv in levels if lv["migrating"] == lv["runs"]]
        hi = min(all_moving) if all_moving else math.nan
        none_moving = [lv["v0"] for lv in levels if lv["migrating"] == 0 and not (lv["v0"] >= hi)]
        lo = max(none_moving) if none_moving else math.nan
        return lo, hi

    def probability_table(self) -> list[dict[str, Any]]:
        """One row per v0 level: runs, migrating, the fraction and the fitted p."""
        rows = []
        for level in self.fit.levels:
            fitted = self.fit.probability(np.array([level["v0"]]))[0]
            rows.append(
                {
                    **level,
                    "fraction": level["migrating"] / level["runs"],
                    "fitted_p": float(fitted) if math.isfinite(fitted) else None,
                }
            )
        return rows

    def to_dict(self) -> dict[str, Any]:
        """The content of ``threshold.json``: the fit, every run and the fitted curve."""
        lo, hi = self.bracket
        velocities = [run.v0 for run in self.valid_runs]
        curve_v = (
            np.geomspace(min(velocities) / 1.2, max(velocities) * 1.2, 60)
            if velocities
            else np.array([])
        )
        fitted = self.fit.probability(curve_v)
        return {
            "v_threshold": _number(self.v_threshold),
            "interval_95": [_number(self.interval[0]), _number(self.interval[1])],
            "relative_uncertainty": _number(self.relative_uncertainty),
            "measured": self.measured,
            "reason": self.reason,
            "converged": bool(self.converged),
            "precision": float(self.precision),
            "monotone": bool(self.monotone),
            "bracket": [_number(lo), _number(hi)],
            "first_bracket": [float(v) for v in self.first_bracket],
            "velocity_floor": float(self.velocity_floor),
            "floor_reached": self.floor_reached,
            "n_runs": len(self.runs),
            "invalid_runs": self.invalid_runs,
            "pinned_runs": self.pinned_runs,
            "fit": self.fit.to_dict(),
            "fitted_curve": {
                "v0": [float(v) for v in curve_v],
                "p": [_number(p) for p in fitted],
            },
            "runs": [run.to_dict() for run in self.runs],
        }


def _number(value: float) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def _next_levels(
    fit: ProbitFit, runs: list[RunEvidence], count: int, growth: float, floor: float = 0.0
) -> list[float]:
    """The next velocities: outward steps while one outcome is missing, else posterior
    quantiles of the threshold; none below ``floor`` (0: no floor)."""
    velocities = np.array([run.v0 for run in runs])
    outcomes = np.array([run.migrating for run in runs])
    steps = growth ** np.arange(1, count + 1)
    if not outcomes.any():
        return list(velocities.max() * steps)
    if outcomes.all():
        down = [float(v0) for v0 in velocities.min() / steps]
        if floor <= 0.0:
            return down
        # Levels at or below the floor become the floor, once: the batch ends there.
        out = [v0 for v0 in down if not _at_floor(v0, floor)]
        return out + [floor] if len(out) < len(down) else out
    centres, posterior = _posterior(velocities, outcomes)
    cumulative = np.cumsum(posterior)
    cumulative /= cumulative[-1]
    quantiles = (np.arange(count) + 0.5) / count
    chosen = np.exp(np.interp(quantiles, cumulative, centres))
    clipped = chosen < floor
    chosen = np.where(clipped, floor, chosen)
    # Never ask for a velocity already run to 0.2 % (it would not move the interval more than
    # a new level next to it), and never two equal ones in one batch.
    out: list[float] = []
    for v0, at_floor in zip(chosen, clipped, strict=True):
        candidates = np.concatenate([velocities, np.array(out)]) if out else velocities
        if np.min(np.abs(np.log(candidates / v0))) < 2e-3:
            v0 *= 1.01
        if at_floor and any(math.isclose(v0, v, rel_tol=1e-9) for v in out):
            continue  # quantiles clipped to the floor: one level there, not several
        out.append(float(v0))
    return out


def _at_floor(v0: float, floor: float) -> bool:
    """v0 at or below the floor (to rounding)."""
    return floor > 0.0 and v0 <= floor * (1.0 + 1e-9)


def _floor_reason(
    fit: ProbitFit, runs: list[RunEvidence], floor: float, first_low: float, final: bool
) -> str:
    """Why the floor decides the outcome, or "" while it does not.

    The search stops once a run at the floor has been made and either every valid run migrates
    or the fitted threshold lies below the floor (a probit through a few plug runs at the floor
    extrapolates there). In the ``final`` fit a threshold below the floor is not reported even
    when the budget ended before the floor was run: a velocity curve anchored on it would ask
    for the runs the floor is there to avoid.
    """
    if floor <= 0.0:
        return ""
    valid = [run for run in runs if is_valid(run)]
    floor_run = any(_at_floor(run.v0, floor) for run in runs)
    factor = first_low / floor
    where = (
        f"the floor v0 = {floor:.4g} (1/{factor:.3g} of the first bracket's lower end "
        f"{first_low:.4g})"
    )
    cost = (
        f"where a run costs more than {factor:.3g} times one at the bracket (for a model whose "
        "run length is fixed in flow lengths)"
    )
    if valid and all(run.migrating for run in valid):
        if not floor_run:
            return ""
        lowest = min(run.v0 for run in valid)
        invalid = "" if _at_floor(lowest, floor) else "; the runs at the floor were invalid"
        return (
            f"every run migrated (v0 from {lowest:.4g} to {max(r.v0 for r in valid):.4g}) down "
            f"to {where}{invalid}: a threshold, if any, lies below it, {cost}"
        )
    below = math.isfinite(fit.v_threshold) and fit.v_threshold < floor
    if below and (floor_run or final):
        extra = f"; {fit.reason}" if fit.reason else ""
        return (
            f"the fitted threshold v_th = {fit.v_threshold:.4g} lies below {where}, {cost}: "
            f"not measured{extra}"
        )
    return ""


def _posterior(velocities: np.ndarray, outcomes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """exp(l_profile(mu) - l_max) on the fit's grid of mu = ln v_th."""
    from .probability import _Grid, _levels, _log_likelihood

    unique, runs, hits = _levels(velocities, outcomes)
    log_v = np.log(unique)
    grid = _Grid(log_v)
    profile = _log_likelihood(grid.centres, grid.widths, log_v, runs, hits).max(axis=1)
    return grid.centres, np.exp(profile - profile.max())


def measure_threshold(
    classify_many: Callable[[list[float]], Sequence[RunEvidence]],
    first_bracket: tuple[float, float],
    *,
    precision: float,
    max_runs: int,
    replicas: int = 1,
    batch_levels: int = 2,
    growth: float = 2.0,
    seed: int = 0,
    velocity_floor: float = 0.0,
) -> MeasuredThreshold:
    """Measure p(v0) = 1/2 with a 95 % interval, choosing each batch of runs adaptively.

    Parameters
    ----------
    classify_many : callable
        ``classify_many([v0, ...]) -> [RunEvidence, ...]``: one piece of evidence per entry, in
        order; a velocity listed ``replicas`` times is asked for ``replicas`` ensemble members
        (the caller gives each its own seed).
    first_bracket : (float, float)
        First two velocities, 0 < lo < hi [velocity] (see
        :func:`compare.experiments.first_bracket`); they need not bracket the threshold.
    precision : float
        Stop when sqrt(hi / lo) - 1 of the 95 % interval is below this, > 0.
    max_runs : int
        Budget in runs (each level costs ``replicas``), >= 2 replicas.
    replicas : int
        Runs per velocity level, >= 1.
    batch_levels : int
        Velocity levels per round (the parallel width of the search), >= 1.
    growth : float
        Step factor while one outcome is missing, > 1.
    seed : int
        Seed of the goodness-of-fit bootstrap.
    velocity_floor : float
        The lowest v0 asked for [velocity], 0 <= floor < lo; 0: no floor. Downward steps stop
        there: once the floor has been run and every valid run migrates, or the fitted
        threshold lies below the floor, the search ends with no threshold and says why.

    Returns
    -------
    MeasuredThreshold

    Raises
    ------
    ValueError
        For a bracket that is not 0 < lo < hi, non-positive precision, budget or counts, or a
        velocity floor outside 0 <= floor < lo.
    """
    lo, hi = (float(first_bracket[0]), float(first_bracket[1]))
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
        raise ValueError(
            f"first bracket = {first_bracket!r} is not allowed: expected 0 < lo < hi, finite"
        )
    if not (math.isfinite(precision) and precision > 0.0):
        raise ValueError(f"precision = {precision!r} is not allowed: expected a number > 0")
    for name, value, least in (("replicas", replicas, 1), ("batch_levels", batch_levels, 1)):
        if int(value) != value or value < least:
            raise ValueError(f"{name} = {value!r} is not allowed: expected an integer >= {least}")
    if int(max_runs) != max_runs or max_runs < 2 * replicas:
        raise ValueError(
            f"max_runs = {max_runs!r} is not allowed: expected an integer >= 2 x replicas "
            f"= {2 * replicas}"
        )
    if not (math.isfinite(growth) and growth > 1.0):
        raise ValueError(f"growth = {growth!r} is not allowed: expected a number > 1")
    floor = float(velocity_floor)
    if not (math.isfinite(floor) and 0.0 <= floor < lo):
        raise ValueError(
            f"velocity_floor = {velocity_floor!r} is not allowed: expected 0 (no floor) or a "
            f"number with 0 < floor < the first bracket's lower end {lo!r}"
        )
    runs: list[RunEvidence] = []

    def run(velocities: list[float]) -> None:
        asked = [float(v0) for v0 in velocities for _ in range(replicas)]
        evidence = list(classify_many(asked))
        if len(evidence) != len(asked):
            raise ValueError(
                f"classify_many returned {len(evidence)} results for {len(asked)} velocities"
            )
        for want, got in zip(asked, evidence, strict=True):
            if not math.isclose(got.v0, want, rel_tol=1e-9):
                raise ValueError(f"classify returned v0 = {got.v0!r} when asked for {want!r}")
        runs.extend(evidence)

    run([lo, hi])
    while True:
        valid = [r for r in runs if is_valid(r)]
        fit = _fit(valid, bootstrap=0, seed=seed)
        done = fit.measured and fit.relative_half_width < precision
        levels = min(batch_levels, (max_runs - len(runs)) // replicas)
        if done or levels <= 0 or _floor_reason(fit, runs, floor, lo, final=False):
            break
        if not valid:  # every run so far invalid: no evidence to steer by
            break
        asked = _next_levels(fit, valid, levels, growth, floor)
        if not asked:
            break
        run(asked)
    final = _fit([r for r in runs if is_valid(r)], bootstrap=300, seed=seed)
    floor_reason = _floor_reason(final, runs, floor, lo, final=True)
    return MeasuredThreshold(
        fit=final,
        runs=tuple(runs),
        precision=float(precision),
        converged=bool(
            final.measured and not floor_reason and final.relative_half_width < precision
        ),
        first_bracket=(lo, hi),
        velocity_floor=floor,
        floor_reason=floor_reason,
    )


def _fit(runs: list[RunEvidence], bootstrap: int, seed: int) -> ProbitFit:
    if not runs:
        return ProbitFit.unmeasured("no valid run: every run was invalid (see each run's reason)")
    return fit_migration_probability(
        [r.v0 for r in runs], [r.migrating for r in runs], bootstrap=bootstrap, seed=seed
    )
