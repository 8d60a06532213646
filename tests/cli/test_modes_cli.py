"""``wheelflex modes``: output, JSON, and one-line errors with nothing written for bad input."""

import json
import os
import subprocess
import sys

import meshio
import numpy as np
import pytest

from conftest import reference_cylinder
from wheelflex.cli import main


def good_tets():
    """Two Tet4 elements sharing a face, positively oriented."""
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=float)
    cells = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])
    cells[1] = cells[1][[0, 2, 1, 3]] if np.linalg.det(points[cells[1][1:]] - points[cells[1][0]]) < 0 else cells[1]
    return points, cells


def run_cli(args, capsys):
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_builtin_default_prints_a_table_and_writes_json(tmp_path, capsys):
    target = tmp_path / "modes.json"
    code, out, _ = run_cli(["modes", "-n", "6", "--size", "0.06", "--json", str(target), "-q"], capsys)
    assert code == 0
    assert "mode" in out and "frequency Hz" in out
    data = json.loads(target.read_text())
    assert set(data) == {"frequencies_hz", "n_rigid", "mass_kg", "n_dofs"}
    assert data["n_rigid"] == 6 and len(data["frequencies_hz"]) == 6
    assert abs(data["frequencies_hz"][0] / 224.46 - 1) < 0.01
    assert abs(data["mass_kg"] / (7850 * np.pi * 0.01 * 2) - 1) < 1e-3


def test_mesh_file_with_fixed_group_and_order_elevation(tmp_path, capsys):
    mesh = reference_cylinder(0.06, order=1)
    path = tmp_path / "cyl.msh"
    cells = [("tetra", mesh.cells)]
    # surface group for --fix: the bottom end as triangles tagged with a named physical group
    bottom = mesh.group_nodes("end_bottom")
    tri = mesh.facet_groups["end_bottom"]
    meshio.write(
        path,
        meshio.Mesh(
            mesh.nodes,
            cells + [("triangle", tri)],
            cell_data={"gmsh:physical": [np.ones(len(mesh.cells), int), np.full(len(tri), 2)],
                       "gmsh:geometrical": [np.ones(len(mesh.cells), int), np.full(len(tri), 2)]},
            field_data={"bar": np.array([1, 3]), "base": np.array([2, 2])},
        ),
        file_format="gmsh22",
        binary=False,
    )
    target = tmp_path / "m.json"
    code, out, _ = run_cli(["modes", str(path), "--order", "2", "--fix", "base", "-n", "3", "--json", str(target), "-q"], capsys)
    assert code == 0, out
    data = json.loads(target.read_text())
    assert data["n_rigid"] == 0
    # cantilever L = 2 m, D = 0.2 m: Euler-Bernoulli 1.875^2/(2 pi L^2) sqrt(EI/rho A) = 36.2 Hz; shear
    # and this coarse faceted section (h = 0.06 m on r = 0.1 m) take a few per cent off
    assert 34.0 < data["frequencies_hz"][0] < 36.2
    assert bottom.size > 0


def write_vtu(path, points, cells, cell_type="tetra"):
    meshio.write(path, meshio.Mesh(points, [(cell_type, cells)]))
    return str(path)


