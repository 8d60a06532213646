"""Rotating-body operators: symmetry, centrifugal load of a ring, geometric stiffness of a tensioned bar."""

import numpy as np
import pytest

from conftest import relative
from fe.assembly import assemble
from fe.materials import STEEL
from fe.rotating import centrifugal_load, geometric_stiffness, gyroscopic_operator, spin_softening_operator
from fe.solvers import Constraints, constrained_modes
from fe.solvers.constraints import dofs_of
from meshes.primitives import tube
from modeshape import first


@pytest.fixture(scope="module")
def ring():
    mesh = tube(inner_radius=0.45, outer_radius=0.5, length=0.05, size=0.025)
    return assemble(mesh, STEEL)


@pytest.mark.parametrize("axis", [(0, 1, 0), (0, 0, 1), (1, 2, -0.5)])
def test_gyroscopic_is_skew_and_softening_symmetric(ring, axis):
    G = gyroscopic_operator(ring.scalar_mass, axis)
    C = spin_softening_operator(ring.scalar_mass, axis)
    assert abs(G + G.T).max() == 0.0
    assert abs(G).max() > 0
    assert abs(C - C.T).max() < 1e-15 * abs(C).max()
    # softening has no component along the axis: a rigid shift along e is in its null space
    e = np.asarray(axis, float) / np.linalg.norm(axis)
    shift = np.tile(e, ring.mesh.n_nodes)
    assert np.abs(C @ shift).max() < 1e-12 * abs(C).max()


def test_centrifugal_load_of_a_spinning_ring(ring):
    omega = 100.0  # rad/s
    f = centrifugal_load(ring.scalar_mass, ring.mesh.nodes, omega, axis=(0, 0, 1)).reshape(-1, 3)
    x = ring.mesh.nodes
    radial_dir = x[:, :2] / np.linalg.norm(x[:, :2], axis=1)[:, None]
    radial = (f[:, :2] * radial_dir).sum(axis=1)
    ri, ro, L, rho = 0.45, 0.5, 0.05, STEEL.rho
    # sum of radial forces = Omega^2 int rho r dV; for a thin ring this is m Omega^2 r
    expected = omega**2 * rho * L * 2 * np.pi * (ro**3 - ri**3) / 3
    assert relative(radial.sum(), expected) < 1e-4
    m = rho * np.pi * (ro**2 - ri**2) * L
    assert relative(radial.sum(), m * omega**2 * 0.5 * (ri + ro)) < 2e-3
    assert np.abs(f.sum(axis=0)).max() < 1e-9 * expected  # balanced
    assert np.abs(f[:, 2]).max() == 0.0  # nothing along the axis
    # pull on the upper half (y > 0): Omega^2 int rho r sin(theta) dV = 2 Omega^2 rho L (ro^3 - ri^3) / 3
    upper = x[:, 1] > 1e-9
    on_plane = np.abs(x[:, 1]) <= 1e-9
    half = f[upper, 1].sum() + 0.5 * f[on_plane, 1].sum()
    assert relative(half, 2 * omega**2 * rho * L * (ro**3 - ri**3) / 3) < 2e-3


def test_geometric_stiffness_adds_string_tension(cylinder_model):
    """A uniform axial stress sigma0 raises the first flexure omega^2 by (pi/L)^2 sigma0 / rho."""
    mesh = cylinder_model.mesh
    ends = np.union1d(mesh.group_nodes("end_bottom"), mesh.group_nodes("end_top"))
    constraints = Constraints(mesh.n_dofs).fix(dofs_of(ends, "xy"))
    sigma0 = 100e6
    stress = np.zeros((mesh.n_elements, len(mesh.element.stiffness_rule.weights), 6))
    stress[..., 2] = sigma0
    Ks = geometric_stiffness(mesh, stress)
    assert abs(Ks - Ks.T).max() < 1e-12 * abs(Ks).max()
    plain = constrained_modes(cylinder_model.K, cylinder_model.M, 4, constraints)
    tensioned = constrained_modes(cylinder_model.K + Ks, cylinder_model.M, 4, constraints)
    w0 = (2 * np.pi * first(cylinder_model, plain, "flexure")) ** 2
    w1 = (2 * np.pi * first(cylinder_model, tensioned, "flexure")) ** 2
    expected = (np.pi / 2.0) ** 2 * sigma0 / STEEL.rho
    assert relative(w1 - w0, expected) < 0.01


def test_node_scalar_product_is_the_expanded_geometric_stiffness(cylinder_model):
    """(S (x) I3) X through the node-pair matrix equals the expanded K_sigma times X, for one
    vector and for a block, under a stress field with every component."""
    from fe.rotating import NodeScalarProduct, geometric_stiffness_scalar

    mesh = cylinder_model.mesh
    rng = np.random.default_rng(5)
    stress = 1e6 * rng.standard_normal((mesh.n_elements, len(mesh.element.stiffness_rule.weights), 6))
    expanded = geometric_stiffness(mesh, stress)
    product = NodeScalarProduct(geometric_stiffness_scalar(mesh, stress))
    X = rng.standard_normal((mesh.n_dofs, 5))
    scale = abs(expanded).max() * np.abs(X).max()
    assert np.abs(product @ X - expanded @ X).max() <= 1e-12 * scale * mesh.n_nodes ** 0.5
    assert np.abs(product @ X[:, 0] - expanded @ X[:, 0]).max() <= 1e-12 * scale * mesh.n_nodes ** 0.5
    assert (product @ X[:, 1:3]).shape == (mesh.n_dofs, 2)


def test_the_assembled_models_pattern_gives_the_same_geometric_stiffness(cylinder_model):
    """The node-pair pattern kept by ``assemble`` is the mesh's own (M_s's indices), and K_sigma
    assembled on it is the one assembled on a pattern made anew."""
    import scipy.sparse as sp

    from fe.assembly import node_pattern
    from fe.rotating import geometric_stiffness_scalar

    mesh = cylinder_model.mesh
    kept, fresh = cylinder_model.pattern, node_pattern(mesh)
    assert np.array_equal(kept.indptr, fresh.indptr) and np.array_equal(kept.indices, fresh.indices)
    assert np.array_equal(cylinder_model.scalar_mass.indices, kept.indices)
    stress = 1e6 * np.random.default_rng(6).standard_normal((mesh.n_elements, len(mesh.element.stiffness_rule.weights), 6))
    on_kept = geometric_stiffness_scalar(mesh, stress, kept)
    assert abs(sp.csr_matrix(on_kept) - geometric_stiffness_scalar(mesh, stress)).max() == 0.0
