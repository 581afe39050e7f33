"""Both models on matched physics, in one set of reduced units (issue 10, item 2).

The Potts model's dissipation is linear in velocity; its like-for-like partner is the vertex
model with ``effects.friction.exponent = 1``. Both run on the same foam (bubble count, LB,
box), and every velocity is divided by that model's own tension-over-friction velocity scale
V*, *measured* in the model rather than assumed (the Potts model has no friction coefficient
to read off, and its effective line tension is renormalised by temperature and the lattice).

How V* is measured: a relaxation, chosen by ``compare.velocity_calibration``. "shear_wave": the
decay rate Gamma of one bubble-scale shear wave, V* = Gamma / (k^2 sqrt(A))
(:mod:`compare.wave_calibration`), the bubble-scale tension over friction in both models.
"jitter" (the default, so the committed studies stay what they say; :func:`velocity_scale`): the
scene's foam, without LB and without flow, is perturbed by moving every vertex by up to
``CALIBRATION_JITTER`` sqrt(A) (``foam.jitter``, the same seeds in both models) and is *not*
relaxed first; the excess film length over the unperturbed foam (vertex: ``total_film_length``;
Potts: ``boundary_energy``, proportional to the boundary length) then decays, driven by tension
and resisted by friction. Its 1/e time tau, counted from the largest excess (the Potts lattice
first roughens the rasterised films for about one MCS), gives V* = sqrt(A) / tau in the model's
units. Why this measures tension over friction: with linear friction a film displacement u obeys
xi du/dt = gamma h d^2u/ds^2 (per unit length, up to geometry), so every relaxation mode decays
at a rate gamma h / (xi l^2) with l its wavelength; the same foam and the same perturbation
excite the same modes with the same weights in both models, so tau is c l^2 xi / (gamma h) with
one geometric constant c, and the ratio of the models' V* is the ratio of their gamma h / (xi
sqrt(A)). For the vertex model at alpha = 2/3 the relaxation is not exponential and tau depends
on the perturbation's amplitude; it is measured the same way at the same amplitude and shown
beside, not in the matched test.

Then, per model: the threshold (its 95 % interval) and the LB relative velocity at the same
reduced velocities u = v0 / V* (factors ``compare.velocity_factors`` of the matched vertex
model's reduced threshold), compared point by point (:func:`agreement`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from .experiments import SweepOptions, _seconds, model_threshold, velocity_curve
from .scene import Scene, SceneError
from .threshold_search import MeasuredThreshold

__all__ = [
    "Agreement",
    "MatchedStudy",
    "VelocityScale",
    "agreement",
    "calibrated_velocity_scale",
    "calibration_scene",
    "check_matched_scene",
    "matched_study",
    "relaxation_time",
    "velocity_scale",
]

Z_95 = 1.959963984540054
CALIBRATION_JITTER = 0.2  # sqrt(A): the largest foam.jitter; 1.6 pixels at 64 pixels per bubble
CALIBRATION_SEEDS = 4
CALIBRATION_SAMPLES = {"vertex": 400, "potts": 60}
EXCESS_COLUMN = {"vertex": "total_film_length", "potts": "boundary_energy"}
AGREEMENT_LEVEL = 0.05


@dataclass(frozen=True)
class VelocityScale:
    """A model's tension-over-friction velocity V*, measured by relaxation.

    Attributes
    ----------
    velocity, stderr : float
        V* and its standard error over the seeds [model velocity].
    tau, tau_stderr : float
        The excess film length's 1/e time, mean over the seeds and its error [model time].
    taus : tuple of float
        Each seed's tau [model time].
    length_scale : float
        sqrt(A) [model length].
    cpu_seconds : float
        The calibration runs' own times (wall clock in one process, as the sweep counts them).
    method : str
        "jitter" (this module) or "shear_wave" (:mod:`compare.wave_calibration`, where tau is
        1 / Gamma and V* = Gamma / (k^2 sqrt(A))).
    detail : dict
        The method's own numbers (shear wave: Gamma, k, amplitude, m).
    """

    velocity: float
    stderr: float
    tau: float
    tau_stderr: float
    taus: tuple[float, ...]
    length_scale: float
    cpu_seconds: float
    method: str = "jitter"
    detail: dict[str, Any] = field(default_factory=dict)

    @property
    def log_sigma(self) -> float:
        """Standard error of ln V* [-]."""
        return self.tau_stderr / self.tau


def relaxation_time(time_axis: Any, excess: Any) -> float:
    """The 1/e time of a decaying excess, from its largest value (log-linear interpolation).

    Parameters
    ----------
    time_axis, excess : array, shape (n,)
        Sample times [model time] and the excess over the relaxed state [any unit].

    Returns
    -------
    float
        tau [model time]; NaN when the excess never falls to 1/e of its peak.
    """
    t = np.asarray(time_axis, dtype=float)
    e = np.asarray(excess, dtype=float)
    peak = int(np.argmax(e))
    if not e[peak] > 0:
        return math.nan
    level = e[peak] / math.e
    below = np.nonzero(e[peak:] <= level)[0]
    if below.size == 0:
        return math.nan
    j = peak + int(below[0])
    a, b = e[j - 1], e[j]
    if b > 0 and a > 0:
        fraction = math.log(a / level) / math.log(a / b)
    else:  # a noisy sample at or below zero: linear interpolation
        fraction = (a - level) / (a - b)
    return float(t[j - 1] + fraction * (t[j] - t[j - 1]) - t[peak])


def calibration_scene(scene: Scene, model: str, seed: int, jitter: float, duration: float):
    """The scene's foam without LB or flow, perturbed by ``jitter`` and not relaxed."""
    return scene.with_overrides(
        [
            "large_bubble=off",
            "effects.flow=off",
            "run.relax=false",
            f"foam.jitter={jitter!r}",
            f"foam.seed={seed}",
            "run.duration_unit=model_time",
            f"run.duration={duration!r}",
            "run.transient=0",
            f"run.samples={CALIBRATION_SAMPLES[model]}",
        ]
    )


