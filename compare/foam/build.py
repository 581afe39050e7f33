"""Build the foam a scene describes: the network, then (optionally) its large bubble."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .hexagonal import hexagonal
from .jitter import jitter_vertices
from .large_bubble import inflate_large_bubble, merge_large_bubble
from .network import FoamNetwork
from .shear_wave import shear_wave
from .voronoi import voronoi

if TYPE_CHECKING:
    from compare.scene import Scene

__all__ = ["build_foam"]


def build_foam(scene: Scene) -> FoamNetwork:
    """The model-neutral network of a scene, lengths in units of the small-bubble size.

    Reads ``foam.kind`` ("hexagonal" | "voronoi"), ``foam.nx``, ``foam.ny``, ``foam.seed``,
    ``foam.polydispersity``, ``foam.lloyd_iterations`` (voronoi only), ``foam.jitter`` (a
    random displacement of every vertex, :func:`compare.foam.jitter.jitter_vertices`),
    ``foam.shear_wave`` and ``foam.shear_wave_periods`` (a shear wave of the vertices after the
    jitter, :func:`compare.foam.shear_wave.shear_wave`) and, when
    the scene has a ``[large_bubble]`` section, ``large_bubble.area_ratio``,
    ``large_bubble.method`` ("inflate" | "merge") and ``large_bubble.position``.

    Returns
    -------
    FoamNetwork
        ``meta["scene_source"]`` names where the scene came from.
    """
    kind = scene["foam.kind"]
    nx, ny, seed = scene["foam.nx"], scene["foam.ny"], scene["foam.seed"]
    polydispersity = scene["foam.polydispersity"]
    if kind == "hexagonal":
        net = hexagonal(nx, ny, seed=seed, polydispersity=polydispersity)
    elif kind == "voronoi":
        net = voronoi(
            nx,
            ny,
            seed=seed,
            lloyd_iterations=scene["foam.lloyd_iterations"],
            polydispersity=polydispersity,
        )
    else:
        raise ValueError(f"foam.kind = {kind!r} is not allowed: expected 'hexagonal' or 'voronoi'")
    net = jitter_vertices(net, scene["foam.jitter"], seed)
    net = shear_wave(net, scene["foam.shear_wave"], scene["foam.shear_wave_periods"])
    if scene.has("large_bubble"):
        method = scene["large_bubble.method"]
        ratio = scene["large_bubble.area_ratio"]
        position = tuple(scene["large_bubble.position"])
        if method == "merge":
            net = merge_large_bubble(net, ratio, position)
        elif method == "inflate":
            net = inflate_large_bubble(net, ratio, position)
        else:
            raise ValueError(
                f"large_bubble.method = {method!r} is not allowed: expected 'inflate' or 'merge'"
            )
    net.meta["scene_source"] = scene.source
    return net
