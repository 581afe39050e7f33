"""The migration probability p(v0) and the threshold where it crosses 1/2.

Near the threshold a run migrates or not by chance: the Potts model through its thermal noise,
the vertex model through the foam it starts from (which T1s the LB's inflation took, the jitter
of the vertices, docs/physics-findings.md items 2 and 12). The threshold is therefore a
measured quantity: every run is a Bernoulli trial of a probability that rises with v0, modelled
as a probit in log v0,

    p(v0) = Phi( ln(v0 / v_th) / s ),

with Phi the standard normal distribution. ``v_th`` is where p = 1/2, ``s`` the width of the
transition in ln v0 (p goes from 0.16 to 0.84 over a factor exp(2 s)). Both are fitted by
maximum likelihood; the 95 % interval of v_th is the profile-likelihood interval
(2 [l_max - l_profile(v_th)] <= 3.84, Wilks), which stays correct when the runs are separated
(all plug below, all migrating above: then s -> 0 and the interval is the gap between the runs,
widened where few runs at its ends leave a wider transition possible). The goodness of fit is
the deviance against the saturated model (one free probability per v0), its p-value from a
parametric bootstrap under the fitted probit (the deviance of a few binary trials is not
chi-square distributed).
Where that p-value is below 0.05 the runs reject a monotone probit (for instance migration at
some v0 and plug flow at a higher one beyond what the fitted width allows) and no threshold is
reported.

Everything here works on numbers only: velocities and outcomes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import log_ndtr, ndtr

__all__ = [
    "ProbitFit",
    "fit_migration_probability",
    "CHI2_95_ONE_DOF",
    "WIDTH_FLOOR",
]

# 95 % quantile of chi-square with one degree of freedom: the profile-likelihood cut (Wilks).
CHI2_95_ONE_DOF = 3.841458820694124
# Smallest transition width s in ln v0 the fit resolves: 0.1 % of v0, far below the spacing of
# any run a search makes, so a separated data set is fitted as a step.
WIDTH_FLOOR = 1.0e-3
WIDTH_CEILING = 3.0
GOODNESS_LEVEL = 0.05
BOOTSTRAP_SAMPLES = 300
_GRID_CENTRES = 601
_GRID_WIDTHS = 61


@dataclass(frozen=True)
class ProbitFit:
    """A probit in ln v0 fitted to runs that migrated or not.

    Attributes
    ----------
    v_threshold : float
        Maximum-likelihood v0 at p = 1/2 [velocity]; NaN when not measured.
    interval : tuple of float
        95 % profile-likelihood interval of ``v_threshold`` [velocity]; an end that the runs do
        not bound is NaN.
    log_width : float
        Maximum-likelihood width s of the transition in ln v0 (``WIDTH_FLOOR`` for separated
        runs).
    log_width_upper : float
        Upper end of the 95 % profile interval of s: the transition is at most this wide.
    deviance : float
        2 (l_saturated - l_fit).
    dof : int
        Degrees of freedom of the deviance: distinct v0 levels minus 2.
    p_value : float
        Parametric-bootstrap p-value of the deviance (1 when the fit is exact).
    separated : bool
        All plug runs lie below all migrating runs.
    n_runs, n_migrating : int
    levels : list of dict
        One per distinct v0: ``v0``, ``runs``, ``migrating``.
    reason : str
        Empty when the threshold is measured, else why it is not.
    """

    v_threshold: float
    interval: tuple[float, float]
    log_width: float
    log_width_upper: float
    deviance: float
    dof: int
    p_value: float
    separated: bool
    n_runs: int
    n_migrating: int
    levels: list[dict[str, Any]] = field(default_factory=list)
    reason: str = ""

    @classmethod
    def unmeasured(
        cls,
        reason: str,
        n_runs: int = 0,
        n_migrating: int = 0,
        levels: list[dict[str, Any]] | None = None,
        dof: int = 0,
    ) -> ProbitFit:
        """No fit: every number NaN, and the reason."""
        nan = math.nan
        return cls(
            nan,
            (nan, nan),
            nan,
            nan,
            nan,
            dof,
            nan,
            True,
            n_runs,
            n_migrating,
            levels or [],
            reason,
        )

    @property
    def measured(self) -> bool:
        """A threshold with a bounded interval from runs the probit does not reject."""
        return not self.reason

    @property
    def relative_half_width(self) -> float:
        """sqrt(hi / lo) - 1: the threshold is within a factor (1 + this) of the interval's
        geometric centre; NaN for an open interval."""
        lo, hi = self.interval
        if not (math.isfinite(lo) and math.isfinite(hi)):
            return math.nan
        return math.sqrt(hi / lo) - 1.0

    @property
    def width_ratio(self) -> float:
        """v0 at p = 0.84 over v0 at p = 0.16: exp(2 s)."""
        return math.exp(2.0 * self.log_width)

    def probability(self, v0: ArrayLike) -> NDArray:
        """The fitted p(v0) (NaN everywhere when no threshold was fitted)."""
        v0 = np.asarray(v0, dtype=float)
        if not math.isfinite(self.v_threshold):
            return np.full(v0.shape, np.nan)
        return ndtr(np.log(v0 / self.v_threshold) / self.log_width)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (NaN becomes None)."""

        def number(value: float) -> float | None:
            return float(value) if math.isfinite(value) else None

        return {
            "v_threshold": number(self.v_threshold),
            "interval_95": [number(self.interval[0]), number(self.interval[1])],
            "relative_half_width": number(self.relative_half_width),
            "log_width": number(self.log_width),
            "log_width_upper_95": number(self.log_width_upper),
            "width_ratio_16_84": number(self.width_ratio),
            "deviance": number(self.deviance),
            "dof": int(self.dof),
            "goodness_p_value": number(self.p_value),
            "separated": bool(self.separated),
            "n_runs": int(self.n_runs),
            "n_migrating": int(self.n_migrating),
            "levels": self.levels,
            "measured": self.measured,
            "reason": self.reason,
        }


