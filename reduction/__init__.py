"""Modal reduction: plain functions over K and M that return an orthogonalised
:class:`~reduction.basis.ReducedBasis` (Craig-Bampton, modal + residual flexibility with
inertia-relief attachment modes, rigid RBE2 interfaces so far; the MAC-paired frequency check;
RBE3, tread harmonics, mode labels and stress modes follow in the reduction issue)."""

from .basis import ReducedBasis, orthogonalise
from .check import FrequencyCheck, frequency_check, mac_matrix
from .craig_bampton import constraint_modes, craig_bampton
from .inertia_relief import inertia_relief_modes, modal_residual_flexibility, statically_determinate_support
from .interfaces import CoupledModel, RigidInterface, couple, rigid_interface

__all__ = [
    "CoupledModel", "FrequencyCheck", "ReducedBasis", "RigidInterface", "constraint_modes", "couple",
    "craig_bampton", "frequency_check", "inertia_relief_modes", "mac_matrix", "modal_residual_flexibility",
    "orthogonalise", "rigid_interface", "statically_determinate_support",
]
