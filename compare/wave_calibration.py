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
WAVE_SEEDS = {"vertex": 1, "potts": 32}  # vertex: the honeycomb without jitter is one foam
WAVE_SAMPLES = {"vertex": 80, "potts": 120}
# The fit window in units of the mode's own time 1/Gamma: after the bubble-internal transient
# (vertex: the local rate settles within 0.3 / Gamma) and before the amplitude nears the noise.
FIT_START, FIT_END = 0.5, 2.0
# c of the vertex honeycomb (above), used only to size the first vertex run.
VERTEX_GEOMETRIC_FACTOR = 0.365
# Potts: 1 / Gamma ~ 9.5 MCS x (pixels per bubble) / (k sqrt(A))^2 at 25 pixels per bubble on the
# quick foam (less at higher resolution); sizes the first run only.
POTTS_MCS_PER_PIXEL = 9.5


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
    centroids: np.ndarray, reference: np.ndarray, box: Any, periods: int
) -> np.ndarray:
    """The wave's amplitude in the bubble centroids at every sample.

    ``A(t) = sum_b dx_b(t) s_b / sum_b s_b^2`` with ``dx_b = x_b(t) - x_b^ref`` and
    ``s_b = sin(k y_b^ref)``: the least-squares amplitude of the wave's shape in the
    displacements (a uniform drift of the foam does not project on it when the bubbles fill
    whole periods). A centroid that starts at another periodic image than its reference (a
    bubble across the box's seam) is brought back by whole box widths, once for the whole run.

    Parameters
    ----------
    centroids : ndarray, shape (n_samples, n_bubbles, 2)
        Unwrapped centroids of the perturbed run [model length].
    reference : ndarray, shape (n_bubbles, 2)
        The unperturbed foam's centroids [model length].
    box : array, shape (2,)
        (Lx, Ly) [model length].
    periods : int
        m.

    Returns
    -------
    ndarray, shape (n_samples,)
        A [model length]; a bubble centroid of a wave of amplitude a starts slightly below a
        (0.955 a in the quick honeycomb: sin averaged over the bubble's area).
    """
    centroids = np.asarray(centroids, dtype=float)
    reference = np.asarray(reference, dtype=float)
    width, height = (float(v) for v in box)
    shape = wave_shape(reference[:, 1], height, periods)
    dx = centroids[:, :, 0] - reference[None, :, 0]
    dx -= width * np.rint(dx[0] / width)[None, :]
    return dx @ shape / float(shape @ shape)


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


def _one_over_e_rate(time_axis: Any, amplitude: Any) -> tuple[float, float, int]:
    """1 / (the 1/e time of A from its largest value) [1 / model time], NaN error, 0 points.

    For non-linear friction (vertex, alpha != 1), where the decay is not exponential and no
    single rate exists: the rate then depends on the amplitude, as the jitter calibration's does.
    """
    from .matched import relaxation_time

    tau = relaxation_time(time_axis, amplitude)
    return (1.0 / tau if tau > 0 else math.nan), math.nan, 0


def _first_duration(scene: Scene, model: str, wavenumber_sqrt_a: float) -> float:
    """A run of about 2.5 / Gamma, in the model's time [s or MCS]; k in 1 / sqrt(A)."""
    if model == "potts":
        return 2.5 * POTTS_MCS_PER_PIXEL * scene["potts.pixels_per_bubble"] / wavenumber_sqrt_a**2
    area, gap = scene["foam.bubble_area"], scene["foam.gap"]
    xi = scene["effects.friction.prefactor"] * scene["effects.friction.liquid_viscosity"]
    tension = scene["effects.tension.surface_tension"] * gap
    k = wavenumber_sqrt_a / math.sqrt(area)
    return 2.5 * xi / (VERTEX_GEOMETRIC_FACTOR * tension * k**2)


def _model_box(run: Any, model: str, box: np.ndarray) -> tuple[float, float]:
    """(Lx, Ly) in the model's length: the lattice (Potts rounds the box), else box x sqrt(A)."""
    if model == "potts":
        rows, cols = run.summary_extra["lattice_shape"]
        return float(cols), float(rows)
    return float(box[0]) * run.length_scale, float(box[1]) * run.length_scale