def _levels(velocities: NDArray, migrating: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Distinct v0 (sorted), runs and migrating runs at each."""
    unique, inverse = np.unique(velocities, return_inverse=True)
    runs = np.bincount(inverse, minlength=unique.size).astype(float)
    hits = np.bincount(inverse, weights=migrating.astype(float), minlength=unique.size)
    return unique, runs, hits


def _log_likelihood(
    centres: NDArray, widths: NDArray, log_v: NDArray, runs: NDArray, hits: NDArray
) -> NDArray:
    """l(mu, s) on the outer grid of centres mu = ln v_th and widths s: shape (mu, s)."""
    z = (log_v[None, None, :] - centres[:, None, None]) / widths[None, :, None]
    return np.sum(hits * log_ndtr(z) + (runs - hits) * log_ndtr(-z), axis=-1)


def _saturated(runs: NDArray, hits: NDArray) -> float:
    with np.errstate(divide="ignore", invalid="ignore"):
        fraction = hits / runs
        terms = hits * np.log(fraction) + (runs - hits) * np.log1p(-fraction)
    return float(np.sum(np.nan_to_num(terms, nan=0.0)))


class _Grid:
    """The (mu, s) grid every fit of one data set is evaluated on."""

    def __init__(self, log_v: NDArray):
        # A wide margin, so that an interval end at the grid's edge means the runs do not bound
        # it (not that the grid was too narrow).
        span = float(log_v.max() - log_v.min())
        margin = max(span, 1.0)
        self.centres = np.linspace(log_v.min() - margin, log_v.max() + margin, _GRID_CENTRES)
        self.widths = np.geomspace(WIDTH_FLOOR, WIDTH_CEILING, _GRID_WIDTHS)

    def best(self, log_v: NDArray, runs: NDArray, hits: NDArray) -> tuple[float, int, int, NDArray]:
        table = _log_likelihood(self.centres, self.widths, log_v, runs, hits)
        i, j = np.unravel_index(int(np.argmax(table)), table.shape)
        return float(table[i, j]), int(i), int(j), table

    def refined(self, log_v: NDArray, runs: NDArray, hits: NDArray) -> _Grid:
        """A grid of as many centres over the region the 95 % interval can reach.

        The first grid spans the runs with a wide margin, so over a decade of v0 its step is
        about 2 %; the interval's ends need a finer one. The region kept is where
        2 (l_max - l_profile) <= 3.84 + 4, widened by one coarse step each side; an end at the
        first grid's edge stays there (an open end stays open).
        """
        best, _, _, table = self.best(log_v, runs, hits)
        inside = np.flatnonzero(2.0 * (best - table.max(axis=1)) <= CHI2_95_ONE_DOF + 4.0)
        lo = max(int(inside[0]) - 1, 0)
        hi = min(int(inside[-1]) + 1, self.centres.size - 1)
        fine = _Grid.__new__(_Grid)
        fine.centres = np.linspace(self.centres[lo], self.centres[hi], _GRID_CENTRES)
        fine.widths = self.widths
        fine.open_low = lo == 0
        fine.open_high = hi == self.centres.size - 1
        return fine


def _separated(log_v: NDArray, runs: NDArray, hits: NDArray) -> bool:
    plug = log_v[hits < runs]
    moving = log_v[hits > 0]
    return plug.size == 0 or moving.size == 0 or plug.max() < moving.min()


def _interval(
    centres: NDArray, profile: NDArray, best: float, open_low: bool, open_high: bool
) -> tuple[float, float]:
    inside = np.flatnonzero(2.0 * (best - profile) <= CHI2_95_ONE_DOF)
    lo_index, hi_index = int(inside[0]), int(inside[-1])
    # Each end is the first grid point outside the region, so the interval holds every centre
    # the runs allow (for a step, the whole gap between two levels), to one grid step.
    lo = math.exp(centres[max(lo_index - 1, 0)]) if lo_index > 0 or not open_low else math.nan
    last = centres.size - 1
    hi = (
        math.exp(centres[min(hi_index + 1, last)]) if hi_index < last or not open_high else math.nan
    )
    return lo, hi


def fit_migration_probability(
    velocities: Sequence[float] | ArrayLike,
    migrating: Sequence[bool] | ArrayLike,
    *,
    bootstrap: int = BOOTSTRAP_SAMPLES,
    seed: int = 0,
) -> ProbitFit:
    """Fit p(v0) = Phi(ln(v0 / v_th) / s) to runs by maximum likelihood.

    Parameters
    ----------
    velocities : array_like, shape (n,)
        v0 of each run [velocity], > 0 and finite.
    migrating : array_like of bool, shape (n,)
        Whether each run migrated.
    bootstrap : int
        Parametric-bootstrap samples of the goodness-of-fit test (0: no test, p-value NaN).
    seed : int
        Seed of the bootstrap draws (the test is reproducible).

    Returns
    -------
    ProbitFit
        ``reason`` is non-empty when no threshold is reported: no plug run or no migrating run,
        an interval the runs do not bound, or runs that reject the probit.

    Raises
    ------
    ValueError
        For empty or mismatched inputs, or velocities that are not finite and > 0.
    """
    v0 = np.asarray(velocities, dtype=float).ravel()
    outcome = np.asarray(migrating, dtype=bool).ravel()
    if v0.size == 0 or v0.size != outcome.size:
        raise ValueError(
            f"velocities ({v0.size}) and migrating ({outcome.size}) must be non-empty and match"
        )
    if not np.all(np.isfinite(v0) & (v0 > 0)):
        raise ValueError(f"velocities = {v0.tolist()!r} are not allowed: expected finite v0 > 0")
    unique, runs, hits = _levels(v0, outcome)
    levels = [
        {"v0": float(v), "runs": int(n), "migrating": int(k)}
        for v, n, k in zip(unique, runs, hits, strict=True)
    ]
    log_v = np.log(unique)
    common = {
        "n_runs": int(v0.size),
        "n_migrating": int(outcome.sum()),
        "levels": levels,
        "dof": max(int(unique.size) - 2, 0),
    }
    if hits.sum() == 0 or hits.sum() == runs.sum():
        which = "no run migrated" if hits.sum() == 0 else "every run migrated"
        return ProbitFit.unmeasured(
            f"{which} (v0 from {unique[0]:.4g} to {unique[-1]:.4g}): no transition seen", **common
        )
    grid = _Grid(log_v)
    fine = grid.refined(log_v, runs, hits)
    best, i, j, table = fine.best(log_v, runs, hits)
    deviance = max(2.0 * (_saturated(runs, hits) - best), 0.0)
    profile_centre = table.max(axis=1)
    profile_width = table.max(axis=0)
    interval = _interval(fine.centres, profile_centre, best, fine.open_low, fine.open_high)
    width_inside = np.flatnonzero(2.0 * (best - profile_width) <= CHI2_95_ONE_DOF)
    width_upper = float(fine.widths[width_inside[-1]])
    p_value = _bootstrap_p_value(
        grid, log_v, runs, fine.centres[i], fine.widths[j], deviance, bootstrap, seed, hits
    )
    reason = ""
    if not (math.isfinite(interval[0]) and math.isfinite(interval[1])):
        reason = (
            "the runs do not bound the threshold's 95 % interval "
            f"(lower end {'open' if not math.isfinite(interval[0]) else f'{interval[0]:.4g}'}, "
            f"upper end {'open' if not math.isfinite(interval[1]) else f'{interval[1]:.4g}'})"
        )
    if math.isfinite(p_value) and p_value < GOODNESS_LEVEL:
        reason = (
            f"the runs reject a monotone p(v0): deviance {deviance:.3g} on {common['dof']} "
            f"dof, bootstrap p = {p_value:.3g} < {GOODNESS_LEVEL}"
        )
    return ProbitFit(
        v_threshold=math.exp(fine.centres[i]),
        interval=interval,
        log_width=float(fine.widths[j]),
        log_width_upper=width_upper,
        deviance=deviance,
        p_value=p_value,
        separated=bool(_separated(log_v, runs, hits)),
        reason=reason,
        **common,
    )


def _bootstrap_p_value(
    grid: _Grid,
    log_v: NDArray,
    runs: NDArray,
    centre: float,
    width: float,
    deviance: float,
    samples: int,
    seed: int,
    observed_hits: NDArray,
) -> float:
    """Fraction of data sets drawn from the fitted probit whose deviance is at least ours."""
    if samples <= 0:
        return math.nan
    if deviance <= 1e-9:
        return 1.0
    rng = np.random.default_rng([seed, 0x70B1])
    # Both sides of the comparison on the same (coarse) grid, so its resolution cancels.
    deviance = 2.0 * (
        _saturated(runs, observed_hits) - _log_likelihood_best(grid, log_v, runs, observed_hits)
    )
    probability = ndtr((log_v - centre) / width)
    exceed = 0
    for _ in range(int(samples)):
        hits = rng.binomial(runs.astype(np.int64), probability).astype(float)
        if hits.sum() in (0.0, runs.sum()):
            continue  # a perfect fit (all one outcome): deviance 0 < ours
        best = float(_log_likelihood_best(grid, log_v, runs, hits))
        if 2.0 * (_saturated(runs, hits) - best) >= deviance - 1e-9:
            exceed += 1
    return (exceed + 1) / (int(samples) + 1)


def _log_likelihood_best(grid: _Grid, log_v: NDArray, runs: NDArray, hits: NDArray) -> float:
    # A coarser grid is enough for the bootstrap's deviance (it only needs the maximum).
    centres = grid.centres[::4]
    widths = grid.widths[::3]
    return float(_log_likelihood(centres, widths, log_v, runs, hits).max())
