"""wheelflex's own finite elements: Tet4/Tet10 elasticity, assembly, stresses, rotating operators.

Typical use reads like the maths::

    mesh = read_mesh("wheelset.msh")
    fem = assemble(mesh, STEEL)                      # K, M (CSR, node-interleaved DOFs)
    modes = free_modes(fem.K, fem.M, n_modes=30)     # six rigid modes checked and set apart
"""

from .assembly import FEModel, assemble, assemble_scalar_mass, assemble_stiffness, expand_to_dofs, lumped_mass
from .elements import Tet4, Tet10
from .mass_properties import MassProperties, mass_properties, rigid_body_modes
from .materials import STEEL, Material
from .mesh import Mesh, elevate_order, from_arrays, read_mesh
from .solvers import Constraints, Modes, constrained_modes, free_modes, solve_static

__all__ = [
    "FEModel", "Material", "MassProperties", "Mesh", "Modes", "Constraints", "STEEL", "Tet4", "Tet10",
    "assemble", "assemble_scalar_mass", "assemble_stiffness", "constrained_modes", "elevate_order",
    "expand_to_dofs", "free_modes", "from_arrays", "lumped_mass",
    "mass_properties", "read_mesh", "rigid_body_modes", "solve_static",
]
