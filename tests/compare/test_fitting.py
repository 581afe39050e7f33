"""Fits and block averages (compare.fitting) on synthetic data with known answers."""

import math

import numpy as np
import pytest

from compare import fitting, theory

TRUE_THRESHOLD, TRUE_PREFACTOR, SIZE_RATIO = 0.1, 0.2, 3.0
V0 = np.geomspace(0.11, 1.0, 12)


def synthetic(law, rng):
    clean = TRUE_PREFACTOR * V0 * SIZE_RATIO * law(TRUE_THRESHOLD / V0)
    sigma = 0.05 * clean + 0.002
    return clean + sigma * rng.standard_normal(V0.size), sigma


def coverage(fit, law, trials, seed):
    """Fraction of fits whose v_th and c lie within one stated standard error of the truth."""
    rng = np.random.default_rng(seed)
    inside = np.zeros(2)
    chi2 = []
    for _ in range(trials):
        data, sigma = synthetic(law, rng)
        result = fit(V0, data, sigma, SIZE_RATIO)
        inside += [
            abs(result.v_threshold - TRUE_THRESHOLD) < result.v_threshold_stderr,
            abs(result.prefactor - TRUE_PREFACTOR) < result.prefactor_stderr,
        ]
        chi2.append(result.reduced_chi2)
    return inside / trials, float(np.mean(chi2))


def test_approx_fit_recovers_threshold_and_prefactor_within_stated_errors():
    # 68 % of fits should fall within 1 sigma; with 200 trials the binomial spread is 3.3 %.
    fraction, mean_chi2 = coverage(
        fitting.fit_velocity_law_approx, theory.relative_velocity_approx, 200, seed=7
    )
    assert np.all((fraction > 0.58) & (fraction < 0.78)), fraction
    assert mean_chi2 == pytest.approx(1.0, abs=0.1)


def test_exact_fit_recovers_threshold_and_prefactor_within_stated_errors():
    def law(x):
        return theory.relative_velocity_exact(x, SIZE_RATIO)

    fraction, mean_chi2 = coverage(fitting.fit_velocity_law_exact, law, 80, seed=8)
    assert np.all((fraction > 0.52) & (fraction < 0.84)), fraction  # 80 trials: spread 5 %
    assert mean_chi2 == pytest.approx(1.0, abs=0.15)


def test_noise_free_fit_is_exact_and_residuals_vanish():
    clean = TRUE_PREFACTOR * V0 * SIZE_RATIO * theory.relative_velocity_approx(TRUE_THRESHOLD / V0)
    result = fitting.fit_velocity_law_approx(V0, clean, 0.01 * clean, SIZE_RATIO)
    assert result.v_threshold == pytest.approx(TRUE_THRESHOLD, rel=1e-7)
    assert result.prefactor == pytest.approx(TRUE_PREFACTOR, rel=1e-7)
    assert result.max_residual_fraction < 1e-7
    assert np.allclose(result.predict(V0), clean, rtol=1e-7)
    assert result.to_dict()["law"] == "anal_approx"


def test_relative_weights_give_errors_independent_of_the_sigma_scale():
    rng = np.random.default_rng(9)
    data, sigma = synthetic(theory.relative_velocity_approx, rng)
    small = fitting.fit_velocity_law_approx(V0, data, sigma, SIZE_RATIO, absolute_sigma=False)
    large = fitting.fit_velocity_law_approx(V0, data, 10 * sigma, SIZE_RATIO, absolute_sigma=False)
    absolute = fitting.fit_velocity_law_approx(V0, data, sigma, SIZE_RATIO)
    assert large.v_threshold_stderr == pytest.approx(small.v_threshold_stderr, rel=1e-6)
    ratio = small.prefactor_stderr / absolute.prefactor_stderr
    assert ratio == pytest.approx(math.sqrt(absolute.reduced_chi2), rel=1e-6)


