"""Reduced units of the vertex model and their conversion to SI.

- length ell = sqrt(A), A the small-bubble area [m];
- force gamma h, the film line tension as the paper writes it (eq Ft: gamma h, not 2 gamma h) [N];
- friction prefactor k = lambda eta_w^beta gamma^(1-beta) [N m^-1 (m/s)^-beta] (beta = 2/3 gives
  the paper's lambda eta_w^(2/3) gamma^(1/3)), set to 1 by the choice of velocity unit
  U = (gamma h / (k ell))^(1/beta) [m/s], from gamma h = k ell U^beta;
- time ell / U [s]; pressure gamma h / (h ell) = gamma / ell [Pa], so the reduced gas modulus is
  P0 ell / gamma.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ReducedUnits"]


@dataclass(frozen=True)
class ReducedUnits:
    """Conversion between SI and the vertex model's reduced units.

    Parameters
    ----------
    bubble_area : float
        Small-bubble area A [m^2].
    gap : float
        Plate separation h [m].
    surface_tension : float
        gamma [N/m].
    liquid_viscosity : float
        eta_w [Pa s].
    friction_prefactor : float
        lambda (dimensionless, ~10 in the paper).
    friction_exponent : float
        beta in (0, 1].
    """

    bubble_area: float
    gap: float
    surface_tension: float
    liquid_viscosity: float
    friction_prefactor: float = 10.0
    friction_exponent: float = 2.0 / 3.0

    def __post_init__(self) -> None:
        for name in (
            "bubble_area",
            "gap",
            "surface_tension",
            "liquid_viscosity",
            "friction_prefactor",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r} is not allowed: must be a finite number > 0")
        if not 0 < self.friction_exponent <= 1:
            raise ValueError(
                f"friction_exponent = {self.friction_exponent!r} is not allowed: must be in (0, 1]"
            )

    @property
    def length(self) -> float:
        """ell = sqrt(A) [m]."""
        return math.sqrt(self.bubble_area)

    @property
    def force(self) -> float:
        """gamma h [N]."""
        return self.surface_tension * self.gap

    @property
    def friction_coefficient(self) -> float:
        """k = lambda eta_w^beta gamma^(1 - beta) [SI]."""
        beta = self.friction_exponent
        return (
            self.friction_prefactor
            * self.liquid_viscosity**beta
            * self.surface_tension ** (1.0 - beta)
        )

    @property
    def velocity(self) -> float:
        """U = (gamma h / (k ell))^(1/beta) [m/s]."""
        return (self.force / (self.friction_coefficient * self.length)) ** (
            1.0 / self.friction_exponent
        )

    @property
    def time(self) -> float:
        """ell / U [s]."""
        return self.length / self.velocity

    @property
    def pressure(self) -> float:
        """gamma / ell [Pa]."""
        return self.surface_tension / self.length

    def gas_modulus(self, reference_pressure: float) -> float:
        """Reduced reference pressure P0 ell / gamma for P0 [Pa]."""
        return reference_pressure / self.pressure

    def capillary_number(self, velocity_si: float) -> float:
        """Ca = eta_w v / gamma for a velocity [m/s]."""
        return self.liquid_viscosity * velocity_si / self.surface_tension

    def as_dict(self) -> dict[str, float]:
        """The unit values in SI, for summaries."""
        return {
            "length_m": self.length,
            "time_s": self.time,
            "velocity_m_per_s": self.velocity,
            "force_N": self.force,
            "pressure_Pa": self.pressure,
            "friction_coefficient_SI": self.friction_coefficient,
        }
