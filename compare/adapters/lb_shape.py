"""The LB's shape at the end of a run: how elongated it is and along which direction.

A pinned LB (docs/physics-findings.md, item 2) is stretched across the flow with no T1 around
it: the threshold search counts such plug runs apart (:func:`compare.threshold_search.is_pinned`).
The shape is the second moment of area about the centroid (the vertex model's polygon, or the
Potts model's pixels on the periodic lattice); its eigenvalues give the axes' ratio
sqrt(I_max / I_min) (1 for a disc, a / b for an ellipse of semi-axes a and b).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["pixel_shape", "polygon_shape"]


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
    return _axes(np.array([[sxx, sxy], [sxy, syy]]) / area)


def pixel_shape(mask: np.ndarray) -> tuple[float, float]:
    """Elongation and long-axis angle of one bubble on a periodic lattice.

    Parameters
    ----------
    mask : ndarray of bool, shape (ny, nx)
        The bubble's pixels; rows are y, columns x (the flow direction). The bubble must be
        narrower than half the lattice along each axis (the Potts run is invalid otherwise), so
        that the minimum image about its centre is the bubble itself.

    Returns
    -------
    elongation : float
        sqrt(I_max / I_min) of the area moments about the centroid, >= 1 (each pixel a unit
        square, whose own moment 1/12 is included).
    angle : float
        Angle of the long axis from the flow direction x, in [0, pi) [rad].
    """
    if not mask.any():
        raise ValueError("pixel_shape: the mask holds no pixel")
    ny, nx = mask.shape
    rows, columns = np.nonzero(mask)
    dy = _minimum_image(rows, ny)
    dx = _minimum_image(columns, nx)
    dx, dy = dx - dx.mean(), dy - dy.mean()
    own = 1.0 / 12.0
    moments = np.array(
        [[np.mean(dx * dx) + own, np.mean(dx * dy)], [np.mean(dx * dy), np.mean(dy * dy) + own]]
    )
    return _axes(moments)


def _minimum_image(coordinate: np.ndarray, period: int) -> np.ndarray:
    """Coordinates unwrapped about their circular mean, in (-period/2, period/2]."""
    phase = 2.0 * np.pi * coordinate / period
    centre = period * (math.atan2(np.sin(phase).mean(), np.cos(phase).mean()) / (2 * np.pi))
    return (coordinate - centre + 0.5 * period) % period - 0.5 * period


def _axes(moments: np.ndarray) -> tuple[float, float]:
    values, vectors = np.linalg.eigh(moments)
    elongation = math.sqrt(values[1] / values[0]) if values[0] > 0 else math.inf
    long_axis = vectors[:, 1]
    return float(elongation), float(math.atan2(long_axis[1], long_axis[0]) % math.pi)
