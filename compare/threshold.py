"""Threshold extraction: bracket the plug/migrating transition in v0, then bisect it.

The classifier is any function of v0 that runs a model and says whether the LB migrates (see
:class:`RunEvidence`). Runs are the expensive part, so the search is written around batches:
:func:`find_threshold` asks ``classify_many`` for ``batch_size`` velocities at a time (bracket
steps in geometric progression, then k-section of the bracket), which a process pool or a dask
cluster evaluates in parallel. With ``batch_size = 1`` it is plain geometric bisection::

    result = find_threshold(classify, 0.05, 0.5, relative_precision=0.05)
    # in parallel, n workers:
    result = find_threshold(
        None, 0.05, 0.5, 0.05,
        classify_many=lambda velocities: list(pool.map(classify, velocities)),
        batch_size=n,
    )
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "RunEvidence",
    "ThresholdResult",
    "ThresholdNotBracketedError",
    "find_threshold",
    "bisection_runs_needed",
]

DEFAULT_MAX_RUNS = 40


@dataclass(frozen=True)
class RunEvidence:
    """What one run at imposed velocity v0 showed.

    Attributes
    ----------
    v0 : float
        Imposed mean flow velocity [model velocity units].
    migrating : bool
        True if the LB migrates through the foam, False for plug flow.
    lb_relative_velocity : float
        Mean v_LB - v0 over the measurement window [velocity]; NaN if not measured.
    stderr : float
        Standard error of ``lb_relative_velocity``; NaN if not measured.
    details : dict
        Anything else the classifier wants to keep (T1 counts, window, CPU time...); values
        should be JSON-serialisable.
    """

    v0: float
    migrating: bool
    lb_relative_velocity: float = math.nan
    stderr: float = math.nan
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready flat dictionary (NaN becomes None; the fields win over ``details`` keys)."""
        return {
            **{str(key): _json_value(value) for key, value in self.details.items()},
            "v0": float(self.v0),
            "migrating": bool(self.migrating),
            "lb_relative_velocity": _json_float(self.lb_relative_velocity),
            "stderr": _json_float(self.stderr),
        }


