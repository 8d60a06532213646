"""``wheelflex mesh`` and ``wheelflex modes --preset``: files, summary JSON, wheelset frequencies."""

import re
import json

import meshio
import numpy as np
import pytest

from wheelflex.cli import main


def test_mesh_writes_msh_with_groups_and_summary_json(tmp_path, capsys):
    out, summary = tmp_path / "freight.msh", tmp_path / "freight.json"
    code = main(["mesh", "--preset", "freight", "--size", "0.1", "-o", str(out), "--json", str(summary), "-q"])
    assert code == 0
    s = json.loads(summary.read_text())
    for key in ("n_nodes", "n_elements", "mass_kg", "inertia_kgm2", "groups"):
        assert key in s
    assert np.array(s["inertia_kgm2"]).shape == (3, 3)
    assert {"axle", "wheel_left", "wheel_right", "journal_left", "tread_ring_right"} <= set(s["groups"])
    assert 1050 < s["mass_kg"] < 1200
    raw = meshio.read(out)
    assert "tetra10" in raw.cells_dict
    assert "axle" in raw.field_data and "tread_left" in raw.field_data
    printed = capsys.readouterr().out
    assert "against exact" in printed and "against trimesh" in printed


def test_mesh_to_calculix_input_with_sets(tmp_path):
    out = tmp_path / "freight.inp"
    assert main(["mesh", "--preset", "freight", "--size", "0.1", "-o", str(out), "-q"]) == 0
    text = out.read_text()
    assert "*ELEMENT, TYPE=C3D10, ELSET=wheel_left" in text
    assert "*NSET, NSET=N_journal_left" in text
    assert "*SOLID SECTION, ELSET=axle, MATERIAL=M_axle" in text


def test_unwritable_format_is_refused_before_meshing(tmp_path, capsys):
    assert main(["mesh", "--preset", "freight", "-o", str(tmp_path / "w.stl")]) == 2
    assert "-o:" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_standard_preset_modes_are_those_of_a_real_wheelset(tmp_path, capsys):
    out = tmp_path / "modes.json"
    code = main(["modes", "--preset", "standard", "--size", "0.1", "-n", "10", "--json", str(out), "-q"])
    assert code == 0
    f = np.array(json.loads(out.read_text())["frequencies_hz"])
    assert len(f) == 10
    paired = np.isclose(f[:, None], f[None, :], rtol=5e-3).sum(axis=1) == 2  # bending modes come in pairs (split by the mesh)
    torsion = f[~paired][0]
    bending = f[paired][0]
    assert 50 <= torsion <= 90, f
    assert 70 <= bending <= 110, f
    printed = capsys.readouterr().out
    assert printed.count("\n") > 10


def test_linear_mesh_too_coarse_for_the_mass_check_is_refused(tmp_path, capsys):
    out = tmp_path / "f.msh"
    assert main(["mesh", "--preset", "freight", "--size", "0.1", "--order", "1", "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    # one density throughout: the mass and volume errors are the same number, either may be named
    assert re.search(r"--preset freight: mesh\.size: the mesh's (mass|volume) differs from the exact value", err), err
    assert list(tmp_path.iterdir()) == []
