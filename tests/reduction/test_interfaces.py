"""RBE2 interfaces: exact rigid kinematics, and Craig-Bampton on the master DOFs."""

import numpy as np
import pytest

from fe.mass_properties import mass_properties
from fe.materials import STEEL
from fe.solvers import free_modes
from reduction import craig_bampton
from reduction.interfaces import couple, rigid_interface
from wheelflex.errors import InputError


@pytest.fixture(scope="module")
def coupled(cylinder_model):
    mesh = cylinder_model.mesh
    ends = [rigid_interface(g, mesh.node_groups[g], mesh.nodes) for g in ("end_bottom", "end_top")]
    return couple(cylinder_model.K, cylinder_model.M, mesh.nodes, ends), ends


def test_master_rotation_moves_the_slaves_rigidly(cylinder_model, coupled):
    model, ends = coupled
    q = np.zeros(model.T.shape[1])
    top = model.interface_dofs["end_top"]
    q[top[3:]] = [0.0, 1e-3, 0.0]  # rotation about y through the face centroid
    u = (model.T @ q).reshape(-1, 3)
    nodes = ends[1].nodes
    r = cylinder_model.mesh.nodes[nodes] - ends[1].point
    assert np.allclose(u[nodes], np.cross([0.0, 1e-3, 0.0], r), atol=1e-15)