def wave_velocity_scale(
    scene: Scene,
    model: str,
    seeds: int | None = None,
    amplitude: float = WAVE_AMPLITUDE,
    periods: int = WAVE_PERIODS,
):
    """Measure V* = Gamma / (k^2 sqrt(A)) of ``model`` on ``scene``'s honeycomb.

    Each seed runs the wave and the unperturbed foam for one sample interval (its centroids at
    t = 0 are the reference); Gamma is fitted to the amplitude averaged over the seeds (a
    single Potts seed's curve is noisy enough to move its own fit window), with a jackknife
    error over the seeds (one seed: the fit's error). All seeds are run again twice as long, up
    to three times, until the fit window fits in the run. Runs are in this process, not cached.

    Returns
    -------
    compare.matched.VelocityScale
        ``tau`` = 1 / Gamma, ``taus`` each seed's own fit (NaN where its curve alone gives
        none), ``method`` "shear_wave", ``detail`` with Gamma, k [1 / model length], the
        amplitude, m, the seeds, the run length and the T1s during the runs.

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
    duration, seconds = _first_duration(scene, model, k_sqrt_a), 0.0
    linear = model == "potts" or abs(scene["effects.friction.exponent"] - 1.0) < 1e-12
    rate = decay_rate if linear else _one_over_e_rate
    for _ in range(4 if linear else 8):
        curves, t1s = [], 0
        for j in range(seeds):
            seed = scene["foam.seed"] + j
            start = time.perf_counter()
            wave = api.run(wave_scene(scene, model, seed, amplitude, periods, duration), model)
            still = api.run(
                wave_scene(scene, model, seed, 0.0, periods, duration / WAVE_SAMPLES[model]),
                model,
            )
            seconds += time.perf_counter() - start
            run = wave.model_run
            sides = _model_box(run, model, box)
            curves.append(
                wave_amplitude(run.centroids, still.model_run.centroids[0], sides, periods)
            )
            t1s += int(wave.trajectory["t1_total"].iloc[-1])
        times = wave.trajectory["time"].to_numpy(float)
        times = times - times[0]
        curves_array = np.array(curves)
        gamma, gamma_err, points = rate(times, curves_array.mean(axis=0))
        if math.isfinite(gamma):
            break
        duration *= 2.0
    if not math.isfinite(gamma):
        raise RuntimeError(
            f"{model}: the shear wave's mean amplitude over {seeds} seeds did not decay past "
            f"{FIT_END:g} / Gamma in {duration:g} model time units; no velocity scale"
        )
    if seeds > 1:
        # Jackknife over the seeds: the thermal noise of each seed's curve is the error.
        leave_out = np.array(
            [rate(times, np.delete(curves_array, j, axis=0).mean(axis=0))[0] for j in range(seeds)]
        )
        gamma_err = float(np.sqrt((seeds - 1) / seeds * np.nansum((leave_out - gamma) ** 2)))
    length_scale = run.length_scale
    k = k_sqrt_a / length_scale
    mean_tau = 1.0 / gamma
    tau_err = mean_tau * gamma_err / gamma
    per_seed = tuple(1.0 / rate(times, c)[0] for c in curves_array)
    velocity = gamma / (k**2 * length_scale)
    return VelocityScale(
        velocity=velocity,
        stderr=velocity * tau_err / mean_tau,
        tau=mean_tau,
        tau_stderr=tau_err,
        taus=per_seed,
        length_scale=float(length_scale),
        cpu_seconds=seconds,
        method="shear_wave",
        detail={
            "gamma": gamma,
            "gamma_stderr": gamma_err,
            "fit_points": points,
            "rate": "exponential fit" if linear else "1 / (1/e time): friction not linear",
            "duration": duration,
            "wavenumber": k,
            "amplitude_sqrt_a": amplitude,
            "periods": periods,
            "seeds": seeds,
            "t1_during_runs": t1s,
        },
    )