def _first_duration(scene: Scene, model: str) -> float:
    """A run long enough for a few relaxation times, in the model's time [s or MCS]."""
    if model == "potts":
        return 40.0
    # Linear friction: the slowest bubble-scale mode relaxes in ~ xi d^2 / (gamma h) with
    # xi = lambda eta_w and d = sqrt(2 sqrt3 A); the measured 1/e time is ~1/45 of it
    # (quick scene: 3.1e-4 s against 0.014 s).
    area, gap = scene["foam.bubble_area"], scene["foam.gap"]
    xi = scene["effects.friction.prefactor"] * scene["effects.friction.liquid_viscosity"]
    return xi * 2.0 * math.sqrt(3.0) * area / (scene["effects.tension.surface_tension"] * gap)


def velocity_scale(
    scene: Scene, model: str, seeds: int = CALIBRATION_SEEDS, jitter: float = CALIBRATION_JITTER
) -> VelocityScale:
    """Measure V* of ``model`` on ``scene``'s foam (see the module docstring).

    Each seed runs the perturbed foam and the unperturbed one (same seed: the Potts noise and
    roughening then cancel on average); the run is doubled in length, up to three times, until
    the excess has fallen to 1/e. Runs are in this process (a few seconds each), not cached.
    """
    from . import api

    taus, seconds, length_scale = [], 0.0, math.nan
    column = EXCESS_COLUMN[model]
    for k in range(seeds):
        seed = scene["foam.seed"] + k
        duration = _first_duration(scene, model)
        for _ in range(4):
            start = time.perf_counter()
            perturbed = api.run(calibration_scene(scene, model, seed, jitter, duration), model)
            reference = api.run(calibration_scene(scene, model, seed, 0.0, duration), model)
            seconds += time.perf_counter() - start
            a, b = perturbed.trajectory, reference.trajectory
            excess = a[column].to_numpy(float) - b[column].to_numpy(float)[: len(a)]
            tau = relaxation_time(a["time"].to_numpy(float) - a["time"].iloc[0], excess)
            length_scale = perturbed.model_run.length_scale
            if math.isfinite(tau):
                break
            duration *= 2.0
        if not math.isfinite(tau):
            raise RuntimeError(
                f"{model}: the excess film length of seed {seed} did not fall to 1/e in "
                f"{duration:g} model time units; no velocity scale"
            )
        taus.append(tau)
    mean = float(np.mean(taus))
    err = float(np.std(taus, ddof=1) / math.sqrt(len(taus))) if len(taus) > 1 else math.nan
    return VelocityScale(
        velocity=length_scale / mean,
        stderr=length_scale / mean * err / mean,
        tau=mean,
        tau_stderr=err,
        taus=tuple(taus),
        length_scale=float(length_scale),
        cpu_seconds=seconds,
    )