def bad_inputs(tmp_path):
    pts, cells = good_tets()
    cases = {}
    cases["missing file"] = (["modes", str(tmp_path / "nope.msh")], "nope.msh: file not found")
    garbage = tmp_path / "garbage.msh"
    garbage.write_text("$MeshFormat\nthis is not a mesh\n")
    cases["unreadable"] = (["modes", str(garbage)], "garbage.msh: cannot read mesh")
    surface = write_vtu(tmp_path / "surface.vtu", pts, np.array([[0, 1, 2], [0, 1, 3]]), "triangle")
    cases["no volume"] = (["modes", surface], "surface.vtu: cells: no volume elements")
    mixed = tmp_path / "mixed.vtu"
    tet10 = np.arange(10)[None, :]
    p10 = np.vstack([pts, np.random.default_rng(0).random((5, 3))])
    meshio.write(mixed, meshio.Mesh(p10, [("tetra", cells), ("tetra10", tet10)]))
    cases["mixed"] = (["modes", str(mixed)], "mixed.vtu: cells: mixed cell types")
    hexa = write_vtu(tmp_path / "hex.vtu", np.vstack([pts, pts[:3] + 5]), np.arange(8)[None, :], "hexahedron")
    cases["unknown type"] = (["modes", hexa], "hex.vtu: cells: unsupported volume cell type 'hexahedron'")
    nan_pts = pts.copy()
    nan_pts[2, 1] = np.nan
    cases["nan"] = (["modes", write_vtu(tmp_path / "nan.vtu", nan_pts, cells)], "nan.vtu: points: non-finite coordinates")
    inverted = cells.copy()
    inverted[1] = inverted[1][[1, 0, 2, 3]]
    cases["inverted"] = (["modes", write_vtu(tmp_path / "inv.vtu", pts, inverted)], "inv.vtu: cells: inverted element 2 (nodes")
    flat = pts.copy()
    flat[4] = (flat[1] + flat[2] + flat[3]) / 3  # second element has zero volume
    cases["degenerate"] = (["modes", write_vtu(tmp_path / "flat.vtu", flat, cells)], "flat.vtu: cells: degenerate (zero volume) element 2")
    good = write_vtu(tmp_path / "good.vtu", pts, cells)
    cases["negative E"] = (["modes", good, "--material=-1,0.3,7850"], "--material: E: Young's modulus must be positive")
    cases["nu"] = (["modes", good, "--material", "210e9,0.5,7850"], "--material: nu: Poisson's ratio must lie in (-1, 0.5)")
    cases["bad material"] = (["modes", good, "--material", "steel"], "--material: expected E,NU,RHO")
    cases["unknown group"] = (["modes", good, "--fix", "axle"], "good.vtu: axle: no group named 'axle'")
    cases["bad components"] = (["modes", good, "--fix", "volume:xq"], "--fix: volume:xq: components must be letters from xyz")
    two = np.vstack([pts, pts + 10.0])
    cases["disconnected"] = (
        ["modes", write_vtu(tmp_path / "two.vtu", two, np.vstack([cells, cells + 5])), "--order", "2", "-n", "3"],
        "free-free solve found at least 9 rigid-body modes instead of 6",
    )
    return cases


CASES = ["missing file", "unreadable", "no volume", "mixed", "unknown type", "nan", "inverted", "degenerate",
         "negative E", "nu", "bad material", "unknown group", "bad components", "disconnected"]


@pytest.mark.parametrize("case", CASES)
def test_bad_input_gives_one_line_and_writes_nothing(case, tmp_path, capsys):
    args, expected = bad_inputs(tmp_path)[case]
    target = tmp_path / "out.json"
    before = set(os.listdir(tmp_path))
    code, out, err = run_cli(args + ["--json", str(target), "-q"], capsys)
    assert code == 2
    lines = [l for l in err.splitlines() if l.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("wheelflex: error: ")
    assert expected in lines[0], lines[0]
    assert set(os.listdir(tmp_path)) == before  # no output, no temporary file left behind


def test_existing_output_survives_a_failed_run(tmp_path, capsys):
    target = tmp_path / "out.json"
    target.write_text("earlier result\n")
    code, _, _ = run_cli(["modes", str(tmp_path / "missing.msh"), "--json", str(target)], capsys)
    assert code == 2 and target.read_text() == "earlier result\n"


def test_console_script_exit_status(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "wheelflex.cli", "modes", str(tmp_path / "none.vtu")],
        capture_output=True, text=True,
    )
    assert result.returncode == 2
    assert result.stderr.strip() == f"wheelflex: error: {tmp_path / 'none.vtu'}: file not found"
