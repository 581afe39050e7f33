"""The vertex model of a flowing 2D foam (Cantat & Delannay, Eur. Phys. J. E 18, 55 (2005)).

Reduced units throughout (:mod:`vertex.units`): length sqrt(A), force gamma h, friction
prefactor k = 1. ``vertex`` never imports ``compare`` or ``potts``.
"""

from .forces import GasPressure, LineTension
from .friction import PlateFriction
from .integrate import T1Settings, TimeStepRule, relax, relax_with_line_fixed
from .mesh import Mesh
from .model import VertexModel, VertexResult, VertexState
from .units import ReducedUnits

__all__ = [
    "Mesh",
    "LineTension",
    "GasPressure",
    "PlateFriction",
    "TimeStepRule",
    "T1Settings",
    "relax",
    "relax_with_line_fixed",
    "VertexModel",
    "VertexResult",
    "VertexState",
    "ReducedUnits",
]
