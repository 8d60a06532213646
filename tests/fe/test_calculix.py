"""Independent FE: our Tet10 model against CalculiX C3D10 on the same mesh."""

import numpy as np
import pytest

from calculix import frequencies, matrices, require_ccx, rounded_nodes
from conftest import reference_cylinder
from fe.assembly import assemble
from fe.mass_properties import mass_properties, rigid_body_modes
from fe.materials import Material
from fe.mesh import elevate_order, from_arrays
from fe.solvers import free_modes

MATERIAL = Material(E=210e9, nu=0.3, rho=7850.0)


@pytest.fixture(scope="module")
def shared_mesh():
    base = reference_cylinder(0.06)
    # both codes see exactly the coordinates written to the deck
    return from_arrays(rounded_nodes(base.nodes), base.cells, "tetra10", source="cylinder h=0.06")


@pytest.fixture(scope="module")
def ccx():
    return require_ccx()


def test_free_free_frequencies_agree_with_calculix(shared_mesh, ccx, tmp_path):
    fem = assemble(shared_mesh, MATERIAL)
    ours = free_modes(fem.K, fem.M, 12)
    theirs = frequencies(ccx, tmp_path, shared_mesh.nodes, shared_mesh.cells, 210e9, 0.3, 7850.0, 18)
    theirs_elastic = np.sort(theirs)[6:]
    assert ours.n_rigid == 6
    assert np.max(np.sort(theirs)[:6]) < 1.0  # ccx also finds six rigid modes
    assert np.abs(ours.frequencies_hz / theirs_elastic - 1).max() < 1e-3


def straight_sided_mesh():
    """Tet10 with every mid-edge node at its edge midpoint (a linear mesh elevated)."""
    linear = reference_cylinder(0.06, order=1)
    mesh = elevate_order(from_arrays(rounded_nodes(linear.nodes), linear.cells, "tetra"))
    return from_arrays(rounded_nodes(mesh.nodes), mesh.cells, "tetra10", source="straight-sided cylinder")


def test_stiffness_agrees_with_calculix_entry_by_entry(shared_mesh, ccx, tmp_path):
    fem = assemble(shared_mesh, MATERIAL)
    K_ccx, _ = matrices(ccx, tmp_path, shared_mesh.nodes, shared_mesh.cells, 210e9, 0.3, 7850.0)
    # curved elements too: both codes integrate C3D10 stiffness with the same 4-point rule
    assert abs(K_ccx - fem.K).max() < 1e-11 * abs(fem.K).max()


def test_mass_and_inertia_agree_with_calculix_mass_matrix(ccx, tmp_path):
    """Mass, first moment and inertia from ccx's own mass matrix, R^T M R with rigid modes R.

    ccx integrates the C3D10 mass with a lower-order rule than ours (its entries differ from the
    exact ones, see test_element_mass_is_exact), which still integrates rho |r|^2 exactly on
    straight-sided elements; so mass and inertia are compared on such a mesh.
    """
    mesh = straight_sided_mesh()
    _, M_ccx = matrices(ccx, tmp_path, mesh.nodes, mesh.cells, 210e9, 0.3, 7850.0)
    R = rigid_body_modes(mesh.nodes, origin=np.zeros(3))
    rigid_ccx = R.T @ (M_ccx @ R)
    props = mass_properties(mesh, MATERIAL)
    assert abs(props.mass - rigid_ccx[0, 0]) / props.mass < 1e-9
    inertia_origin = props.inertia_about(np.zeros(3))
    assert np.abs(inertia_origin - rigid_ccx[3:, 3:]).max() / np.abs(inertia_origin).max() < 1e-9
    # translation-rotation coupling: R_t^T M R_r = -[m c]~
    mc = props.mass * props.centre_of_mass
    coupling = rigid_ccx[:3, 3:]
    expected = -np.array([[0, -mc[2], mc[1]], [mc[2], 0, -mc[0]], [-mc[1], mc[0], 0]])
    assert np.abs(coupling - expected).max() < 1e-9 * props.mass


def test_element_mass_is_exact():
    """Our Tet10 consistent mass equals the exact integral of Na Nb over a straight element."""
    from itertools import product
    from math import factorial

    from fe.assembly import element_scalar_mass
    from fe.elements import Tet10

    nodes = np.array([[0.1, 0.0, 0.0], [1.0, 0.2, 0.0], [0.3, 1.1, 0.1], [0.2, 0.3, 0.9]])
    tet = np.vstack([nodes, [(nodes[i] + nodes[j]) / 2 for i, j in Tet10.edges]])
    mesh = from_arrays(tet, np.arange(10)[None, :], "tetra10")
    ours = element_scalar_mass(mesh, np.array([0]), np.array([1.0]))[0]
    volume = abs(np.linalg.det(nodes[1:] - nodes[0])) / 6

    # each shape function as a polynomial in barycentric coordinates: {exponents: coefficient}
    def poly(a):
        if a < 4:
            e2, e1 = [0] * 4, [0] * 4
            e2[a], e1[a] = 2, 1
            return {tuple(e2): 2.0, tuple(e1): -1.0}
        i, j = Tet10.edges[a - 4]
        e = [0] * 4
        e[i] += 1
        e[j] += 1
        return {tuple(e): 4.0}

    def integral(p, q):
        total = 0.0
        for (ea, ca), (eb, cb) in product(p.items(), q.items()):
            e = [x + y for x, y in zip(ea, eb)]
            total += ca * cb * np.prod([factorial(k) for k in e]) * 6 / factorial(sum(e) + 3)
        return total * volume

    exact = np.array([[integral(poly(a), poly(b)) for b in range(10)] for a in range(10)])
    assert np.allclose(ours, exact, rtol=1e-13, atol=1e-15)
