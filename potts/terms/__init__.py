"""Hamiltonian terms: one file per term, each a NumPy ``energy`` plus an ``@njit`` delta kernel."""

from .area import AreaConstraint
from .base import KERNEL_REQUESTS, HamiltonianTerm
from .boundary import BoundaryEnergy
from .drive import CentreOfMassDrive
from .wall import WallEnergy

__all__ = [
    "AreaConstraint",
    "BoundaryEnergy",
    "CentreOfMassDrive",
    "HamiltonianTerm",
    "KERNEL_REQUESTS",
    "WallEnergy",
]
