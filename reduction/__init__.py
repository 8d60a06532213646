"""Modal reduction: plain functions over K and M that return an orthogonalised
:class:`~reduction.basis.ReducedBasis` (Craig-Bampton; modal + residual flexibility with
inertia-relief attachment modes), the interfaces they keep (RBE2, RBE3, node sets), load patterns
around the tread, and the MAC-paired frequency check."""

from .basis import ReducedBasis, orthogonalise
from .check import FrequencyCheck, frequency_check, mac_matrix
from .craig_bampton import constraint_modes, craig_bampton
from .inertia_relief import inertia_relief_modes, modal_residual_flexibility, statically_determinate_support, unit_loads
from .interfaces import (
    CoupledModel, Interface, couple, distributing_interface, mesh_interface, node_set_interface, parse_interface,
    rigid_interface,
)

__all__ = [
    "CoupledModel", "FrequencyCheck", "Interface", "ReducedBasis", "constraint_modes", "couple", "craig_bampton",
    "distributing_interface", "frequency_check", "inertia_relief_modes", "mac_matrix", "mesh_interface",
    "modal_residual_flexibility", "node_set_interface", "orthogonalise", "parse_interface", "rigid_interface",
    "statically_determinate_support", "unit_loads",
]
