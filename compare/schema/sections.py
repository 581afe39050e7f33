"""What each scene section is, and for an optional one what leaving it out changes.

The key tables hold the keys; this file holds the words about their sections, so that the key
reference (``foam keys``, the documentation) is generated from the schema alone. A test checks
that every section of :data:`compare.schema.SECTIONS` is described here and that every optional
section says what turning it off changes.
"""

from __future__ import annotations

SECTION_DOCS: dict[str, str] = {
    "foam": "the periodic foam both models start from: network, size, seed, bubble area, gap",
    "large_bubble": "the large bubble (LB) whose migration through the foam is measured",
    "effects.tension": "film line tension gamma h (vertex); boundary energy J (Potts)",
    "effects.pressure": "bubble pressure: ideal gas (vertex); area constraint (Potts)",
    "effects.friction": "plate friction of the films, force ~ v^exponent (vertex only)",
    "effects.flow": "the imposed flow at v0: the driven line L (vertex); a steered force (Potts)",
    "effects.t1": "neighbour swaps of films shorter than epsilon (vertex only)",
    "effects.t2": "a squeezed three-sided bubble disappears (vertex only; not in the paper)",
    "effects.film_contact": (
        "a bubble's corner closed onto its own film is reconnected (vertex only; not in the paper)"
    ),
    "run": "how long a run lasts, what it excludes as transient and how often it samples",
    "compare": "the multi-run studies: threshold search, velocity curve, LB size scan",
    "vertex": "numerical knobs of the vertex model (reduced units)",
    "potts": "the cellular Potts model: lattice, temperature, drive, tiles, T1 detection",
}

# What ``--set SECTION=off`` (or leaving the table out of a scene file) changes. Only the
# optional sections can be switched off; the others are always filled with their defaults.
WITHOUT: dict[str, str] = {
    "large_bubble": "a foam of small bubbles only: no LB is tracked (its velocities are NaN)",
    "effects.tension": "no line tension: vertex films carry no force; Potts has no J term",
    "effects.pressure": (
        "no pressure: vertex bubbles are free to change area; Potts has no area term "
        "(refused with potts.drive = 'channel' and a flow)"
    ),
    "effects.friction": (
        "vertex: linear friction with k = 1, an overdamped relaxation, not the paper's v^(2/3) "
        "law; Potts: no change (Metropolis dynamics is its friction)"
    ),
    "effects.flow": "the foam is at rest (v0 = 0): relaxation and coarsening only",
    "effects.t1": (
        "vertex: no neighbour swaps, so the foam cannot flow plastically and the LB stays "
        "pinned; Potts: no change (its neighbours change by themselves)"
    ),
    "effects.t2": (
        "vertex: no bubble ever disappears (the paper's model); a three-sided bubble squeezed "
        "towards zero area then ends the run when its films cross; Potts: no change"
    ),
    "effects.film_contact": (
        "vertex: a vertex driven onto a film of its own bubble (far above threshold) is never "
        "reconnected, and the run stops when no step is short enough (the paper's model); "
        "Potts: no change"
    ),
}
