"""Exudyn export: Exudyn loads our file, builds the body with AddObjectFFRFreducedOrder, and finds
our mass and free-free frequencies; and every floating-frame term we export equals the one
Exudyn's own ObjectFFRFreducedOrderInterface computes from the full mass matrix and full basis.

Exudyn (PyPI ``exudyn``) is a test extra; the import is not skipped when it is missing, so a
broken install fails here rather than passing quietly."""

import dataclasses
import functools

import numpy as np
import pytest
import scipy.sparse as sp

from conftest import assert_stored_invariants_match_full_field, reference_cylinder_model
from fe.materials import STEEL
from formats.body_file import read_body, write_body
from formats.exudyn import export_exudyn, export_exudyn_fem
from reduction.pipeline import ReductionOptions, reduce_model
from wheelflex.errors import InputError

pytestmark = pytest.mark.slow

import exudyn as exu  # noqa: E402  (a test extra: missing means a failed install, not a skip)
from exudyn.FEM import FEMinterface, ObjectFFRFreducedOrderInterface  # noqa: E402

from wheelflex.cli import main  # noqa: E402

TERMS = ("totalMass", "Mtt", "chiU", "chiUtilde", "inertiaLocal", "mPsiTildePsi", "mPsiTildePsiTilde",
         "mPhitTPsi", "mPhitTPsiTilde", "mXRefTildePsi", "mXRefTildePsiTilde", "massMatrixReduced",
         "stiffnessMatrixReduced")


@functools.cache
def reduced_cylinder():
    fem = reference_cylinder_model(0.06)
    options = ReductionOptions(method="irm", n_modes=8, interfaces=("top:end_top:rbe3", "bottom:end_bottom:rbe2"),
                               full_field=True)
    return fem, reduce_model(fem, STEEL, options)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """The cylinder body written with and without the full field."""
    fem, body = reduced_cylinder()
    folder = tmp_path_factory.mktemp("exudyn")
    write_body(body, folder / "full.h5", fem.mesh.nodes)
    write_body(dataclasses.replace(body, full_field=None), folder / "surface.h5", fem.mesh.nodes)
    return fem, folder / "full.h5", folder / "surface.h5"


@pytest.fixture(scope="module")
def cylinder(files):
    return files[0], read_body(files[1])


def load(path):
    cms = ObjectFFRFreducedOrderInterface()
    cms.LoadFromFile(str(path))
    return cms


@pytest.mark.parametrize("rotation, which", [("euler-parameters", "full"), ("rxyz", "full"),
                                             ("euler-parameters", "surface")])
def test_exudyn_finds_our_mass_and_free_free_frequencies(files, tmp_path, rotation, which):
    fem, full, surface = files
    body = read_body(full if which == "full" else surface)
    path = tmp_path / "cylinder.hdf5"
    counts = export_exudyn(body, path, rotation=rotation)
    n_nodes = fem.mesh.n_nodes if which == "full" else body.surface_nodes.size
    assert counts["nodes"] == n_nodes and counts["modes"] == body.n_vectors - body.n_rigid
    cms = load(path)
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    cms.AddObjectFFRFreducedOrder(mbs)
    mbs.Assemble()
    assert abs(mbs.GetObject(cms.oFFRFreducedOrder)["mass"] / body.mass - 1) < 1e-12
    eigenvalues, _ = mbs.ComputeODE2Eigenvalues()
    hz = np.sqrt(np.abs(np.sort(eigenvalues))) / (2 * np.pi)
    assert np.all(hz[:6] < 1e-3 * hz[6])  # the floating frame: six rigid-body motions
    assert np.allclose(hz[6:], body.frequencies_hz, rtol=1e-6, atol=0)


