"""Area constraint: a quadratic penalty on each bubble's departure from its target area.

.. math:: H_a = \\lambda \\sum_s (a_s - A_s)^2

It plays the role of the gas compressibility; the bubble pressure is
``P_s = -dH/da_s = -2 lambda (a_s - A_s)`` and at temperature T the area fluctuates with
variance ``T / (2 lambda)``.

A channel's medium (``free_label``) has no area constraint: it is the outlet and inlet
reservoir, at zero pressure. Its parameter tuple has a third entry and ``terms.compose`` picks
:func:`area_delta_with_medium` for it, so the periodic kernel is unchanged.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit

from ..lattice import Lattice
from ..state import PottsState
from .base import HamiltonianTerm


@njit(cache=True, inline="always")
def area_delta(padded, centre, area, sum_x, sum_y, y, x, old, new, params):
    """lambda * [(a'+1-A')^2 - (a'-A')^2 + (a-1-A)^2 - (a-A)^2] for gaining s', losing s."""
    target_area, stiffness = params
    gain = 2.0 * (area[new] - target_area[new]) + 1.0
    loss = -2.0 * (area[old] - target_area[old]) + 1.0
    return stiffness * (gain + loss)


@njit(cache=True, inline="always")
def area_delta_with_medium(padded, centre, area, sum_x, sum_y, y, x, old, new, params):
    """As :func:`area_delta`, without the half of the copy that involves the medium."""
    target_area, stiffness, free_label = params
    change = 0.0
    if new != free_label:
        change += 2.0 * (area[new] - target_area[new]) + 1.0
    if old != free_label:
        change += -2.0 * (area[old] - target_area[old]) + 1.0
    return stiffness * change


class AreaConstraint(HamiltonianTerm):
    """Quadratic area constraint.

    Parameters
    ----------
    target_area : array of float, shape (n_bubbles,)
        A_s [pixel]; each > 0.
    stiffness : float
        lambda [energy / pixel^2]; > 0.
    free_label : int or None
        A label without constraint (a channel's medium); None: every label is constrained.
    """

    name = "area"

    def __init__(
        self, target_area: np.ndarray, stiffness: float = 1.0, free_label: int | None = None
    ) -> None:
        target_area = np.asarray(target_area, dtype=np.float64)
        if target_area.ndim != 1 or not np.all(target_area > 0):
            raise ValueError(
                f"target_area = {target_area!r} is not allowed: expected a 1-d array of values > 0"
            )
        if not stiffness > 0:
            raise ValueError(f"area_stiffness = {stiffness!r} is not allowed: expected > 0")
        self.target_area = target_area
        self.stiffness = float(stiffness)
        self.free_label = None if free_label is None else int(free_label)

    def pressures(self, state: PottsState) -> np.ndarray:
        """Bubble pressures ``-2 lambda (a - A)``, shape (n_bubbles,) [energy / pixel]."""
        pressure = -2.0 * self.stiffness * (state.area - self.target_area)
        if self.free_label is not None:
            pressure[self.free_label] = 0.0
        return pressure

    def energy(self, state: PottsState, lattice: Lattice) -> float:
        area = np.bincount(state.labels.ravel(), minlength=self.target_area.size)
        penalty = (area - self.target_area) ** 2
        if self.free_label is not None:
            penalty[self.free_label] = 0.0
        return float(self.stiffness * np.sum(penalty))

    def parameters(self) -> tuple:
        if self.free_label is not None:
            return (self.target_area, self.stiffness, self.free_label)
        return (self.target_area, self.stiffness)

    def _kernel(self) -> Callable:
        return area_delta if self.free_label is None else area_delta_with_medium
