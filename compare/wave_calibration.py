"""V* from the decay of a bubble-scale shear wave (``compare.velocity_calibration = "shear_wave"``).

The jitter calibration (:func:`compare.matched.velocity_scale`) times the relaxation of random
vertex displacements: in the vertex model that is a bubble-scale relaxation, in the Potts model
it is the lattice's (tau = 4 MCS at every resolution, docs/physics-findings.md item 20). This
one times a single long-wavelength mode instead. The scene's honeycomb, without LB, flow or
jitter, is given a transverse shear wave ``u_x = a sin(k y)``, ``k = 2 pi m / Ly``
(:func:`compare.foam.shear_wave.shear_wave`; unit Jacobian, so it strains the films and not the
bubbles' areas), and is let go unrelaxed. The mode's amplitude is read off the bubble
centroids (:func:`wave_amplitude`) and decays as ``exp(-Gamma t)`` after a short transient
(the bubble-internal modes the affine wave also excites).

How the rate maps to a velocity. With linear friction a shear displacement u(y) of the foam
obeys ``xi_A du/dt = G d^2u/dy^2``: G ~ (line tension) / sqrt(A) the foam's shear modulus,
xi_A ~ (film friction) x (film length per area) ~ xi / sqrt(A). So the mode decays at
``Gamma = (G / xi_A) k^2 = c (tension / friction) k^2`` with c a geometric constant of the
foam, and

    V* = Gamma / (k^2 sqrt(A))        [model length / model time]

is ``c`` times the tension-over-friction velocity ``gamma h / (xi sqrt(A))``: the same foam and
the same mode carry the same c in both models, so the ratio of the models' V* is the ratio of
their tension over friction at the bubble scale. Measured on the quick honeycomb (vertex
model, alpha = 1; docs/physics-findings.md): c = 0.365, V* independent of the amplitude
(0.05 .. 0.2 sqrt(A)) to 4 digits, exactly proportional to 1/lambda, and Gamma / k^2 falls by
5 % at m = 2 and 16 % at m = 3 (the foam's dispersion at k d ~ 1): m = 1 is the default, 2 % from
the k -> 0 limit.

The unperturbed honeycomb is at rest (vertex) or fluctuates symmetrically about its raster
(Potts), so the displacement is measured against its centroids at t = 0, without a reference run
over the whole duration: a run of a Voronoi or jittered foam would relax on its own and
contaminate the mode, and is refused.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from .foam.shear_wave import wave_shape
from .scene import Scene, SceneError

__all__ = [
    "WAVE_AMPLITUDE",
    "WAVE_PERIODS",
    "decay_rate",
    "wave_amplitude",
    "wave_scene",
    "wave_velocity_scale",
]

WAVE_AMPLITUDE = 0.2  # sqrt(A): 1.6 pixels at 64 pixels per bubble; strain a k = 0.17
WAVE_PERIODS = 1
WAVE_SEEDS = {"vertex": 1, "potts": 4}  # the vertex honeycomb without jitter is one foam
WAVE_SAMPLES = {"vertex": 80, "potts": 120}
# The fit window in units of the mode's own time 1/Gamma: after the bubble-internal transient
# (vertex: the local rate settles within 0.3 / Gamma) and before the amplitude nears the noise.
FIT_START, FIT_END = 0.5, 2.0
# c of the vertex honeycomb (above), used only to size the first vertex run.
VERTEX_GEOMETRIC_FACTOR = 0.365
# Potts: Gamma ~ 1 / (17 MCS x pixels per bubble) at m = 1 on the quick foam; sizes the first run.
POTTS_MCS_PER_PIXEL = 17.0


def wave_scene(
    scene: Scene, model: str, seed: int, amplitude: float, periods: int, duration: float
) -> Scene:
    """The scene's honeycomb without LB, flow or jitter, with the wave, not relaxed."""
    return scene.with_overrides(
        [
            "large_bubble=off",
            "effects.flow=off",
            "run.relax=false",
            "foam.jitter=0.0",
            f"foam.shear_wave={amplitude!r}",
            f"foam.shear_wave_periods={periods}",
            f"foam.seed={seed}",
            "run.duration_unit=model_time",
            f"run.duration={duration!r}",
            "run.transient=0",
            f"run.samples={WAVE_SAMPLES[model]}",
            "run.record_centroids=true",
            "run.stop_when_settled=off",
        ]
    )


