"""MBDyn modal .fem: the format's rules (counts, ordering, symmetric modal matrices), the rigid-body
record, lumped masses that carry the body's mass, centre and inertia, and damaged files."""

import numpy as np
import pytest

from formats.body_file import read_body, write_body
from formats.mbdyn import export_mbdyn, lumped_point_masses, read_mbdyn_fem
from test_body_file import cylinder_body
from wheelflex.cli import main
from wheelflex.errors import FormatError


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    body, mesh = cylinder_body()
    folder = tmp_path_factory.mktemp("mbdyn")
    write_body(body, folder / "body.h5", mesh.nodes)
    stored = read_body(folder / "body.h5")
    export_mbdyn(stored, folder / "body.fem")
    return stored, folder / "body.fem"


def test_counts_ordering_and_modal_matrices(exported):
    body, path = exported
    fem = read_mbdyn_fem(path)
    nr, m = body.n_rigid, body.n_vectors - body.n_rigid
    masters = [itf for itf in body.interfaces if itf.kind != "nodes"]
    n = len(masters) + body.surface_nodes.size
    assert fem.counts == (n, m, 0, 0, 0)
    # masters first (labels after the largest FE id), then the surface nodes by FE id
    first = int(body.surface_nodes.max()) + 1
    assert fem.labels.tolist() == list(range(first, first + len(masters))) + body.surface_nodes.tolist()
    assert np.allclose(fem.coordinates[:len(masters)], [itf.point for itf in masters], rtol=0, atol=0)
    assert np.allclose(fem.coordinates[len(masters):], body.surface_coordinates, rtol=0, atol=0)
    for k, itf in enumerate(masters):
        assert np.array_equal(fem.shapes[k], np.asarray(itf.shapes)[:6, nr:])
    surface = np.asarray(body.surface_shapes, dtype=float).reshape(-1, 3, body.n_vectors)[:, :, nr:]
    assert np.allclose(fem.shapes[len(masters):, :3], surface, rtol=1e-6, atol=1e-6 * np.abs(surface).max())
    assert not np.any(fem.shapes[len(masters):, 3:])  # solid nodes have no rotations
    assert np.array_equal(fem.modal_mass, body.modal_mass) and np.array_equal(fem.modal_stiffness, body.modal_stiffness)
    assert np.array_equal(fem.modal_damping, body.modal_damping)


def test_rigid_body_record_and_lumped_masses(exported):
    body, path = exported
    fem = read_mbdyn_fem(path)
    assert fem.mass == body.mass and np.array_equal(fem.centre_of_mass, body.centre_of_mass)
    assert np.allclose(fem.inertia, body.inertia, rtol=1e-15, atol=1e-12 * np.abs(body.inertia).max())
    w = fem.lumped[:, 0]
    assert np.array_equal(fem.lumped[:, 1], w) and np.array_equal(fem.lumped[:, 2], w)
    assert np.all(w >= 0) and not np.any(fem.lumped[:, 3:])
    assert abs(w.sum() / body.mass - 1) < 1e-9
    assert np.allclose(w @ fem.coordinates / w.sum(), body.centre_of_mass, atol=1e-9)
    assert np.count_nonzero(w) > 0.5 * w.size  # spread over the nodes, not piled on a few


def test_with_every_node_the_lumped_masses_carry_the_inertia_too(tmp_path):
    import dataclasses

    from reduction.pipeline import FullField

    body, mesh = cylinder_body()
    m = body.eigenvalues.size
    full = FullField(shapes=np.zeros((mesh.n_dofs, m)), stress_modes=np.zeros((mesh.n_nodes, 6, m),
                     dtype=np.float32), cells=np.asarray(mesh.cells))
    write_body(dataclasses.replace(body, full_field=full), tmp_path / "full.h5", mesh.nodes)
    counts = export_mbdyn(read_body(tmp_path / "full.h5"), tmp_path / "full.fem")
    fem = read_mbdyn_fem(tmp_path / "full.fem")
    w = fem.lumped[:, 0]
    r = fem.coordinates - fem.centre_of_mass
    J = np.einsum("a,ab,ab->", w, r, r) * np.eye(3) - np.einsum("a,ap,ar->pr", w, r, r)
    assert np.allclose(J, fem.inertia, atol=1e-6 * np.abs(fem.inertia).max())
    assert counts["lumped_inertia_error"] < 1e-6 and abs(w.sum() / fem.mass - 1) < 1e-9


def test_lumped_masses_of_a_known_cloud():
    """Eight unit masses at the corners of a cube are found again exactly; an inertia the corners
    cannot carry (far too small for the mass) shows in the residual."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    w, error = lumped_point_masses(corners, 8.0, np.zeros(3), np.eye(3) * 16.0)  # 8 unit masses at corners
    assert error < 1e-12 and np.allclose(w, 1.0)
    w, error = lumped_point_masses(corners, 8.0, np.zeros(3), np.eye(3) * 1e-3)
    assert error > 1e3 and abs(w.sum() - 8) < 1e-12 and np.allclose(w @ corners, 0, atol=1e-12)
    with pytest.raises(ValueError, match="hull"):
        lumped_point_masses(corners, 8.0, np.array([5.0, 0, 0]), np.eye(3))


@pytest.mark.parametrize("damage, group", [
    (lambda t: t.replace("REV0 ", "REV0 1", 1), "record group 2"),
    (lambda t: t.replace("** RECORD GROUP 12, RIGID BODY INERTIA MATRIX", "** RECORD GROUP 14, SOMETHING"), "record group 12"),
    (lambda t: t.replace("**    NORMAL MODE SHAPE #  2\n", "**    NORMAL MODE SHAPE #  2\n1 2 3 4 5 6\n"), "record group 8"),
    (lambda t: t.replace("** RECORD GROUP 9, MODAL MASS MATRIX\n1.", "** RECORD GROUP 9, MODAL MASS MATRIX\n2.", 1), None),
    (lambda t: t.replace("** RECORD GROUP 10, MODAL STIFFNESS MATRIX\n", "** RECORD GROUP 10, MODAL STIFFNESS MATRIX\n0 ", 1), "record group 10"),
])
def test_a_damaged_file_is_one_format_error(exported, tmp_path, damage, group):
    _, path = exported
    text = path.read_text()
    bad = tmp_path / "bad.fem"
    bad.write_text(damage(text))
    if group is None:  # a changed diagonal entry is still a valid file
        read_mbdyn_fem(bad)
        return
    with pytest.raises(FormatError, match=group):
        read_mbdyn_fem(bad)


def test_an_asymmetric_modal_mass_is_refused(exported, tmp_path):
    _, path = exported
    lines = path.read_text().splitlines()
    k = lines.index("** RECORD GROUP 9, MODAL MASS MATRIX") + 1
    row = lines[k].split()
    row[1] = "1.0e-3"
    lines[k] = " ".join(row)
    bad = tmp_path / "bad.fem"
    bad.write_text("\n".join(lines))
    with pytest.raises(FormatError, match="record group 9: not symmetric"):
        read_mbdyn_fem(bad)


def test_command_line(exported, tmp_path):
    body, _ = exported
    out = tmp_path / "cli.fem"
    assert main(["export", body.path, "--to", "mbdyn", "-o", str(out)]) == 0
    assert read_mbdyn_fem(out).counts[1] == body.n_vectors - body.n_rigid
    sid = tmp_path / "cli.SID_FEM"
    assert main(["export", body.path, "--to", "sid", "-o", str(sid)]) == 0
    assert sid.read_text().startswith("part\nnew modal\n")
