"""CAD import: STEP, IGES or BREP through gmsh (OCC), STL or OBJ through trimesh, named by a map.

The map (TOML) says which volumes are which parts and with what material, and which faces and
curves form the interface groups, by geometric selectors (:mod:`meshes.selectors`) or by the
names in the CAD file::

    [materials]
    EA4T = { E = 206e9, nu = 0.3, rho = 7850.0 }
    [volumes.axle]
    point = [0.0, 0.0, 0.08]
    material = "EA4T"
    [surfaces.journal_left]
    cylinder = { radius = 0.065, y = [0.905, 1.095] }
    [curves.tread_ring_left]
    circle = { radius = 0.46, y = 0.75 }
    nodes = 120
    [mesh]
    size = 0.04
    order = 2
    elements_per_circle = 16   # curvature-based sizing (CAD carries no sizing intent)

Surface groups only take faces on the outside of the body (a face between two parts is an
interface, not a connection point); a face claimed by two groups, or a group that matches no face,
is an error.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fe.materials import STEEL, Material
from fe.mesh import Mesh, check_extent
from fe.progress import step
from wheelflex.errors import InputError

from .gmsh_model import QualityReport, bounding_volumes, entity_points, mesh_volumes, quiet_stdout, read_back
from .primitives import gmsh_session
from .selectors import circle_selector, is_circle, matches, surface_selectors
from .spec import TableReader, read_materials, read_toml

CAD_SUFFIXES = (".step", ".stp", ".iges", ".igs", ".brep")
SURFACE_SUFFIXES = (".stl", ".obj")
#: CAD carries no sizing intent: curved faces get at least this many elements per full turn, so
#: that a bore or a fillet is not spanned by two or three elements
CURVATURE_ELEMENTS = 16


@dataclass(frozen=True)
class CadMesh:
    """A meshed CAD wheelset: mesh, material per volume block, quality report."""

    mesh: Mesh
    materials: dict[str, Material]
    quality: QualityReport


@dataclass(frozen=True)
class CadMap:
    volumes: dict[str, tuple[str, object, str]]  # name -> (kind, selector, material)
    surfaces: dict[str, list[tuple[str, object]]]
    curves: dict[str, tuple[tuple[float, float, float], int]]
    materials: dict[str, Material]
    size: float
    order: int
    min_quality: float
    elements_per_circle: int
    source: str


def load_map(path: str | os.PathLike[str]) -> CadMap:
    """Read and check a selector map."""
    source = str(path)
    data = read_toml(path)
    unknown = sorted(set(data) - {"materials", "volumes", "surfaces", "curves", "mesh"})
    if unknown:
        raise InputError("unknown table (materials, volumes, surfaces, curves, mesh)", source, unknown[0])
    materials = read_materials(TableReader(data, source).sub("materials", {}))
    volumes = {}
    for name, v in data.get("volumes", {}).items():
        where = f"volumes.{name}"
        material = v.get("material")
        if material is not None and material not in materials:
            raise InputError(f"no material {material!r} in [materials]", source, f"{where}.material")
        if "point" in v:
            p = v["point"]
            if not (isinstance(p, list) and len(p) == 3):
                raise InputError("must be [x, y, z]", source, f"{where}.point")
            volumes[name] = ("point", np.array(p, dtype=float), material)
        elif "name" in v:
            volumes[name] = ("name", str(v["name"]), material)
        else:
            raise InputError("needs point = [x, y, z] or name = \"...\"", source, where)
    surfaces = {name: surface_selectors(t, f"surfaces.{name}", source) for name, t in data.get("surfaces", {}).items()}
    curves = {}
    for name, t in data.get("curves", {}).items():
        nodes = t.get("nodes", 0)
        if not isinstance(nodes, int) or nodes < 0:
            raise InputError("must be a whole number", source, f"curves.{name}.nodes")
        curves[name] = (circle_selector(t, f"curves.{name}", source), nodes)
    mesh = data.get("mesh", {})
    size = mesh.get("size", 0.04)
    order = mesh.get("order", 2)
    if isinstance(size, bool) or not isinstance(size, (int, float)) or size <= 0:
        raise InputError(f"must be a positive number, got {size!r}", source, "mesh.size")
    if order not in (1, 2):
        raise InputError(f"must be 1 or 2, got {order!r}", source, "mesh.order")
    per_circle = mesh.get("elements_per_circle", CURVATURE_ELEMENTS)
    if not isinstance(per_circle, int) or isinstance(per_circle, bool) or per_circle < 0:
        raise InputError(f"must be a whole number, got {per_circle!r}", source, "mesh.elements_per_circle")
    return CadMap(volumes, surfaces, curves, materials, float(size), int(order),
                  float(mesh.get("min_quality", 0.01)), per_circle, source)


def mesh_cad(
    cad: str | os.PathLike[str],
    map_path: str | os.PathLike[str],
    size: float | None = None,
    order: int | None = None,
    progress: bool = False,
    msh_file: str | None = None,
) -> CadMesh:
    """Import, heal, name and mesh a CAD wheelset.

    Parameters
    ----------
    cad
        STEP/IGES/BREP (solids, or shells that close) or STL/OBJ (a closed triangulated surface).
    map_path
        The selector map naming volumes, faces and curves (see the module docstring).
    size, order
        Override the map's mesh size (m) and element order.
    msh_file
        Also write the mesh as .msh 4.1 with its groups here.
    """
    source = str(cad)
    if not os.path.isfile(cad):
        raise InputError("no such file", source)
    cmap = load_map(map_path)
    size = size or cmap.size
    order = order or cmap.order
    suffix = Path(cad).suffix.lower()
    if suffix not in CAD_SUFFIXES + SURFACE_SUFFIXES:
        raise InputError(f"unknown CAD format {suffix!r} ({', '.join(CAD_SUFFIXES + SURFACE_SUFFIXES)})", source)
    with gmsh_session("cad", verbose=progress) as gmsh:
        with step(f"importing {cad}", progress):
            if suffix in CAD_SUFFIXES:
                _import_occ(gmsh, source)
            else:
                _import_surface(gmsh, source)
        # before meshing: a wheelset in millimetres read as metres would be meshed 1e9 times over
        box = np.reshape(gmsh.model.getBoundingBox(-1, -1), (2, 3))
        check_extent(box, source, "geometry")
        names = _name_volumes(gmsh, cmap)
        for name, tag in names.items():
            gmsh.model.addPhysicalGroup(3, [tag], name=name)
        for name, tag, nodes in _find_curves(gmsh, cmap):
            if nodes:
                gmsh.model.mesh.setTransfiniteCurve(tag, nodes + 1)
            gmsh.model.addPhysicalGroup(1, [tag], name=name)

        def name_faces() -> None:
            for name, tags in _find_surfaces(gmsh, cmap).items():
                gmsh.model.addPhysicalGroup(2, sorted(tags), name=name)

        quality = mesh_volumes(gmsh, size, order, {t: n for n, t in names.items()}, cmap.min_quality, cmap.source,
                               "mesh.min_quality", progress=progress, after_curves=name_faces,
                               elements_per_circle=cmap.elements_per_circle)
        mesh = read_back(gmsh, f"{source} (mesh h={size:g} m)")
        if msh_file is not None:
            gmsh.write(msh_file)
    materials = {name: cmap.materials[cmap.volumes[name][2]] if name in cmap.volumes and cmap.volumes[name][2] else STEEL
                 for name in mesh.block_names}
    return CadMesh(mesh, materials, quality)


def _import_occ(gmsh, source: str) -> None:
    occ = gmsh.model.occ
    try:
        with quiet_stdout():
            entities = occ.importShapes(source)
    except Exception as exc:  # gmsh raises a bare Exception with its log message
        raise InputError(f"cannot read the CAD file ({str(exc).splitlines()[0] if str(exc) else 'unreadable'})", source) from None
    if not entities:
        raise InputError("the CAD file holds no shapes", source)
    occ.synchronize()
    if not gmsh.model.getEntities(3):
        # faces or shells only: sew them and try to make solids (healing solids that are already
        # valid is left out: it can drop them)
        occ.healShapes(entities, sewFaces=True, makeSolids=True)
        occ.synchronize()
    if not gmsh.model.getEntities(3) and gmsh.model.getEntities(2):
        # IGES carries faces, not solids: sew them into one closed shell and fill it
        try:
            shell = occ.addSurfaceLoop([t for _, t in gmsh.model.getEntities(2)], sewing=True)
            occ.addVolume([shell])
            occ.synchronize()
        except Exception:
            pass  # reported below: the faces do not close
    volumes = gmsh.model.getEntities(3)
    if not volumes:
        raise InputError("the shapes do not close into a volume (no solid after healing)", source)
    if len(volumes) > 1:  # parts that touch must share their faces for a conforming mesh
        occ.fragment(volumes[:1], volumes[1:])
        occ.synchronize()


def _import_surface(gmsh, source: str) -> None:
    import trimesh

    try:
        surface = trimesh.load(source, force="mesh")
    except Exception as exc:
        raise InputError(f"cannot read the surface ({exc})", source) from None
    if len(surface.faces) == 0:
        raise InputError("the surface has no triangles", source)
    if not surface.is_watertight:
        # safe repairs only: merge duplicate vertices, drop degenerate faces, fill small holes
        surface.merge_vertices()
        surface.update_faces(surface.nondegenerate_faces())
        trimesh.repair.fill_holes(surface)
    if not surface.is_watertight:
        raise InputError("the surface does not close into a volume (not watertight after repair)", source)
    trimesh.repair.fix_normals(surface)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "surface.stl")
        surface.export(path)
        gmsh.merge(path)
    # split the triangulation into faces at sharp edges and give them a geometry to remesh on
    gmsh.model.mesh.classifySurfaces(np.radians(30.0), True, True, np.pi)
    gmsh.model.mesh.createGeometry()
    loop = gmsh.model.geo.addSurfaceLoop([t for _, t in gmsh.model.getEntities(2)])
    gmsh.model.geo.addVolume([loop])
    gmsh.model.geo.synchronize()


def _name_volumes(gmsh, cmap: CadMap) -> dict[str, int]:
    volumes = [t for _, t in gmsh.model.getEntities(3)]
    named: dict[str, int] = {}
    for name, (kind, arg, _) in cmap.volumes.items():
        if kind == "point":
            hits = [v for v in volumes if gmsh.model.isInside(3, v, list(arg))]
            if not hits and len(volumes) == 1:
                # a volume built on a triangulated surface cannot answer isInside: its box will do
                box = np.reshape(gmsh.model.getBoundingBox(3, volumes[0]), (2, 3))
                hits = volumes if np.all((arg >= box[0]) & (arg <= box[1])) else []
        else:
            hits = [v for v in volumes if arg.lower() in gmsh.model.getEntityName(3, v).lower()]
        if len(hits) != 1:
            raise InputError(f"selects {len(hits)} volumes, not one", cmap.source, f"volumes.{name}")
        if hits[0] in named.values():
            other = next(n for n, t in named.items() if t == hits[0])
            raise InputError(f"selects the same volume as {other}", cmap.source, f"volumes.{name}")
        named[name] = hits[0]
    for k, v in enumerate(v for v in volumes if v not in named.values()):
        named[f"volume_{k + 1}"] = v
    return named


def _find_surfaces(gmsh, cmap: CadMap) -> dict[str, set[int]]:
    outer = [t for _, t in gmsh.model.getEntities(2) if len(bounding_volumes(gmsh, t)) == 1]
    points = {t: entity_points(gmsh, 2, t) for t in outer}
    owner: dict[int, str] = {}
    groups = {}
    for name, selectors in cmap.surfaces.items():
        hits = {t for t in outer for kind, arg in selectors
                if matches(kind, arg, points[t], gmsh.model.getEntityName(2, t))}
        if not hits:
            raise InputError("matches no face on the outside of the body", cmap.source, f"surfaces.{name}")
        for t in hits:
            if t in owner:
                raise InputError(f"claims a face that {owner[t]} already has", cmap.source, f"surfaces.{name}")
            owner[t] = name
        groups[name] = hits
    return groups


def _find_curves(gmsh, cmap: CadMap) -> list[tuple[str, int, int]]:
    found = []
    for name, ((radius, y, tol), nodes) in cmap.curves.items():
        hits = [t for _, t in gmsh.model.getEntities(1) if is_circle(gmsh.model.getBoundingBox(1, t), radius, y, tol)]
        if len(hits) != 1:
            raise InputError(f"matches {len(hits)} circles, not one", cmap.source, f"curves.{name}")
        found.append((name, hits[0], nodes))
    return found
