"""Measurements sampled during a run: LB centroid (unwrapped), foam velocity, pressures, T1 counts.

Bubble centroids are area-weighted polygon centroids (:func:`vertex.kernels.centroids`). They are
unwrapped across the periodic box by tracking each bubble's displacement between samples (the
displacement is brought to the nearest image, so a bubble must move less than half the box
between two samples); the mean small-bubble velocity is the mean of those displacements over the
sampling interval.
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .geometry import Workspace
from .mesh import Mesh

__all__ = ["Sampler", "COLUMNS"]

COLUMNS = (
    "time",
    "lb_x",
    "lb_y",
    "mean_foam_vx",
    "mean_foam_vy",
    "lb_sides",
    "t1_total",
    "t1_lb",
    "lb_pressure",
    "mean_pressure",
    "pressure_std",
    "lb_area",
    "total_film_length",
    "max_vertex_speed",
    "dt",
)


class Sampler:
    """Accumulates one row per sample; all state is plain arrays.

    Parameters
    ----------
    mesh : Mesh
    n_samples : int
        Rows to hold.
    """

    def __init__(self, mesh: Mesh, n_samples: int) -> None:
        self.rows = {name: np.full(n_samples, np.nan) for name in COLUMNS}
        self.count = 0
        self.unwrapped = np.zeros((mesh.n_bubbles, 2))
        self.last_raw = np.zeros((mesh.n_bubbles, 2))
        self.last_time = np.nan
        self.raw = np.zeros((mesh.n_bubbles, 2))
        small = np.ones(mesh.n_bubbles, dtype=bool)
        if mesh.large_bubble >= 0:
            small[mesh.large_bubble] = False
        self.small = small

    def drop_bubbles(self, keep: np.ndarray) -> None:
        """Forget the bubbles a T2 removed; ``keep`` (F_old,) bool, the order of the rest kept."""
        self.unwrapped = self.unwrapped[keep]
        self.last_raw = self.last_raw[keep]
        self.raw = self.raw[keep]
        self.small = self.small[keep]

    def add_bubble(self, mesh: Mesh, face_first: np.ndarray, parent: int) -> None:
        """Track the bubble a neck split appended (id F - 1) from ``parent``'s path: its
        unwrapped centroid starts at the parent's last one plus the offset (wrapped) from the
        parent's last raw centroid to its own centroid now."""
        from .geometry import bubble_polygons, polygon_centroids

        centres, _ = polygon_centroids(bubble_polygons(mesh, face_first)[-1:])
        centre = centres[0]
        offset = centre - self.last_raw[parent]
        offset -= mesh.box * np.rint(offset / mesh.box)
        self.unwrapped = np.vstack([self.unwrapped, self.unwrapped[parent] + offset])
        self.last_raw = np.vstack([self.last_raw, centre])
        self.raw = np.vstack([self.raw, centre])
        self.small = np.append(self.small, True)

    def centroids(self, mesh: Mesh, face_first: np.ndarray, work: Workspace) -> np.ndarray:
        """Current unwrapped centroids, shape (F, 2) (updates the tracking)."""
        kernels.centroids(
            mesh.positions,
            mesh.edge_vertices,
            work.edge_vectors,
            mesh.half_edge_next,
            face_first,
            self.raw,
        )
        if self.count == 0:
            self.unwrapped[:] = self.raw
        else:
            step = self.raw - self.last_raw
            step -= mesh.box * np.rint(step / mesh.box)
            self.unwrapped += step
        self.last_raw[:] = self.raw
        return self.unwrapped

    def sample(
        self,
        mesh: Mesh,
        face_first: np.ndarray,
        work: Workspace,
        time: float,
        t1_total: int,
        t1_lb: int,
        dt: float,
        has_pressure: bool,
    ) -> None:
        """Record one row. ``work`` must hold the geometry of the current positions."""
        if self.count >= len(self.rows["time"]):
            return
        previous = self.unwrapped.copy()
        first = self.count == 0
        current = self.centroids(mesh, face_first, work)
        row = self.rows
        k = self.count
        row["time"][k] = time
        if not first and time > self.last_time:
            velocity = (current[self.small] - previous[self.small]) / (time - self.last_time)
            row["mean_foam_vx"][k], row["mean_foam_vy"][k] = velocity.mean(axis=0)
        lb = mesh.large_bubble
        if lb >= 0:
            row["lb_x"][k], row["lb_y"][k] = current[lb]
            row["lb_sides"][k] = np.count_nonzero(mesh.half_edge_face == lb)
            row["lb_area"][k] = work.areas[lb]
            if has_pressure:
                row["lb_pressure"][k] = work.pressure[lb]
        if has_pressure:
            row["mean_pressure"][k] = work.pressure.mean()
            row["pressure_std"][k] = work.pressure.std()
        row["t1_total"][k] = t1_total
        row["t1_lb"][k] = t1_lb
        row["total_film_length"][k] = work.edge_lengths.sum()
        row["max_vertex_speed"][k] = np.sqrt((work.velocity**2).sum(axis=1).max())
        row["dt"][k] = dt
        self.last_time = time
        self.count += 1

    def table(self) -> dict[str, np.ndarray]:
        """The recorded rows, one array per column."""
        return {name: values[: self.count].copy() for name, values in self.rows.items()}
