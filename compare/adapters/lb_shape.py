"""The LB's shape at the end of a run: how elongated it is and along which direction.

A pinned LB (docs/physics-findings.md, item 2) is stretched across the flow with no T1 around
it: the threshold search counts such plug runs apart (:func:`compare.threshold_search.is_pinned`).
The shape is the polygon's second moment of area about its centroid; its eigenvalues give the
axes' ratio sqrt(I_max / I_min) (1 for a disc, a / b for an ellipse of semi-axes a and b).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["polygon_shape"]


def polygon_shape(polygon: np.ndarray) -> tuple[float, float]:
    """Elongation and long-axis angle of a simple polygon.

    Parameters
    ----------
    polygon : ndarray, shape (n, 2)
        Vertices in order (either orientation), unwrapped [any length unit].

    Returns
    -------
    elongation : float
        sqrt(I_max / I_min) of the area moments about the centroid, >= 1.
    angle : float
        Angle of the long axis from the flow direction x, in [0, pi) [rad].
    """
    x, y = polygon[:, 0], polygon[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum()
    cx = ((x + xn) * cross).sum() / (6.0 * area)
    cy = ((y + yn) * cross).sum() / (6.0 * area)
    # Second moments about the origin (Green's theorem), then shifted to the centroid.
    sxx = ((x * x + x * xn + xn * xn) * cross).sum() / 12.0 - area * cx * cx
    syy = ((y * y + y * yn + yn * yn) * cross).sum() / 12.0 - area * cy * cy
    sxy = ((x * yn + 2 * x * y + 2 * xn * yn + xn * y) * cross).sum() / 24.0 - area * cx * cy
    moments = np.array([[sxx, sxy], [sxy, syy]]) / area
    values, vectors = np.linalg.eigh(moments)
    elongation = math.sqrt(values[1] / values[0]) if values[0] > 0 else math.inf
    long_axis = vectors[:, 1]
    return float(elongation), float(math.atan2(long_axis[1], long_axis[0]) % math.pi)
