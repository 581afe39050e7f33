"""Scene section ``[vertex]``: numerical knobs of the vertex model (owned by the vertex adapter)."""

from __future__ import annotations

from .spec import Key

VERTEX = {
    "time_step_safety": Key(
        "float",
        0.5,
        low=0.0,
        high=1.0,
        low_open=True,
        doc="dt as a fraction of the stability limit",
        role="accuracy",
    ),
    "max_displacement": Key(
        "float",
        0.1,
        low=0.0,
        high=1.0,
        low_open=True,
        units="epsilon",
        doc="largest vertex move per step, as a fraction of epsilon",
        role="accuracy",
    ),
    "relax_tolerance": Key(
        "float",
        1e-9,
        low=0.0,
        low_open=True,
        units="gamma h",
        doc="relaxation stops below this force",
        role="accuracy",
    ),
    "relax_max_steps": Key(
        "int", 200_000, low=1, doc="give up relaxing after this many steps", role="accuracy"
    ),
    "relax_stage_from": Key(
        "float",
        50.0,
        low=1.0,
        low_open=True,
        units="target area / initial area",
        doc="a bubble whose target area exceeds its initial area more than this many times (an "
        "inflated large bubble) is grown in stages during the relaxation, each stage relaxed "
        "before the next, with the refractory T1 rule (vertex.growth); at the default an LB "
        "of up to ~48 areas relaxes in one stage as before (an LB of 60 or 100 did not relax "
        "in one: physics-findings item 22); a staged relaxation that does not converge is "
        "redone in one stage and the better kept; 1e6: never staged",
        role="accuracy",
    ),
    "relax_stage_factor": Key(
        "float",
        1.25,
        low=1.0,
        high=100.0,
        low_open=True,
        units="ratio per stage",
        doc="growth of a staged bubble's target area from one relaxation stage to the next "
        "(its initial area times 1.25, 1.25^2, ..., then its target: 20 stages for an LB of "
        "100 areas)",
        role="accuracy",
    ),
    "dt_max": Key(
        "float",
        0.05,
        low=0.0,
        low_open=True,
        units="sqrt(bubble_area) / U (reduced time)",
        doc="upper bound of the time step (bounds it when the foam is at rest)",
        role="accuracy",
    ),
    "step_halvings": Key(
        "int",
        6,
        low=0,
        high=20,
        doc="a step that would leave a non-positive bubble area or crossing films is retried "
        "with dt halved up to this many times (floor dt / 2^k) before the run stops; 0: stop "
        "at the first such step (it is never kept)",
        role="accuracy",
    ),
    "threads": Key(
        "int",
        1,
        low=1,
        high=256,
        doc="threads of the step's kernels (more than the machine has run on as many as it has); "
        "the trajectory does not depend on it, bit for bit",
        role="speed",
    ),
}
