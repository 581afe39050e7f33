r"""Stiff gases: the ideal-gas pressure taken implicitly (one sparse solve per step).

Why: explicitly the gas mode limits dt to ~ 1 / (mu h P0) (the rank-one part of the Hessian,
:mod:`vertex.integrate`), so P0 = 1e5 Pa costs ~100x P0 = 1000 Pa. Pressure *differences*, which
move the films, are only O(tension / radius): the stiffness is in how fast a pressure answers an
area change, and that is what this scheme solves for instead of resolving it in time.

Choice: a linearly implicit (backward-Euler in the pressure) step, not an incompressible
projection. Both lead to the same symmetric sparse system over the F bubbles; the projection is
its limit P0 -> infinity (areas held at fixed values). The implicit step keeps the ideal gas at
any P0, reduces to the explicit step as dt -> 0 and agrees with it at moderate P0 (tested).

The step. C (F x 2V) holds the area gradients g_ik = dA_k/dr_i, M_i (2 x 2) the friction law's
Jacobian dv_i/dF_i at the explicit force F^n, v^n = v(F^n) the explicit velocities (driven
vertices of L at v0, with M = 0). The pressure at the end of the step, linearised in the area
change dA = dt C v, is P + dP with dP_k = -(P_k / A_k) dA_k, and the velocities answer it as
v = v^n + M C^T dP. Eliminating v:

.. math:: \left(\mathrm{diag}\frac{A_k}{P_k\,dt} + C M C^T\right) dP = -C v^n,

symmetric positive definite (C M C^T is a discrete -div(M grad), its uniform mode held by the
diagonal, the ideal gas's compliance). One scipy.sparse LU solve gives dP; v moves the vertices.

What is exact, what is approximated:

- exact: the pressures at the start of every step are the ideal-gas law at the current areas,
  P = P0 A0 / A (no pressure is carried from step to step, so nothing drifts); the tension force
  and the non-stiff part of the gas force (-P d2A/dr2, couplings O(|P_left - P_right|)) are
  explicit, as in the explicit scheme, and stay in the dt rule;
- approximated, first order in dt: the end-of-step pressure is linear in the area change (the area
  is quadratic in the positions: the dropped term is the area swept by the displacement polygon,
  O((v dt)^2) per step, which the next step's pressure sees and corrects); the area gradients are
  taken at the start of the step;
- the nonlinear friction: its mobility depends on the force (v ~ F^(1/beta)). It is linearised
  about F^n: along F the slope (1/beta)|v|/|F|, across F |v|/|F| (the velocity turns with the
  force); the dependence of the friction length S on the direction of F is neglected (as in the
  stability limit). A vertex at rest under the power law (mobility 0) does not answer the pressure
  change within that step; it answers in the next one, through F. The velocity used is the
  linearised v^n + M C^T dP, not v(F^n + C^T dP): that is what makes the discrete step the
  linearly implicit Euler step, unconditionally stable in the gas mode.

Time step: dt = min(safety 2 / max(mu K), cap / v_max, dt_max) with K the tension term and the
non-stiff gas coupling only (the rank-one gas term O(P0) dropped). The cap is checked on the
corrected velocities: if they move a vertex by more than the cap, dt is shortened to cap / v_max
and the system solved again (at most ``MAX_RESOLVES`` times; then the step is taken with the
last dt = cap / v_max and its velocities).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sparse
from scipy.sparse.linalg import spsolve

from . import gas_kernels
from .forces import GasPressure
from .friction import PlateFriction
from .geometry import Geometry, Workspace
from .mesh import Mesh

__all__ = ["ImplicitGasPressure", "SCHEMES", "gas_term", "reference_pressure_correction"]

SCHEMES = ("explicit", "implicit")
MAX_RESOLVES = 3
# dP to a relative residual of 1e-12: its error in the velocities is then far below the
# first-order error of the step; n iterations solve any SPD system exactly in exact arithmetic.
CG_TOLERANCE = 1e-12
CG_MAX_ITERATIONS_PER_ROW = 2


def gas_term(gas_modulus: float, scheme: str = "explicit") -> GasPressure:
    """The gas-pressure term of ``scheme`` ("explicit": the paper's; "implicit": this module)."""
    if scheme not in SCHEMES:
        raise ValueError(f"scheme = {scheme!r} is not allowed: one of {', '.join(SCHEMES)}")
    if scheme == "implicit":
        return ImplicitGasPressure(gas_modulus)
    return GasPressure(gas_modulus)


@dataclass(frozen=True)
class ImplicitGasPressure(GasPressure):
    """Ideal-gas bubbles whose pressure answers the step's area change implicitly.

    Same energy, pressures and force as :class:`vertex.forces.GasPressure`; its stiffness omits
    the rank-one gas term, and the stepper calls :meth:`correct_velocities` after the explicit
    velocities and dt are known. Buffers sized for the mesh are kept in ``buffers``.
    """

    buffers: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    def stiffness(self, mesh: Mesh, geom: Geometry) -> np.ndarray:
        jump, _ = self._jump_and_perp(mesh, geom)
        coupling = 0.5 * np.abs(jump)
        out = np.zeros(mesh.n_vertices)
        np.add.at(out, mesh.edge_vertices[:, 0], coupling)
        np.add.at(out, mesh.edge_vertices[:, 1], coupling)
        return out

    def _buffers(self, mesh: Mesh) -> dict[str, Any]:
        b = self.buffers
        sizes = (mesh.n_vertices, mesh.n_edges, mesh.n_bubbles)
        if b.get("sizes") != sizes:
            n_v, n_e, n_f = sizes
            b.clear()
            b.update(
                sizes=sizes,
                area_gradient=np.zeros((2 * n_e, 2)),
                mobility_matrix=np.zeros((n_v, 3)),
                explicit_velocity=np.zeros((n_v, 2)),
                indptr=np.zeros(n_f + 1, dtype=np.int64),
                indices=np.zeros(9 * n_v + n_f, dtype=np.int64),
                data=np.zeros(9 * n_v + n_f),
                rhs=np.zeros(n_f),
                jump=np.zeros(n_f),
                scratch=np.zeros((5, n_f)),
                solves=0,
                iterations=0,
                fallbacks=0,
            )
        return b

    def accumulate(self, mesh: Mesh, work: Workspace) -> None:
        b = self._buffers(mesh)
        gas_kernels.gas_pressure_implicit(
            work.edge_vectors,
            mesh.edge_vertices,
            mesh.half_edge_face,
            mesh.half_edge_next,
            work.areas,
            mesh.target_area,
            self.gas_modulus,
            work.pressure,
            b["area_gradient"],
            work.force,
            work.stiffness,
        )

    def solve(self, mesh: Mesh, work: Workspace, dt: float) -> np.ndarray:
        """dP (F,) [gamma / sqrt(A)] of the step dt, from v^n and M in the buffers."""
        b = self._buffers(mesh)
        nnz = gas_kernels.assemble(
            mesh.vertex_half_edges,
            mesh.half_edge_face,
            b["area_gradient"],
            b["mobility_matrix"],
            b["explicit_velocity"],
            work.areas,
            work.pressure,
            dt,
            b["indptr"],
            b["indices"],
            b["data"],
            b["rhs"],
        )
        n_f = mesh.n_bubbles
        b["solves"] += 1
        iterations, _ = gas_kernels.conjugate_gradient(
            b["indptr"],
            b["indices"],
            b["data"],
            b["rhs"],
            b["jump"],
            CG_TOLERANCE,
            CG_MAX_ITERATIONS_PER_ROW * n_f,
            b["scratch"],
        )
        if iterations >= 0:
            b["iterations"] += iterations
            return b["jump"]
        # Not converged (never seen on the scenes tried): the direct sparse solve.
        b["fallbacks"] += 1
        matrix = sparse.csc_matrix(
            (b["data"][:nnz], b["indices"][:nnz], b["indptr"]), shape=(n_f, n_f)
        )
        # Symmetric: a minimum-degree ordering of A^T + A keeps the planar graph's fill low.
        b["jump"][:] = spsolve(matrix, b["rhs"], permc_spec="MMD_AT_PLUS_A")
        return b["jump"]

    def correct_velocities(
        self, mesh: Mesh, work: Workspace, dt: float, max_move: float, fixed: bool = False
    ) -> tuple[float, float]:
        """Replace ``work.velocity`` (v^n) by the implicit velocities; returns (dt, v_max).

        Parameters
        ----------
        dt : float
            The step the explicit rule chose without the gas stiffness [reduced time].
        max_move : float
            The displacement cap [sqrt(A)]: dt is shortened until max |v| dt <= max_move.
        fixed : bool
            A fixed dt (``TimeStepRule.fixed_dt``): never shortened.
        """
        b = self._buffers(mesh)
        gas_kernels.mobility_matrix(work.force, work.velocity, work.mobility, b["mobility_matrix"])
        b["explicit_velocity"][:] = work.velocity
        v_max = 0.0
        for _ in range(MAX_RESOLVES + 1):
            jump = self.solve(mesh, work, dt)
            work.velocity[:] = b["explicit_velocity"]
            v_max = gas_kernels.correct(
                mesh.vertex_half_edges,
                mesh.half_edge_face,
                b["area_gradient"],
                b["mobility_matrix"],
                jump,
                work.velocity,
            )
            if fixed or v_max * dt <= max_move * (1.0 + 1e-9):
                break
            dt = max_move / v_max
        return dt, v_max


def _friction_jacobians(
    force: np.ndarray, velocity: np.ndarray, mobility: np.ndarray
) -> np.ndarray:
    """dv/dF per vertex, shape (V, 2, 2), plain NumPy (see :func:`gas_kernels.mobility_matrix`)."""
    norm = np.linalg.norm(force, axis=1)
    moving = (mobility > 0) & (norm > 0)
    safe = np.where(norm > 0, norm, 1.0)
    unit = np.where(moving[:, None], force / safe[:, None], [1.0, 0.0])
    across = np.where(moving, np.linalg.norm(velocity, axis=1) / safe, mobility)
    outer = unit[:, :, None] * unit[:, None, :]
    return mobility[:, None, None] * outer + across[:, None, None] * (np.eye(2) - outer)


def reference_pressure_correction(
    mesh: Mesh,
    face_first: np.ndarray,
    terms: tuple,
    friction: PlateFriction,
    dt: float,
    line_vertices: np.ndarray,
    flow_velocity: float | None,
) -> tuple[np.ndarray, np.ndarray]:
    """dP (F,) and the implicit velocities (V, 2) of one step of length dt, dense NumPy.

    Built independently of the kernels: C as a dense (F, 2V) matrix from each bubble's polygon,
    M as a block-diagonal (2V, 2V) matrix, the system solved densely.
    """
    from .reference import reference_velocities

    geom, force, _, velocity, mobility = reference_velocities(mesh, face_first, terms, friction)
    if flow_velocity is not None:
        velocity[line_vertices] = (flow_velocity, 0.0)
        mobility[line_vertices] = 0.0
    gas = next(t for t in terms if isinstance(t, GasPressure))
    pressure = gas.pressures(mesh, geom)
    half = np.empty((2 * mesh.n_edges, 2))
    half[0::2] = geom.edge_vectors
    half[1::2] = -geom.edge_vectors
    n_v, n_f = mesh.n_vertices, mesh.n_bubbles
    gradient = np.zeros((n_f, 2 * n_v))
    for h in range(2 * mesh.n_edges):
        head = mesh.edge_vertices[h >> 1, 0 if h & 1 else 1]
        d = half[h] + half[mesh.half_edge_next[h]]
        gradient[mesh.half_edge_face[h], 2 * head : 2 * head + 2] += 0.5 * np.array([d[1], -d[0]])
    blocks = _friction_jacobians(force, velocity, mobility)
    mobility_full = np.zeros((2 * n_v, 2 * n_v))
    for i in range(n_v):
        mobility_full[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = blocks[i]
    system = np.diag(geom.areas / (pressure * dt)) + gradient @ mobility_full @ gradient.T
    jump = np.linalg.solve(system, -gradient @ velocity.ravel())
    corrected = velocity.ravel() + mobility_full @ gradient.T @ jump
    return jump, corrected.reshape(n_v, 2)