@dataclass(frozen=True)
class Agreement:
    """Two sets of measurements compared point by point.

    Attributes
    ----------
    chi2 : float
        sum (a - b)^2 / (sa^2 + sb^2) over the pairs with both values finite.
    dof : int
        Number of such pairs (no parameter is fitted).
    p_value : float
        P(chi2_dof >= chi2); NaN without pairs.
    agree : bool or None
        p_value >= 0.05; None without pairs.
    resolution : float
        The 95 % half-width of a common offset a - b (the errors' weighted mean): an offset
        smaller than this is not resolved by these data, whatever the verdict; NaN without
        pairs. In the units of a and b (log units for the thresholds).
    offset, offset_stderr : float
        The weighted mean of a - b (weights 1 / (sa^2 + sb^2)) and its standard error: a common
        offset can be resolved (|offset| > 1.96 offset_stderr) where the point-by-point chi2,
        which spends a degree of freedom on every point, still passes.
    """

    chi2: float
    dof: int
    p_value: float
    agree: bool | None
    resolution: float = math.nan
    offset: float = math.nan
    offset_stderr: float = math.nan

    @property
    def chi2_per_dof(self) -> float:
        return self.chi2 / self.dof if self.dof else math.nan

    def to_dict(self) -> dict[str, Any]:
        return {**self.__dict__, "chi2_per_dof": self.chi2_per_dof}


def agreement(a: Any, a_err: Any, b: Any, b_err: Any) -> Agreement:
    """Chi-square of a - b over their combined errors, its p-value and the verdict.

    Parameters
    ----------
    a, a_err, b, b_err : array, shape (n,)
        Values and standard errors (> 0 where used); pairs with a NaN are left out.
    """
    a, a_err, b, b_err = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (a, a_err, b, b_err))
    variance = a_err**2 + b_err**2
    keep = np.isfinite(a) & np.isfinite(b) & np.isfinite(variance) & (variance > 0)
    dof = int(keep.sum())
    if dof == 0:
        return Agreement(math.nan, 0, math.nan, None)
    chi2 = float(np.sum((a[keep] - b[keep]) ** 2 / variance[keep]))
    p_value = float(stats.chi2.sf(chi2, dof))
    weights = 1.0 / variance[keep]
    offset_stderr = 1.0 / math.sqrt(float(np.sum(weights)))
    offset = float(np.sum(weights * (a[keep] - b[keep]))) * offset_stderr**2
    return Agreement(
        chi2, dof, p_value, p_value >= AGREEMENT_LEVEL, Z_95 * offset_stderr, offset, offset_stderr
    )


@dataclass
class MatchedStudy:
    """The matched-physics table, the reduced curves and the agreement statistics.

    Attributes
    ----------
    table : DataFrame
        One row per variant (``variant``, ``model``, ``alpha``, ``v_star``, ``v_star_stderr``,
        ``calibration`` ("jitter" | "shear_wave"), ``tau``, ``v_threshold``, ``interval_low``,
        ``interval_high`` in model units,
        ``u_threshold`` = v_th / V* with ``u_low``, ``u_high`` (95 %, V*'s error included),
        ``runs``, ``cpu_seconds``, ``note``).
    curves : DataFrame
        ``variant``, ``u`` (v0 / V*), ``v0``, ``relative_velocity`` ((v_LB - v0)/v0) and
        ``stderr``, ``migrating``.
    agreements : dict
        "<variant> vs potts" -> {"threshold": Agreement, "curve": Agreement}.
    """

    table: pd.DataFrame
    curves: pd.DataFrame
    agreements: dict[str, dict[str, Agreement]] = field(default_factory=dict)
    cpu_seconds: float = 0.0
    wall_seconds: float = 0.0


def _variants(scene: Scene) -> dict[str, tuple[str, Scene]]:
    own = scene["effects.friction.exponent"]
    variants = {
        "vertex, alpha = 1": ("vertex", scene.with_overrides(["effects.friction.exponent=1.0"]))
    }
    if abs(own - 1.0) > 1e-12:
        variants[f"vertex, alpha = {own:.3g}"] = ("vertex", scene)
    variants["potts"] = ("potts", scene)
    return variants


def calibrated_velocity_scale(scene: Scene, model: str) -> VelocityScale:
    """V* by the scene's ``compare.velocity_calibration``: "jitter" (:func:`velocity_scale`)
    or "shear_wave" (:func:`compare.wave_calibration.wave_velocity_scale`)."""
    if scene["compare.velocity_calibration"] == "shear_wave":
        from .wave_calibration import wave_velocity_scale

        return wave_velocity_scale(scene, model)
    return velocity_scale(scene, model)