def test_fitting_approx_law_to_exact_data_leaves_a_shape_residual():
    """The two laws differ in shape (test_theory): fitting one to the other's exact values
    leaves residuals of a few percent of the mean, and a biased prefactor."""
    clean = 0.25 * V0 * SIZE_RATIO * theory.relative_velocity_exact(TRUE_THRESHOLD / V0, SIZE_RATIO)
    result = fitting.fit_velocity_law_approx(V0, clean, 0.03 * clean, SIZE_RATIO)
    # Measured: max residual 18.1 % of the mean (at the point nearest threshold), prefactor
    # 0.298 = 1.19 x the true 0.25. The paper found the opposite order (0.2 approx, 0.25 exact):
    # its eq anal_exact as printed is not the one derived here (see compare.theory).
    assert result.max_residual_fraction == pytest.approx(0.181, abs=0.01)
    assert result.prefactor == pytest.approx(0.298, abs=0.005)


def test_reduced_form_maps_the_law_onto_prefactor_times_f():
    clean = TRUE_PREFACTOR * V0 * SIZE_RATIO * theory.relative_velocity_approx(TRUE_THRESHOLD / V0)
    reduced = fitting.reduced_relative_velocity(V0, clean, 0.1 * clean, SIZE_RATIO, TRUE_THRESHOLD)
    assert np.allclose(reduced.x, TRUE_THRESHOLD / V0)
    assert np.allclose(reduced.y, TRUE_PREFACTOR * theory.relative_velocity_approx(reduced.x))
    assert np.allclose(reduced.y_err, 0.1 * reduced.y)


def test_velocity_fit_rejects_bad_input():
    with pytest.raises(ValueError, match="n >= 3"):
        fitting.fit_velocity_law_approx([0.2, 0.3], [0.1, 0.2], [0.01, 0.01], 3.0)
    with pytest.raises(ValueError, match="stderr"):
        fitting.fit_velocity_law_approx([0.2, 0.3, 0.4], [0.1, 0.2, 0.3], [0.01, 0.0, 0.01], 3.0)
    with pytest.raises(ValueError, match="v0"):
        fitting.fit_velocity_law_approx([-0.2, 0.3, 0.4], [0.1, 0.2, 0.3], [0.01] * 3, 3.0)


def test_power_law_exponent_within_stated_uncertainty():
    rng = np.random.default_rng(11)
    ratios = np.array([2.0, 2.5, 3.0, 4.0, 5.0, 6.5])
    log_sigma = np.full(ratios.size, 0.05)
    inside, trials = 0, 400
    for _ in range(trials):
        thresholds = 2.0 * ratios**-3.0 * np.exp(log_sigma * rng.standard_normal(ratios.size))
        fit = fitting.fit_power_law(ratios, thresholds, log_sigma)
        inside += abs(fit.exponent + 3.0) < fit.exponent_stderr
    assert 0.62 < inside / trials < 0.74  # 68 %, binomial spread 2.3 %
    # Analytic stderr of a slope: sigma / sqrt(sum (ln x - mean)^2).
    spread = np.log(ratios) - np.log(ratios).mean()
    assert fit.exponent_stderr == pytest.approx(0.05 / math.sqrt(np.sum(spread**2)), rel=1e-10)


def test_power_law_without_errors_uses_scatter():
    ratios = np.array([2.0, 3.0, 4.0, 6.0])
    exact = fitting.fit_power_law(ratios, 0.7 * ratios**-1.5)
    assert exact.exponent == pytest.approx(-1.5, abs=1e-12)
    assert exact.prefactor == pytest.approx(0.7, rel=1e-12)
    assert exact.exponent_stderr < 1e-12
    with pytest.raises(ValueError, match="n >= 3"):
        fitting.fit_power_law([2.0, 3.0], [1.0, 0.5])


def test_block_average_stderr_matches_white_noise_value():
    rng = np.random.default_rng(5)
    n_samples, sigma, trials = 4000, 2.0, 1000
    means, variances = [], []
    for _ in range(trials):
        mean, stderr = fitting.block_average(sigma * rng.standard_normal(n_samples) + 1.0, 20)
        means.append(mean)
        variances.append(stderr**2)
    expected = sigma / math.sqrt(n_samples)  # 0.0316
    # stderr^2 is unbiased: its mean over 1000 trials has a 1.0 % relative spread.
    assert math.sqrt(np.mean(variances)) == pytest.approx(expected, rel=0.03)
    assert np.std(means) == pytest.approx(expected, rel=0.08)  # spread of the estimate: 2.2 %
    assert np.mean(means) == pytest.approx(1.0, abs=4 * expected / math.sqrt(trials))