def test_coupling_keeps_mass_and_six_rigid_modes(cylinder_model, coupled):
    model, _ = coupled
    # the rigid translations of the coupled model carry the whole mass
    mass = mass_properties(cylinder_model.mesh, STEEL).mass
    q = np.zeros(model.T.shape[1])
    q[0::3][: (model.T.shape[1] - 12) // 3] = 1.0
    for name in model.interface_dofs:
        q[model.interface_dofs[name][0]] = 1.0
    assert np.allclose(model.T @ q, np.tile([1.0, 0, 0], cylinder_model.mesh.n_nodes))
    assert q @ (model.M @ q) == pytest.approx(mass, rel=1e-12)
    modes = free_modes(model.K, model.M, 6)
    assert modes.n_rigid == 6


def test_craig_bampton_on_interface_dofs_matches_the_coupled_model(coupled):
    model, _ = coupled
    interface = np.concatenate(list(model.interface_dofs.values()))
    basis = craig_bampton(model.K, model.M, interface, 30)
    full = free_modes(model.K, model.M, 10)
    ratio = basis.frequencies_hz[:10] / full.frequencies_hz
    assert np.all(ratio >= 1 - 1e-9) and np.all(ratio - 1 < 5e-3), ratio - 1
    assert basis.n_rigid == 6


def test_overlapping_or_empty_interfaces_are_errors(cylinder_model):
    mesh = cylinder_model.mesh
    a = rigid_interface("a", mesh.node_groups["end_top"], mesh.nodes)
    b = rigid_interface("b", mesh.node_groups["mantle"], mesh.nodes)
    with pytest.raises(InputError, match="--interface: b: shares .* nodes with interface 'a'"):
        couple(cylinder_model.K, cylinder_model.M, mesh.nodes, [a, b])
    with pytest.raises(InputError, match="has no nodes"):
        rigid_interface("c", np.array([], dtype=int), mesh.nodes)


# --- RBE3 (distributing) and node-set interfaces -------------------------------------------------

from fe.mass_properties import rigid_body_modes  # noqa: E402
from reduction.interfaces import distribution, mesh_interface, node_set_interface, parse_interface, surface_weights  # noqa: E402


def test_surface_weights_sum_to_the_face_area(cylinder_model):
    nodes, w = surface_weights(cylinder_model.mesh, "end_top")
    # flat sub-triangles through the mid-edge nodes: the circle becomes a polygon of 2 x 16 sides
    polygon = 0.5 * 32 * 0.1**2 * np.sin(2 * np.pi / 32)
    assert w.sum() == pytest.approx(polygon, rel=2e-3)
    assert np.all(w > 0) and nodes.size == cylinder_model.mesh.node_groups["end_top"].size


def test_rbe3_distribution_is_statically_equivalent_and_reads_rigid_motion(cylinder_model, rng):
    mesh = cylinder_model.mesh
    itf = mesh_interface(mesh, "top", "end_top", "rbe3", point=np.array([0.03, 1.1, -0.02]))  # off the face
    D = distribution(itf, mesh.nodes)
    r = mesh.nodes[itf.nodes] - itf.point
    for k in range(6):
        f = D[:, k].reshape(-1, 3)
        expected = np.eye(6)[k]
        assert np.allclose(np.r_[f.sum(axis=0), np.cross(r, f).sum(axis=0)], expected, atol=1e-12)
    a, theta = rng.normal(size=3), rng.normal(size=3)
    u = a + np.cross(theta, r)  # a rigid motion, described at the master point
    assert np.allclose(D.T @ u.ravel(), np.r_[a, theta], atol=1e-12)


@pytest.fixture(scope="module")
def rbe3_model(cylinder_model):
    mesh = cylinder_model.mesh
    ends = [mesh_interface(mesh, g, g, "rbe3") for g in ("end_bottom", "end_top")]
    return couple(cylinder_model.K, cylinder_model.M, mesh.nodes, ends)


def test_rbe3_adds_no_stiffness_and_keeps_the_mass(cylinder_model, rbe3_model):
    mesh = cylinder_model.mesh
    R = rbe3_model.rigid_modes(mesh.nodes)
    U = (rbe3_model.T @ R).reshape(mesh.n_nodes, 3, 6)
    for k in range(3):
        assert np.allclose(U[:, :, k], np.eye(3)[k], atol=1e-12)
        assert np.allclose(U[:, :, 3 + k], np.cross(np.eye(3)[k], mesh.nodes), atol=1e-12)
    mass = mass_properties(mesh, STEEL).mass
    assert R[:, 0] @ (rbe3_model.M @ R[:, 0]) == pytest.approx(mass, rel=1e-12)
    # u -> q is one-to-one (masters follow the slaves), so the free-free spectrum is the full one
    coupled = free_modes(rbe3_model.K, rbe3_model.M, 8, rigid_modes=R)
    full = free_modes(cylinder_model.K, cylinder_model.M, 8, rigid_modes=rigid_body_modes(mesh.nodes))
    assert np.allclose(coupled.frequencies_hz, full.frequencies_hz, rtol=1e-9)


def test_craig_bampton_on_rbe3_masters_converges_to_the_free_body(cylinder_model, rbe3_model):
    basis = craig_bampton(rbe3_model.K, rbe3_model.M, rbe3_model.all_interface_dofs, 30)
    full = free_modes(cylinder_model.K, cylinder_model.M, 10, rigid_modes=rigid_body_modes(cylinder_model.mesh.nodes))
    ratio = basis.frequencies_hz[:10] / full.frequencies_hz
    assert np.all(ratio >= 1 - 1e-9) and np.all(ratio - 1 < 5e-3), ratio - 1


def test_node_set_interface_dofs_are_the_nodes_dofs(cylinder_model):
    mesh = cylinder_model.mesh
    ring = node_set_interface("ring", mesh.node_groups["end_top"][:20], mesh.nodes)
    rbe2 = rigid_interface("bottom", mesh.node_groups["end_bottom"], mesh.nodes)
    model = couple(cylinder_model.K, cylinder_model.M, mesh.nodes, [ring, rbe2])
    dofs = model.interface_dofs["ring"]
    assert dofs.size == 60
    q = np.zeros(model.T.shape[1])
    q[dofs] = np.arange(60.0)
    u = (model.T @ q).reshape(-1, 3)
    assert np.array_equal(u[ring.nodes].ravel(), np.arange(60.0))


def test_coupled_matrices_are_the_congruent_products(cylinder_model, monkeypatch):
    """K_c and M_c, formed from the eliminated DOFs' rows alone, against T^T K T and T^T M T over
    the whole of T, with an RBE2, an RBE3 and a node set at once."""
    import scipy.sparse as sp

    mesh = cylinder_model.mesh
    ends = np.union1d(mesh.node_groups["end_top"], mesh.node_groups["end_bottom"])
    interfaces = [rigid_interface("bottom", mesh.node_groups["end_bottom"], mesh.nodes),
                  mesh_interface(mesh, "top", "end_top", "rbe3"),
                  node_set_interface("ring", np.setdiff1d(mesh.node_groups["mantle"], ends)[:12], mesh.nodes)]
    model = couple(cylinder_model.K, cylinder_model.M, mesh.nodes, interfaces)
    T = model.T
    assert model.free_dofs.size < T.shape[0]  # some DOFs were eliminated
    for full, coupled in ((cylinder_model.K, model.K), (cylinder_model.M, model.M)):
        product = (T.T @ sp.csr_matrix(full) @ T).tocsr()
        assert coupled.shape == product.shape
        assert abs(coupled - product).max() <= 1e-14 * abs(product).max()
    # the mass's faster product (A_ff plus the couplings' low-rank terms) and the stiffness's kept
    # one give the CSR matrices' products
    from fe.solvers.products import CoupledProduct, block_product

    X = np.random.default_rng(3).standard_normal((model.M.shape[0], 5))
    fast = block_product(model.M)
    assert isinstance(fast, CoupledProduct) and block_product(model.K) is block_product(model.K)
    # one product per precision, however it is named (block Lanczos asks with np.dtype, others with
    # the scalar type), for the parts and their CSR sum alike
    for matrix in (model.mass, model.M, model.stiffness):
        assert block_product(matrix, np.float64) is block_product(matrix, np.dtype("float64"))
    exact_k = sp.csr_matrix(model.K) @ X
    assert np.abs(block_product(model.K) @ X - exact_k).max() <= 1e-14 * np.abs(exact_k).max()
    exact = sp.csr_matrix(model.M) @ X
    assert np.abs(fast @ X - exact).max() <= 1e-14 * np.abs(exact).max()
    assert np.abs(fast @ X[:, 0] - exact[:, 0]).max() <= 1e-14 * np.abs(exact).max()
    single = block_product(model.M, np.float32) @ X.astype(np.float32)
    assert single.dtype == np.float32 and np.abs(single - exact).max() <= 1e-6 * np.abs(exact).max()
    # the parts without their sum (what the reduction uses): products and diagonal; the RBE2
    # couples its slaves' DOFs in a sparse A_dd, the RBE3's in a dense one
    import reduction.interfaces

    monkeypatch.setattr(reduction.interfaces, "DENSE_DEPENDENT_LIMIT", 100)
    sparse_parts = couple(cylinder_model.K, cylinder_model.M, mesh.nodes, interfaces)
    assert sp.issparse(sparse_parts.stiffness.D) and isinstance(model.stiffness.D, np.ndarray)
    for parts, matrix in ((model.stiffness, model.K), (model.mass, model.M),
                          (sparse_parts.stiffness, model.K), (sparse_parts.mass, model.M)):
        assert parts.shape == matrix.shape
        exact = sp.csr_matrix(matrix) @ X
        assert np.abs(parts @ X - exact).max() <= 1e-14 * np.abs(exact).max()
        assert np.abs(parts.diagonal() - matrix.diagonal()).max() <= 1e-14 * np.abs(matrix.diagonal()).max()
        # a block of whole columns of a wider array (a basis's elastic part), read where it lies
        wide = np.hstack([X, np.ones((X.shape[0], 2))])[:, 1:6]
        assert not wide.flags.c_contiguous
        strided = sp.csr_matrix(matrix) @ np.ascontiguousarray(wide)
        assert np.abs(block_product(parts) @ wide - strided).max() <= 1e-14 * np.abs(strided).max()
    rbe3_only = couple(cylinder_model.K, cylinder_model.M, mesh.nodes, interfaces[1:])
    assert isinstance(rbe3_only.stiffness.D, np.ndarray) and "K" not in vars(rbe3_only)
    Y = np.random.default_rng(4).standard_normal((rbe3_only.n_dofs, 3))
    exact = rbe3_only.T.T @ (sp.csr_matrix(cylinder_model.K) @ (rbe3_only.T @ Y))
    assert np.abs(rbe3_only.stiffness @ Y - exact).max() <= 1e-13 * np.abs(exact).max()
    with pytest.raises(TypeError, match="dense blocks"):
        model.stiffness @ sp.identity(model.n_dofs, format="csr")


def test_without_rbe2_the_coupling_is_a_change_of_variables_solved_through_the_full_k(cylinder_model):
    """With RBE3 interfaces and a node set T is square and T_inverse its inverse (q_m the slaves'
    weighted motion); the inertia relief that factors the full K and maps loads and responses
    through T_inverse gives the coupled K's responses; with an RBE2 there is no inverse."""
    import scipy.sparse as sp

    from reduction.inertia_relief import InertiaRelief, rigid_support

    mesh = cylinder_model.mesh
    ends = np.union1d(mesh.node_groups["end_top"], mesh.node_groups["end_bottom"])
    interfaces = [mesh_interface(mesh, "bottom", "end_bottom", "rbe3"),
                  mesh_interface(mesh, "top", "end_top", "rbe3"),
                  node_set_interface("ring", np.setdiff1d(mesh.node_groups["mantle"], ends)[:12], mesh.nodes)]
    model = couple(cylinder_model.K, cylinder_model.M, mesh.nodes, interfaces)
    T, T_inverse = model.T, model.T_inverse
    assert T.shape[0] == T.shape[1] and T_inverse.shape == T.shape[::-1]
    assert abs(T_inverse @ T - sp.eye(T.shape[1])).max() < 1e-12
    assert abs(T @ T_inverse - sp.eye(T.shape[0])).max() < 1e-12
    R = model.rigid_modes(mesh.nodes, mesh.nodes.mean(axis=0))
    R = R @ np.linalg.inv(np.linalg.cholesky(R.T @ (model.M @ R)).T)
    coupled = InertiaRelief(model.K, model.M, R, rigid_support(R))
    through = InertiaRelief(cylinder_model.K, model.M, R, rigid_support(T @ R), T_inverse=T_inverse)
    F = np.zeros((T.shape[1], 14))
    F[model.all_interface_dofs[:14], np.arange(14)] = 1.0  # the masters' unit loads and the ring's
    expected, got = coupled.solve(F), through.solve(F, chunk=5)
    assert np.abs(got - expected).max() <= 1e-10 * np.abs(expected).max()
    coupled.close()
    through.close()
    with pytest.raises(ValueError, match="change of variables"):
        InertiaRelief(cylinder_model.K, model.M, R, rigid_support(T @ R), T_inverse=T_inverse[:, :-3])
    # (Sylvester's law: the coupled K - s M has the assembled one's inertia, which the pipeline's
    # Sturm count takes)
    from fe.solvers.eigen import eigenvalues_below

    limit = (2 * np.pi * 2000.0) ** 2
    count = eigenvalues_below(cylinder_model.K, cylinder_model.M, limit)
    assert count is not None and count > 6 and count == eigenvalues_below(model.K, model.M, limit)
    rbe2 = couple(cylinder_model.K, cylinder_model.M, mesh.nodes,
                  [rigid_interface("bottom", mesh.node_groups["end_bottom"], mesh.nodes)])
    assert rbe2.T_inverse is None


def test_interface_input_errors(cylinder_model):
    mesh = cylinder_model.mesh
    with pytest.raises(InputError, match="no group named 'nowhere'"):
        parse_interface("j:nowhere:rbe2", mesh)
    with pytest.raises(InputError, match="unknown kind 'rbe4'"):
        parse_interface("j:end_top:rbe4", mesh)
    with pytest.raises(InputError, match="expected NAME:GROUP"):
        parse_interface("j", mesh)
    line = mesh.node_groups["end_top"][:1]
    with pytest.raises(InputError, match="collinear"):
        couple(cylinder_model.K, cylinder_model.M, mesh.nodes, [distributing_one_node(mesh, line)])
    a = mesh_interface(mesh, "same", "end_top", "rbe3")
    b = mesh_interface(mesh, "same", "end_bottom", "rbe2")
    with pytest.raises(InputError, match="two interfaces have this name"):
        couple(cylinder_model.K, cylinder_model.M, mesh.nodes, [a, b])


def distributing_one_node(mesh, nodes):
    from reduction.interfaces import distributing_interface

    return distributing_interface("single", nodes, mesh.nodes)
