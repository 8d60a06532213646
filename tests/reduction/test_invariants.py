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
