"""Modal reduction: plain functions over K and M that return an orthogonalised
:class:`~reduction.basis.ReducedBasis` (Craig-Bampton, modal + residual flexibility with
inertia-relief attachment modes, rigid RBE2 interfaces so far; RBE3, tread harmonics, the
frequency check and stress modes follow in the reduction issue)."""

from .basis import ReducedBasis, orthogonalise
from .craig_bampton import constraint_modes, craig_bampton
from .inertia_relief import inertia_relief_modes, modal_residual_flexibility, statically_determinate_support
from .interfaces import CoupledModel, RigidInterface, couple, rigid_interface

__all__ = [
    "CoupledModel", "ReducedBasis", "RigidInterface", "constraint_modes", "couple", "craig_bampton",
    "inertia_relief_modes", "modal_residual_flexibility", "orthogonalise", "rigid_interface",
    "statically_determinate_support",
]
