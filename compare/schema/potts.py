"""Scene section ``[potts]``: the lattice model's knobs (owned by the Potts adapter)."""

from __future__ import annotations

from .spec import Key

POTTS = {
    "pixels_per_bubble": Key("int", 100, low=1, doc="lattice sites per small bubble"),
    "temperature": Key("float", 0.5, low=0.0, doc="Metropolis temperature T [J]"),
    "neighbour_order": Key("int", 4, low=1, high=6, doc="boundary-energy stencil order (4 = 20 sites)"),
    "drive": Key("str", "periodic", choices=("periodic", "channel"), doc="how the flux is driven"),
    "boundary_energy": Key("float", 1.0, low=0.0, low_open=True, doc="J per unlike neighbour pair"),
    "area_stiffness": Key("float", 1.0, low=0.0, low_open=True, doc="lambda of lambda (a - A)^2"),
    "connectivity": Key("bool", True, doc="forbid copies that split a bubble"),
}
