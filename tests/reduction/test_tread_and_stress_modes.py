"""Tread-ring load patterns (resultants against closed forms) and stress modes (against the FE
core's nodal stresses)."""

import numpy as np
import pytest

from fe.materials import STEEL
from fe.mesh import from_arrays
from fe.stress import nodal_stresses
from reduction.stress_modes import block_surface_nodes, stress_modes
from reduction.tread import harmonic_loads, point_load, tread_ring
from wheelflex.errors import InputError

R, Y, N = 0.46, 0.75, 48


@pytest.fixture(scope="module")
def ring_mesh():
    theta = np.linspace(-np.pi, np.pi, N, endpoint=False) + 0.01
    ring = np.column_stack([R * np.sin(theta), np.full(N, Y), R * np.cos(theta)])
    tet = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]])
    nodes = np.vstack([ring, tet])
    return from_arrays(nodes, np.array([[N, N + 1, N + 2, N + 3]]), node_groups={"ring": np.arange(N)})


def resultant(F, mesh):
    f = F.reshape(-1, 3)
    return f.sum(axis=0), np.cross(mesh.nodes, f).sum(axis=0)


def test_ring_is_ordered_and_its_arcs_close_the_circle(ring_mesh):
    ring = tread_ring(ring_mesh, "ring")
    assert np.all(np.diff(ring.theta) > 0)
    assert ring.arc.sum() == pytest.approx(2 * np.pi * R, rel=1e-12)
    assert ring.radius == pytest.approx(R) and ring.y == pytest.approx(Y)


def test_harmonic_patterns_have_the_closed_form_resultants(ring_mesh):
    ring = tread_ring(ring_mesh, "ring")
    F, labels = harmonic_loads(ring, ring_mesh.n_nodes, 2)
    assert F.shape == (3 * ring_mesh.n_nodes, 3 * 5) and len(labels) == 15
    col = {lab.split(" ", 1)[1]: F[:, k].toarray().ravel() for k, lab in enumerate(labels)}
    force, _ = resultant(col["radial cos 0"], ring_mesh)
    assert np.allclose(force, 0, atol=1e-12)  # a uniform radial line load has no resultant
    force, _ = resultant(col["lateral cos 0"], ring_mesh)
    assert np.allclose(force, [0, 2 * np.pi * R, 0], rtol=1e-12)
    force, moment = resultant(col["circumferential cos 0"], ring_mesh)
    assert np.allclose(force, 0, atol=1e-12) and moment[1] == pytest.approx(2 * np.pi * R * R, rel=1e-12)
    force, _ = resultant(col["radial cos 1"], ring_mesh)  # sum arc cos(t) e_r(t) = pi R e_z
    assert np.allclose(force, [0, 0, np.pi * R], rtol=1e-3, atol=1e-12)
    force, _ = resultant(col["radial sin 1"], ring_mesh)  # ... and pi R e_x
    assert np.allclose(force, [np.pi * R, 0, 0], rtol=1e-3, atol=1e-12)
    force, _ = resultant(col["radial cos 2"], ring_mesh)  # n >= 2: self-balanced
    assert np.allclose(force, 0, atol=1e-12)


def test_point_load_between_nodes_is_a_unit_force_at_that_angle(ring_mesh):
    ring = tread_ring(ring_mesh, "ring")
    t = 0.5 * (ring.theta[10] + ring.theta[11])
    f = point_load(ring, ring_mesh.n_nodes, t, "radial").reshape(-1, 3)
    assert np.count_nonzero(np.abs(f).sum(axis=1)) == 2
    assert np.allclose(f.sum(axis=0), [np.sin(t), 0, np.cos(t)])
    # across the seam at +-pi too
    f = point_load(ring, ring_mesh.n_nodes, np.pi - 1e-3, "lateral").reshape(-1, 3)
    assert np.allclose(f.sum(axis=0), [0, 1, 0])
    with pytest.raises(InputError, match="needs more than"):
        harmonic_loads(ring, ring_mesh.n_nodes, 30)


def test_stress_modes_match_the_fe_nodal_stresses(cylinder_model, rng):
    mesh = cylinder_model.mesh
    u = rng.normal(size=(mesh.n_dofs, 2)) * 1e-6
    nodes = block_surface_nodes(mesh, mesh.block_names[0])
    assert nodes.size > 0 and nodes.size < mesh.n_nodes
    S = stress_modes(mesh, STEEL, u, nodes)
    for k in range(2):
        assert np.allclose(S[:, :, k], nodal_stresses(mesh, u[:, k], STEEL)[nodes], rtol=1e-10, atol=1e-6)
    r = np.hypot(mesh.nodes[nodes, 0], mesh.nodes[nodes, 1])
    z = mesh.nodes[nodes, 2]
    on_surface = (r > 0.1 - 1e-6) | (z < 1e-9) | (z > 2 - 1e-9)
    assert np.all(on_surface)  # the cylinder's surface nodes are on its mantle and end faces
