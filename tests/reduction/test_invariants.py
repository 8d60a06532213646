"""Mass invariants: closed forms for rigid-rotation test vectors, and consistency with the spin
terms and the orthogonality of the basis."""

import numpy as np
import pytest
import scipy.sparse as sp

from fe.mass_properties import mass_properties, rigid_body_modes
from fe.materials import STEEL
from fe.rotating import skew
from fe.solvers import free_modes
from reduction.invariants import mass_invariants
from reduction.rotating import spin_matrices


def test_rigid_rotations_give_the_closed_form_first_order_inertia(cylinder_model):
    """For phi = e_k x x (a small rotation about axis k through the origin) the inertia tensor
    changes as dJ/dtheta = e~_k J - J e~_k, and Cr = J e_k, Ct = m e_k x c."""
    mesh = cylinder_model.mesh
    props = mass_properties(mesh, STEEL)
    J0 = props.inertia_about(np.zeros(3))
    R = rigid_body_modes(mesh.nodes, np.zeros(3))[:, 3:]  # rotations about x, y, z through the origin
    inv = mass_invariants(cylinder_model.scalar_mass, mesh.nodes, sp.identity(mesh.n_dofs, format="csr"), R)
    scale = np.abs(J0).max()
    for k in range(3):
        e = skew(np.eye(3)[k])
        assert np.allclose(inv.inertia_first_order[k], e @ J0 - J0 @ e, atol=1e-10 * scale)
        assert np.allclose(inv.cr[:, k], J0[:, k], atol=1e-10 * scale)
        assert np.allclose(inv.ct[:, k], props.mass * np.cross(np.eye(3)[k], props.centre_of_mass),
                           atol=1e-10 * props.mass)


def test_elastic_basis_invariants_agree_with_the_spin_terms(cylinder_model):
    mesh = cylinder_model.mesh
    modes = free_modes(cylinder_model.K, cylinder_model.M, 8, rigid_modes=rigid_body_modes(mesh.nodes))
    V = modes.shapes
    T = sp.identity(mesh.n_dofs, format="csr")
    inv = mass_invariants(cylinder_model.scalar_mass, mesh.nodes, T, V)
    # elastic vectors are M-orthogonal to the rigid motions: no linear coupling to the frame
    assert np.abs(inv.ct).max() < 1e-9 and np.abs(inv.cr).max() < 1e-9
    # Ge for spin about y is twice G^T of the spin terms; Oe on w = (0, 1, 0, 0, 0, 0) is -L
    Ms = cylinder_model.scalar_mass
    G = V.T @ (sp.kron(Ms, skew([0.0, 1.0, 0.0])) @ V)
    assert np.allclose(inv.ge[:, :, 1], 2 * G.T, atol=1e-12)
    P = sp.kron(Ms, np.diag([1.0, 0.0, 1.0]))
    L = V.T @ (P @ mesh.nodes.ravel())
    assert np.allclose(-inv.oe @ np.array([0, 1, 0, 0, 0, 0.0]), L, atol=1e-10 * np.abs(L).max())
    assert np.allclose(inv.ge, -np.transpose(inv.ge, (1, 0, 2)))


def test_spin_matrices_from_the_shape_shape_integrals_are_the_projected_operators(cylinder_model):
    """G and C summed from the invariants' P (what the reduction stores) against Phi^T (M_s (x) e~) Phi
    and Phi^T (M_s (x) (I - e e^T)) Phi formed with the operators, for spin about y and about a
    skew axis, on coupled vectors (T not the identity: a random sparse coupling)."""
    from fe.rotating import gyroscopic_operator, spin_softening_operator

    mesh = cylinder_model.mesh
    modes = free_modes(cylinder_model.K, cylinder_model.M, 6, rigid_modes=rigid_body_modes(mesh.nodes))
    rng = np.random.default_rng(7)
    n = mesh.n_dofs
    T = (sp.identity(n, format="csr") + sp.random(n, n, density=2e-4, random_state=rng, format="csr")).tocsr()
    V = modes.shapes + 1e-3 * rng.standard_normal(modes.shapes.shape)  # not an eigenbasis: every entry counts
    inv = mass_invariants(cylinder_model.scalar_mass, mesh.nodes, T, V, chunk=4)
    U = T @ V
    for axis in ([0.0, 1.0, 0.0], [0.3, -0.5, 0.8]):
        G, C = spin_matrices(inv.shape_shape, np.array(axis))
        G_ref = U.T @ (gyroscopic_operator(cylinder_model.scalar_mass, axis) @ U)
        C_ref = U.T @ (spin_softening_operator(cylinder_model.scalar_mass, axis) @ U)
        scale = np.abs(C_ref).max()
        assert np.abs(G - G_ref).max() <= 1e-12 * scale and np.abs(C - C_ref).max() <= 1e-12 * scale
        assert np.abs(G_ref).max() > 1e-3 * scale  # the gyroscopic coupling is not trivially zero here
        assert np.array_equal(G, -G.T) and np.array_equal(C, C.T)


def test_second_order_term_has_the_closed_form_of_rigid_rotations(cylinder_model):
    """For phi_k = e_k x x: P_kl = e~_k E e~_l^T with E = int rho x x^T = tr(J0)/2 I - J0, and the
    second-order inertia is tr(P_kl) I - P_kl."""
    mesh = cylinder_model.mesh
    J0 = mass_properties(mesh, STEEL).inertia_about(np.zeros(3))
    E = 0.5 * np.trace(J0) * np.eye(3) - J0
    R = rigid_body_modes(mesh.nodes, np.zeros(3))[:, 3:]
    inv = mass_invariants(cylinder_model.scalar_mass, mesh.nodes, sp.identity(mesh.n_dofs, format="csr"), R, chunk=2)
    scale = np.abs(J0).max()
    J2 = inv.inertia_second_order()
    for k in range(3):
        for m in range(3):
            Pkl = skew(np.eye(3)[k]) @ E @ skew(np.eye(3)[m]).T
            assert np.allclose(inv.shape_shape[k, m], Pkl, atol=1e-10 * scale)
            assert np.allclose(J2[k, m], np.trace(Pkl) * np.eye(3) - Pkl, atol=1e-10 * scale)


