"""Patch tests: constant strain for Tet4 and Tet10, linear strain for Tet10, on unstructured meshes."""

import numpy as np
import pytest

from fe.assembly import assemble_stiffness
from fe.materials import Material
from fe.mesh import elevate_order, read_mesh
from fe.solvers import Constraints, solve_static
from fe.solvers.constraints import dofs_of
from fe.stress import gauss_point_stresses, nodal_stresses
from meshes.primitives import gmsh_session

MATERIAL = Material(E=200e9, nu=0.27, rho=7800.0)


@pytest.fixture(scope="module")
def box_mesh(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("patch") / "box.msh")
    with gmsh_session("patch") as gmsh:
        gmsh.model.occ.addBox(0.1, -0.2, 0.05, 1.0, 0.6, 0.5)
        gmsh.model.occ.synchronize()
        gmsh.model.addPhysicalGroup(3, [1], name="box")
        gmsh.model.addPhysicalGroup(2, [t for _, t in gmsh.model.getEntities(2)], name="skin")
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.2)
        gmsh.model.mesh.generate(3)
        gmsh.write(path)
    return read_mesh(path)


def solve_with_boundary(mesh, field):
    """Impose the exact field on the skin nodes, solve for the interior."""
    K = assemble_stiffness(mesh, MATERIAL)
    skin = mesh.group_nodes("skin")
    exact = field(mesh.nodes)
    constraints = Constraints(mesh.n_dofs).fix(dofs_of(skin), exact[skin].ravel())
    sol = solve_static(K, np.zeros(mesh.n_dofs), constraints)
    interior = np.setdiff1d(np.arange(mesh.n_nodes), skin)
    assert interior.size > 5
    return sol.u.reshape(-1, 3), exact, interior


A = np.array([[1.0, 0.4, -0.3], [0.2, -0.5, 0.7], [0.6, 0.1, 0.3]]) * 1e-4


def linear_field(x):
    return x @ A.T + np.array([1e-5, -2e-5, 3e-5])


def quadratic_field(x):
    # Navier's equation holds with no body force: harmonic components and zero divergence
    u = np.zeros_like(x)
    u[:, 0] = x[:, 0] ** 2 - x[:, 1] ** 2
    u[:, 1] = -2.0 * x[:, 0] * x[:, 1]
    u[:, 2] = x[:, 2] * 0.0
    return 1e-4 * u


def exact_stress(strain):
    lam, mu = MATERIAL.lame
    return lam * np.trace(strain) * np.eye(3) + 2 * mu * strain


@pytest.mark.parametrize("order", [1, 2])
def test_constant_strain_is_reproduced(box_mesh, order):
    mesh = box_mesh if order == 1 else elevate_order(box_mesh)
    u, exact, interior = solve_with_boundary(mesh, linear_field)
    assert np.abs(u[interior] - exact[interior]).max() < 1e-12 * np.abs(exact).max() * 1e3
    gp, _ = gauss_point_stresses(mesh, u.ravel(), MATERIAL)
    s = exact_stress(0.5 * (A + A.T))
    expected = np.array([s[0, 0], s[1, 1], s[2, 2], s[1, 2], s[0, 2], s[0, 1]])
    assert np.allclose(gp, expected, rtol=0, atol=1e-7 * np.abs(expected).max())
    assert np.allclose(nodal_stresses(mesh, u.ravel(), MATERIAL), expected, atol=1e-7 * np.abs(expected).max())


def test_tet10_reproduces_linear_strain(box_mesh):
    mesh = elevate_order(box_mesh)
    u, exact, interior = solve_with_boundary(mesh, quadratic_field)
    assert np.abs(u[interior] - exact[interior]).max() < 1e-9 * np.abs(exact).max()
    gp, pts = gauss_point_stresses(mesh, u.ravel(), MATERIAL)
    x, y = pts[..., 0], pts[..., 1]
    lam, mu = MATERIAL.lame
    # strain: exx = 2x, eyy = -2x, exy = -2y (x 1e-4); trace zero
    expected_xx = 2 * mu * 2e-4 * x
    expected_xy = 2 * mu * (-2e-4 * y)
    assert np.allclose(gp[..., 0], expected_xx, atol=1e-6 * np.abs(expected_xx).max())
    assert np.allclose(gp[..., 5], expected_xy, atol=1e-6 * np.abs(expected_xx).max())


def test_tet4_cannot_reproduce_linear_strain(box_mesh):
    # the same check fails for the linear element: the patch test above is able to fail
    u, exact, interior = solve_with_boundary(box_mesh, quadratic_field)
    assert np.abs(u[interior] - exact[interior]).max() > 1e-3 * np.abs(exact).max()


def test_compiled_stiffness_kernel_matches_numpy_element_matrices(box_mesh):
    """The numba scatter and the einsum element matrices are two codings of one integral."""
    import scipy.sparse as sp

    from fe.assembly import element_stiffness

    mesh = elevate_order(box_mesh)
    K = assemble_stiffness(mesh, MATERIAL)
    lam, mu = MATERIAL.lame
    el = np.arange(mesh.n_elements)
    Ke = element_stiffness(mesh, el, np.full(el.size, lam), np.full(el.size, mu))
    dofs = 3 * mesh.cells[:, :, None] + np.arange(3)  # (e, a, i)
    rows = np.broadcast_to(dofs[:, :, None, :, None], Ke.shape).ravel()
    cols = np.broadcast_to(dofs[:, None, :, None, :], Ke.shape).ravel()
    reference = sp.coo_matrix((Ke.ravel(), (rows, cols)), shape=K.shape).tocsr()
    assert abs(K - reference).max() < 1e-12 * abs(K).max()
