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
    top = model.master_dofs["end_top"]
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
    for name in model.master_dofs:
        q[model.master_dofs[name][0]] = 1.0
    assert np.allclose(model.T @ q, np.tile([1.0, 0, 0], cylinder_model.mesh.n_nodes))
    assert q @ (model.M @ q) == pytest.approx(mass, rel=1e-12)
    modes = free_modes(model.K, model.M, 6)
    assert modes.n_rigid == 6


def test_craig_bampton_on_master_dofs_matches_the_coupled_model(coupled):
    model, _ = coupled
    interface = np.concatenate(list(model.master_dofs.values()))
    basis = craig_bampton(model.K, model.M, interface, 30)
    full = free_modes(model.K, model.M, 10)
    ratio = basis.frequencies_hz[:10] / full.frequencies_hz
    assert np.all(ratio >= 1 - 1e-9) and np.all(ratio - 1 < 5e-3), ratio - 1
    assert basis.n_rigid == 6


def test_overlapping_or_empty_interfaces_are_errors(cylinder_model):
    mesh = cylinder_model.mesh
    a = rigid_interface("a", mesh.node_groups["end_top"], mesh.nodes)
    b = rigid_interface("b", mesh.node_groups["mantle"], mesh.nodes)
    with pytest.raises(InputError, match="interface: b: shares nodes with interface a"):
        couple(cylinder_model.K, cylinder_model.M, mesh.nodes, [a, b])
    with pytest.raises(InputError, match="has no nodes"):
        rigid_interface("c", np.array([], dtype=int), mesh.nodes)
