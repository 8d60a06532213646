"""CAD import: the parametric wheelset written as STEP comes back through the CAD path with the
same mass and groups; STL surfaces are volume-meshed; bad CAD and bad maps are clear errors."""

import functools
import os

import numpy as np
import pytest

from meshes.cad import mesh_cad
from meshes.checks import check_mass
from meshes.primitives import gmsh_session
from meshes.spec import load_preset, with_mesh
from meshes.wheelset import build_wheelset, selector_map
from wheelflex.cli import main
from wheelflex.errors import InputError


@functools.cache
def round_trip(folder: str):
    # 8 elements per circle: 99 k nodes, the mass within 5e-4 of the exact one (12 per circle:
    # 218 k nodes, 2.5e-4, and 2.4 times the meshing time)
    spec = with_mesh(load_preset("freight"), size=0.1)
    step = os.path.join(folder, "freight.step")
    built = build_wheelset(spec, step_file=step)
    map_path = os.path.join(folder, "freight.map.toml")
    with open(map_path, "w") as f:
        f.write(selector_map(spec).replace("[mesh]", "[mesh]\nelements_per_circle = 8"))
    return built, mesh_cad(step, map_path)


@pytest.fixture(scope="module")
def trip(tmp_path_factory):
    return round_trip(str(tmp_path_factory.mktemp("cad")))


def test_step_round_trip_keeps_mass_and_groups(trip):
    built, cad = trip
    assert set(cad.mesh.node_groups) == set(built.mesh.node_groups)
    assert cad.mesh.block_names == built.mesh.block_names
    m_built = check_mass(built.mesh, built.materials).meshed.mass
    m_cad = check_mass(cad.mesh, cad.materials).meshed.mass
    assert m_cad == pytest.approx(m_built, rel=1e-3)
    assert m_cad == pytest.approx(built.exact.mass, rel=1e-3)
    assert len(cad.mesh.node_groups["tread_ring_left"]) == len(built.mesh.node_groups["tread_ring_left"])


def cylinder_step(folder, radius=0.1, length=0.5, suffix="step"):
    path = os.path.join(folder, f"cyl.{suffix}")
    # gmsh writes IGES numbers as they are, labelled millimetres (the STEP writer converts from
    # the session's metres): draw the IGES cylinder in millimetres, as a CAD system would write it
    scale = 1000.0 if suffix == "iges" else 1.0
    radius, length = radius * scale, length * scale
    with gmsh_session("cyl") as gmsh:
        gmsh.model.occ.addCylinder(0, -length / 2, 0, 0, length, 0, radius)
        gmsh.model.occ.synchronize()
        gmsh.write(path)
    return path


def write_map(folder, text):
    path = os.path.join(folder, "map.toml")
    with open(path, "w") as f:
        f.write(text)
    return path


BASE = """
[volumes.shaft]
point = [0.0, 0.0, 0.05]
[mesh]
size = 0.05
"""


@pytest.mark.parametrize("suffix", ["step", "brep", "iges"])
def test_cad_cylinder_with_selectors(tmp_path, suffix):
    step = cylinder_step(str(tmp_path), suffix=suffix)
    cmap = write_map(str(tmp_path), BASE + """
[surfaces.mantle]
cylinder = { radius = 0.1, y = [-0.25, 0.25] }
[surfaces.ends]
any = [{ plane = { y = 0.25 } }, { plane = { y = -0.25 } }]
""")
    result = mesh_cad(step, cmap)
    y = result.mesh.nodes[result.mesh.node_groups["ends"], 1]
    assert set(np.round(np.abs(y), 9)) == {0.25}
    mass = check_mass(result.mesh, result.materials).meshed.mass
    assert mass == pytest.approx(7850 * np.pi * 0.01 * 0.5, rel=1e-4)


def test_selector_that_matches_nothing(tmp_path):
    step = cylinder_step(str(tmp_path))
    cmap = write_map(str(tmp_path), BASE + "[surfaces.journal]\ncylinder = { radius = 0.065 }\n")
    with pytest.raises(InputError, match=r"map.toml: surfaces.journal: matches no face"):
        mesh_cad(step, cmap)


def test_two_groups_claiming_one_face(tmp_path):
    step = cylinder_step(str(tmp_path))
    cmap = write_map(str(tmp_path), BASE + "[surfaces.a]\nplane = { y = 0.25 }\n[surfaces.b]\nregion = { y = [0.2, 0.3], r = [0.0, 0.2] }\n")
    with pytest.raises(InputError, match=r"surfaces.b: claims a face that a already has"):
        mesh_cad(step, cmap)


def test_stl_tube_is_volume_meshed(tmp_path):
    import trimesh

    outer = trimesh.creation.cylinder(radius=0.1, height=0.4, sections=64)
    inner = trimesh.creation.cylinder(radius=0.05, height=0.5, sections=64)
    tube = outer.difference(inner) if trimesh.boolean.engines_available else None
    if tube is None:
        tube = outer  # no boolean engine: a solid cylinder still tests the path
    tube.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))  # axis z -> y
    stl = tmp_path / "part.stl"
    tube.export(stl)
    cmap = write_map(str(tmp_path), "[volumes.part]\npoint = [0.0, 0.0, 0.08]\n[mesh]\nsize = 0.015\norder = 1\n")
    result = mesh_cad(str(stl), cmap)
    mesh_volume = check_mass(result.mesh, result.materials).meshed.volume
    # remeshed with new, longer chords on the faceted surface: the chord deficit h^2 / (12 R^2)
    assert mesh_volume == pytest.approx(tube.volume, rel=4e-3)


def test_open_surface_is_refused(tmp_path):
    import trimesh

    pipe = trimesh.creation.cylinder(radius=0.1, height=0.4, sections=32)
    keep = np.abs(pipe.face_normals[:, 2]) < 0.5  # drop both end caps: two large holes
    pipe.update_faces(keep)
    stl = tmp_path / "open.stl"
    pipe.export(stl)
    cmap = write_map(str(tmp_path), "[mesh]\nsize = 0.05\n")
    with pytest.raises(InputError, match="does not close into a volume"):
        mesh_cad(str(stl), cmap)


def test_cli_missing_cad_file(tmp_path, capsys):
    out = tmp_path / "w.msh"
    code = main(["mesh", "--cad", str(tmp_path / "none.step"), "--map", str(tmp_path / "m.toml"), "-o", str(out)])
    assert code == 2
    assert "none.step: no such file" in capsys.readouterr().err
    assert not out.exists()


def test_cli_broken_step_file(tmp_path, capsys):
    bad = tmp_path / "broken.step"
    bad.write_text("ISO-10303-21;\nthis is not a STEP body\n")
    cmap = write_map(str(tmp_path), BASE)
    code = main(["mesh", "--cad", str(bad), "--map", cmap, "-o", str(tmp_path / "w.msh")])
    err = capsys.readouterr().err
    assert code == 2 and "broken.step:" in err and err.count("\n") == 1
    assert not (tmp_path / "w.msh").exists()
