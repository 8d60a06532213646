"""The flexible-body file: round trip, reproducible writes, the spec document, and one FormatError
for every kind of corruption."""

import functools
import re
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import reference_cylinder_model
from fe.materials import STEEL
from formats.body_file import VERSION, read_body, write_body
from reduction.pipeline import ReductionOptions, reduce_model
from wheelflex.errors import FormatError

DOC = Path(__file__).resolve().parents[2] / "docs" / "flexible-body-format.md"


@functools.cache
def cylinder_body():
    fem = reference_cylinder_model(0.06)
    options = ReductionOptions(method="irm", n_modes=8, interfaces=("top:end_top:rbe3", "bottom:end_bottom:rbe2"),
                               stress_groups=("end_top",), damping_ratio=0.01)
    return reduce_model(fem, STEEL, options), fem.mesh


@pytest.fixture
def written(tmp_path):
    body, mesh = cylinder_body()
    path = tmp_path / "body.h5"
    write_body(body, path, mesh.nodes)
    return body, mesh, path


def datasets(path):
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
    return out


def test_round_trip_is_bit_identical(written):
    body, mesh, path = written
    b = read_body(path)
    assert b.version == VERSION and b.method == body.method and b.n_rigid == 6
    assert np.array_equal(b.eigenvalues, body.eigenvalues)
    assert b.labels == body.labels
    for itf, rec in zip(body.interfaces, b.interfaces):
        assert rec.name == itf.name and rec.kind == itf.kind
        assert np.array_equal(rec.shapes, body.interface_shapes[itf.name])
        assert np.array_equal(rec.nodes, body.node_ids[itf.nodes])
    assert np.array_equal(b.stress_modes, body.stress_modes) and b.stress_modes.shape[1] == 6
    assert np.array_equal(b.surface_shapes, body.surface_shapes)
    assert np.array_equal(b.rotating["gyroscopic"], body.rotating.gyroscopic)
    assert np.array_equal(b.centrifugal_stress, body.centrifugal_stress)
    assert b.mass == body.mass and np.array_equal(b.inertia, body.inertia)
    assert np.allclose(np.diag(b.modal_damping), 2 * 0.01 * 2 * np.pi * b.frequencies_hz)
    assert b.check["pass"] and len(b.check["fe_hz"]) == 8
    assert b.provenance["parameters"]["method"] == "irm"
    assert b.provenance["parameters"]["orthogonality_residual"] < 1e-10
    with pytest.raises(ValueError):
        b.eigenvalues[0] = 1.0  # the record is read-only


def test_two_writes_give_identical_datasets(written, tmp_path):
    body, mesh, path = written
    again = tmp_path / "again.h5"
    write_body(body, again, mesh.nodes)
    a, b = datasets(path), datasets(again)
    assert a.keys() == b.keys()
    for name in a:
        assert np.array_equal(np.asarray(a[name]), np.asarray(b[name])), name


def test_every_dataset_is_in_the_format_document(written):
    _, _, path = written
    doc = DOC.read_text()
    documented = {word for quoted in re.findall(r"`([^`]+)`", doc) for word in re.split(r"[^a-z_0-9]+", quoted)}
    with h5py.File(path, "r") as f:
        names = []
        f.visititems(lambda name, obj: names.append(name))
        for name in names:
            leaf = name.split("/")[-1]
            if name.startswith(("interfaces/", "rings/")) and name.count("/") == 1:
                continue  # the group named after the interface
            assert leaf in documented, name
        for key in f.attrs:
            assert key in documented, key


def corrupt(path, action):
    with h5py.File(path, "r+") as f:
        action(f)


@pytest.mark.parametrize("action, message", [
    (lambda f: f.attrs.__setitem__("version", "2.0.0"), "@version: version 2.0.0 is newer than this reader"),
    (lambda f: f.attrs.__setitem__("format", "something"), "not a wheelflex flexible-body file"),
    (lambda f: (f.__delitem__("modes/modal_mass"), f.create_dataset("modes/modal_mass", data=np.eye(2))),
     "modes/modal_mass: shape (2, 2), expected"),
    (lambda f: f["modes/modal_mass"].__setitem__((0, 0), np.nan), "modes/modal_mass: contains NaN"),
    (lambda f: f["modes/modal_mass"].__setitem__((0, 0), -1.0), "modes/modal_mass: not positive definite"),
    (lambda f: f.__delitem__("stress/modes"), "stress/modes: missing"),
    (lambda f: f["rotating/gyroscopic"].__setitem__((0, 1), 7.0), "rotating/gyroscopic: not skew-symmetric"),
    (lambda f: f["surface/triangles"].__setitem__((0, 0), 10**6), "surface/triangles: indices outside"),
    # the links: HDF5's visits settle a sound tree, anything else is walked and named
    (lambda f: f.__setitem__("modes/alias", h5py.SoftLink("/modes/modal_mass")), "modes/alias: is a soft link"),
    (lambda f: f.__setitem__("extra", f["modes"]), "links back to an object met before; damaged"),
    (lambda f: f["modes"].__setitem__("loop", f["/"]), "links back to an object met before; damaged"),
])
def test_corruption_gives_one_format_error_naming_the_dataset(written, action, message):
    _, _, path = written
    corrupt(path, action)
    with pytest.raises(FormatError, match=re.escape(message)):
        read_body(path)


