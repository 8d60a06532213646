"""Modal reduction: plain functions over K and M that return an orthogonalised
:class:`~reduction.basis.ReducedBasis` (Craig-Bampton; modal + residual flexibility with
inertia-relief attachment modes), the interfaces they keep (RBE2, RBE3, node sets), load patterns
around the tread, the MAC-paired frequency check, static checks, mode labels, stress modes, spin
terms, and :func:`~reduction.pipeline.reduce_model`, which chains them into a checked
:class:`~reduction.pipeline.ReducedBody`."""

from .basis import ReducedBasis, orthogonalise
from .check import FrequencyCheck, frequency_check, mac_matrix
from .craig_bampton import constraint_modes, craig_bampton
from .inertia_relief import (
    InertiaRelief, inertia_relief_modes, modal_residual_flexibility, statically_determinate_support, unit_loads,
)
from .interfaces import (
    CoupledModel, Interface, couple, distributing_interface, mesh_interface, node_set_interface, parse_interface,
    rigid_interface,
)
from .labels import mode_labels
from .pipeline import ReducedBody, ReductionOptions, reduce_model
from .rotating import RotatingTerms, rotating_terms
from .static_checks import WheelsetFlexibility, static_check, wheelset_flexibility
from .stress_modes import block_surface_nodes, stress_modes
from .tread import TreadRing, harmonic_loads, point_load, tread_ring

__all__ = [
    "CoupledModel", "FrequencyCheck", "InertiaRelief", "Interface", "ReducedBasis", "ReducedBody",
    "ReductionOptions", "RotatingTerms", "TreadRing", "WheelsetFlexibility", "block_surface_nodes",
    "constraint_modes", "couple", "craig_bampton", "distributing_interface", "frequency_check", "harmonic_loads",
    "inertia_relief_modes", "mac_matrix", "mesh_interface", "modal_residual_flexibility", "mode_labels",
    "node_set_interface", "orthogonalise", "parse_interface", "point_load", "reduce_model", "rigid_interface",
    "rotating_terms", "static_check", "statically_determinate_support", "stress_modes", "tread_ring",
    "unit_loads", "wheelset_flexibility",
]
