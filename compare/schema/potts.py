"""Scene section ``[potts]``: the lattice model's knobs (owned by the Potts adapter).

Energies and T are in units of the boundary energy J, lengths in pixels, time in MCS; the flow
velocity ``effects.flow.velocity`` is v0 in pixels per MCS for this model.
"""

from __future__ import annotations

from .spec import Key

POTTS = {
    "pixels_per_bubble": Key(
        "int",
        100,
        low=16,
        units="pixel",
        doc="lattice sites per small bubble; >= 16 so a bubble is wider than the order-4 stencil",
        role="accuracy",
    ),
    "temperature": Key(
        "float",
        1.0,
        low=0.0,
        units="J",
        doc="Metropolis temperature T; at order 4 the foam is frozen at T = 0.5, flows at 1",
        role="physics",
    ),
    "neighbour_order": Key(
        "int", 4, low=1, high=6, doc="boundary-energy stencil order (4 = 20 sites)", role="accuracy"
    ),
    "drive": Key(
        "str",
        "periodic",
        choices=("periodic", "channel"),
        doc="periodic: centre-of-mass force steered to v0 in a periodic box; channel: walls, "
        "bubbles injected at the inlet (the drive) and removed at the outlet",
        role="physics",
    ),
    "nucleation_area": Key(
        "float",
        0.0,
        low=0.0,
        units="pixel",
        doc="channel: area of each injected bubble; 0 = the small-bubble area (pixels_per_bubble)",
        role="physics",
    ),
    "nucleation_period": Key(
        "float",
        0.0,
        low=0.0,
        units="MCS",
        doc="channel: MCS between injections; 0 = nucleation_area / (v0 * channel width)",
        role="physics",
    ),
    "wall_thickness": Key(
        "int",
        2,
        low=2,
        high=32,
        units="pixel",
        doc="channel: wall rows at each side (2 t > 3, the largest stencil reach)",
        role="accuracy",
    ),
    "wall_energy": Key(
        "float",
        0.0,
        low=-1.0,
        high=10.0,
        units="J",
        doc="channel: J_w per bubble-wall pair on top of J (bubble-wall vs medium-wall contact)",
        role="physics",
    ),
    "boundary_energy": Key(
        "float",
        1.0,
        low=0.0,
        low_open=True,
        units="J",
        doc="J per unlike neighbour pair",
        role="physics",
    ),
    "area_stiffness": Key(
        "float",
        1.0,
        low=0.0,
        low_open=True,
        units="J/pixel^2",
        doc="lambda of lambda (a - A)^2",
        role="physics",
    ),
    "connectivity": Key("bool", True, doc="forbid copies that split a bubble", role="accuracy"),
    "sampling": Key(
        "str",
        "boundary",
        choices=("boundary", "random"),
        doc="copy targets from the boundary set (fast) or from all sites (textbook, same chain)",
        role="speed",
    ),
    "tile_size": Key(
        "int",
        0,
        low=0,
        high=65536,
        units="pixel",
        doc="0: copy targets from the whole lattice (exact); else the side (>= 8) of the tiles "
        "swept one at a time so that their data stay in cache (2x at 4096^2): many bubbles wide "
        "(256 for large lattices), since bubbles astride tile edges lag (physics-findings 13)",
        role="accuracy",
    ),
    "tile_visit_mcs": Key(
        "float",
        0.25,
        low=0.0,
        low_open=True,
        units="MCS",
        doc="MCS a tile runs per visit when tile_size > 0: smaller is closer to the exact chain",
        role="accuracy",
    ),
    "threads": Key(
        "int",
        1,
        low=1,
        high=256,
        doc="threads of a tiled sweep (tile counts multiples of 3); the result does not depend "
        "on it",
        role="speed",
    ),
    "feedback_time": Key(
        "float",
        50.0,
        low=0.0,
        low_open=True,
        units="MCS",
        doc="response time of the flux feedback",
        role="accuracy",
    ),
    "mobility_estimate": Key(
        "float",
        0.3,
        low=0.0,
        low_open=True,
        units="pixel/MCS per J/pixel^3",
        doc="guess of v/f that sets the feedback gains (0.25-0.5 at order 4, T = 1)",
        role="accuracy",
    ),
    "contact_to_gain": Key(
        "int",
        3,
        low=1,
        units="site pairs",
        doc="contact two bubbles need to become neighbours (lost at zero): T1 detection",
        role="output",
    ),
    "flicker_time": Key(
        "float",
        200.0,
        low=0.0,
        units="MCS",
        doc="a pair lost and regained within this time is a reverted flicker, not a T1",
        role="output",
    ),
    "relax_mcs": Key(
        "int",
        500,
        low=0,
        units="MCS",
        doc="relaxation without drive when run.relax is true",
        role="accuracy",
    ),
}