def test_every_exported_term_equals_exudyns_own_from_the_full_model(cylinder, tmp_path):
    """Exudyn's ObjectFFRFreducedOrderInterface(FEMinterface) computes the terms itself from the full
    consistent mass M_s (x) I3 and the basis at every node: an implementation we did not write."""
    fem, body = cylinder
    path = tmp_path / "cylinder.hdf5"
    export_exudyn(body, path)
    ours = load(path)
    full = FEMinterface()
    full.nodes = {"Position": np.array(fem.mesh.nodes)}
    full.massMatrix = sp.csr_matrix(sp.kron(fem.scalar_mass, np.eye(3)))
    full.stiffnessMatrix = sp.csr_matrix(fem.K)
    full.modeBasis = {"matrix": np.array(body.full_field["shapes"][:, body.n_rigid:]), "type": "NormalModes"}
    full.surface = [{"Name": "surface", "Trigs": np.array(body.surface_triangles)}]
    theirs = ObjectFFRFreducedOrderInterface(full)
    scale = {"mPhitTPsi": body.mass, "mPhitTPsiTilde": body.mass, "mXRefTildePsi": np.abs(body.inertia).max()}
    for key in TERMS:
        a, b = np.asarray(getattr(ours, key), float), np.asarray(getattr(theirs, key), float)
        assert a.shape == b.shape, key
        # Ct, Cr are zero for this basis (about 1e-10 kg m): compare them against the body's own scale
        tol = 1e-9 * scale.get(key, max(np.abs(b).max(), 1e-300))
        assert np.abs(a - b).max() <= tol, key
    assert np.allclose(np.asarray(ours.xRef).reshape(-1, 3), fem.mesh.nodes, rtol=0, atol=0)
    assert np.allclose(ours.modeBasis, full.modeBasis["matrix"], rtol=0, atol=0)
    stress = np.asarray(ours.postProcessingModes["matrix"])
    assert stress.shape == (fem.mesh.n_nodes, 6 * (body.n_vectors - body.n_rigid))


def test_stored_invariants_equal_those_from_the_full_mass_and_basis(cylinder):
    fem, body = cylinder
    assert_stored_invariants_match_full_field(body, fem.scalar_mass, fem.mesh.nodes)


def test_the_command_line_export_and_its_errors(files, tmp_path, capsys):
    _, _, surface = files
    out = tmp_path / "body.hdf5"
    assert main(["export", str(surface), "--to", "exudyn", "-o", str(out)]) == 0
    body = read_body(surface)
    cms = load(out)
    assert cms.nNodes == body.surface_nodes.size and cms.nModes == body.n_vectors - body.n_rigid
    assert np.asarray(cms.postProcessingModes).size == 0 or not cms.postProcessingModes  # no full field, no stresses
    bad = tmp_path / "body.npz"
    assert main(["export", str(surface), "--to", "exudyn", "-o", str(bad)]) == 2
    assert "hdf5" in capsys.readouterr().err and not bad.exists()
    with pytest.raises(InputError, match="rotation"):
        export_exudyn(body, tmp_path / "x.hdf5", rotation="quaternions")


def test_the_full_model_loads_in_exudyns_feminterface(files, tmp_path):
    """--full: FEMinterface().LoadFromFile gives Exudyn our nodes, elements, M, K and basis, and the
    reduced-order terms Exudyn derives from that file equal those of our reduced export."""
    fem, full_path, surface_path = files
    body = read_body(full_path)
    path = tmp_path / "cylinder_fem.hdf5"
    counts = export_exudyn_fem(body, path)
    assert counts == {"nodes": fem.mesh.n_nodes, "elements": fem.mesh.cells.shape[0], "modes": body.n_vectors - body.n_rigid}
    loaded = FEMinterface()
    loaded.LoadFromFile(str(path))
    assert np.array_equal(loaded.GetNodePositionsAsArray(), fem.mesh.nodes)
    assert np.array_equal(loaded.elements[0]["Tet10"], fem.mesh.cells)
    M = sp.kron(fem.scalar_mass, np.eye(3), format="csr")
    assert abs(loaded.GetMassMatrix() - M).max() == 0 and abs(loaded.GetStiffnessMatrix() - fem.K).max() == 0
    assert [s["Name"] for s in loaded.nodeSets] == [itf.name for itf in body.interfaces]
    derived = ObjectFFRFreducedOrderInterface(loaded)
    export_exudyn(body, tmp_path / "reduced.hdf5")
    ours = load(tmp_path / "reduced.hdf5")
    for key in ("inertiaLocal", "mPsiTildePsi", "mPsiTildePsiTilde", "mXRefTildePsiTilde", "stiffnessMatrixReduced"):
        a, b = np.asarray(getattr(ours, key), float), np.asarray(getattr(derived, key), float)
        assert np.abs(a - b).max() <= 1e-9 * np.abs(b).max(), key
    with pytest.raises(InputError, match="full-field"):
        export_exudyn_fem(read_body(surface_path), tmp_path / "no.hdf5")
    assert main(["export", str(surface_path), "--to", "exudyn", "--full", "-o", str(tmp_path / "x.hdf5")]) == 2
    assert not (tmp_path / "x.hdf5").exists()
