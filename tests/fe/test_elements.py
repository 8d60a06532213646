"""Shape functions: partition of unity, Kronecker property, gradients, and node order in gmsh files."""

import numpy as np
import pytest

from fe.elements import Tet4, Tet10
from meshes.primitives import gmsh_session
from fe.mesh import read_mesh


@pytest.mark.parametrize("element", [Tet4, Tet10])
def test_kronecker_and_partition_of_unity(element, rng):
    N = element.shape(element.reference_nodes)
    assert np.allclose(N, np.eye(element.n_nodes), atol=1e-14)
    xi = rng.dirichlet(np.ones(4), size=50)[:, 1:]
    assert np.allclose(element.shape(xi).sum(axis=1), 1.0)
    assert np.allclose(element.shape_grad(xi).sum(axis=1), 0.0, atol=1e-13)


@pytest.mark.parametrize("element", [Tet4, Tet10])
def test_gradients_match_finite_differences(element, rng):
    xi = rng.dirichlet(np.ones(4), size=10)[:, 1:]
    h = 1e-6
    numeric = np.stack(
        [(element.shape(xi + h * np.eye(3)[j]) - element.shape(xi - h * np.eye(3)[j])) / (2 * h) for j in range(3)],
        axis=-1,
    )
    assert np.allclose(element.shape_grad(xi), numeric, atol=1e-8)


@pytest.mark.parametrize("element", [Tet4, Tet10])
def test_reproduces_quadratic_geometry_exactly(element, rng):
    # interpolating x**2 with the shape functions is exact for Tet10 and not for Tet4
    xi = rng.dirichlet(np.ones(4), size=20)[:, 1:]
    f_nodes = element.reference_nodes[:, 0] ** 2
    err = np.abs(element.shape(xi) @ f_nodes - xi[:, 0] ** 2).max()
    assert (err < 1e-14) if element is Tet10 else (err > 1e-3)


def test_gmsh_tet10_nodes_sit_on_the_documented_edges(tmp_path):
    """A straight-edged gmsh box: every mid-edge node must be the midpoint of its documented edge."""
    with gmsh_session("box") as gmsh:
        gmsh.model.occ.addBox(0, 0, 0, 1.0, 0.7, 0.4)
        gmsh.model.occ.synchronize()
        gmsh.model.addPhysicalGroup(3, [1], name="box")
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.3)
        gmsh.option.setNumber("Mesh.ElementOrder", 2)
        gmsh.model.mesh.generate(3)
        path = str(tmp_path / "box.msh")
        gmsh.write(path)
    mesh = read_mesh(path)
    assert mesh.element is Tet10
    X = mesh.nodes[mesh.cells]
    for k, (i, j) in enumerate(Tet10.edges):
        assert np.allclose(X[:, 4 + k], 0.5 * (X[:, i] + X[:, j]), atol=1e-12)


def test_compiled_geometry_matches_numpy_on_curved_elements(rng):
    # the compiled Jacobian kernel against numpy's determinant and inverse, on Tet10 elements
    # whose mid-edge nodes are moved off the edges (curved, |J| varying over the element)
    from fe.geometry import element_geometry
    from fe.mesh import from_arrays

    n_el = 40
    elements = []
    for _ in range(n_el):
        x = 0.05 * (Tet10.reference_nodes + 0.03 * rng.standard_normal((10, 3))) @ (np.eye(3) + 0.3 * rng.normal(size=(3, 3)))
        if np.linalg.det(x[1:4] - x[0]) < 0:
            x[:, 0] *= -1.0  # mirrored: the same node order, now positively oriented
        elements.append(x + rng.normal(size=3))
    nodes = np.concatenate(elements)
    cells = np.arange(10 * n_el).reshape(n_el, 10)
    mesh = from_arrays(nodes, cells, "tetra10")
    points = Tet10.stiffness_rule.points
    det, grad = element_geometry(mesh, np.arange(n_el), points)
    dN = Tet10.shape_grad(points)
    J = np.einsum("eni,qnj->eqij", nodes[cells], dN)
    assert np.allclose(det, np.linalg.det(J), rtol=1e-12, atol=0)
    assert np.allclose(grad, np.einsum("qnj,eqji->eqni", dN, np.linalg.inv(J)), rtol=1e-11, atol=1e-9)
    only_det, none = element_geometry(mesh, np.arange(n_el), points, gradients=False)
    assert none is None and np.array_equal(only_det, det)
