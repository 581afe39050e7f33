"""Area constraint: a quadratic penalty on each bubble's departure from its target area.

.. math:: H_a = \\lambda \\sum_s (a_s - A_s)^2

It plays the role of the gas compressibility; the bubble pressure is
``P_s = -dH/da_s = -2 lambda (a_s - A_s)`` and at temperature T the area fluctuates with
variance ``T / (2 lambda)``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit

from ..lattice import Lattice
from ..state import PottsState
from .base import HamiltonianTerm


@njit(cache=True, inline="always")
def area_delta(labels, area, sum_x, sum_y, wrap_y, wrap_x, y, x, old, new, params):
    """lambda * [(a'+1-A')^2 - (a'-A')^2 + (a-1-A)^2 - (a-A)^2] for gaining s', losing s."""
    target_area, stiffness = params
    gain = 2.0 * (area[new] - target_area[new]) + 1.0
    loss = -2.0 * (area[old] - target_area[old]) + 1.0
    return stiffness * (gain + loss)


class AreaConstraint(HamiltonianTerm):
    """Quadratic area constraint.

    Parameters
    ----------
    target_area : array of float, shape (n_bubbles,)
        A_s [pixel]; each > 0.
    stiffness : float
        lambda [energy / pixel^2]; > 0.
    """

    name = "area"

    def __init__(self, target_area: np.ndarray, stiffness: float = 1.0) -> None:
        target_area = np.asarray(target_area, dtype=np.float64)
        if target_area.ndim != 1 or not np.all(target_area > 0):
            raise ValueError(
                f"target_area = {target_area!r} is not allowed: expected a 1-d array of values > 0"
            )
        if not stiffness > 0:
            raise ValueError(f"area_stiffness = {stiffness!r} is not allowed: expected > 0")
        self.target_area = target_area
        self.stiffness = float(stiffness)

    def pressures(self, state: PottsState) -> np.ndarray:
        """Bubble pressures ``-2 lambda (a - A)``, shape (n_bubbles,) [energy / pixel]."""
        return -2.0 * self.stiffness * (state.area - self.target_area)

    def energy(self, state: PottsState, lattice: Lattice) -> float:
        area = np.bincount(state.labels.ravel(), minlength=self.target_area.size)
        return float(self.stiffness * np.sum((area - self.target_area) ** 2))

    def parameters(self) -> tuple:
        return (self.target_area, self.stiffness)

    def _kernel(self) -> Callable:
        return area_delta
