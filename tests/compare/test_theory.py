"""The paper's analytic laws (compare.theory): limits, the exact solution, scalings, fields."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from compare import theory


# --------------------------------------------------------------------------- eq anal_approx
def test_anal_approx_vanishes_at_threshold():
    f = theory.relative_velocity_approx
    assert f(1.0 - 1e-9) < 0.06  # -1/ln(1e-9) = 0.048: the log-steep onset
    assert f(1.0 - 1e-15) < 0.03
    assert f(1.0) == 0.0 and f(1.5) == 0.0  # below threshold: plug flow


def test_anal_approx_small_x_expansion_without_cancellation():
    f = theory.relative_velocity_approx
    x = 1e-3
    assert abs(f(x) - (1.0 - x / 2.0)) < 1e-6
    assert abs(f(x) - (1.0 - x / 2.0 - x**2 / 12.0)) < 1e-10
    assert f(0.0) == 1.0
    assert abs(f(1e-12) - (1.0 - 0.5e-12)) < 1e-15  # log(1 - x) would lose every digit here


def test_anal_approx_decreases_monotonically():
    values = theory.relative_velocity_approx(np.linspace(0.0, 1.0 - 1e-12, 2001))
    assert np.all(np.diff(values) < 0)


def test_anal_approx_rejects_negative_or_nan():
    for bad in (-0.1, float("nan")):
        with pytest.raises(ValueError, match="x"):
            theory.relative_velocity_approx(bad)


def test_constant_viscosity_cycle_gives_anal_approx_times_one_minus_d_over_big_d():
    """Integrate eq eq_mouv at constant eta; the mean over a cycle is (1 - d/D) f(x).

    Dimensionless, time unit tau = d D eta / (gamma h): v = D/d - s, s = int (v - 1) dt, the
    cycle ends at s = D/(v0 tau) = (D/d - 1) x. The paper's eq anal_approx drops 1 - d/D (D >> d).
    """
    ratio, x = 3.0, 0.6
    end = (ratio - 1.0) * x

    def reach_end(_t, s):
        return s[0] - end

    reach_end.terminal = True
    sol = solve_ivp(
        lambda _t, s: [ratio - s[0] - 1.0],
        (0, 100),
        [0.0],
        events=reach_end,
        rtol=1e-12,
        atol=1e-14,
    )
    mean_relative = end / sol.t_events[0][0]
    expected = (1.0 - 1.0 / ratio) * float(theory.relative_velocity_approx(x)) * ratio
    assert mean_relative == pytest.approx(expected, rel=1e-9)


# --------------------------------------------------------------------------- exact solution
def test_h_function_derivative_is_inverse_of_eq_mouv_adim_der():
    v = np.array([1.01, 1.5, 3.0, 10.0, 300.0])
    step = 1e-6 * v
    numeric = (theory.h_function(v + step) - theory.h_function(v - step)) / (2 * step)
    assert np.allclose(numeric, -1.0 / (v ** (4 / 3) - v ** (1 / 3)), rtol=1e-7)
    with pytest.raises(ValueError, match="v/v0 > 1"):
        theory.h_function(1.0)


@pytest.mark.parametrize("ratio", [1.5, 3.0, 10.0])
@pytest.mark.parametrize("x", [0.1, 0.5, 0.95])
def test_h_solution_matches_direct_integration_of_eq_mouv_adim(ratio, x):
    duration = float(theory.exact_cycle_duration(x, ratio))
    time = np.linspace(0.0, duration, 101)
    analytic = theory.exact_velocity(time, ratio)
    numeric = theory.integrate_exact_cycle(ratio, time)
    assert np.max(np.abs(analytic / numeric.velocity - 1.0)) < 1e-6
    # End of the cycle: the displacement reaches delta_max = D exactly when H says it does.
    assert numeric.displacement[-1] == pytest.approx(
        float(theory.exact_cycle_displacement(x, ratio)), rel=1e-8
    )
    assert analytic[-1] == pytest.approx(float(theory.exact_cycle_end_velocity(x, ratio)), rel=1e-9)


def test_dimensional_eq_mouv_cycle_gives_anal_exact():
    """Integrate eq eq_mouv itself in SI units with eta(v) = eta1 (v/v1)^(-1/3), until the LB
    displacement reaches D; D / t_max must equal v0 (D/d) relative_velocity_exact(v_th/v0).

    This checks the whole reduction: the threshold eta(v_th) v_th = gamma h / (D - d), the time
    unit (2/3) d D eta(v0)/(gamma h) and the corrected eq eq_mouv_adim.
    """
    gamma, h, d, big = 0.03, 2e-3, 1e-2, 3e-2
    eta1, v1 = 0.05, 1e-2

    def friction(v):  # eta(v) v [N/m]
        return eta1 * v1 ** (1 / 3) * v ** (2 / 3)

    v_th = (gamma * h / ((big - d) * eta1 * v1 ** (1 / 3))) ** 1.5
    v0 = 2.5 * v_th
    drive = friction(v0) * big**2 / d

    def rate(_t, delta):  # d delta / dt = v - v0, v from eq eq_mouv
        return [((drive - gamma * h * delta[0] / d) / (big * eta1 * v1 ** (1 / 3))) ** 1.5 - v0]

    def reach_big(_t, delta):
        return delta[0] - big

    reach_big.terminal = True
    guess = 1e4 * theory.exact_time_unit(d, big, friction(v0) / v0, gamma, h)
    sol = solve_ivp(rate, (0, guess), [0.0], events=reach_big, rtol=1e-12, atol=1e-15)
    t_max = sol.t_events[0][0]
    expected = v0 * big / d * float(theory.relative_velocity_exact(v_th / v0, big / d))
    assert big / t_max == pytest.approx(expected, rel=1e-7)
    tau = theory.exact_time_unit(d, big, friction(v0) / v0, gamma, h)
    assert t_max / tau == pytest.approx(float(theory.exact_cycle_duration(v_th / v0, 3.0)), 1e-7)


def test_paper_printed_eq_mouv_adim_fails_at_t0_and_the_corrected_one_holds():
    ratio = 3.0
    v0 = theory.exact_initial_velocity(ratio)
    printed = ratio - 1.5 * v0 ** (2 / 3)  # must equal int_0^0 (v - 1) dt = 0
    corrected = 1.5 * (ratio - v0 ** (2 / 3))
    assert printed == pytest.approx(-ratio / 2)
    assert corrected == pytest.approx(0.0, abs=1e-12)


def test_exact_law_limits():
    ratio = 3.0
    f = theory.relative_velocity_exact
    assert f(0.0, ratio) == pytest.approx((ratio**1.5 - 1) / ratio, rel=1e-12)
    assert f(1e-8, ratio) == pytest.approx((ratio**1.5 - 1) / ratio, rel=1e-4)
    assert f(1.0 - 1e-9, ratio) < 0.06 and f(1.0, ratio) == 0.0
    values = f(np.linspace(1e-6, 1.0 - 1e-9, 3001), ratio)
    assert np.all(np.diff(values) < 0)  # monotone, including across the quadrature switch


def test_exact_and_approximate_laws_differ_by_a_few_percent_in_shape():
    """The paper: the approximate law "differs only by few percents from the exact one".

    Measured at D/d = 3 over x = v_th/v0 in [0.1, 0.9] (both with the same threshold):
    - raw, the exact law is 1.3 % to 27.3 % above eq anal_approx;
    - with a free prefactor for each (the paper fits one to each, Fig vdev0fit), the shapes
      differ by 11.3 % at most (minimax prefactor 0.875) and 6.4 % rms (least squares 0.889).
    The brief's 10 % bound on the maximum is not met (11.3 %); the rms figure is the "few
    percents". No parameter was tuned; the numbers are asserted to 0.5 %.
    """
    x = np.linspace(0.1, 0.9, 201)
    exact = theory.relative_velocity_exact(x, 3.0)
    approx = theory.relative_velocity_approx(x)
    ratio = exact / approx
    assert ratio.min() - 1 == pytest.approx(0.013, abs=0.005)
    assert ratio.max() - 1 == pytest.approx(0.273, abs=0.005)
    minimax = minimize_scalar(
        lambda c: np.max(np.abs(c * ratio - 1)), bounds=(0.5, 1.5), method="bounded"
    )
    assert minimax.fun == pytest.approx(0.113, abs=0.005)
    best = np.sum(ratio) / np.sum(ratio**2)
    rms = np.sqrt(np.mean((best * ratio - 1) ** 2))
    assert rms == pytest.approx(0.064, abs=0.005) and rms < 0.07


def test_exact_cycle_duration_branches_agree():
    # The short-cycle quadrature and the H difference must agree where the switch happens.
    ratio = 3.0
    u_start = math.sqrt(ratio)
    for x in (1e-3, 0.05, 0.2):
        u_end = np.cbrt(theory.exact_cycle_end_velocity(x, ratio))
        by_h = theory.h_function(u_end**3) - theory.h_function(u_start**3)
        by_rule = theory.exact_cycle_duration(x, ratio)
        assert by_rule == pytest.approx(float(by_h), rel=1e-9)


# --------------------------------------------------------------------------- sizes
def test_size_reading_gives_paper_ratio_3_for_an_lb_of_20_areas():
    sizes = theory.bubble_sizes(small_area=2.0, lb_area=40.0)
    assert round(sizes.ratio) == 3  # the paper quotes one significant figure
    assert sizes.ratio == pytest.approx(2.7113, abs=1e-4)
    readings = theory.bubble_size_readings(20.0)
    assert readings["adopted"] == pytest.approx(sizes.ratio)
    # Treating d and D alike gives sqrt(20): that is not what the paper meant.
    assert readings["disc diameters (both)"] == pytest.approx(math.sqrt(20.0))
    with pytest.raises(ValueError, match="lb_area"):
        theory.bubble_sizes(1.0, 0.5)


def test_capillary_number():
    assert theory.capillary_number(1e-3, 1e-2, 0.03) == pytest.approx(1e-3 / 3)
    with pytest.raises(ValueError, match="surface_tension"):
        theory.capillary_number(1e-3, 1e-2, 0.0)


# --------------------------------------------------------------------------- threshold scaling
def test_vth_exponents_span_the_paper_range():
    bubble, large = theory.ThresholdLength.BUBBLE, theory.ThresholdLength.LARGE_BUBBLE
    assert theory.threshold_exponent(0.5, bubble) == -4.0
    assert theory.threshold_exponent(0.66, large) == pytest.approx(-1.5, abs=0.02)
    assert theory.threshold_exponent(theory.VERTEX_FRICTION_EXPONENT, bubble) == pytest.approx(-3)
    # The function's log-log slope in D is the stated exponent.
    sizes = np.array([2.0, 4.0])
    for alpha in theory.FRICTION_EXPONENT_RANGE:
        for length in (bubble, large):
            ca = theory.threshold_capillary_number(0.1, 1.0, sizes, alpha, length)
            slope = np.log(ca[1] / ca[0]) / np.log(2.0)
            assert slope == pytest.approx(theory.threshold_exponent(alpha, length), rel=1e-12)


def test_experimental_threshold_fit():
    ca = theory.experimental_threshold_capillary_number(np.array([0.1, 0.1]), np.array([1.0, 2.0]))
    assert ca[0] == pytest.approx(68 * 0.1**3.7, rel=1e-12)
    assert np.log(ca[1] / ca[0]) / np.log(2.0) == pytest.approx(-3.7)


# --------------------------------------------------------------------------- driving force
def test_driving_force_balances_lb_friction_at_plug_flow_displacement():
    """eq eq_delta: at the plug-flow delta = eta v0 D (D - d)/(gamma h), F_x = D eta v0."""
    eta, v0, d, big, gamma, h = 0.05, 0.01, 0.01, 0.03, 0.03, 0.002
    delta = eta * v0 * big * (big - d) / (gamma * h)
    force = theory.driving_force(eta, v0, d, big, gamma, h, delta)
    assert force == pytest.approx(big * eta * v0, rel=1e-12)


def test_faxen_denominator_value_and_domain():
    assert theory.faxen_denominator(1.0, 5.0) == pytest.approx(
        math.log(10.0) - 0.9157 + 0.4325 * 0.04, rel=1e-12
    )
    with pytest.raises(ValueError, match="half_width"):
        theory.faxen_denominator(1.0, 0.4)


# --------------------------------------------------------------------------- pressure fields
def test_defect_pressure_signs_and_hexagon():
    r = np.array([2.0, 4.0])
    assert np.all(theory.defect_pressure(r, 6, 0.03, 1.0) == 0.0)
    five = theory.defect_pressure(r, 5, 0.03, 1.0)
    assert five[1] < five[0] < 0.0  # higher pressure near the 5-sided bubble: Laplace
    assert five[0] == pytest.approx(-0.03 * math.pi / 3 * math.log(2.0))


def test_neutral_defect_cluster_is_a_quadrupole_far_away():
    """An LB with n sides and n - 6 five-sided neighbours on its two flanks (y = +-a).

    Total topological charge 0 and no dipole: far away the superposed log fields of eq pmoinsp0
    fall as (y^2 - x^2)/r^4, the harmonic part of the paper's LB formula.
    """
    n_lb, a = 8, 1.0
    angle = np.linspace(0, 2 * np.pi, 9)[:-1]
    r = 200.0
    x, y = r * np.cos(angle), r * np.sin(angle)
    total = theory.defect_pressure(np.hypot(x, y), n_lb, 1.0, 1.0)
    for side in (+a, -a):
        total = total + (n_lb - 6) / 2 * theory.defect_pressure(np.hypot(x, y - side), 5, 1.0, 1.0)
    shape = (y**2 - x**2) / r**4
    coefficient = total[0] / shape[0]
    # Next order is (a/r)^2 = 2.5e-5 relative.
    assert np.allclose(total, coefficient * shape, rtol=1e-4, atol=1e-4 * np.abs(total).max())
    along_axis = theory.lb_quadrupole_pressure(np.array([2.0, 4.0]), 0.0, n_lb, 1.0, 1.0)
    assert np.allclose(along_axis, -n_lb / np.array([4.0, 16.0]))


def test_dynamic_pressure_balances_viscous_stress_and_its_dipole_is_harmonic():
    eta, v0, d, big, h = 0.05, 0.01, 0.01, 0.03, 0.002

    def field(x, y):
        return theory.dynamic_pressure(x, y, 0.0, 0.0, eta, v0, d, big, h)

    step = 1e-4
    far = 100.0
    gradient = (field(far + step, 0.3) - field(far - step, 0.3)) / (2 * step)
    assert -h * gradient == pytest.approx(eta * v0 / d, rel=1e-6)
    x, y = 0.07, -0.04
    laplacian = (
        field(x + step, y) + field(x - step, y) + field(x, y + step) + field(x, y - step)
    ) - 4 * field(x, y)
    dipole_scale = eta * v0 / d * big**2 / (2 * math.pi * h) / (x**2 + y**2) ** 1.5
    assert abs(laplacian / step**2) < 1e-5 * dipole_scale
