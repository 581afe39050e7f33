"""Reduced units: the paper's prefactor, the velocity unit from the force balance, Ca."""

import math

import pytest

from vertex.units import ReducedUnits


def test_units_reproduce_the_friction_balance():
    units = ReducedUnits(1e-5, 1e-3, 0.025, 1e-3, 10.0, 2.0 / 3.0)
    # k = lambda eta^(2/3) gamma^(1/3) (paper, after eq Fv)
    assert units.friction_coefficient == pytest.approx(10 * 1e-3 ** (2 / 3) * 0.025 ** (1 / 3))
    # a vertex sweeping S = ell under F = gamma h moves at U: gamma h = k ell U^(2/3)
    balance = units.friction_coefficient * units.length * units.velocity ** (2 / 3)
    assert balance == pytest.approx(units.force, rel=1e-12)
    assert units.time == pytest.approx(units.length / units.velocity)
    assert units.gas_modulus(1000.0) == pytest.approx(1000.0 * math.sqrt(1e-5) / 0.025)
    assert units.capillary_number(0.03) == pytest.approx(1e-3 * 0.03 / 0.025)


def test_linear_friction_units():
    units = ReducedUnits(1e-5, 1e-3, 0.025, 1e-3, 10.0, 1.0)
    assert units.friction_coefficient == pytest.approx(10 * 1e-3)
    assert units.velocity == pytest.approx(0.025 * 1e-3 / (1e-2 * math.sqrt(1e-5)))


def test_bad_units_name_the_parameter():
    with pytest.raises(ValueError, match="gap = -1"):
        ReducedUnits(1e-5, -1, 0.025, 1e-3)