def wave_amplitude(
    centroids: np.ndarray, reference: np.ndarray, box_height: float, periods: int
) -> np.ndarray:
    """The wave's amplitude in the bubble centroids at every sample.

    ``A(t) = sum_b dx_b(t) s_b / sum_b s_b^2`` with ``dx_b = x_b(t) - x_b^ref`` and
    ``s_b = sin(k y_b^ref)``: the least-squares amplitude of the wave's shape in the
    displacements (a uniform drift of the foam does not project on it when the bubbles fill
    whole periods).

    Parameters
    ----------
    centroids : ndarray, shape (n_samples, n_bubbles, 2)
        Unwrapped centroids of the perturbed run [model length].
    reference : ndarray, shape (n_bubbles, 2)
        The unperturbed foam's centroids [model length].
    box_height : float
        Ly [model length].
    periods : int
        m.

    Returns
    -------
    ndarray, shape (n_samples,)
        A [model length]; a bubble centroid of a wave of amplitude a starts slightly below a
        (0.955 a in the quick honeycomb: sin averaged over the bubble's height).
    """
    centroids = np.asarray(centroids, dtype=float)
    reference = np.asarray(reference, dtype=float)
    shape = wave_shape(reference[:, 1], box_height, periods)
    return (centroids[:, :, 0] - reference[None, :, 0]) @ shape / float(shape @ shape)


def decay_rate(time_axis: Any, amplitude: Any) -> tuple[float, float, int]:
    """Gamma of ``A(t) ~ A0 exp(-Gamma t)`` over ``FIT_START / Gamma <= t <= FIT_END / Gamma``.

    A least-squares fit of A0 and Gamma to the amplitudes themselves (their noise, thermal in
    the Potts model, is additive: a fit of log A would be biased where A nears zero), in a window
    set by the rate itself, found by iteration from the 1/e time of the samples.

    Parameters
    ----------
    time_axis, amplitude : array, shape (n,)
        Times from the wave's release [model time] and A [model length].

    Returns
    -------
    gamma, gamma_stderr, points : float, float, int
        Gamma [1 / model time], its standard error from the fit's residuals and the samples in
        the window; NaN (and 0) when A never falls to 1/e or the window holds fewer than 4.
    """
    from scipy.optimize import curve_fit

    t = np.asarray(time_axis, dtype=float)
    a = np.asarray(amplitude, dtype=float)
    if not a[0] > 0:
        return math.nan, math.nan, 0
    below = np.nonzero(a <= a[0] / math.e)[0]
    if below.size == 0:
        return math.nan, math.nan, 0
    gamma, stderr, points = 1.0 / t[below[0]], math.nan, 0
    for _ in range(6):
        window = (t >= FIT_START / gamma) & (t <= FIT_END / gamma)
        points = int(window.sum())
        if points < 4 or t[-1] < FIT_END / gamma:
            return math.nan, math.nan, points
        start = a[window][0] * math.exp(gamma * t[window][0])
        (a0, new), cov = curve_fit(
            lambda x, a0, g: a0 * np.exp(-g * x), t[window], a[window], p0=(start, gamma)
        )
        stderr = float(math.sqrt(cov[1, 1])) if np.isfinite(cov[1, 1]) else math.nan
        converged = abs(new - gamma) < 1e-6 * gamma
        gamma = float(new)
        if not gamma > 0:
            return math.nan, math.nan, points
        if converged:
            break
    return gamma, stderr, points


def _first_duration(scene: Scene, model: str, wavenumber_sqrt_a: float) -> float:
    """A run of about 2.5 / Gamma, in the model's time [s or MCS]; k in 1 / sqrt(A)."""
    if model == "potts":
        return 2.5 * POTTS_MCS_PER_PIXEL * scene["potts.pixels_per_bubble"] / wavenumber_sqrt_a**2
    area, gap = scene["foam.bubble_area"], scene["foam.gap"]
    xi = scene["effects.friction.prefactor"] * scene["effects.friction.liquid_viscosity"]
    tension = scene["effects.tension.surface_tension"] * gap
    k = wavenumber_sqrt_a / math.sqrt(area)
    return 2.5 * xi / (VERTEX_GEOMETRIC_FACTOR * tension * k**2)


