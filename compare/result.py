"""What a model run hands back to ``compare``: the one contract both model adapters fill.

Trajectory columns (model units; ``units`` says which)
------------------------------------------------------
Required: ``time``, ``lb_x``, ``lb_y`` (LB centroid unwrapped across periodic boundaries),
``mean_foam_vx``, ``mean_foam_vy`` (mean small-bubble velocity), ``lb_sides`` (LB sides or
neighbours), ``t1_total`` (cumulative T1 count), ``t1_lb`` (cumulative T1s involving the LB).
Optional (written when the model has them): ``total_film_length``, ``max_vertex_speed``,
``lb_pressure``, ``mean_pressure``, ``pressure_std``, ``driving_force``, ``boundary_energy``,
``area_std``, ``lb_area``.

T1-event columns
----------------
``time``, ``edge`` (-1 when the model has no edges), ``bubble_a``..``bubble_d`` (the four bubbles:
a, b lose contact, c, d gain it; -1 when unknown), ``involves_lb`` (bool).
Optional (vertex): ``flip_back`` (bool: the row undoes an earlier T1) and ``undoes`` (the row it
undoes, -1 otherwise; :mod:`vertex.flip_backs`); ``compare.analysis`` then counts net T1s.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

REQUIRED_TRAJECTORY = (
    "time",
    "lb_x",
    "lb_y",
    "mean_foam_vx",
    "mean_foam_vy",
    "lb_sides",
    "t1_total",
    "t1_lb",
)
T1_COLUMNS = ("time", "edge", "bubble_a", "bubble_b", "bubble_c", "bubble_d", "involves_lb")


@dataclass
class ModelRun:
    """One finished run of one model.

    Attributes
    ----------
    model : str
        ``"vertex"`` or ``"potts"``.
    trajectory : DataFrame
        Time series, one row per sample, columns as in the module docstring.
    t1_events : DataFrame
        One row per T1 (vertex) or neighbour change (Potts).
    flow_velocity : float
        Imposed v0 in model units (0 without flow).
    units : dict
        ``{"length": ..., "time": ..., "velocity": ...}`` of the model's outputs.
    length_scale : float
        Small-bubble size sqrt(A) in model length units (sets the migration criterion).
    steps : int
        Time steps (vertex) or Monte Carlo steps (Potts) taken.
    window_end : float or None
        End of the measurement window when it had to stop early (LB reached the driven line).
    notes : list of str
        Things the summary must say (e.g. how L was repaired).
    summary_extra : dict
        Model-specific summary entries (e.g. ``capillary_number``, applied force).
    draw : callable
        ``draw(ax)`` draws the final state on a matplotlib Axes, LB highlighted.
    state : object
        The model's final state (for further runs or checkpoints).
    centroids : ndarray, shape (n_samples, n_bubbles, 2), or None
        Every bubble's unwrapped centroid ``(x, y)`` at every trajectory row [model length],
        bubbles in the network's order; only with ``run.record_centroids`` (else None).
    """

    model: str
    trajectory: pd.DataFrame
    t1_events: pd.DataFrame
    flow_velocity: float
    units: dict[str, str]
    length_scale: float
    steps: int
    window_end: float | None = None
    notes: list[str] = field(default_factory=list)
    summary_extra: dict[str, Any] = field(default_factory=dict)
    draw: Callable[[Any], None] | None = None
    state: Any = None
    centroids: np.ndarray | None = None

    def __post_init__(self) -> None:
        missing = [c for c in REQUIRED_TRAJECTORY if c not in self.trajectory.columns]
        if missing:
            raise ValueError(f"trajectory lacks required columns {missing}")
        missing = [c for c in T1_COLUMNS if c not in self.t1_events.columns]
        if missing:
            raise ValueError(f"t1_events lacks required columns {missing}")


def empty_t1_table() -> pd.DataFrame:
    """A T1-event table with the right columns and no rows."""
    columns = {c: pd.Series(dtype=bool if c == "involves_lb" else float) for c in T1_COLUMNS}
    return pd.DataFrame(columns)
