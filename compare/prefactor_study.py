"""What moves the Potts prefactor (issue 10, item 3): temperature, stencil order, resolution.

At each setting of a ladder of ``potts.temperature`` (physics), ``potts.neighbour_order`` and
``potts.pixels_per_bubble`` (the lattice), on one scene:

- V*, the model's tension-over-friction velocity measured by relaxation
  (:func:`compare.matched.calibrated_velocity_scale`, as ``compare.velocity_calibration``
  says): the temperature and the lattice renormalise the
  effective line tension and the mobility, so V* is measured at every setting, not carried over;
- v_th with its 95 % interval (:func:`compare.experiments.model_threshold`);
- u_th = v_th / V*, the reduced threshold, with the interval of v_th and the error of V*
  combined in ln u (:func:`reduced_threshold`);
- c, the reduced prefactor of eq anal_approx, <v_LB - v0> = c v0 (D/d) f(v_th / v0), fitted to
  the velocity curve at ``compare.velocity_factors`` times the threshold exactly as
  ``foam compare`` fits it (:func:`compare.experiments._fit`; dimensionless, no V* needed).

Each ladder's rows carry the error against its reference setting: the most accurate one for the
lattice knobs (highest order, most pixels), the scene's own temperature for the temperature
(physics has no "most accurate" setting). Whether u_th and c depend on a knob is read from two
fits over the ladder (:func:`dependence`): a constant (1 parameter, from 3 points) and a power of
the setting (2 parameters, from 4 points); fewer points, no fit, and the reason says so.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from .convergence import relative_errors
from .experiments import (
    SweepOptions,
    _fit,
    _seconds,
    model_threshold,
    size_ratio,
    velocity_curve,
)
from .fitting import fit_power_law
from .matched import VelocityScale, calibrated_velocity_scale
from .scene import Scene, SceneError

__all__ = [
    "PREFACTOR_KNOBS",
    "PrefactorKnob",
    "PrefactorLadder",
    "PrefactorStudy",
    "base_velocity_scale",
    "check_prefactor_scene",
    "dependence",
    "parse_prefactor_knob",
    "prefactor_study",
    "reduced_threshold",
    "search_scene",
    "setting_scene",
]

Z_95 = 1.959963984540054
LEVEL = 0.05  # p-value below which a dependence is resolved
OBSERVABLES = ("v_star", "v_threshold", "u_threshold", "prefactor")
TESTED = ("u_threshold", "prefactor")  # the reduced numbers whose dependence is asked
LATTICE = ("potts.neighbour_order", "potts.pixels_per_bubble")


@dataclass(frozen=True)
class PrefactorKnob:
    """One knob of the study and its default ladder.

    Attributes
    ----------
    name : str
        The scene key.
    ladder : tuple of float
        Default settings, increasing (factors of the scene's value when ``relative``).
    integer, relative : bool
    reference : {"last", "scene"}
        The setting errors are measured against: the most accurate (last) one, or the scene's
        own value (a physics key has no most accurate setting).
    what : str
    """

    name: str
    ladder: tuple[float, ...]
    what: str
    integer: bool = False
    relative: bool = False
    reference: str = "last"

    def defaults(self, scene: Scene) -> list[float]:
        values = [v * float(scene[self.name]) if self.relative else v for v in self.ladder]
        return [int(round(v)) for v in values] if self.integer else [float(v) for v in values]

    def reference_index(self, scene: Scene, settings: list[float]) -> int:
        if self.reference == "last":
            return len(settings) - 1
        return [abs(s - scene[self.name]) < 1e-12 for s in settings].index(True)


PREFACTOR_KNOBS: dict[str, PrefactorKnob] = {
    k.name: k
    for k in (
        PrefactorKnob(
            "potts.temperature",
            (0.5, 1.0, 2.0, 4.0),
            "Metropolis temperature (physics: it renormalises the line tension and the "
            "mobility); factors of the scene's, reference the scene's own",
            relative=True,
            reference="scene",
        ),
        PrefactorKnob(
            "potts.neighbour_order",
            (2, 3, 4, 6),
            "boundary-energy stencil order (lattice: isotropy of the tension); reference the "
            "highest",
            integer=True,
        ),
        PrefactorKnob(
            "potts.pixels_per_bubble",
            (25, 49, 100, 196),
            "lattice sites per small bubble (lattice: resolution); reference the most",
            integer=True,
        ),
    )
}
MIN_SETTINGS = 4  # the accuracy format's floor


def parse_prefactor_knob(text: str, scene: Scene) -> tuple[PrefactorKnob, list[float]]:
    """``NAME`` or ``NAME=s1,s2,...`` (absolute settings, increasing) -> knob and settings.

    Raises
    ------
    SceneError
        Naming the knob: an unknown one, fewer than 4 settings, a non-number, a fraction for an
        integer knob, settings not increasing, a value the schema refuses, or a temperature
        ladder without the scene's own temperature (its reference).
    """
    name, _, given = text.partition("=")
    name = name.strip()
    if name not in PREFACTOR_KNOBS:
        raise SceneError(
            f"--knob {name!r} is not allowed in foam study prefactor: expected one of "
            f"{', '.join(PREFACTOR_KNOBS)}"
        )
    knob = PREFACTOR_KNOBS[name]
    if not given.strip():
        settings = knob.defaults(scene)
    else:
        try:
            settings = [float(v) for v in given.split(",")]
        except ValueError:
            raise SceneError(
                f"--knob {text!r}: settings of {name} must be numbers separated by commas"
            ) from None
    if len(settings) < MIN_SETTINGS:
        raise SceneError(
            f"--knob {text!r}: {name} needs at least {MIN_SETTINGS} settings, got {len(settings)}"
        )
    if knob.integer:
        if any(s != round(s) for s in settings):
            raise SceneError(f"--knob {text!r}: settings of {name} must be whole numbers")
        settings = [int(round(s)) for s in settings]
    if any(b <= a for a, b in zip(settings, settings[1:], strict=False)) or settings[0] <= 0:
        raise SceneError(f"--knob {text!r}: settings of {name} must be > 0 and increasing")
    for setting in settings:
        try:
            scene.with_overrides([f"{name}={setting!r}"])
        except SceneError as error:
            raise SceneError(
                f"--knob {name}: setting {setting:g} is not allowed: {error}"
            ) from None
    if knob.reference == "scene" and not any(abs(s - scene[name]) < 1e-12 for s in settings):
        raise SceneError(
            f"--knob {text!r}: the {name} ladder must contain the scene's own {name} = "
            f"{scene[name]:g}, the reference its errors are measured against"
        )
    return knob, settings


def check_prefactor_scene(scene: Scene, model: str) -> None:
    """Refuse what the study cannot run, naming the field (before any run)."""
    if model != "potts":
        raise SceneError(
            f"--model {model!r} is not allowed in foam study prefactor: it measures the Potts "
            "model's reduced threshold and prefactor (expected --model potts)"
        )
    for section, why in (
        ("effects.tension", "the tension that relaxes the calibration foam (V*)"),
        ("large_bubble", "the LB whose threshold and velocity are measured"),
        ("effects.flow", "the flow that drives the LB"),
    ):
        if not scene.has(section):
            raise SceneError(f"{section} = off is not allowed in foam study prefactor: it is {why}")


def reduced_threshold(
    v_threshold: float, low: float, high: float, v_star: float, v_star_stderr: float
) -> dict[str, float]:
    """u_th = v_th / V* with its 95 % interval and standard error.

    The interval of v_th may be asymmetric (a probit's); each side is combined in ln u with the
    error of ln V* (independent measurements): ln(u / u_low) = sqrt(ln(v / low)^2 +
    (1.96 s)^2) with s = V*'s relative error, and likewise above. ``u_stderr`` is
    u * hypot(sigma_ln v, s), sigma_ln v = ln(high / low) / (2 * 1.96).

    Parameters
    ----------
    v_threshold, low, high : float
        v_th and its 95 % interval [velocity]; NaN when not measured.
    v_star, v_star_stderr : float
        V* and its standard error [the same velocity unit].

    Returns
    -------
    dict
        ``u_threshold``, ``u_low``, ``u_high``, ``u_stderr`` [-] (NaN when either is missing).
    """
    s = v_star_stderr / v_star if v_star > 0 else math.nan
    if not (v_threshold > 0 and high >= low > 0 and math.isfinite(s)):
        nan = math.nan
        return {"u_threshold": nan, "u_low": nan, "u_high": nan, "u_stderr": nan}
    u = v_threshold / v_star
    below = math.hypot(math.log(v_threshold / low), Z_95 * s)
    above = math.hypot(math.log(high / v_threshold), Z_95 * s)
    sigma = math.hypot(math.log(high / low) / (2 * Z_95), s)
    return {
        "u_threshold": u,
        "u_low": u * math.exp(-below),
        "u_high": u * math.exp(above),
        "u_stderr": u * sigma,
    }


def dependence(settings: Any, values: Any, stderrs: Any) -> dict[str, Any]:
    """Does ``values`` depend on the setting? A constant and a power law over the ladder.

    Parameters
    ----------
    settings, values, stderrs : array, shape (n,)
        The knob's settings (> 0), the measured values and their standard errors; points with
        a NaN, a value <= 0 or no positive error are left out.

    Returns
    -------
    dict
        ``points``; ``constant``: the weighted mean, its chi2 over n - 1 dof, p-value and
        ``rejected`` (p < 0.05: the values differ beyond their errors), or None with fewer than
        3 points; ``power``: y = A setting^b, ``amplitude`` A, ``slope`` b with its 95 %
        interval (widened by sqrt(chi2/dof) when the fit is rejected), its ``p_value`` and
        ``resolved`` (0 outside the interval), or None with fewer than 4 points; ``reason``:
        why a fit is missing (empty when both are there).
    """
    x, y, s = (np.asarray(v, dtype=float) for v in (settings, values, stderrs))
    keep = np.isfinite(x) & (x > 0) & np.isfinite(y) & (y > 0) & np.isfinite(s) & (s > 0)
    x, y, s = x[keep], y[keep], s[keep]
    out: dict[str, Any] = {"points": int(x.size), "constant": None, "power": None, "reason": ""}
    reasons = []
    if x.size >= 3:  # one parameter + 2
        w = 1.0 / s**2
        mean = float(np.sum(w * y) / np.sum(w))
        chi2 = float(np.sum(w * (y - mean) ** 2))
        p = float(stats.chi2.sf(chi2, x.size - 1))
        out["constant"] = {
            "mean": mean,
            "mean_stderr": float(1.0 / math.sqrt(np.sum(w))),
            "chi2": chi2,
            "dof": int(x.size - 1),
            "p_value": p,
            "rejected": p < LEVEL,
        }
    else:
        reasons.append(f"{x.size} measured setting(s); a constant needs at least 3")
    if x.size >= 4:  # two parameters + 2
        fit = fit_power_law(x, y, s / y)
        p = float(stats.chi2.sf(fit.chi2, fit.dof))
        # Birge: scatter beyond the error bars widens the slope's interval (Student's t).
        scale = max(1.0, math.sqrt(fit.chi2 / fit.dof)) if p < LEVEL else 1.0
        quantile = float(stats.t.ppf(0.975, fit.dof)) if p < LEVEL else Z_95
        err = fit.exponent_stderr * scale
        low, high = fit.exponent - quantile * err, fit.exponent + quantile * err
        out["power"] = {
            "amplitude": fit.prefactor,
            "slope": fit.exponent,
            "slope_stderr": err,
            "interval": [low, high],
            "chi2": fit.chi2,
            "dof": fit.dof,
            "p_value": p,
            "resolved": not low <= 0.0 <= high,
        }
    else:
        reasons.append(f"{x.size} measured setting(s); a power law needs at least 4")
    out["reason"] = "; ".join(reasons)
    return out


@dataclass
class PrefactorLadder:
    """One knob's ladder: what each setting measured and the dependence tests.

    Attributes
    ----------
    knob : PrefactorKnob
    settings : list of float
    reference : int
        Index of the reference setting.
    rows : list of dict
        One per setting (:func:`measure_setting`).
    tests : dict
        Observable in ``TESTED`` -> :func:`dependence` output.
    """

    knob: PrefactorKnob
    settings: list[float]
    reference: int
    rows: list[dict[str, Any]] = field(default_factory=list)
    tests: dict[str, dict[str, Any]] = field(default_factory=dict)


@dataclass
class PrefactorStudy:
    ladders: list[PrefactorLadder]
    scene: Scene
    cpu_seconds: float = 0.0
    wall_seconds: float = 0.0


def setting_scene(scene: Scene, knob: PrefactorKnob, setting: float) -> Scene:
    """The scene one ladder setting is measured on: ``scene`` with the knob's key set.

    Parameters
    ----------
    scene : Scene
        The study's scene (its overrides included).
    knob : PrefactorKnob
    setting : float
        The knob's value (absolute, in the key's own unit).
    """
    return scene.with_overrides([f"{knob.name}={setting!r}"])


def search_scene(scene: Scene, v_star: float, base_scale: float) -> Scene:
    """The scene the threshold search of one setting runs on (where its bracket starts).

    With ``compare.first_bracket = "scene"`` and both velocity scales measured,
    ``compare.potts_bracket`` is multiplied by ``v_star / base_scale``; otherwise ``scene`` is
    returned unchanged.

    Parameters
    ----------
    scene : Scene
        A setting's scene (:func:`setting_scene`).
    v_star : float
        V* of that scene [pixel/MCS]; NaN when not measured.
    base_scale : float
        V* of the scene the bracket was chosen for [pixel/MCS]; NaN for none.
    """
    if scene["compare.first_bracket"] == "scene" and v_star > 0 and base_scale > 0:
        low, high = (v * v_star / base_scale for v in scene["compare.potts_bracket"])
        return scene.with_overrides([f"compare.potts_bracket=[{low!r}, {high!r}]"])
    return scene


def base_velocity_scale(scene: Scene) -> VelocityScale | None:
    """V* of the study's own scene, which the bracket is scaled from, or None.

    Measured only with ``compare.first_bracket = "scene"`` (:func:`search_scene`); a few CPU
    seconds with the jitter calibration, 13 with the shear wave on the quick foam (64 pixels).
    """
    if scene["compare.first_bracket"] != "scene":
        return None
    return calibrated_velocity_scale(scene, "potts")


def measure_setting(
    scene: Scene, options: SweepOptions, base_scale: float = math.nan, curve: bool = True
) -> dict[str, Any]:
    """V*, v_th (95 %), u_th and c of eq anal_approx on one scene, or why each is missing.

    With ``compare.first_bracket = "scene"`` and ``base_scale`` (V* of the scene the bracket
    was chosen for), the search starts from ``compare.potts_bracket`` times V* / base_scale:
    where u_th would not change, v_th moves with V* (pixels per bubble change the length
    unit). Only the start moves; the search widens the bracket when the threshold is outside.
    With ``curve = False`` the velocity curve is not run and the prefactor is left missing
    (V*, v_th and u_th only: a test of the thresholds at a fraction of the cost).

    Returns
    -------
    dict
        ``v_star``, ``v_star_stderr``, ``tau``, ``v_threshold``, ``interval_low``,
        ``interval_high``, ``v_threshold_stderr`` (v_th times its log-sigma), the keys of
        :func:`reduced_threshold`, ``prefactor``, ``prefactor_stderr``, ``curve_points``,
        CPU seconds per part (``scale_seconds``, ``search_seconds``, ``curve_seconds``), ``runs``
        and ``notes`` (why something was not measured).
    """
    notes = []
    try:
        scale = calibrated_velocity_scale(scene, "potts")
    except RuntimeError as error:  # the excess never fell to 1/e: no V*
        scale = VelocityScale(math.nan, math.nan, math.nan, math.nan, (), math.nan, 0.0)
        notes.append(f"no V*: {error}")
    scene = search_scene(scene, scale.velocity, base_scale)
    threshold = model_threshold(scene, "potts", options)
    lo, hi = threshold.interval if threshold.measured else (math.nan, math.nan)
    if not threshold.measured:
        notes.append(f"no threshold: {threshold.reason}")
    row: dict[str, Any] = {
        "v_star": scale.velocity,
        "v_star_stderr": scale.stderr,
        "tau": scale.tau,
        "v_threshold": threshold.v_threshold,
        "interval_low": lo,
        "interval_high": hi,
        "v_threshold_stderr": threshold.v_threshold * threshold.log_sigma,
        **reduced_threshold(threshold.v_threshold, lo, hi, scale.velocity, scale.stderr),
        "prefactor": math.nan,
        "prefactor_stderr": math.nan,
        "curve_points": 0,
        "scale_seconds": scale.cpu_seconds,
        "search_seconds": _seconds(threshold.runs),
        "curve_seconds": 0.0,
        "runs": len(threshold.runs),
    }
    if threshold.measured and not curve:
        notes.append("no prefactor: not asked (curve=False)")
    elif threshold.measured:
        # The law's v_th is the threshold: a curve anchored anywhere else (foam compare's
        # fallback, e.g. the lowest v0 where every run migrated) has no c to measure.
        velocities = [threshold.v_threshold * f for f in scene["compare.velocity_factors"]]
        curve = velocity_curve(scene, "potts", velocities, options)
        row["curve_seconds"] = float(pd.to_numeric(curve["wall_seconds"]).fillna(0.0).sum())
        row["runs"] += len(curve) * scene["compare.seeds_per_velocity"]
        row["curve_points"] = int(
            (curve["migrating"].astype(bool) & (curve["lb_relative_velocity"] > 0)).sum()
        )
        fit, why = _fit(curve, size_ratio(scene), exact=False)
        if fit is not None:
            row["prefactor"], row["prefactor_stderr"] = fit.prefactor, fit.prefactor_stderr
        else:
            notes.append(f"no prefactor: {why}")
    else:
        notes.append("no prefactor: no threshold to anchor the velocity curve on")
    row["notes"] = "; ".join(notes)
    return row


def prefactor_study(
    scene: Scene, knobs: list[tuple[PrefactorKnob, list[float]]], options: SweepOptions
) -> PrefactorStudy:
    """Every ladder's settings measured (a setting shared by two ladders once) and tested."""
    check_prefactor_scene(scene, "potts")
    start = time.perf_counter()
    measured: dict[str, dict[str, Any]] = {}
    base, base_seconds = math.nan, 0.0
    own = base_velocity_scale(scene)
    if own is not None:
        base, base_seconds = own.velocity, own.cpu_seconds
    ladders = []
    for knob, settings in knobs:
        ladder = PrefactorLadder(knob, list(settings), knob.reference_index(scene, settings))
        for setting in settings:
            sized = setting_scene(scene, knob, setting)
            key = sized.content_hash()
            if key not in measured:
                measured[key] = measure_setting(sized, options, base)
            ladder.rows.append({"setting": setting, **measured[key]})
        for name in TESTED:
            ladder.tests[name] = dependence(
                settings,
                [r[name] for r in ladder.rows],
                [stderr_of(r, name) for r in ladder.rows],
            )
        ladders.append(ladder)
    cpu = base_seconds + sum(
        r["scale_seconds"] + r["search_seconds"] + r["curve_seconds"] for r in measured.values()
    )
    return PrefactorStudy(ladders, scene, cpu, time.perf_counter() - start)


def stderr_of(row: dict[str, Any], observable: str) -> float:
    """The standard error column of one observable in a setting's row."""
    return row["u_stderr" if observable == "u_threshold" else f"{observable}_stderr"]


def cpu_of(row: dict[str, Any], observable: str) -> float:
    """CPU seconds it took to measure ``observable`` at this setting (the parts it needs)."""
    parts = {
        "v_star": ("scale_seconds",),
        "v_threshold": ("search_seconds",),
        "u_threshold": ("scale_seconds", "search_seconds"),
        "prefactor": ("search_seconds", "curve_seconds"),  # the curve is anchored on v_th
    }[observable]
    return float(sum(row[p] for p in parts))


def _bounds(row: dict[str, Any], observable: str) -> tuple[float, float]:
    """The 95 % interval of a threshold (v_th or u_th); NaN for the other observables."""
    if observable == "u_threshold":
        return row["u_low"], row["u_high"]
    if observable == "v_threshold":
        return row["interval_low"], row["interval_high"]
    return math.nan, math.nan


def prefactor_table(study: PrefactorStudy) -> pd.DataFrame:
    """The accuracy format: one row per (knob, setting, observable), then the extra columns.

    ``error`` is |x - x_ref| / |x_ref| against the ladder's reference setting (empty on it),
    ``error_stderr`` its standard error (both errors in quadrature, :func:`relative_errors`).
    """
    rows = []
    for ladder in study.ladders:
        ref = ladder.rows[ladder.reference]
        for name in OBSERVABLES:
            values = [r[name] for r in ladder.rows]
            errs = [stderr_of(r, name) for r in ladder.rows]
            error, error_stderr = relative_errors(values, errs, ref[name], stderr_of(ref, name))
            for i, r in enumerate(ladder.rows):
                own = i == ladder.reference
                rows.append(
                    {
                        "model": "potts",
                        "knob": ladder.knob.name,
                        "setting": r["setting"],
                        "observable": name,
                        "value": r[name],
                        "stderr": errs[i],
                        "error": math.nan if own else error[i],
                        "cpu_seconds": cpu_of(r, name),
                        "error_stderr": math.nan if own else error_stderr[i],
                        "low": _bounds(r, name)[0],
                        "high": _bounds(r, name)[1],
                        "reference": own,
                        "runs": r["runs"],
                        "note": r["notes"],
                    }
                )
    return pd.DataFrame(rows)
