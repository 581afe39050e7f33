"""Model-neutral periodic foam builder: hexagonal and Voronoi networks with one large bubble.

Lengths are in units of the small-bubble size ``sqrt(A)``; see :mod:`compare.foam.network` for
the array conventions shared with the vertex model.
"""

from .build import build_foam
from .checks import check_network, crossing_pairs, network_invariants
from .hexagonal import EDGE_LENGTH, hexagonal, hexagonal_box
from .large_bubble import inflate_large_bubble, merge_large_bubble
from .network import FoamNetwork
from .raster import component_counts, rasterise
from .voronoi import periodic_voronoi, voronoi

__all__ = [
    "EDGE_LENGTH",
    "FoamNetwork",
    "build_foam",
    "check_network",
    "component_counts",
    "crossing_pairs",
    "hexagonal",
    "hexagonal_box",
    "inflate_large_bubble",
    "merge_large_bubble",
    "network_invariants",
    "periodic_voronoi",
    "rasterise",
    "voronoi",
]