@dataclass(frozen=True)
class ThresholdResult:
    """A bracketed threshold velocity.

    Attributes
    ----------
    v_threshold : float
        Geometric mean of the bracket [velocity].
    bracket : tuple of float
        (lo, hi): the largest plug-flow v0 below the smallest migrating v0, and that v0. The
        true threshold lies in [lo, hi).
    relative_uncertainty : float
        sqrt(hi/lo) - 1: the threshold is within a factor (1 + u) of ``v_threshold``.
    runs : tuple of RunEvidence
        Every run, in the order it was requested.
    converged : bool
        True if (hi - lo)/lo reached the requested precision within ``max_runs``.
    monotone : bool
        False if some plug run lies above a migrating one (a noisy or non-sharp transition).
    """

    v_threshold: float
    bracket: tuple[float, float]
    relative_uncertainty: float
    runs: tuple[RunEvidence, ...]
    converged: bool = True
    monotone: bool = True

    @property
    def log_sigma(self) -> float:
        """Standard deviation of ln(v_th) for a threshold uniform in ln inside the bracket."""
        lo, hi = self.bracket
        return math.log(hi / lo) / math.sqrt(12.0)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary with the keys of ``threshold.json``."""
        return {
            "v_threshold": float(self.v_threshold),
            "bracket": [float(self.bracket[0]), float(self.bracket[1])],
            "relative_uncertainty": float(self.relative_uncertainty),
            "converged": bool(self.converged),
            "monotone": bool(self.monotone),
            "n_runs": len(self.runs),
            "runs": [run.to_dict() for run in self.runs],
        }


class ThresholdNotBracketedError(RuntimeError):
    """No plug/migrating pair was found within ``max_runs``; ``runs`` keeps what was run."""

    def __init__(self, message: str, runs: Sequence[RunEvidence]):
        super().__init__(message)
        self.runs = tuple(runs)


def _json_float(value: float) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def _json_value(value: Any) -> Any:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return _json_float(value)
    if isinstance(value, np.ndarray):
        return [_json_value(item) for item in value.tolist()]
    if isinstance(value, dict):
        return {str(key): _json_value(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_value(item) for item in value]
    return value


def _check_velocity(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} = {value!r} is not allowed: expected a finite velocity > 0")
    return value


def bisection_runs_needed(v_low: float, v_high: float, relative_precision: float) -> int:
    """Runs of serial geometric bisection to shrink a valid bracket to the precision.

    Each run halves ln(hi/lo); the loop stops once hi/lo < 1 + precision.
    """
    width = math.log(v_high / v_low)
    target = math.log1p(relative_precision)
    return math.floor(math.log2(width / target)) + 1 if width >= target else 0


class _Search:
    """The evidence gathered so far and the bracket it implies."""

    def __init__(self, classify_many: Callable[[list[float]], Sequence[RunEvidence]], max_runs):
        self.classify_many = classify_many
        self.max_runs = max_runs
        self.runs: list[RunEvidence] = []

    @property
    def remaining(self) -> int:
        return self.max_runs - len(self.runs)

    def run(self, velocities: list[float]) -> None:
        velocities = [float(v0) for v0 in velocities[: self.remaining]]
        evidence = list(self.classify_many(list(velocities)))
        if len(evidence) != len(velocities):
            raise ValueError(
                f"classify_many returned {len(evidence)} results for {len(velocities)} velocities"
            )
        for asked, got in zip(velocities, evidence, strict=True):
            if not isinstance(got, RunEvidence):
                raise TypeError(f"classify returned {type(got).__name__}, expected RunEvidence")
            if not math.isclose(got.v0, asked, rel_tol=1e-9):
                raise ValueError(
                    f"classify returned evidence for v0 = {got.v0!r} when asked for {asked!r} "
                    "(results out of order?)"
                )
        self.runs.extend(evidence)

    def migrating_velocities(self) -> list[float]:
        return [run.v0 for run in self.runs if run.migrating]

    def bracket(self) -> tuple[float | None, float | None]:
        """(lo, hi): hi the smallest migrating v0, lo the largest plug v0 below it."""
        migrating = self.migrating_velocities()
        hi = min(migrating) if migrating else None
        plug = [run.v0 for run in self.runs if not run.migrating and (hi is None or run.v0 < hi)]
        return (max(plug) if plug else None), hi

    def monotone(self) -> bool:
        migrating = self.migrating_velocities()
        plug = [run.v0 for run in self.runs if not run.migrating]
        return not (migrating and plug) or max(plug) < min(migrating)


def find_threshold(
    classify: Callable[[float], RunEvidence] | None,
    v_low: float,
    v_high: float,
    relative_precision: float,
    growth: float = 2.0,
    max_runs: int = DEFAULT_MAX_RUNS,
    *,
    classify_many: Callable[[list[float]], Sequence[RunEvidence]] | None = None,
    batch_size: int = 1,
) -> ThresholdResult:
    """Bracket the threshold velocity in geometric steps, then bisect it geometrically.

    First ``v_low`` and ``v_high`` are run. While no run is plug below the smallest migrating
    v0, the search steps down from it by factors of ``growth``; while none migrates it steps up
    from the largest plug v0. Then the bracket (lo, hi) is cut at ``batch_size`` geometrically
    equidistant points per round (k-section; bisection at the geometric mean for one point)
    until (hi - lo)/lo < ``relative_precision``.

    Parameters
    ----------
    classify : callable, optional
        ``classify(v0) -> RunEvidence``. Ignored if ``classify_many`` is given.
    v_low, v_high : float
        Initial guesses, 0 < v_low < v_high [velocity]. They need not bracket the threshold.
    relative_precision : float
        Target (hi - lo)/lo, > 0.
    growth : float
        Step factor of the bracketing phase, > 1.
    max_runs : int
        Total run budget, >= 2. Bracketing beyond it raises; bisection stops with
        ``converged = False``.
    classify_many : callable, optional
        ``classify_many([v0, ...]) -> [RunEvidence, ...]`` in the same order: the seam for a
        parallel map.
    batch_size : int
        Velocities per call of ``classify_many``, >= 1 (typically the number of workers).

    Returns
    -------
    ThresholdResult

    Raises
    ------
    ValueError
        For non-positive or non-finite velocities or precision, v_low >= v_high, growth <= 1,
        max_runs < 2 or batch_size < 1.
    ThresholdNotBracketedError
        If no plug/migrating pair is found within ``max_runs`` runs.
    """
    v_low = _check_velocity("v_low", v_low)
    v_high = _check_velocity("v_high", v_high)
    if v_low >= v_high:
        raise ValueError(f"v_low = {v_low!r} is not allowed: expected v_low < v_high = {v_high!r}")
    precision = float(relative_precision)
    if not math.isfinite(precision) or precision <= 0.0:
        raise ValueError(
            f"relative_precision = {relative_precision!r} is not allowed: expected a number > 0"
        )
    growth = float(growth)
    if not math.isfinite(growth) or growth <= 1.0:
        raise ValueError(f"growth = {growth!r} is not allowed: expected a number > 1")
    if int(max_runs) != max_runs or max_runs < 2:
        raise ValueError(f"max_runs = {max_runs!r} is not allowed: expected an integer >= 2")
    if int(batch_size) != batch_size or batch_size < 1:
        raise ValueError(f"batch_size = {batch_size!r} is not allowed: expected an integer >= 1")
    if classify_many is None:
        if classify is None:
            raise ValueError("classify = None is not allowed without classify_many")
        single = classify

        def classify_many(velocities: list[float]) -> list[RunEvidence]:
            return [single(v0) for v0 in velocities]

    search = _Search(classify_many, int(max_runs))
    search.run([v_low, v_high])
    steps = np.arange(1, int(batch_size) + 1)
    while True:
        lo, hi = search.bracket()
        if lo is not None and hi is not None:
            break
        if search.remaining <= 0:
            raise ThresholdNotBracketedError(
                f"no threshold bracket within max_runs = {max_runs}: tried v0 from "
                f"{min(r.v0 for r in search.runs):.6g} to {max(r.v0 for r in search.runs):.6g}, "
                f"{'all migrating' if hi is not None else 'all plug'}",
                search.runs,
            )
        if hi is not None:  # everything run so far below hi migrates: step down
            search.run(list(hi / growth**steps))
        else:  # everything plug: step up from the largest plug velocity
            search.run(list(lo * growth**steps))

    while hi / lo - 1.0 >= precision and search.remaining > 0:
        points = min(int(batch_size), search.remaining)
        fractions = np.arange(1, points + 1) / (points + 1)
        search.run(list(lo * (hi / lo) ** fractions))
        lo, hi = search.bracket()

    lo, hi = float(lo), float(hi)
    return ThresholdResult(
        v_threshold=math.sqrt(lo * hi),
        bracket=(lo, hi),
        relative_uncertainty=math.sqrt(hi / lo) - 1.0,
        runs=tuple(search.runs),
        converged=bool(hi / lo - 1.0 < precision),
        monotone=bool(search.monotone()),
    )