def _box_height(run: Any, model: str, box: np.ndarray) -> float:
    """Ly in the model's length: the lattice's rows (Potts rounds the box), else box x sqrt(A)."""
    if model == "potts":
        return float(run.summary_extra["lattice_shape"][0])
    return float(box[1]) * run.length_scale


def wave_velocity_scale(
    scene: Scene,
    model: str,
    seeds: int | None = None,
    amplitude: float = WAVE_AMPLITUDE,
    periods: int = WAVE_PERIODS,
):
    """Measure V* = Gamma / (k^2 sqrt(A)) of ``model`` on ``scene``'s honeycomb.

    Each seed runs the wave (the run doubled in length, up to three times, until the fit
    window fits in it) and the unperturbed foam for one sample interval (its centroids at t = 0
    are the reference). Runs are in this process, not cached.

    Returns
    -------
    compare.matched.VelocityScale
        ``tau`` = 1 / Gamma (mean over seeds of 1 / Gamma_seed), ``method`` "shear_wave",
        ``detail`` with Gamma, k, the amplitude, m and the T1s during the runs.

    Raises
    ------
    SceneError
        If the foam is not a honeycomb (``foam.kind``), or has no tension (nothing relaxes).
    RuntimeError
        If a seed's amplitude does not decay within the longest run.
    """
    from . import api
    from .foam.build import build_foam
    from .matched import VelocityScale

    if scene["foam.kind"] != "hexagonal":
        raise SceneError(
            f"foam.kind = {scene['foam.kind']!r} is not allowed with compare.velocity_calibration"
            " = 'shear_wave': expected 'hexagonal' (an unrelaxed Voronoi foam relaxes on its "
            "own and its motion projects on the wave)"
        )
    if not scene.has("effects.tension"):
        raise SceneError("effects.tension = off is not allowed: the tension relaxes the wave")
    seeds = WAVE_SEEDS[model] if seeds is None else seeds
    box = build_foam(wave_scene(scene, model, scene["foam.seed"], 0.0, periods, 1.0)).box
    k_sqrt_a = 2.0 * math.pi * periods / float(box[1])
    rates, rate_errors, taus, t1s, seconds, length_scale = [], [], [], 0, 0.0, math.nan
    for j in range(seeds):
        seed = scene["foam.seed"] + j
        duration = _first_duration(scene, model, k_sqrt_a)
        for _ in range(4):
            start = time.perf_counter()
            wave = api.run(wave_scene(scene, model, seed, amplitude, periods, duration), model)
            still = api.run(
                wave_scene(scene, model, seed, 0.0, periods, duration / WAVE_SAMPLES[model]),
                model,
            )
            seconds += time.perf_counter() - start
            run = wave.model_run
            length_scale = run.length_scale
            height = _box_height(run, model, box)
            amp = wave_amplitude(run.centroids, still.model_run.centroids[0], height, periods)
            times = wave.trajectory["time"].to_numpy(float)
            gamma, gamma_err, _ = decay_rate(times - times[0], amp)
            if math.isfinite(gamma):
                break
            duration *= 2.0
        if not math.isfinite(gamma):
            raise RuntimeError(
                f"{model}: the shear wave of seed {seed} did not decay past {FIT_END:g} / Gamma "
                f"in {duration:g} model time units; no velocity scale"
            )
        t1s += int(wave.trajectory["t1_total"].iloc[-1])
        rates.append(gamma)
        rate_errors.append(gamma_err)
        taus.append(1.0 / gamma)
    k = k_sqrt_a / length_scale
    mean_tau = float(np.mean(taus))
    if len(taus) > 1:
        tau_err = float(np.std(taus, ddof=1) / math.sqrt(len(taus)))
    else:  # one deterministic foam: the fit's own error
        tau_err = mean_tau * rate_errors[0] / rates[0]
    velocity = 1.0 / (mean_tau * k**2 * length_scale)
    return VelocityScale(
        velocity=velocity,
        stderr=velocity * tau_err / mean_tau,
        tau=mean_tau,
        tau_stderr=tau_err,
        taus=tuple(taus),
        length_scale=float(length_scale),
        cpu_seconds=seconds,
        method="shear_wave",
        detail={
            "gamma": 1.0 / mean_tau,
            "gammas": rates,
            "gamma_fit_stderr": rate_errors,
            "wavenumber": k,
            "amplitude_sqrt_a": amplitude,
            "periods": periods,
            "seeds": seeds,
            "t1_during_runs": t1s,
        },
    )
