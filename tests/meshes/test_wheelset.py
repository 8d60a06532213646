"""The parametric wheelset meshed with gmsh: groups, conformity, rolling-circle rings, quality,
mass properties against the exact solids of revolution and against trimesh."""

import functools

import numpy as np

from meshes.checks import check_mass
from meshes.spec import load_preset, with_mesh
from meshes.wheelset import build_wheelset

SIZE = 0.1  # coarse for the test suite; the local refinement still resolves fillets and treads


@functools.cache
def standard():
    return build_wheelset(with_mesh(load_preset("standard"), size=SIZE))


def test_groups_of_every_part_and_interface():
    mesh = standard().mesh
    assert mesh.block_names == ("axle", "wheel_left", "wheel_right", "disc_1", "disc_2")
    for name in ("journal_left", "journal_right", "tread_left", "tread_right", "flange_left", "flange_right",
                 "disc_1_faces", "disc_2_faces", "tread_ring_left", "tread_ring_right"):
        assert len(mesh.node_groups[name]) > 0, name
    assert mesh.element.__name__ == "Tet10"


def test_groups_lie_where_they_should():
    meshed = standard()
    spec, mesh = meshed.spec, meshed.mesh
    x, y, z = mesh.nodes.T
    r = np.hypot(x, z)
    journal = mesh.node_groups["journal_left"]
    assert np.allclose(r[journal], 0.065, atol=1e-6) and np.all(y[journal] > 0.9)
    tread = mesh.node_groups["tread_right"]
    yc = spec.rolling_circle_y
    assert np.all(np.abs(-y[tread] - yc) <= spec.mesh.tread_band / 2 + 1e-6)
    assert np.allclose(r[tread], 0.46, atol=spec.mesh.tread_band / 2 / 40 + 1e-6)  # on the 1:40 cone
    faces = mesh.node_groups["disc_1_faces"]
    assert set(np.round(y[faces], 6)) == {0.275, 0.385}


def test_rolling_circle_rings_are_equally_spaced():
    meshed = standard()
    mesh, spec = meshed.mesh, meshed.spec
    for side, sign in (("left", 1), ("right", -1)):
        ring = mesh.node_groups[f"tread_ring_{side}"]
        x, y, z = mesh.nodes[ring].T
        assert len(ring) == 2 * spec.mesh.ring_nodes  # vertices and mid-edge nodes
        assert np.allclose(np.hypot(x, z), spec.wheel.diameter / 2, atol=1e-9)
        assert np.allclose(y, sign * spec.rolling_circle_y, atol=1e-9)
        angles = np.sort(np.arctan2(z, x))
        steps = np.diff(np.concatenate([angles, angles[:1] + 2 * np.pi]))
        assert np.allclose(steps, np.pi / spec.mesh.ring_nodes, rtol=1e-6)


def test_pressed_fits_are_conforming():
    """Wheel seat and hub bore share their nodes: the axle and wheel blocks have common nodes on
    the seat cylinder, and nowhere else."""
    mesh = standard().mesh
    axle = np.unique(mesh.cells[mesh.cell_blocks == 0])
    wheel = np.unique(mesh.cells[mesh.cell_blocks == 1])
    shared = np.intersect1d(axle, wheel)
    x, y, z = mesh.nodes[shared].T
    assert len(shared) > 100
    assert np.allclose(np.hypot(x, z), 0.100, atol=1e-6)
    assert np.all((y > 0.66) & (y < 0.86))


def test_quality_report():
    q = standard().quality
    assert q.minimum >= 0.01
    assert sum(q.histogram.values()) == standard().mesh.n_elements
    assert set(q.elements_by_part) == set(standard().mesh.block_names)


def test_mass_properties_agree_with_exact_and_trimesh():
    meshed = standard()
    check = check_mass(meshed.mesh, meshed.materials, meshed.exact)
    for ref in ("exact", "trimesh"):
        assert check.deviations[ref]["mass"] < 5e-3, ref
        assert check.deviations[ref]["inertia"] < 5e-3, ref
        assert check.deviations[ref]["centre_of_mass"] < 1e-4, ref
    # the Tet10 geometry follows the true surfaces except where elements had to be straightened
    assert check.deviations["exact"]["mass"] < 2e-3
    assert 1300 < check.meshed.mass < 1400


def test_materials_per_part():
    meshed = standard()
    assert meshed.materials["disc_1"].rho == 4300.0
    assert meshed.materials["axle"].E == 206e9