def _row(variant: str, model: str, sized: Scene, scale: VelocityScale, th: MeasuredThreshold):
    lo, hi = th.interval if th.measured else (math.nan, math.nan)
    sigma = math.hypot(th.log_sigma, scale.log_sigma) if th.measured else math.nan
    u = th.v_threshold / scale.velocity
    return {
        "variant": variant,
        "model": model,
        "alpha": sized["effects.friction.exponent"] if model == "vertex" else 1.0,
        "v_star": scale.velocity,
        "v_star_stderr": scale.stderr,
        "calibration": scale.method,
        "tau": scale.tau,
        "v_threshold": th.v_threshold,
        "interval_low": lo,
        "interval_high": hi,
        "u_threshold": u,
        "u_log_sigma": sigma,
        "u_low": u * math.exp(-Z_95 * sigma),
        "u_high": u * math.exp(Z_95 * sigma),
        "runs": len(th.runs),
        "cpu_seconds": _seconds(th.runs) + scale.cpu_seconds,
        "note": th.reason,
    }


def check_matched_scene(scene: Scene) -> None:
    """Refuse a scene the matched study cannot run, naming the section (before any run)."""
    for section, why in (
        ("effects.friction", "the vertex friction law whose exponent is matched"),
        ("effects.tension", "the tension that relaxes the calibration foam"),
        ("large_bubble", "the LB whose threshold is compared"),
        ("effects.flow", "the flow that drives the LB"),
    ):
        if not scene.has(section):
            raise SceneError(f"{section} = off is not allowed in foam study matched: it is {why}")


def matched_study(scene: Scene, options: SweepOptions) -> MatchedStudy:
    """Vertex at alpha = 1, vertex at the scene's alpha and Potts in reduced units."""
    check_matched_scene(scene)
    start = time.perf_counter()
    rows, scenes, scales = [], {}, {}
    for variant, (model, sized) in _variants(scene).items():
        scales[variant] = calibrated_velocity_scale(sized, model)
        threshold = model_threshold(sized, model, options)
        rows.append(_row(variant, model, sized, scales[variant], threshold))
        scenes[variant] = (model, sized)
    table = pd.DataFrame(rows)
    measured = table[np.isfinite(table["u_threshold"].to_numpy(float))]
    curves = []
    if len(measured):
        u_ref = float(measured.iloc[0]["u_threshold"])  # the matched vertex model's, if any
        factors = list(scene["compare.velocity_factors"])
        for variant, (model, sized) in scenes.items():
            v_star = scales[variant].velocity
            curve = velocity_curve(sized, model, [f * u_ref * v_star for f in factors], options)
            table.loc[table["variant"] == variant, "runs"] += len(curve)
            table.loc[table["variant"] == variant, "cpu_seconds"] += float(
                pd.to_numeric(curve["wall_seconds"]).fillna(0.0).sum()
            )
            curves.append(
                pd.DataFrame(
                    {
                        "variant": variant,
                        "u": curve["v0"] / v_star,
                        "v0": curve["v0"],
                        "relative_velocity": curve["lb_relative_velocity"] / curve["v0"],
                        "stderr": curve["stderr"] / curve["v0"],
                        "migrating": curve["migrating"],
                    }
                )
            )
    curves_table = pd.concat(curves, ignore_index=True) if curves else pd.DataFrame()
    study = MatchedStudy(table=table, curves=curves_table)
    potts = table[table["variant"] == "potts"].iloc[0]
    for _, row in table[table["model"] == "vertex"].iterrows():
        threshold = agreement(
            math.log(row["u_threshold"]),
            row["u_log_sigma"],
            math.log(potts["u_threshold"]),
            potts["u_log_sigma"],
        )
        curve = agreement(math.nan, math.nan, math.nan, math.nan)
        if len(curves_table):
            mine = curves_table[curves_table["variant"] == row["variant"]]
            theirs = curves_table[curves_table["variant"] == "potts"]
            curve = agreement(
                mine["relative_velocity"],
                mine["stderr"],
                theirs["relative_velocity"],
                theirs["stderr"],
            )
        study.agreements[f"{row['variant']} vs potts"] = {"threshold": threshold, "curve": curve}
    study.cpu_seconds = float(table["cpu_seconds"].sum())
    study.wall_seconds = time.perf_counter() - start
    return study
