"""Model-neutral scene sections: the foam, the large bubble, the effects and the run.

Lengths that are numerical knobs (``effects.t1.epsilon``, ``effects.friction.min_length``) are in
units of the small-bubble size ``sqrt(foam.bubble_area)``; physical parameters are SI.
"""

from __future__ import annotations

from .spec import Key

FOAM = {
    "kind": Key("str", "hexagonal", choices=("hexagonal", "voronoi"), doc="network type"),
    "nx": Key("int", 24, low=2, doc="bubbles along the flow (x)"),
    "ny": Key("int", 14, low=2, doc="bubbles across the flow (y); even for hexagonal"),
    "seed": Key("int", 1, low=0, doc="the one seed every random choice flows from"),
    "polydispersity": Key(
        "float", 0.0, low=0.0, high=0.5, high_open=True, doc="relative std of target areas"
    ),
    "lloyd_iterations": Key("int", 2, low=0, high=200, doc="Lloyd relaxation steps (voronoi)"),
    "bubble_area": Key(
        "float", 1.0e-5, low=0.0, low_open=True, units="m^2", doc="mean small-bubble area"
    ),
    "gap": Key("float", 1.0e-3, low=0.0, low_open=True, units="m", doc="plate separation h"),
}

LARGE_BUBBLE = {
    "area_ratio": Key("float", 20.0, low=1.0, doc="LB area in small-bubble areas"),
    "method": Key(
        "str",
        "inflate",
        choices=("inflate", "merge"),
        doc="inflate one bubble's reference area and relax (paper), or merge the nearest bubbles",
    ),
    "position": Key("pair", [0.3, 0.5], doc="LB centre as fractions of the box (x, y) in [0, 1)"),
}

TENSION = {
    "surface_tension": Key(
        "float", 0.025, low=0.0, low_open=True, units="N/m", doc="gamma; film line tension gamma*h"
    ),
}

PRESSURE = {
    "reference_pressure": Key(
        "float",
        1000.0,
        low=0.0,
        low_open=True,
        units="Pa",
        doc="P0 of P_k = P0 A_k0 / A_k; lowered from 1e5 Pa for stability, as in the paper",
    ),
}

FRICTION = {
    "liquid_viscosity": Key(
        "float", 1.0e-3, low=0.0, low_open=True, units="Pa s", doc="eta_w of the soap solution"
    ),
    "prefactor": Key(
        "float", 10.0, low=0.0, low_open=True, doc="lambda in k = lambda eta^(2/3) gamma^(1/3)"
    ),
    "exponent": Key(
        "float",
        2.0 / 3.0,
        low=0.0,
        high=1.0,
        low_open=True,
        doc="friction force ~ v^exponent (2/3 in the paper, 1 = linear)",
    ),
    "min_length": Key(
        "float",
        0.05,
        low=0.0,
        low_open=True,
        units="sqrt(bubble_area)",
        doc="floor of the friction length S (a vertex's own Plateau border)",
    ),
}

FLOW = {
    "velocity": Key(
        "float", 0.01, low=0.0, units="m/s (vertex), pixel/MCS (potts)", doc="imposed v0"
    ),
}

T1 = {
    "epsilon": Key(
        "float",
        0.05,
        low=0.0,
        low_open=True,
        high=0.5,
        units="sqrt(bubble_area)",
        doc="edges shorter than this undergo a T1",
    ),
    "new_length_ratio": Key("float", 1.5, low=1.0, high=5.0, doc="epsilon'/epsilon after a T1"),
    "per_step": Key(
        "str", "one", choices=("one", "all"), doc="one T1 per step (paper) or all non-adjacent"
    ),
    "rule": Key(
        "str",
        "refractory",
        choices=("paper", "refractory"),
        doc="paper: every edge that would get shorter than epsilon flips (new edges can flip "
        "straight back); refractory: only a shrinking edge flips, and a new edge waits until it "
        "has grown past epsilon' or refractory_time has passed (docs/t1-flip-backs.md)",
    ),
    "refractory_time": Key(
        "float",
        0.1,
        low=0.0,
        low_open=True,
        units="sqrt(bubble_area) / U (reduced time)",
        doc="how long a new edge is protected from a flip under rule = refractory",
    ),
}

RUN = {
    "duration": Key(
        "float", 1.0, low=0.0, low_open=True, units="run.duration_unit", doc="length of the run"
    ),
    "transient": Key(
        "float", 0.2, low=0.0, units="run.duration_unit", doc="excluded from the averages"
    ),
    "duration_unit": Key(
        "str",
        "model_time",
        choices=("model_time", "flow_length"),
        doc="model_time: s (vertex) or MCS (potts); flow_length: the time the flow takes to "
        "travel one small-bubble size sqrt(A), the same for both models",
    ),
    "samples": Key("int", 400, low=10, high=1_000_000, doc="trajectory rows over the run"),
    "relax": Key("bool", True, doc="relax to equilibrium before the flow starts"),
}

# section name -> keys. Sections under "effects." are optional: absent means not simulated.
CORE_SECTIONS = {
    "foam": FOAM,
    "large_bubble": LARGE_BUBBLE,
    "effects.tension": TENSION,
    "effects.pressure": PRESSURE,
    "effects.friction": FRICTION,
    "effects.flow": FLOW,
    "effects.t1": T1,
    "run": RUN,
}
OPTIONAL_SECTIONS = {
    "large_bubble",
    "effects.tension",
    "effects.pressure",
    "effects.friction",
    "effects.flow",
    "effects.t1",
}

COMPARE = {
    "vertex_bracket": Key(
        "pair", [0.01, 0.08], units="m/s", doc="first guesses of v0 around the vertex threshold"
    ),
    "potts_bracket": Key(
        "pair",
        [0.003, 0.03],
        units="pixel/MCS",
        doc="first guesses of v0 around the Potts threshold",
    ),
    "relative_precision": Key(
        "float", 0.15, low=0.005, high=2.0, doc="bisect the threshold until (hi - lo)/lo < this"
    ),
    "max_runs": Key("int", 14, low=2, high=200, doc="run budget of one threshold search"),
    "seeds_per_velocity": Key(
        "int",
        1,
        low=1,
        high=64,
        doc=(
            "runs per v0 of a threshold search, with foam.seed, foam.seed + 1, ...; the v0 "
            "migrates when more than half of them do (the Potts classification is stochastic "
            "near threshold; the deterministic vertex model runs once per v0 when the seed "
            "does not change the foam: a monodisperse hexagonal one)"
        ),
    ),
    "velocity_factors": Key(
        "list",
        [1.25, 1.6, 2.2, 3.2],
        low=1.0,
        low_open=True,
        doc="v0 / v_threshold of the velocity-curve runs",
    ),
    "area_ratios": Key(
        "list", [8.0, 20.0], low=1.0, low_open=True, doc="LB area ratios of the size scan"
    ),
}
CORE_SECTIONS["compare"] = COMPARE
