"""A transverse shear wave of the vertices: the one bubble-scale mode the V* calibration watches.

Every vertex is moved along the flow by ``u_x(y) = a sin(2 pi m y / Ly)`` (``a`` the amplitude
in sqrt(A), ``m`` whole periods across the box height Ly, so the wave is periodic). The map ``x
-> x + u_x(y)`` has unit Jacobian, so it keeps the area of any curved region; a polygon's films
stay straight chords of the sheared curve, so its area changes by the chords' sag, ``a f'' l^3 /
12`` per film of height l: first order in a but of order ``a k^2 l^3`` (0.02 a for the quick
foam jittered by 0.15 at m = 1), and zero in a honeycomb, whose sags cancel by its mirror
symmetry (tests/compare/test_wave_calibration.py). The wave therefore loads the films' tension,
not the gas or the area term, and it relaxes at a rate set by tension over friction alone
(:func:`compare.wave_calibration.wave_velocity_scale`). A bubble's centroid follows the wave
with the same shape evaluated at its centre (:func:`wave_shape`), which is how the mode is
projected out.
"""

from __future__ import annotations

import numpy as np

from .network import FoamNetwork

__all__ = ["shear_wave", "wave_shape"]


def wave_shape(y: np.ndarray, box_height: float, periods: int) -> np.ndarray:
    """sin(2 pi m y / Ly): the wave's profile at heights ``y`` [same unit as ``box_height``]."""
    return np.sin(2.0 * np.pi * periods * np.asarray(y, dtype=float) / box_height)


def shear_wave(net: FoamNetwork, amplitude: float, periods: int) -> FoamNetwork:
    """Displace every vertex along x by ``amplitude * sin(2 pi periods y / Ly)``.

    Parameters
    ----------
    net : FoamNetwork
        The network (lengths in sqrt(A)).
    amplitude : float
        Wave amplitude [sqrt(A)], >= 0; 0 returns ``net`` unchanged.
    periods : int
        Whole periods across the box height, >= 1.

    Returns
    -------
    FoamNetwork
        A copy; vertices that leave the box are wrapped and their edges' image offsets
        corrected, so every edge keeps its length and direction.

    Raises
    ------
    ValueError
        If ``amplitude`` is negative or not finite, ``periods`` is not an integer >= 1, or the
        wave inverts a bubble.
    """
    amplitude = float(amplitude)
    if not np.isfinite(amplitude) or amplitude < 0.0:
        raise ValueError(f"foam.shear_wave = {amplitude!r} is not allowed: expected a number >= 0")
    if isinstance(periods, bool) or not isinstance(periods, int | np.integer) or periods < 1:
        raise ValueError(
            f"foam.shear_wave_periods = {periods!r} is not allowed: expected an integer >= 1"
        )
    if amplitude == 0.0:
        return net
    moved = net.positions.copy()
    moved[:, 0] += amplitude * wave_shape(moved[:, 1], float(net.box[1]), int(periods))
    out = net.with_moved_vertices(moved, {"shear_wave": [amplitude, int(periods)]})
    if np.any(out.areas() <= 0.0):
        raise ValueError(
            f"foam.shear_wave = {amplitude!r} turns a bubble inside out: expected an amplitude "
            "well below the row spacing over 2 pi periods"
        )
    return out
