"""Modal reduction: plain functions over K and M that return an orthogonalised
:class:`~reduction.basis.ReducedBasis` (Craig-Bampton and rigid RBE2 interfaces so far; RBE3,
modal + residual flexibility, the frequency check and stress modes follow in the reduction issue)."""

from .basis import ReducedBasis, orthogonalise
from .craig_bampton import constraint_modes, craig_bampton
from .interfaces import CoupledModel, RigidInterface, couple, rigid_interface

__all__ = [
    "CoupledModel", "ReducedBasis", "RigidInterface", "constraint_modes", "couple", "craig_bampton",
    "orthogonalise", "rigid_interface",
]
