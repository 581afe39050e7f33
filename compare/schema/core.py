"""Model-neutral scene sections: the foam, the large bubble, the effects and the run.

Lengths that are numerical knobs (``effects.t1.epsilon``, ``effects.friction.min_length``) are in
units of the small-bubble size ``sqrt(foam.bubble_area)``; physical parameters are SI.
"""

from __future__ import annotations

from .spec import Key

FOAM = {
    "kind": Key(
        "str", "hexagonal", choices=("hexagonal", "voronoi"), doc="network type", role="physics"
    ),
    "nx": Key("int", 24, low=2, doc="bubbles along the flow (x)", role="accuracy"),
    "ny": Key(
        "int", 14, low=2, doc="bubbles across the flow (y); even for hexagonal", role="accuracy"
    ),
    "seed": Key(
        "int", 1, low=0, doc="the one seed every random choice flows from", role="statistics"
    ),
    "polydispersity": Key(
        "float",
        0.0,
        low=0.0,
        high=0.5,
        high_open=True,
        doc="relative std of target areas",
        role="physics",
    ),
    "lloyd_iterations": Key(
        "int", 2, low=0, high=200, doc="Lloyd relaxation steps (voronoi)", role="physics"
    ),
    "jitter": Key(
        "float",
        0.0,
        low=0.0,
        high=0.2,
        units="sqrt(bubble_area)",
        doc="random displacement of every vertex before relaxation (from foam.seed): an ensemble "
        "of foams for the deterministic vertex model",
        role="statistics",
    ),
    "shear_wave": Key(
        "float",
        0.0,
        low=0.0,
        high=0.3,
        units="sqrt(bubble_area)",
        doc="amplitude a of a shear wave u_x = a sin(2 pi m y / Ly) of every vertex after the "
        "jitter (compare.foam.shear_wave): the bubble-scale mode whose decay measures V* in "
        "foam study matched (compare.velocity_calibration = 'shear_wave'); 0 = none",
        role="physics",
    ),
    "shear_wave_periods": Key(
        "int",
        1,
        low=1,
        doc="m: whole periods of foam.shear_wave across the box height (wavenumber 2 pi m / Ly)",
        role="physics",
    ),
    "bubble_area": Key(
        "float",
        1.0e-5,
        low=0.0,
        low_open=True,
        units="m^2",
        doc="mean small-bubble area",
        role="physics",
    ),
    "gap": Key(
        "float", 1.0e-3, low=0.0, low_open=True, units="m", doc="plate separation h", role="physics"
    ),
}

LARGE_BUBBLE = {
    "area_ratio": Key("float", 20.0, low=1.0, doc="LB area in small-bubble areas", role="physics"),
    "method": Key(
        "str",
        "inflate",
        choices=("inflate", "merge"),
        doc="inflate one bubble's reference area and relax (paper), or merge the nearest bubbles",
        role="physics",
    ),
    "position": Key(
        "pair",
        [0.3, 0.5],
        doc="LB centre as fractions of the box (x, y) in [0, 1)",
        role="accuracy",
    ),
}

TENSION = {
    "surface_tension": Key(
        "float",
        0.025,
        low=0.0,
        low_open=True,
        units="N/m",
        doc="gamma; film line tension gamma*h",
        role="physics",
    ),
}

PRESSURE = {
    "reference_pressure": Key(
        "float",
        1000.0,
        low=0.0,
        low_open=True,
        units="Pa",
        doc="P0 of P_k = P0 A_k0 / A_k; lowered from 1e5 Pa for stability, as in the paper "
        "(larger is closer to the incompressible bubbles of the experiment; with scheme = "
        "implicit the vertex step's cost no longer grows with it)",
        role="accuracy",
    ),
    "scheme": Key(
        "str",
        "explicit",
        choices=("explicit", "implicit"),
        doc="vertex: explicit (the paper's step, dt bound by the gas stiffness ~ 1/P0) or "
        "implicit (the pressure answers the step's area change, one sparse solve per step; dt "
        "no longer depends on P0: vertex/implicit_gas.py); Potts: ignored",
        role="accuracy",
    ),
}