def test_block_average_sees_correlations_that_a_naive_error_misses():
    """AR(1) noise with phi = 0.9: the error of the mean is sqrt((1+phi)/(1-phi)) = 4.36 times
    the naive sigma/sqrt(n). Blocks of 500 samples (50 correlation times) recover it."""
    rng = np.random.default_rng(6)
    phi, n_samples, trials = 0.9, 10000, 200
    stderrs, means = [], []
    for _ in range(trials):
        kicks = rng.standard_normal(n_samples) * math.sqrt(1 - phi**2)
        series = np.empty(n_samples)
        series[0] = rng.standard_normal()
        for i in range(1, n_samples):
            series[i] = phi * series[i - 1] + kicks[i]
        mean, stderr = fitting.block_average(series, 20)
        means.append(mean)
        stderrs.append(stderr)
    expected = math.sqrt((1 + phi) / (1 - phi)) / math.sqrt(n_samples)
    assert math.sqrt(np.mean(np.square(stderrs))) == pytest.approx(expected, rel=0.08)
    assert np.std(means) == pytest.approx(expected, rel=0.15)


def test_block_average_rejects_bad_input():
    with pytest.raises(ValueError, match="n_blocks"):
        fitting.block_average(np.ones(10), 1)
    with pytest.raises(ValueError, match="fewer than n_blocks"):
        fitting.block_average(np.ones(3), 5)


def test_cycle_average_of_a_sawtooth_matches_the_analytic_mean():
    """v - v0 = A exp(-(t - t_k)/tau) in each cycle (eq vdetexp), cycles of random length."""
    rng = np.random.default_rng(3)
    amplitude, tau = 2.0, 0.3
    durations = rng.uniform(0.5, 1.5, 12)
    starts = np.concatenate([[0.2], 0.2 + np.cumsum(durations)])
    time = np.linspace(0.0, starts[-1] + 0.3, 200001)
    cycle = np.searchsorted(starts, time, side="right") - 1
    since = time - starts[np.clip(cycle, 0, None)]
    values = np.where(cycle >= 0, amplitude * np.exp(-since / tau), 0.0)
    # T1 avalanches: each boundary comes with two more T1s within 0.01.
    t1_times = np.concatenate([starts, starts + 0.004, starts + 0.009])
    result = fitting.cycle_block_average(time, values, t1_times, min_cycle_duration=0.05)
    assert result.n_cycles == 12
    assert np.allclose(result.boundaries, starts)
    per_cycle = amplitude * tau * (1 - np.exp(-durations / tau)) / durations
    assert np.allclose(result.cycle_means, per_cycle, rtol=1e-4)
    expected = np.sum(per_cycle * durations) / np.sum(durations)
    assert result.mean == pytest.approx(expected, rel=1e-4)


def test_cycle_average_stderr_matches_cycle_to_cycle_scatter():
    """Equal cycles with independent levels: the standard error is spread / sqrt(n_cycles)."""
    rng = np.random.default_rng(4)
    n_levels, level_spread, trials = 16, 0.5, 500
    time = (np.arange(n_levels * 40) + 0.5) / 40  # samples between the integer boundaries
    boundaries = np.arange(1.0, n_levels)  # inside the samples: 14 complete cycles
    variances, means = [], []
    for _ in range(trials):
        levels = 1.0 + level_spread * rng.standard_normal(n_levels)
        result = fitting.cycle_block_average(time, levels[time.astype(int)], boundaries)
        variances.append(result.stderr**2)
        means.append(result.mean)
    expected = level_spread / math.sqrt(result.n_cycles)
    assert result.n_cycles == 14
    assert math.sqrt(np.mean(variances)) == pytest.approx(expected, rel=0.05)  # spread 1.7 %
    assert np.std(means) == pytest.approx(expected, rel=0.1)  # spread 3.2 %


def test_cycle_average_needs_a_complete_cycle():
    time = np.linspace(0, 10, 101)
    with pytest.raises(ValueError, match="complete cycle"):
        fitting.cycle_block_average(time, np.ones_like(time), [5.0])
