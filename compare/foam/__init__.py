"""Model-neutral periodic foam builder: hexagonal and Voronoi networks with one large bubble."""

from .network import FoamNetwork

__all__ = ["FoamNetwork"]