def test_truncated_or_missing_files(written, tmp_path):
    _, _, path = written
    cut = tmp_path / "cut.h5"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(FormatError, match="cut.h5"):
        read_body(cut)
    with pytest.raises(FormatError, match="no such file"):
        read_body(tmp_path / "nowhere.h5")


def test_an_interrupted_write_leaves_the_old_file(written, monkeypatch):
    body, mesh, path = written
    before = path.read_bytes()
    import formats.body_file as bf

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(bf, "_put", boom)
    with pytest.raises(KeyboardInterrupt):
        write_body(body, path, mesh.nodes)
    assert path.read_bytes() == before
    assert [p.name for p in path.parent.iterdir()] == ["body.h5"]


def test_paraview_export_reads_back_with_meshio(written, tmp_path):
    import meshio

    from wheelflex.cli import main

    _, _, path = written
    out = tmp_path / "modes.vtu"
    assert main(["export", str(path), "--to", "vtu", "-o", str(out)]) == 0
    body = read_body(path)
    mesh = meshio.read(out)
    assert mesh.points.shape == (body.surface_nodes.size, 3)
    modes = [k for k in mesh.point_data if k.startswith("mode_")]
    assert len(modes) == body.n_vectors - body.n_rigid
    first = sorted(modes)[0]
    shapes = np.asarray(body.surface_shapes, dtype=float).reshape(body.surface_nodes.size, 3, -1)
    assert np.allclose(mesh.point_data[first], shapes[:, :, body.n_rigid])
    assert first.startswith("mode_01_") and "Hz" in first
    assert main(["export", str(path), "--to", "vtu", "-o", str(tmp_path / "x.vtk")]) == 2


def test_full_field_round_trip_documentation_and_corruption(tmp_path):
    """--full-field: every vector and stress mode at every node, bit-identical after reading, every
    dataset documented, and cells that point outside the nodes refused."""
    import dataclasses

    from reduction.pipeline import FullField

    body, mesh = cylinder_body()
    rng = np.random.default_rng(5)
    m = body.eigenvalues.size
    full = FullField(shapes=rng.standard_normal((mesh.n_dofs, m)),
                     stress_modes=rng.standard_normal((mesh.n_nodes, 6, m)).astype(np.float32), cells=np.asarray(mesh.cells))
    path = tmp_path / "full.h5"
    write_body(dataclasses.replace(body, full_field=full), path, mesh.nodes)
    b = read_body(path)
    assert np.array_equal(b.full_field["shapes"], full.shapes)
    assert np.array_equal(b.full_field["stress_modes"], full.stress_modes)
    assert np.array_equal(b.full_field["cells"], full.cells) and np.array_equal(b.full_field["coordinates"], mesh.nodes)
    test_every_dataset_is_in_the_format_document((body, mesh, path))
    corrupt(path, lambda f: f["full_field/cells"].__setitem__((0, 0), mesh.n_nodes))
    with pytest.raises(FormatError, match=re.escape("full_field/cells: indices outside")):
        read_body(path)


def test_a_version_1_0_file_still_reads(written):
    """1.0 files have no second-order invariant: they read, and an export that needs it says so."""
    from formats.exudyn import export_exudyn
    from wheelflex.errors import InputError

    _, _, path = written
    corrupt(path, lambda f: (f.__delitem__("invariants/shape_shape"), f.attrs.__setitem__("version", "1.0.0")))
    b = read_body(path)
    assert b.version == "1.0.0" and "shape_shape" not in b.invariants and "ge" in b.invariants
    with pytest.raises(InputError, match="invariants/shape_shape"):
        export_exudyn(b, path.with_suffix(".hdf5"))
    assert not path.with_suffix(".hdf5").exists()
