"""The periodic-mode drive: a centre-of-mass force on every bubble, proportional to its area.

.. math:: H_d = -\\sum_s F_s X_s, \\qquad F_s = f A_s

with X_s the unwrapped x centroid and A_s the bubble's target (reference) area, the analogue of a
uniform pressure gradient: bubbles are pushed like Archimedes bodies. A_s is the *reference*
area, not the instantaneous one, so that H_d is a true potential whose copy difference
``dH = -F_s' dX_s' - F_s dX_s`` (gaining s', losing s) is exact; with the area constraint the two
differ by O(P / lambda) pixels. A per-site body potential could not drive the foam: it is
invariant under relabelling.

The amplitude f is set between sweeps by the flux feedback of :class:`~potts.model.PottsModel`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numba import njit

from ..lattice import Lattice
from ..state import PottsState, nearest_image
from .base import HamiltonianTerm


@njit(cache=True, inline="always")
def drive_delta(padded, centre, area, sum_x, sum_y, y, x, old, new, params):
    """-F_s' dX_s' - F_s dX_s with exact centroid changes, the site at each bubble's image."""
    force_x, period_x, inverse_period_x = params
    centroid_new = sum_x[new] / area[new]
    image_new = x + period_x * math.floor((centroid_new - x) * inverse_period_x + 0.5)
    shift_new = (image_new - centroid_new) / (area[new] + 1)
    centroid_old = sum_x[old] / area[old]
    image_old = x + period_x * math.floor((centroid_old - x) * inverse_period_x + 0.5)
    shift_old = (centroid_old - image_old) / (area[old] - 1)
    return -force_x[new] * shift_new - force_x[old] * shift_old


class CentreOfMassDrive(HamiltonianTerm):
    """Body force ``f * A_s`` along x on every bubble.

    Parameters
    ----------
    force_area : array of float, shape (n_bubbles,)
        A_s, the area the force is proportional to [pixel] (the target areas; 0 for the frozen
        wall label of a channel).
    amplitude : float
        f, force per unit area [energy / pixel^3]; may be changed between sweeps.
    period_x : int
        Lattice width nx [pixel], for the nearest-image rule.
    """

    name = "drive"

    def __init__(self, force_area: np.ndarray, amplitude: float, period_x: int) -> None:
        force_area = np.asarray(force_area, dtype=np.float64)
        if force_area.ndim != 1 or not np.all(force_area >= 0):
            raise ValueError(
                f"force_area = {force_area!r} is not allowed: expected a 1-d array of values >= 0"
            )
        self.force_area = force_area
        self.amplitude = float(amplitude)
        self.period_x = int(period_x)

    @property
    def force_x(self) -> np.ndarray:
        """F_s = f A_s, shape (n_bubbles,) [energy / pixel]."""
        return self.amplitude * self.force_area

    def energy(self, state: PottsState, lattice: Lattice) -> float:
        labels = state.labels
        n = self.force_area.size
        reference = state.centroids()[:, 0]  # NaN for free slots: no site looks it up
        xx = np.broadcast_to(np.arange(lattice.nx), labels.shape)
        images = nearest_image(xx, reference[labels], lattice.nx)
        area = np.bincount(labels.ravel(), minlength=n)
        sums = np.bincount(labels.ravel(), images.ravel(), n)
        # A channel's free slots (area 0) have no centroid and no energy.
        centroid_x = np.divide(sums, area, out=np.zeros(n), where=area > 0)
        return float(-np.sum(self.force_x * centroid_x))

    def parameters(self) -> tuple:
        return (self.force_x, float(self.period_x), 1.0 / self.period_x)

    def _kernel(self) -> Callable:
        return drive_delta
