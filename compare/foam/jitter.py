"""A random displacement of every vertex: the ensemble of foams the vertex model is classified on.

The vertex model has no noise, and a monodisperse honeycomb is the same whatever the seed, so
one scene gives one run per v0. Near the threshold that run is one draw of a process that
depends on details the physics does not care about: which T1s the LB's inflation took while
the foam relaxed, and so the LB's shape and neighbours when the flow starts
(docs/physics-findings.md, item 2). Displacing each vertex by a small random vector before the
relaxation breaks the honeycomb's symmetry differently for each seed; the relaxation heals the
small bubbles (a honeycomb is a stable equilibrium) but the LB's growth takes a different path.
The ensemble over seeds then measures the probability of migration, as thermal noise does for
the Potts model.
"""

from __future__ import annotations

import numpy as np

from .network import FoamNetwork

__all__ = ["jitter_vertices"]


def jitter_vertices(net: FoamNetwork, amplitude: float, seed: int) -> FoamNetwork:
    """Displace every vertex uniformly within a disc of radius ``amplitude``.

    Parameters
    ----------
    net : FoamNetwork
        The network (lengths in sqrt(A)).
    amplitude : float
        Disc radius [sqrt(A)], >= 0; 0 returns ``net`` unchanged. It must stay well below the
        shortest edge (about 0.62 sqrt(A) in a honeycomb) so that no bubble turns inside out.
    seed : int
        The scene's ``foam.seed``; the draws use their own stream of it.

    Returns
    -------
    FoamNetwork
        A copy; vertices that leave the box are wrapped and the image offsets of their edges
        corrected, so every edge keeps its length and direction.

    Raises
    ------
    ValueError
        If ``amplitude`` is negative or not finite, or the displacement inverts a bubble.
    """
    amplitude = float(amplitude)
    if not np.isfinite(amplitude) or amplitude < 0.0:
        raise ValueError(f"foam.jitter = {amplitude!r} is not allowed: expected a number >= 0")
    if amplitude == 0.0:
        return net
    rng = np.random.default_rng([int(seed), 0x717E])
    count = net.n_vertices
    radius = amplitude * np.sqrt(rng.random(count))
    angle = 2.0 * np.pi * rng.random(count)
    moved = net.positions + np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    out = net.with_moved_vertices(moved, {"jitter": amplitude})
    if np.any(out.areas() <= 0.0):
        raise ValueError(
            f"foam.jitter = {amplitude!r} turns a bubble inside out: expected an amplitude well "
            "below the shortest edge"
        )
    return out
