"""The reference cylinder of ``shared/reference`` section 1 against exact and beam-theory values."""

import numpy as np
import pytest

from conftest import reference_cylinder_model, relative
from fe.mass_properties import mass_properties
from fe.materials import STEEL
from fe.solvers import Constraints, constrained_modes, free_modes
from fe.solvers.constraints import dofs_of
from modeshape import first, label

EXACT_ENDS_HELD = {"flexure": 100.388, "torsion": 801.915, "axial": 1292.328}  # Pochhammer-Chree, m = 1


@pytest.fixture(scope="module")
def free(cylinder_model):
    return free_modes(cylinder_model.K, cylinder_model.M, 12)


def test_free_free_has_six_rigid_modes_and_matches_references(cylinder_model, free):
    assert free.n_rigid == 6
    torsion = first(cylinder_model, free, "torsion")
    assert relative(torsion, 801.91) < 0.003
    bending = free.frequencies_hz[:2]
    assert all(label(cylinder_model, free.shapes[:, k]) == "flexure" for k in (0, 1))
    assert relative(bending[0], 224.46) < 0.01 and relative(bending[1], 224.46) < 0.01
    # Euler-Bernoulli (230.22 Hz) is too stiff: the 3-D solid must sit near Timoshenko, not it
    assert bending[0] < 226.0


def test_modes_are_mass_orthonormal_and_orthogonal_to_rigid(cylinder_model, free):
    Phi = np.hstack([free.rigid_shapes, free.shapes])
    G = Phi.T @ (cylinder_model.M @ Phi)
    assert np.abs(G - np.eye(G.shape[0])).max() < 1e-8
    Kr = free.shapes.T @ (cylinder_model.K @ free.shapes)
    assert np.allclose(np.diag(Kr), free.eigenvalues, rtol=1e-8)


def test_ends_held_sideways_match_pochhammer_chree(cylinder_model):
    mesh = cylinder_model.mesh
    ends = np.union1d(mesh.group_nodes("end_bottom"), mesh.group_nodes("end_top"))
    constraints = Constraints(mesh.n_dofs).fix(dofs_of(ends, "xy"))
    modes = constrained_modes(cylinder_model.K, cylinder_model.M, 10, constraints)
    assert modes.n_rigid == 1  # axial translation stays free
    for kind, exact in EXACT_ENDS_HELD.items():
        assert relative(first(cylinder_model, modes, kind), exact) < 0.003, kind
    held = modes.shapes.reshape(-1, 3, modes.shapes.shape[1])[ends][:, :2]
    assert np.abs(held).max() == 0.0


def test_mass_properties_match_the_solid_cylinder(cylinder_model):
    props = mass_properties(cylinder_model.mesh, STEEL)
    r, L = 0.1, 2.0
    m = STEEL.rho * np.pi * r**2 * L
    # curved Tet10 faces follow the circle closely; the meshed volume is within 1e-4 of the true one
    assert relative(props.mass, m) < 1e-4
    assert np.allclose(props.centre_of_mass, [0, 0, 1.0], atol=1e-6)
    expected = np.diag([m * (3 * r**2 + L**2) / 12] * 2 + [m * r**2 / 2])
    assert np.allclose(props.inertia, expected, rtol=3e-4, atol=1e-4 * expected.max())
    # the assembled mass matrix carries the same mass in each direction
    assert relative(cylinder_model.scalar_mass.sum(), props.mass) < 1e-12
    # and the assembly integrated the same properties along with it
    along = cylinder_model.properties
    assert relative(along.mass, props.mass) < 1e-13 and relative(along.volume, props.volume) < 1e-13
    assert np.allclose(along.centre_of_mass, props.centre_of_mass, rtol=0, atol=1e-13)
    assert np.allclose(along.inertia, props.inertia, rtol=1e-12, atol=0)
    # M_s integrates x x^T exactly as the quadrature does: the second moments from the matrix itself
    X = cylinder_model.mesh.nodes
    second = X.T @ (cylinder_model.scalar_mass @ X)
    com = along.centre_of_mass
    S = second - along.mass * np.outer(com, com)
    assert np.allclose(np.trace(S) * np.eye(3) - S, along.inertia, rtol=1e-10, atol=1e-10 * along.inertia.max())


def observed_rate(sizes, errors):
    slope, _ = np.polyfit(np.log(sizes), np.log(errors), 1)
    return slope


def torsion_error(size, order):
    fem = reference_cylinder_model(size, order)
    modes = free_modes(fem.K, fem.M, 8)
    exact = np.sqrt(STEEL.shear_modulus / STEEL.rho) / (2 * 2.0)
    return relative(first(fem, modes, "torsion"), exact)


def test_frequency_error_falls_at_the_expected_rate():
    """Eigenvalue error goes as h^(2p): about h^4 for Tet10, h^2 for Tet4 (free-free torsion)."""
    tet10 = [0.1, 0.07, 0.05]
    tet4 = [0.05, 0.035, 0.025]
    e10 = [torsion_error(h, 2) for h in tet10]
    e4 = [torsion_error(h, 1) for h in tet4]
    assert e10[0] > e10[1] > e10[2] and e4[0] > e4[1] > e4[2]
    assert 3.0 < observed_rate(tet10, e10) < 5.5, e10
    assert 1.3 < observed_rate(tet4, e4) < 2.5, e4


@pytest.mark.parametrize("order", [1, 2])
def test_hrz_lumped_mass_is_positive_and_complete(order):
    from fe.assembly import lumped_mass

    fem = reference_cylinder_model(0.06, order)
    lumped = lumped_mass(fem.mesh, STEEL)
    assert (lumped > 0).all()
    assert relative(lumped.sum() / 3, fem.scalar_mass.sum()) < 1e-12
    assert np.array_equal(fem.lumped_nodal_mass, lumped[0::3])  # what the assembly made along with M_s