FRICTION = {
    "liquid_viscosity": Key(
        "float",
        1.0e-3,
        low=0.0,
        low_open=True,
        units="Pa s",
        doc="eta_w of the soap solution",
        role="physics",
    ),
    "prefactor": Key(
        "float",
        10.0,
        low=0.0,
        low_open=True,
        doc="lambda in k = lambda eta^(2/3) gamma^(1/3)",
        role="physics",
    ),
    "exponent": Key(
        "float",
        2.0 / 3.0,
        low=0.0,
        high=1.0,
        low_open=True,
        doc="friction force ~ v^exponent (2/3 in the paper, 1 = linear)",
        role="physics",
    ),
    "min_length": Key(
        "float",
        0.05,
        low=0.0,
        low_open=True,
        units="sqrt(bubble_area)",
        doc="floor of the friction length S (a vertex's own Plateau border)",
        role="accuracy",
    ),
}

FLOW = {
    "velocity": Key(
        "float",
        0.01,
        low=0.0,
        units="m/s (vertex), pixel/MCS (potts)",
        doc="imposed v0",
        role="physics",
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
        doc="edges shorter than this undergo a T1 (sets the films' liquid fraction)",
        role="physics",
    ),
    "new_length_ratio": Key(
        "float", 1.5, low=1.0, high=5.0, doc="epsilon'/epsilon after a T1", role="accuracy"
    ),
    "per_step": Key(
        "str",
        "one",
        choices=("one", "all"),
        doc="one T1 per step (paper) or all non-adjacent",
        role="accuracy",
    ),
    "rule": Key(
        "str",
        "refractory",
        choices=("paper", "refractory"),
        doc="paper: every edge that would get shorter than epsilon flips (new edges can flip "
        "straight back); refractory: only a shrinking edge flips, and a new edge waits until it "
        "has grown past epsilon' or refractory_time has passed (docs/t1-flip-backs.md)",
        role="accuracy",
    ),
    "refractory_time": Key(
        "float",
        0.1,
        low=0.0,
        low_open=True,
        units="sqrt(bubble_area) / U (reduced time)",
        doc="how long a new edge is protected from a flip under rule = refractory",
        role="accuracy",
    ),
}

T2 = {
    "max_area": Key(
        "float",
        0.01,
        low=0.0,
        low_open=True,
        high=0.5,
        units="bubble_area",
        doc="a bubble of at most three sides squeezed below this area disappears (T2: its "
        "corners merge into one vertex; its gas is lost and counted in the summary)",
        role="physics",
    ),
}

FILM_CONTACT = {
    "distance": Key(
        "float",
        0.01,
        low=0.0,
        low_open=True,
        high=0.5,
        units="sqrt(bubble_area)",
        doc="a vertex this close to a film of a bubble it borders, one corner away, closes that "
        "corner: the side between them is reconnected as in a T1, no vertex moved "
        "(vertex/film_contact.py); the default is twice the largest move of a step at "
        "epsilon = 0.05, so a contact is seen before the next step can cross",
        role="physics",
    ),
    "neck": Key(
        "str",
        "refuse",
        choices=("refuse", "split"),
        doc="a vertex pinching its bubble against one of its films farther than one corner "
        "away, with no corner between that can be reconnected: refuse (the run stops when no "
        "step is short enough) or split (the neck's facing films meet and form one film "
        "across it, the bubble splits in two with its gas shared by area; vertex/neck.py)",
        role="physics",
    ),
}

