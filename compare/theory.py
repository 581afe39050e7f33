"""The analytic laws of Cantat & Delannay, Eur. Phys. J. E 18, 55 (2005), as tested functions.

Equation labels (``anal_approx``, ``eq_mouv``, ...) are the ``\\label``\\ s of the paper's LaTeX
source in ``/work/shared/reference``. Symbols: ``d`` small-bubble size, ``D`` large-bubble (LB)
size (both defined once, in :func:`bubble_sizes`), ``h`` gap between the plates, ``gamma`` surface
tension, ``eta(v)`` effective viscosity of the Plateau-border friction (force per unit border
length ``eta(v) v``), ``v0`` mean flow velocity, ``v_th`` threshold velocity.

Misprints of the paper, found while deriving these functions (each is checked in the tests):

- Appendix ``sol_exacte``: eq ``eq_mouv_adim`` reads ``int_0^t (v-1) dt = D/d - (3/2) v^(2/3)``,
  which is not zero at t = 0 for the stated ``v(0) = (D/d)^(3/2)``. Deriving it from eq
  ``eq_mouv`` with ``eta ~ v^(-1/3)`` gives ``int_0^t (v-1) dt = (3/2) (D/d - v^(2/3))`` in the
  time unit ``tau = (2/3) d D eta(v0) / (gamma h)`` (the paper's ``tau`` lacks the 2/3). Its
  derivative is the paper's eq ``eq_mouv_adim_der``, so the H-function solution stands; the end of
  cycle ``v(t_m)`` and eq ``anal_exact`` are re-derived here (:func:`exact_cycle_end_velocity`).
- eq ``barP`` is ``h`` times a pressure (it must balance ``eta v0 x / d`` in eq ``eqmot``);
  :func:`dynamic_pressure` divides by the gap to return a pressure.
- The sentence before eq ``pmoinsp0`` ("n > 6 has larger pressure") contradicts the equation it
  introduces (and Laplace's law); the equation is implemented as printed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

__all__ = [
    "BubbleSizes",
    "bubble_sizes",
    "bubble_size_readings",
    "capillary_number",
    "relative_velocity_approx",
    "relaxation_time",
    "exact_time_unit",
    "h_function",
    "exact_initial_velocity",
    "exact_cycle_displacement",
    "exact_cycle_end_velocity",
    "exact_cycle_duration",
    "exact_velocity",
    "relative_velocity_exact",
    "integrate_exact_cycle",
    "ExactCycle",
    "ThresholdLength",
    "threshold_capillary_number",
    "threshold_exponent",
    "predicted_size_exponents",
    "LINEAR_FRICTION_EXPONENT",
    "experimental_threshold_capillary_number",
    "EXPERIMENTAL_THRESHOLD_PREFACTOR",
    "EXPERIMENTAL_THRESHOLD_EXPONENT",
    "FRICTION_EXPONENT_RANGE",
    "VERTEX_FRICTION_EXPONENT",
    "faxen_denominator",
    "driving_force",
    "defect_pressure",
    "lb_quadrupole_pressure",
    "dynamic_pressure",
]

SQRT3 = math.sqrt(3.0)
# Regular hexagon of area A: edge L = sqrt(2 A / (3 sqrt 3)); three films belong to each bubble.
HEXAGON_EDGE_PER_SQRT_AREA = math.sqrt(2.0 / (3.0 * SQRT3))

EXPERIMENTAL_THRESHOLD_PREFACTOR = 68.0
"""Prefactor of the experimental fit Ca_th = 68 (h/D)^3.7 (Fig seuil_expe)."""
EXPERIMENTAL_THRESHOLD_EXPONENT = 3.7
"""Exponent of (h/D) in the experimental fit; the exponent of D is minus this."""
FRICTION_EXPONENT_RANGE = (0.5, 0.66)
"""Range of alpha in eta(v) v ~ gamma Ca^alpha quoted in section par_seuil."""
VERTEX_FRICTION_EXPONENT = 2.0 / 3.0
"""alpha of the vertex model: friction ~ v^(2/3) (eq Fv)."""

# Faxen's cylinder between two walls, appendix eq forcehydro: ln(2L/D) - 0.9157 + 1.73 D^2/(2L)^2.
# The main text (eq drivingforce2) rounds these to 0.91 and 0.43 D^2/L^2.
FAXEN_CONSTANT = 0.9157
FAXEN_QUADRATIC = 1.73 / 4.0


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} = {value!r} is not allowed: expected a finite number > 0")
    return value


def _finite_array(name: str, value: ArrayLike, minimum: float | None = None) -> NDArray:
    array = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains non-finite values: {array[~np.isfinite(array)][:3]}")
    if minimum is not None and np.any(array < minimum):
        raise ValueError(
            f"{name} = {array[array < minimum][:3]} is not allowed: expected values >= {minimum}"
        )
    return array


# --------------------------------------------------------------------------- sizes, Ca


@dataclass(frozen=True)
class BubbleSizes:
    """The sizes d and D used everywhere in foamflow (see :func:`bubble_sizes`).

    Attributes
    ----------
    small_area, lb_area : float
        Areas of a small bubble and of the LB [length^2].
    bubble_size : float
        d: film (Plateau-border) length per small bubble [length].
    lb_size : float
        D: diameter of the disc of the LB's area [length].
    """

    small_area: float
    lb_area: float
    bubble_size: float
    lb_size: float

    @property
    def ratio(self) -> float:
        """D/d [-]."""
        return self.lb_size / self.bubble_size


def bubble_sizes(small_area: float, lb_area: float) -> BubbleSizes:
    """d and D from the small-bubble and LB areas: the one definition used in foamflow.

    Reading adopted: D is the diameter of the disc of the LB's area (the paper's internal system
    "a disc of diameter D centred at the LB position"), d is the film length per small bubble in
    the hexagonal foam, three edges of the hexagon:

    .. math:: D = \\sqrt{4 A_{LB} / \\pi}, \\qquad d = 3 L = \\sqrt{2 \\sqrt{3} A}

    For ``lb_area = 20 * small_area`` this gives D/d = 2.71, the paper's "D/d is 3" to the one
    significant figure it quotes (caption of Fig vdev0fit, LB area 20 A in section qualitative).
    Why this reading: readings that treat both sizes alike (two disc diameters, two sqrt(areas),
    two hexagon widths) all give sqrt(20) = 4.47, so the paper did not; the paper calls d both
    "typical bubble size" (eq Fvsurf) and "typical edge length" (eq fract_liq), and the film
    length of one bubble is the length that sets its share of the plate friction. Of the readings
    listed by :func:`bubble_size_readings`, those that round to 3 are this one (2.71), LB radius
    over sqrt(A) (2.52) and LB radius over the isotropic friction length (2.99); the first is the
    only one that keeps D a diameter. The reading does not change fitted exponents of v_th
    against D/d (d is fixed in a size scan), only prefactors: a prefactor of eq anal_approx
    fitted with D/d = 2.71 equals the paper's convention (D/d = 3) times 3/2.71 = 1.107, so the
    paper's 0.2 reads 0.22 here. eq anal_exact also depends on D/d through v(0) = (D/d)^(3/2),
    so its shape, not only its prefactor, follows the reading.

    Parameters
    ----------
    small_area : float
        Area of a small bubble [length^2], > 0.
    lb_area : float
        Area of the LB [length^2], > small_area.

    Returns
    -------
    BubbleSizes
    """
    small_area = _positive("small_area", small_area)
    lb_area = _positive("lb_area", lb_area)
    if lb_area <= small_area:
        raise ValueError(
            f"lb_area = {lb_area!r} is not allowed: the LB must be larger than a small bubble "
            f"(small_area = {small_area!r})"
        )
    bubble_size = 3.0 * HEXAGON_EDGE_PER_SQRT_AREA * math.sqrt(small_area)
    lb_size = math.sqrt(4.0 * lb_area / math.pi)
    return BubbleSizes(small_area, lb_area, bubble_size, lb_size)


def bubble_size_readings(area_ratio: float) -> dict[str, float]:
    """D/d under several readings of d and D, for an LB of ``area_ratio`` small-bubble areas.

    Parameters
    ----------
    area_ratio : float
        A_LB / A [-], > 1.

    Returns
    -------
    dict
        Reading name -> D/d [-]. ``"adopted"`` is the reading of :func:`bubble_sizes`.
    """
    area_ratio = _positive("area_ratio", area_ratio)
    edge = HEXAGON_EDGE_PER_SQRT_AREA  # per sqrt(A)
    lb_diameter = math.sqrt(4.0 * area_ratio / math.pi)
    lb_radius = lb_diameter / 2.0
    # Isotropic friction length: A over (film length per bubble * <|u.n|> = 2/pi), eq eq_f_visc.
    friction_length = 1.0 / (3.0 * edge * 2.0 / math.pi)
    return {
        "adopted": lb_diameter / (3.0 * edge),
        "disc diameters (both)": lb_diameter / math.sqrt(4.0 / math.pi),
        "LB diameter / hexagon edge": lb_diameter / edge,
        "LB diameter / centre spacing": lb_diameter / (SQRT3 * edge),
        "LB radius / hexagon edge": lb_radius / edge,
        "LB radius / disc diameter": lb_radius / math.sqrt(4.0 / math.pi),
        "LB radius / sqrt(A)": lb_radius,
        "LB radius / friction length": lb_radius / friction_length,
        "sqrt(A_LB) / film length": math.sqrt(area_ratio) / (3.0 * edge),
    }


def capillary_number(viscosity: ArrayLike, velocity: ArrayLike, surface_tension: float) -> NDArray:
    """Capillary number Ca = eta_w v / gamma (section par_seuil; "eta_w v / d" is a misprint).

    Parameters
    ----------
    viscosity : float or array
        Liquid viscosity eta_w [Pa s], > 0.
    velocity : float or array
        Velocity [m/s], >= 0.
    surface_tension : float
        gamma [N/m], > 0.

    Returns
    -------
    ndarray
        Ca [-], broadcast shape of the inputs.
    """
    viscosity = _finite_array("viscosity", viscosity)
    if np.any(viscosity <= 0):
        raise ValueError(f"viscosity = {viscosity} is not allowed: expected values > 0")
    velocity = _finite_array("velocity", velocity, minimum=0.0)
    return viscosity * velocity / _positive("surface_tension", surface_tension)


# --------------------------------------------------------------------------- anal_approx


def relative_velocity_approx(x: ArrayLike) -> NDArray:
    """Mean LB relative velocity at constant viscosity, eq anal_approx.

    .. math:: \\frac{\\langle v - v_0\\rangle}{v_0 D/d} = f(x) = \\frac{-x}{\\ln(1 - x)},
              \\qquad x = v_{th}/v_0

    f(0) = 1, f = 1 - x/2 - x^2/12 + O(x^3), f -> 0 like -1/ln(1-x) as x -> 1 (the log-steep
    onset). Below threshold (x >= 1) the flow is plug and 0 is returned. The derivation keeps
    v(0) - v0 = v0 D/d (D >> d); at finite D/d the same cycle gives (1 - d/D) f(x).

    Parameters
    ----------
    x : float or array
        v_th / v0 [-], >= 0.

    Returns
    -------
    ndarray
        Reduced relative velocity [-], same shape as ``x``.
    """
    x = _finite_array("x (= v_th/v0)", x, minimum=0.0)
    migrating = x < 1.0
    safe = np.where(migrating & (x > 0.0), x, 0.5)
    # log1p keeps full precision at small x, where log(1 - x) would cancel.
    value = -safe / np.log1p(-safe)
    return np.where(migrating, np.where(x > 0.0, value, 1.0), 0.0)


def relaxation_time(
    bubble_size: float,
    lb_size: float,
    effective_viscosity: float,
    surface_tension: float,
    gap: float,
) -> float:
    """Decay time of the LB velocity after a T1 at constant viscosity, eq vdetexp.

    tau = d D eta / (gamma h) [time]. The threshold velocity of the same model is
    v_th = d / tau = gamma h / (eta D), so x = v_th/v0 = d / (tau v0).

    Parameters
    ----------
    bubble_size, lb_size : float
        d and D [m].
    effective_viscosity : float
        eta [Pa s] (friction per unit Plateau-border length is eta v).
    surface_tension : float
        gamma [N/m].
    gap : float
        h [m].
    """
    return (
        _positive("bubble_size", bubble_size)
        * _positive("lb_size", lb_size)
        * _positive("effective_viscosity", effective_viscosity)
        / (_positive("surface_tension", surface_tension) * _positive("gap", gap))
    )


def exact_time_unit(
    bubble_size: float,
    lb_size: float,
    effective_viscosity: float,
    surface_tension: float,
    gap: float,
) -> float:
    """Time unit of the exact solution, tau = (2/3) d D eta(v0) / (gamma h) [time].

    The paper's appendix gives tau = D d Ca0^(2/3) / (h v0), i.e. d D eta(v0) / (gamma h) with
    eta(v0) v0 = gamma Ca0^(2/3): without the 2/3, eq eq_mouv_adim_der would read
    dv/dt = -(3/2)(v^(4/3) - v^(1/3)) and H would not solve it.

    Parameters
    ----------
    bubble_size, lb_size : float
        d and D [m].
    effective_viscosity : float
        eta(v0) at the imposed velocity [Pa s].
    surface_tension, gap : float
        gamma [N/m] and h [m].
    """
    return (2.0 / 3.0) * relaxation_time(
        bubble_size, lb_size, effective_viscosity, surface_tension, gap
    )


# --------------------------------------------------------------------------- exact solution


_GAUSS_LEGENDRE_16 = np.polynomial.legendre.leggauss(16)


def _h_of_cube_root(u: NDArray) -> NDArray:
    """H as a function of u = v^(1/3) > 1, written so that u -> 1 does not lose digits."""
    return (
        0.5 * np.log(u * u + u + 1.0) - np.log(u - 1.0) - SQRT3 * np.arctan((2.0 * u + 1.0) / SQRT3)
    )


def h_function(v: ArrayLike) -> NDArray:
    """The H function of appendix sol_exacte: t = H(v(t)) - H(v(0)).

    .. math:: H(v) = \\ln\\frac{\\sqrt{v^{2/3} + v^{1/3} + 1}}{v^{1/3} - 1}
              - \\sqrt{3}\\,\\arctan\\frac{2 v^{1/3} + 1}{\\sqrt{3}}

    dH/dv = -1 / (v^(4/3) - v^(1/3)), the inverse of eq eq_mouv_adim_der, so H decreases from
    +inf at v = 1 to -sqrt(3) pi / 2 at v -> inf.

    Parameters
    ----------
    v : float or array
        v / v0 [-], > 1.
    """
    v = _finite_array("v (= v/v0)", v)
    if np.any(v <= 1.0):
        raise ValueError(f"v = {v[v <= 1.0][:3]} is not allowed: H is defined for v/v0 > 1")
    return _h_of_cube_root(np.cbrt(v))


def _check_ratio(size_ratio: float) -> float:
    size_ratio = _positive("size_ratio (= D/d)", size_ratio)
    if size_ratio <= 1.0:
        raise ValueError(f"size_ratio (= D/d) = {size_ratio!r} is not allowed: expected > 1")
    return size_ratio


def exact_initial_velocity(size_ratio: float) -> float:
    """v(0)/v0 = (D/d)^(3/2) just after a T1 (eq_delta with delta = 0, eta ~ v^(-1/3))."""
    return _check_ratio(size_ratio) ** 1.5


def exact_cycle_displacement(x: ArrayLike, size_ratio: float) -> NDArray:
    """Relative LB displacement per cycle, delta_max = D, in units of v0 tau.

    With eta ~ v^(-1/3), eq eq_mouv has the threshold eta(v_th) v_th = gamma h / (D - d) (plug
    flow when the steady delta, (D - d) D eta(v0) v0 / (gamma h), stays below D). In the time
    unit tau = (2/3) d D eta(v0) / (gamma h) this gives D / (v0 tau) = (3/2)(D/d - 1) x^(2/3),
    x = v_th/v0, and the cycle of eq anal_exact closes exactly at x = 1 as the approximate one.
    """
    x = _finite_array("x (= v_th/v0)", x, minimum=0.0)
    return 1.5 * (_check_ratio(size_ratio) - 1.0) * np.cbrt(x) ** 2


def exact_cycle_end_velocity(x: ArrayLike, size_ratio: float) -> NDArray:
    """v(t_m)/v0 when delta reaches D: v^(2/3) = D/d - (2/3) delta_max / (v0 tau).

    From the corrected eq eq_mouv_adim, int (v - 1) dt = (3/2)(D/d - v^(2/3)); equal to
    :func:`exact_cycle_displacement` at t_m. Equals 1 at threshold (x = 1).
    """
    size_ratio = _check_ratio(size_ratio)
    cube_root_sq = size_ratio - (2.0 / 3.0) * exact_cycle_displacement(x, size_ratio)
    return np.maximum(cube_root_sq, 1.0) ** 1.5


def _cycle_duration_from_cube_roots(u_end: NDArray, u_start: float) -> NDArray:
    """t_m = int_{u_end}^{u_start} 3u / (u^3 - 1) du, without cancellation for u_end ~ u_start."""
    with np.errstate(divide="ignore"):
        by_h = _h_of_cube_root(u_end) - _h_of_cube_root(np.asarray(u_start))
    # Short cycles: H differences cancel; a 16-point Gauss-Legendre rule on the smooth integrand
    # is exact to rounding when the interval is short compared with its distance to u = 1.
    nodes, weights = _GAUSS_LEGENDRE_16
    half = 0.5 * (u_start - u_end)[..., None]
    u = 0.5 * (u_start + u_end)[..., None] + half * nodes
    by_quadrature = np.sum(weights * 3.0 * u / (u**3 - 1.0), axis=-1) * half[..., 0]
    short = (u_start - u_end) < 0.2 * (u_end - 1.0)
    return np.where(short, by_quadrature, by_h)


def exact_cycle_duration(x: ArrayLike, size_ratio: float) -> NDArray:
    """Cycle time t_m / tau = H(v(t_m)) - H(v(0)) (appendix sol_exacte); inf at x >= 1."""
    size_ratio = _check_ratio(size_ratio)
    x = _finite_array("x (= v_th/v0)", x, minimum=0.0)
    u_end = np.cbrt(exact_cycle_end_velocity(np.minimum(x, 1.0), size_ratio))
    u_start = math.sqrt(size_ratio)
    duration = _cycle_duration_from_cube_roots(np.maximum(u_end, 1.0 + 1e-300), u_start)
    return np.where(x < 1.0, duration, np.inf)


def relative_velocity_exact(x: ArrayLike, size_ratio: float) -> NDArray:
    """Mean LB relative velocity with eta ~ v^(-1/3), eq anal_exact, in the reduced form.

    .. math:: \\frac{\\langle v - v_0\\rangle}{v_0 D/d}
              = \\frac{\\delta_{max}/(v_0\\tau)}{(D/d)\\,[H(v(t_m)) - H((D/d)^{3/2})]}

    with delta_max/(v0 tau) from :func:`exact_cycle_displacement` and v(t_m) from
    :func:`exact_cycle_end_velocity`; x = v_th/v0 with the threshold of this model (see there).
    Limits: 0 at x -> 1; ((D/d)^(3/2) - 1)/(D/d) at x -> 0 (the LB keeps v(0) for ever).
    Against eq anal_approx at the same x and D/d = 3 it is 1 % to 27 % higher over
    x in [0.1, 0.9]; with a free prefactor for each law (as the paper fits them, Fig vdev0fit)
    the shapes differ by at most 11 %, 6 % rms: the paper's "few percents" is the rms figure.

    Parameters
    ----------
    x : float or array
        v_th / v0 [-], >= 0; 0 is returned for x >= 1 (plug flow).
    size_ratio : float
        D/d [-], > 1.
    """
    size_ratio = _check_ratio(size_ratio)
    x = _finite_array("x (= v_th/v0)", x, minimum=0.0)
    inside = (x > 0.0) & (x < 1.0)
    safe = np.where(inside, x, 0.5)
    value = exact_cycle_displacement(safe, size_ratio) / exact_cycle_duration(safe, size_ratio)
    at_zero = (size_ratio**1.5 - 1.0) / size_ratio
    return np.where(inside, value / size_ratio, np.where(x == 0.0, at_zero, 0.0))


def exact_velocity(time: ArrayLike, size_ratio: float) -> NDArray:
    """v(t)/v0 during one cycle with eta ~ v^(-1/3), by inverting t = H(v) - H(v(0)).

    Parameters
    ----------
    time : float or array
        t / tau [-], >= 0, tau = (2/3) d D eta(v0) / (gamma h).
    size_ratio : float
        D/d [-], > 1.

    Returns
    -------
    ndarray
        v / v0 [-], same shape as ``time``; decreases from (D/d)^(3/2) towards 1.
    """
    size_ratio = _check_ratio(size_ratio)
    time = _finite_array("time (= t/tau)", time, minimum=0.0)
    u_start = math.sqrt(size_ratio)
    target = _h_of_cube_root(np.asarray(u_start)) + time
    # Unknown w = ln(u - 1): H(w) is smooth and decreasing with slope -3u/(u^2+u+1) in [-1, 0),
    # bounded away from 0 on u <= u_start, which brackets the root for bisection.
    w_high = np.full_like(time, math.log(u_start - 1.0))
    slope_min = 3.0 * u_start / (u_start**2 + u_start + 1.0)
    w_low = w_high - time / slope_min - 1.0
    with np.errstate(divide="ignore"):  # u rounds to 1 once v - 1 < 1e-16: H = inf, still ordered
        for _ in range(200):
            w_mid = 0.5 * (w_low + w_high)
            too_fast = _h_of_cube_root(1.0 + np.exp(w_mid)) < target
            w_high = np.where(too_fast, w_mid, w_high)
            w_low = np.where(too_fast, w_low, w_mid)
            if np.all(w_high - w_low < 1e-15 * np.maximum(1.0, np.abs(w_low))):
                break
    u = 1.0 + np.exp(0.5 * (w_low + w_high))
    return u**3


@dataclass(frozen=True)
class ExactCycle:
    """A direct numerical solution of eq eq_mouv_adim (dimensionless, time unit tau).

    Attributes
    ----------
    time : ndarray, shape (n,)
        t / tau.
    velocity : ndarray, shape (n,)
        v / v0.
    displacement : ndarray, shape (n,)
        int_0^t (v - 1) dt = delta / (v0 tau).
    """

    time: NDArray
    velocity: NDArray
    displacement: NDArray


def integrate_exact_cycle(
    size_ratio: float, time: ArrayLike, rtol: float = 1e-12, atol: float = 1e-14
) -> ExactCycle:
    """Integrate eq eq_mouv_adim numerically (scipy solve_ivp, DOP853): the check of H.

    The integral form is integrated as it stands, not its derivative: the unknown is the
    displacement s = int_0^t (v - 1) dt, with v = (D/d - (2/3) s)^(3/2) from the (corrected)
    equation, so ds/dt = (D/d - (2/3) s)^(3/2) - 1, s(0) = 0.

    Parameters
    ----------
    size_ratio : float
        D/d [-], > 1.
    time : array, shape (n,)
        Increasing output times t / tau, >= 0.
    rtol, atol : float
        Integrator tolerances.
    """
    size_ratio = _check_ratio(size_ratio)
    time = _finite_array("time (= t/tau)", time, minimum=0.0)
    if time.ndim != 1 or np.any(np.diff(time) <= 0):
        raise ValueError("time must be a 1-D strictly increasing array of t/tau values")

    def rate(_t: float, state: NDArray) -> NDArray:
        return np.maximum(size_ratio - (2.0 / 3.0) * state, 0.0) ** 1.5 - 1.0

    solution = solve_ivp(
        rate, (0.0, float(time[-1])), [0.0], method="DOP853", t_eval=time, rtol=rtol, atol=atol
    )
    if not solution.success:
        raise RuntimeError(f"solve_ivp failed on eq eq_mouv_adim: {solution.message}")
    displacement = solution.y[0]
    velocity = (size_ratio - (2.0 / 3.0) * displacement) ** 1.5
    return ExactCycle(time.copy(), velocity, displacement)


# --------------------------------------------------------------------------- threshold scaling


class ThresholdLength(Enum):
    """Which length L_geo sets the maximal elastic displacement in eq etavth."""

    BUBBLE = "d"
    LARGE_BUBBLE = "D"


def threshold_capillary_number(
    gap: ArrayLike,
    bubble_size: ArrayLike,
    lb_size: ArrayLike,
    alpha: float,
    geometric_length: ThresholdLength = ThresholdLength.BUBBLE,
    prefactor: float = 1.0,
) -> NDArray:
    """Threshold capillary number, eq vth: Ca_th = c (h L_geo / D^2)^(1/alpha).

    Parameters
    ----------
    gap, bubble_size, lb_size : float or array
        h, d, D [m], > 0.
    alpha : float
        Exponent of eta(v) v = gamma Ca^alpha, > 0 (the paper: 0.5 to 0.66).
    geometric_length : ThresholdLength
        L_geo = d (BUBBLE) or D (LARGE_BUBBLE).
    prefactor : float
        c, unknown in the scaling argument [-].
    """
    alpha = _positive("alpha", alpha)
    gap = _finite_array("gap", gap)
    bubble_size = _finite_array("bubble_size", bubble_size)
    lb_size = _finite_array("lb_size", lb_size)
    for name, value in (("gap", gap), ("bubble_size", bubble_size), ("lb_size", lb_size)):
        if np.any(value <= 0):
            raise ValueError(f"{name} = {value} is not allowed: expected values > 0")
    length = bubble_size if geometric_length is ThresholdLength.BUBBLE else lb_size
    return prefactor * (gap * length / lb_size**2) ** (1.0 / alpha)


def threshold_exponent(alpha: float, geometric_length: ThresholdLength) -> float:
    """Exponent of D in Ca_th (eq vth) at fixed h and d: -2/alpha (L_geo = d), -1/alpha (D).

    The same exponent applies to v_th against D/d in a size scan at fixed d. alpha = 0.5 with
    L_geo = d gives -4, alpha = 0.66 with L_geo = D gives -1.52: the paper's range -1.5 to -4.
    The vertex model (alpha = 2/3) predicts -3 (d) or -1.5 (D); experiment: -3.7.
    """
    alpha = _positive("alpha", alpha)
    if not isinstance(geometric_length, ThresholdLength):
        raise ValueError(
            f"geometric_length = {geometric_length!r} is not allowed: expected a ThresholdLength"
        )
    return -(2.0 if geometric_length is ThresholdLength.BUBBLE else 1.0) / alpha


LINEAR_FRICTION_EXPONENT = 1.0
"""alpha of a friction linear in velocity (the Potts model's dissipation, the matched vertex)."""


def predicted_size_exponents(alpha: float) -> dict[str, float]:
    """The exponents of v_th against D/d that eq vth predicts, for L_geo = d and L_geo = D.

    Derivation (section par_seuil). Below threshold the LB moves with the foam, so the force
    on the internal system, eq drivingforce3 (the foam's viscous push ``eta(v0) v0 D^2 / d``
    less the elastic response ``gamma h delta / d``), equals the viscous force of the films
    around the LB, ``D eta(v0) v0`` (eq fvisc_loc): eq eq_delta, so for ``D >> d``

    .. math:: \\delta \\simeq \\eta(v_0) v_0 D^2 / (\\gamma h).

    The largest elastic stress, ``gamma delta / (d L_geo)``, reaches the yield stress
    ``gamma / d`` at ``delta_max ~ L_geo``, which is eq etavth,
    ``eta(v_th) v_th ~ gamma h L_geo / D^2``. With ``eta(v) v = gamma Ca^alpha`` (eq
    fvisc_loc; the vertex model's ``lambda`` multiplies the right-hand side, eq Fv) this is eq
    vth,

    .. math:: Ca_{th} \\sim (h L_{geo} / D^2)^{1/\\alpha}.

    At fixed h, d, gamma and eta_w (a size scan changes only D), ``v_th ~ Ca_th``:

    - L_geo = d: ``v_th ~ D^(-2/alpha)``;
    - L_geo = D: ``v_th ~ (D / D^2)^(1/alpha) = D^(-1/alpha)``;

    and since d is fixed the same exponents hold for v_th against D/d. alpha = 2/3 (the vertex
    model's ``v^(2/3)`` friction, eq Fv: ``eta(v) v = lambda gamma Ca^(2/3)``) gives -3 and
    -1.5; alpha = 1 (linear friction) gives -2 and -1; the paper's alpha = 0.5 gives -4 and
    -2 (its range "-1.5 to -4"; the experiment, Fig seuil_expe, -3.7). The argument holds for
    D >> d only: at D/d of 1 to 6 the term ``D eta v0`` of eq eq_delta is not negligible
    (:func:`threshold_exponent` is the same law for one L_geo).

    Parameters
    ----------
    alpha : float
        Friction exponent of ``eta(v) v ~ v^alpha``, > 0.

    Returns
    -------
    dict
        ``{"L_geo = d": -2/alpha, "L_geo = D": -1/alpha}`` [-].
    """
    return {
        "L_geo = d": threshold_exponent(alpha, ThresholdLength.BUBBLE),
        "L_geo = D": threshold_exponent(alpha, ThresholdLength.LARGE_BUBBLE),
    }


def experimental_threshold_capillary_number(gap: ArrayLike, lb_size: ArrayLike) -> NDArray:
    """The experimental boundary Ca_th = 68 (h/D)^3.7 (Fig seuil_expe, Cantat et al.).

    Parameters
    ----------
    gap, lb_size : float or array
        h and D [m], > 0.
    """
    gap = _finite_array("gap", gap)
    lb_size = _finite_array("lb_size", lb_size)
    if np.any(gap <= 0) or np.any(lb_size <= 0):
        raise ValueError("gap and lb_size must be > 0")
    return EXPERIMENTAL_THRESHOLD_PREFACTOR * (gap / lb_size) ** EXPERIMENTAL_THRESHOLD_EXPONENT


# --------------------------------------------------------------------------- driving force


def faxen_denominator(lb_size: float, half_width: float) -> float:
    """Faxen's denominator ln(2L/D) - 0.9157 + 1.73 D^2/(2L)^2 (eq forcehydro, drivingforce2).

    Parameters
    ----------
    lb_size : float
        D [m], > 0.
    half_width : float
        L, half the cell width [m], > D/2 (the disc must fit between the walls).
    """
    lb_size = _positive("lb_size", lb_size)
    half_width = _positive("half_width", half_width)
    if 2.0 * half_width <= lb_size:
        raise ValueError(
            f"half_width = {half_width!r} is not allowed: the LB (D = {lb_size!r}) must fit "
            "between the walls, 2 L > D"
        )
    ratio = lb_size / (2.0 * half_width)
    return -math.log(ratio) - FAXEN_CONSTANT + FAXEN_QUADRATIC * (2.0 * ratio) ** 2


def driving_force(
    effective_viscosity: float,
    flow_velocity: float,
    bubble_size: float,
    lb_size: float,
    surface_tension: float,
    gap: float,
    displacement: float,
    half_width: float | None = None,
) -> float:
    """Net force on the LB's internal system along the flow, eq drivingforce2 / drivingforce3.

    .. math:: F_x = \\frac{\\eta(v_0) v_0 D^2}{d}
              - \\frac{\\gamma h}{d}\\,\\frac{4\\pi\\,\\delta}{\\ln(2L/D) - 0.9157 + 0.43 D^2/L^2}

    The first term is the Archimedes-like drive, the second the elastic reaction of the foam to
    the LB displacement delta. Without ``half_width`` the paper's working form eq drivingforce3 is
    returned, where 4 pi / denominator is replaced by 1.

    Parameters
    ----------
    effective_viscosity : float
        eta(v0) [Pa s].
    flow_velocity : float
        v0 [m/s], >= 0.
    bubble_size, lb_size : float
        d, D [m].
    surface_tension : float
        gamma [N/m].
    gap : float
        h [m].
    displacement : float
        delta, LB displacement from its equilibrium position along the flow [m].
    half_width : float, optional
        L, half the cell width [m] (eq drivingforce2).

    Returns
    -------
    float
        F_x [N].
    """
    eta = _positive("effective_viscosity", effective_viscosity)
    v0 = float(flow_velocity)
    if not math.isfinite(v0) or v0 < 0:
        raise ValueError(f"flow_velocity = {flow_velocity!r} is not allowed: expected >= 0")
    d = _positive("bubble_size", bubble_size)
    big = _positive("lb_size", lb_size)
    tension = _positive("surface_tension", surface_tension) * _positive("gap", gap)
    coefficient = 1.0 if half_width is None else 4.0 * math.pi / faxen_denominator(big, half_width)
    return eta * v0 * big**2 / d - tension / d * coefficient * float(displacement)


# --------------------------------------------------------------------------- pressure fields


def defect_pressure(
    distance: ArrayLike, sides: int, surface_tension: float, bubble_size: float
) -> NDArray:
    """Equilibrium pressure around an n-sided defect (Graner et al.), section pressurefield.

    .. math:: P - P^0 = -\\frac{\\gamma}{d}\\,\\frac{(6 - n)\\pi}{3}\\,\\ln\\frac{r}{d}

    A 5-sided bubble raises the pressure near it (relative to far away), as Laplace's law says;
    contributions of several defects add up.

    Parameters
    ----------
    distance : float or array
        r, distance to the defect [m], > 0.
    sides : int
        n, number of sides of the defect bubble, >= 3.
    surface_tension, bubble_size : float
        gamma [N/m], d [m].

    Returns
    -------
    ndarray
        P - P0 [Pa], shape of ``distance``.
    """
    distance = _finite_array("distance", distance)
    if np.any(distance <= 0):
        raise ValueError(f"distance = {distance[distance <= 0][:3]} is not allowed: expected > 0")
    if int(sides) != sides or sides < 3:
        raise ValueError(f"sides = {sides!r} is not allowed: expected an integer >= 3")
    d = _positive("bubble_size", bubble_size)
    gamma = _positive("surface_tension", surface_tension)
    return -(gamma / d) * (6 - int(sides)) * math.pi / 3.0 * np.log(distance / d)


def lb_quadrupole_pressure(
    x: ArrayLike,
    y: ArrayLike,
    lb_sides: int,
    surface_tension: float,
    bubble_size: float,
    prefactor: float = 1.0,
) -> NDArray:
    """Equilibrium pressure around the elongated LB, eq pmoinsp0 (up to ``prefactor``).

    .. math:: P - P^0 \\sim c\\, n_{LB}\\, d\\, \\gamma\\,
              \\frac{2 y^2 - x^2}{(x^2 + y^2)^2}

    With x along the flow and the LB at the origin. As printed, the angular factor is not a pure
    quadrupole: 2y^2 - x^2 = (3/2)(y^2 - x^2) + r^2/2, i.e. a harmonic quadrupole plus an isotropic
    1/(2 r^2) term; along y = 0 it falls as -c n_LB d gamma / x^2 (the fit of Fig presseq b).

    Parameters
    ----------
    x, y : float or array
        Position relative to the LB centre [m], broadcastable, not both 0.
    lb_sides : int
        n_LB, number of sides of the LB.
    surface_tension, bubble_size : float
        gamma [N/m], d [m].
    prefactor : float
        c, the numerical prefactor left open by the paper [-].
    """
    x = _finite_array("x", x)
    y = _finite_array("y", y)
    radius_sq = x**2 + y**2
    if np.any(radius_sq == 0):
        raise ValueError("x, y = 0, 0 (the LB centre) is not allowed: the field diverges there")
    d = _positive("bubble_size", bubble_size)
    gamma = _positive("surface_tension", surface_tension)
    return prefactor * lb_sides * d * gamma * (2.0 * y**2 - x**2) / radius_sq**2


def dynamic_pressure(
    x: ArrayLike,
    y: ArrayLike,
    lb_x: float,
    lb_y: float,
    effective_viscosity: float,
    flow_velocity: float,
    bubble_size: float,
    lb_size: float,
    gap: float,
) -> NDArray:
    """Dynamic pressure P - P_eq during the flow, eq barP: linear term plus a dipole at the LB.

    .. math:: h\\bar P = -\\frac{\\eta v_0 x}{d}
              + \\frac{\\eta v_0 D^2}{2\\pi d}\\,\\frac{x - x_0}{|\\mathbf r - \\mathbf r_0|^2}

    The paper prints the right-hand side as P-bar; eq eqmot (``eta v0 x / d + h P-bar``) shows it
    is h P-bar, so it is divided by h here. The linear term makes -h grad P-bar balance the mean
    viscous stress eta v0 / d; the dipole is harmonic (the pressure of Faxen's Stokes problem).

    Parameters
    ----------
    x, y : float or array
        Position [m], broadcastable; x along the flow.
    lb_x, lb_y : float
        LB centre r0 [m].
    effective_viscosity : float
        eta(v0) [Pa s].
    flow_velocity : float
        v0 [m/s].
    bubble_size, lb_size, gap : float
        d, D, h [m].

    Returns
    -------
    ndarray
        P-bar [Pa], broadcast shape of x and y.
    """
    x = _finite_array("x", x)
    y = _finite_array("y", y)
    dx = x - float(lb_x)
    radius_sq = dx**2 + (y - float(lb_y)) ** 2
    if np.any(radius_sq == 0):
        raise ValueError("a position at the LB centre (lb_x, lb_y) is not allowed: dipole diverges")
    stress = (
        _positive("effective_viscosity", effective_viscosity)
        * float(flow_velocity)
        / _positive("bubble_size", bubble_size)
    )
    big = _positive("lb_size", lb_size)
    return (-stress * x + stress * big**2 / (2.0 * math.pi) * dx / radius_sq) / _positive(
        "gap", gap
    )