def test_second_order_term_of_a_mass_normalised_basis(cylinder_model):
    """tr P = Me = I for M-orthonormal vectors, and the chunked blocks match one unchunked product."""
    mesh = cylinder_model.mesh
    V = free_modes(cylinder_model.K, cylinder_model.M, 7, rigid_modes=rigid_body_modes(mesh.nodes)).shapes
    T = sp.identity(mesh.n_dofs, format="csr")
    chunked = mass_invariants(cylinder_model.scalar_mass, mesh.nodes, T, V, chunk=3)
    assert np.allclose(np.einsum("ijpp->ij", chunked.shape_shape), np.eye(V.shape[1]), atol=1e-10)
    U = V.reshape(mesh.n_nodes, 3, -1)
    MsU = np.stack([cylinder_model.scalar_mass @ U[:, r, :] for r in range(3)], axis=1)
    direct = np.einsum("api,arj->ijpr", U, MsU)
    assert np.allclose(chunked.shape_shape, direct, atol=1e-12)


def test_given_node_shapes_give_the_same_invariants_and_stiffening(cylinder_model):
    """The pipeline forms T V once and hands it to the invariants and to K_sigma's projection:
    the same numbers as the products with T (and T^T) each of them takes otherwise, on a coupled
    model whose T is not the identity (an RBE3 and an RBE2), chunked; wrong shapes are refused."""
    from fe.materials import STEEL
    from reduction.interfaces import couple, mesh_interface, rigid_interface
    from reduction.rotating import rotating_terms

    mesh = cylinder_model.mesh
    interfaces = [mesh_interface(mesh, "bottom", "end_bottom", "rbe3"),
                  rigid_interface("top", mesh.node_groups["end_top"], mesh.nodes)]
    model = couple(cylinder_model.K, cylinder_model.M, mesh.nodes, interfaces)
    V = np.random.default_rng(3).standard_normal((model.n_dofs, 7))
    U = model.T @ V
    plain = mass_invariants(cylinder_model.scalar_mass, mesh.nodes, model.T, V, chunk=3)
    given = mass_invariants(cylinder_model.scalar_mass, mesh.nodes, model.T, V, chunk=3, node_shapes=U)
    for name in ("ct", "cr", "s", "inertia_first_order", "gr", "ge", "oe", "shape_shape"):
        a, b = getattr(plain, name), getattr(given, name)
        assert np.allclose(a, b, rtol=0, atol=1e-12 * np.abs(a).max()), name
    displacement = 1e-6 * np.random.default_rng(4).standard_normal(model.n_dofs)
    args = (mesh, STEEL, cylinder_model.scalar_mass, model.T, V, None)
    kwargs = dict(displacement=displacement, shape_shape=plain.shape_shape)
    Ks_plain = rotating_terms(*args, **kwargs).geometric_stiffness
    Ks_given = rotating_terms(*args, **kwargs, node_shapes=U).geometric_stiffness
    assert np.abs(Ks_plain).max() > 0
    assert np.allclose(Ks_given, Ks_plain, rtol=0, atol=1e-12 * np.abs(Ks_plain).max())
    # in q's node order (the pipeline's, for the products' locality): the same invariants and K_sigma
    from fe.solvers.ordering import permute_symmetric

    order = model.node_order(mesh.n_nodes)
    assert np.array_equal(np.sort(order), np.arange(mesh.n_nodes))
    # the RBE2's slaves hold no DOF of q: they come last
    slaves = interfaces[1].nodes
    assert np.array_equal(np.sort(order[-slaves.size:]), np.sort(slaves))
    dofs = (3 * order[:, None] + np.arange(3)).ravel()
    ordered = mass_invariants(permute_symmetric(cylinder_model.scalar_mass, order), mesh.nodes[order],
                              model.T[dofs], V, chunk=3, node_shapes=U[dofs])
    for name in ("ct", "cr", "s", "inertia_first_order", "gr", "ge", "oe", "shape_shape"):
        a, b = getattr(plain, name), getattr(ordered, name)
        assert np.allclose(a, b, rtol=0, atol=1e-12 * np.abs(a).max()), name
    Ks_ordered = rotating_terms(*args, **kwargs, node_shapes=U[dofs], node_order=order).geometric_stiffness
    assert np.allclose(Ks_ordered, Ks_plain, rtol=0, atol=1e-12 * np.abs(Ks_plain).max())
    # the order matters: the same shapes taken as if in the mesh's order give another K_sigma
    Ks_unordered = rotating_terms(*args, **kwargs, node_shapes=U[dofs]).geometric_stiffness
    assert not np.allclose(Ks_unordered, Ks_plain, rtol=0, atol=1e-6 * np.abs(Ks_plain).max())
    with pytest.raises(ValueError, match="node_shapes"):
        mass_invariants(cylinder_model.scalar_mass, mesh.nodes, model.T, V, node_shapes=U[:, :6])
    with pytest.raises(ValueError, match="node_shapes"):
        rotating_terms(*args, **kwargs, node_shapes=U[:-3])