RUN = {
    "duration": Key(
        "float",
        1.0,
        low=0.0,
        low_open=True,
        units="run.duration_unit",
        doc="length of the run",
        role="statistics",
    ),
    "transient": Key(
        "float",
        0.2,
        low=0.0,
        units="run.duration_unit",
        doc="excluded from the averages",
        role="accuracy",
    ),
    "duration_unit": Key(
        "str",
        "model_time",
        choices=("model_time", "flow_length"),
        doc="model_time: s (vertex) or MCS (potts); flow_length: the time the flow takes to "
        "travel one small-bubble size sqrt(A), the same for both models",
        role="statistics",
    ),
    "samples": Key(
        "int", 400, low=10, high=1_000_000, doc="trajectory rows over the run", role="statistics"
    ),
    "relax": Key("bool", True, doc="relax to equilibrium before the flow starts", role="accuracy"),
    "record_centroids": Key(
        "bool",
        False,
        doc="keep every bubble's unwrapped centroid at every sample (ModelRun.centroids; the V* "
        "calibration of foam study matched); off the hot path, memory samples x bubbles x 2",
        role="output",
    ),
    "stop_when_settled": Key(
        "str",
        "off",
        choices=("off", "migrating", "both"),
        doc="end the run once its plug/migrating verdict is settled (compare.settled): "
        "migrating, when the LB gained 2x the displacement and net T1s migration needs, or its "
        "vertex window already ended before the line L (exact); both, also plug when the LB "
        "cannot reach 0.5 d by the window's end at its velocity + 2 stderr (measured error "
        "rate: docs/physics-findings.md). The summary gives stopped_early_at; LB velocities "
        "are then over the shorter window",
        role="speed",
    ),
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
    "effects.t2": T2,
    "effects.film_contact": FILM_CONTACT,
    "run": RUN,
}
OPTIONAL_SECTIONS = {
    "large_bubble",
    "effects.tension",
    "effects.pressure",
    "effects.friction",
    "effects.flow",
    "effects.t1",
    "effects.t2",
    "effects.film_contact",
}

COMPARE = {
    "first_bracket": Key(
        "str",
        "theory",
        choices=("theory", "scene"),
        doc="first two v0 of a threshold search: eq vth scaled to the scene from a reference "
        "foam, x 1/2 and x 2 (theory), or compare.<model>_bracket (scene)",
        role="speed",
    ),
    "vertex_bracket": Key(
        "pair",
        [0.01, 0.08],
        units="m/s",
        doc="first two v0 of the vertex search when compare.first_bracket = 'scene'",
        role="speed",
    ),
    "potts_bracket": Key(
        "pair",
        [0.003, 0.03],
        units="pixel/MCS",
        doc="first two v0 of the Potts search when compare.first_bracket = 'scene'",
        role="speed",
    ),
    "early_stop": Key(
        "str",
        "migrating",
        choices=("off", "migrating", "both"),
        doc="run.stop_when_settled for the runs of a threshold search (the velocity curve and "
        "the example run always run their full window); both: settled plug runs stop too, a "
        "bet whose error rate is measured, not bounded (docs/physics-findings.md item 18)",
        role="speed",
    ),
    "relative_precision": Key(
        "float",
        0.15,
        low=0.005,
        high=2.0,
        doc="stop a threshold search when its 95 % interval is within a factor (1 + this) "
        "of its centre",
        role="accuracy",
    ),
    "max_runs": Key(
        "int",
        40,
        low=2,
        high=2000,
        doc="run budget of one threshold search (all replicas)",
        role="accuracy",
    ),
    "seeds_per_velocity": Key(
        "int",
        1,
        low=1,
        high=64,
        doc=(
            "ensemble members per v0 (foam.seed, foam.seed + 1, ...): Potts runs differ by "
            "their noise, vertex runs by their foam (foam.jitter, Voronoi or polydisperse); a "
            "vertex foam the seed does not change is run once per v0"
        ),
        role="statistics",
    ),
    "velocity_calibration": Key(
        "str",
        "jitter",
        choices=("jitter", "shear_wave"),
        doc="how foam study matched measures each model's V*: 'jitter' = sqrt(A) / tau of the "
        "excess film length after foam.jitter = 0.2 (a lattice-scale relaxation in Potts); "
        "'shear_wave' = Gamma / (k^2 sqrt(A)) of a shear wave's decay, m = 1 (bubble scale; "
        "compare.wave_calibration)",
        role="output",
    ),
    "velocity_factors": Key(
        "list",
        [1.25, 1.6, 2.2, 3.2],
        low=1.0,
        low_open=True,
        doc="v0 / v_threshold of the velocity-curve runs",
        role="output",
    ),
    "area_ratios": Key(
        "list",
        [8.0, 20.0],
        low=1.0,
        low_open=True,
        doc="LB area ratios of the size scan",
        role="output",
    ),
    "studies": Key(
        "strings",
        [],
        doc="output folders of earlier `foam study` runs (box, size, matched, prefactor), "
        "relative to the working directory: `foam compare` adds one report section per "
        "folder. Report only: the runs are made with this key emptied, so they share the cache",
        role="output",
    ),
}
CORE_SECTIONS["compare"] = COMPARE
