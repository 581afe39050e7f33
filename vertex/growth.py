"""Staged growth of an over-pressured bubble during the relaxation (``vertex.relax_stage_from``).

A large bubble made by raising one bubble's target area (the paper's "inflate") starts at the
area of a small bubble with a target 60 to 100 times larger. Relaxed in one go, its gas
pressure starts at that ratio times the others' and drives the bubbles around it at the
displacement cap through T1s far from equilibrium; in the size study's foams (LB of 60 areas in
35 x 24, 100 in 45 x 30, stiff gas) this ends with T1s that :func:`vertex.topology.perform_t1`
refuses, their films' ends held, and the foam pushing on them: at LB 60, 1819 T1s done and
1 195 351 refused in 200 000 steps, max |F| still 0.45 gamma h (docs/physics-findings.md,
item 22). Growing the target area by
a bounded factor per stage, each stage relaxed before the next, keeps the foam near equilibrium
so each stage's T1s are few and local.
"""

from __future__ import annotations

import numpy as np

__all__ = ["growth_stages"]


def growth_stages(
    target_area: np.ndarray, areas: np.ndarray, stage_from: float, factor: float
) -> list[np.ndarray]:
    """The intermediate target areas of a staged growth, first stage first.

    A bubble is grown in stages when its target exceeds its present area more than
    ``stage_from`` times; its stage targets are its area times ``factor``, ``factor`` squared,
    ... (each below the final target); every other bubble keeps its target throughout. The
    final stage (the targets as given) is not in the list.

    Parameters
    ----------
    target_area, areas : float arrays, shape (F,)
        Target areas and present areas [A], areas > 0.
    stage_from : float
        Ratio target / area above which a bubble is grown in stages, > 1 (``inf``: never).
    factor : float
        Growth of the target area per stage, > 1.

    Returns
    -------
    list of float arrays, shape (F,) each
        Empty when no bubble is over the ratio.
    """
    if not stage_from > 1.0:
        raise ValueError(f"stage_from = {stage_from!r} is not allowed: must be > 1")
    if not factor > 1.0 or not np.isfinite(factor):
        raise ValueError(f"factor = {factor!r} is not allowed: must be finite and > 1")
    target_area = np.asarray(target_area, dtype=float)
    areas = np.asarray(areas, dtype=float)
    if np.any(areas <= 0):
        raise ValueError("areas must be > 0 to plan a staged growth")
    grown = np.flatnonzero(target_area > stage_from * areas)
    if grown.size == 0:
        return []
    # Stages of every grown bubble advance together; the count is set by the largest ratio.
    count = int(np.ceil(np.log(np.max(target_area[grown] / areas[grown])) / np.log(factor))) - 1
    stages = []
    for k in range(1, count + 1):
        stage = target_area.copy()
        stage[grown] = np.minimum(areas[grown] * factor**k, target_area[grown])
        stages.append(stage)
    return stages
