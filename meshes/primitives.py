"""Simple solids meshed with gmsh: the reference cylinder of ``../shared/reference`` and a tube.

Each function builds the solid with the OCC kernel, meshes it with tetrahedra of the requested
order (second-order nodes placed on the true curved surfaces) and returns a checked
:class:`fe.mesh.Mesh` with named groups.
"""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from typing import Iterator

from fe.mesh import Mesh, read_mesh
from wheelflex.errors import signals_deferred


@contextmanager
def gmsh_session(name: str, verbose: bool = False) -> Iterator[object]:
    """An initialised gmsh with one model, finalised afterwards (gmsh is a process-wide singleton)."""
    import gmsh

    import signal
    import threading

    # gmsh.initialize installs its own C handlers for SIGINT and SIGTERM, which end the process
    # on the spot and leave temporary outputs behind; wheelflex's handlers (wheelflex.cli) are
    # put back, so a stop unwinds once the current gmsh call returns
    main = threading.current_thread() is threading.main_thread()
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)} if main else {}
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    for s, handler in handlers.items():
        if handler is not None:
            signal.signal(s, handler)
    try:
        gmsh.option.setNumber("General.Terminal", 1 if verbose else 0)
        gmsh.option.setNumber("General.NumThreads", 1)
        # OCC's own unit is the millimetre: STEP and IGES files are read into metres (whatever
        # unit they declare) and written as millimetres with their unit said, so that a CAD file
        # from elsewhere and our --step export both carry true sizes
        gmsh.option.setString("Geometry.OCCTargetUnit", "M")
        gmsh.model.add(name)
        yield gmsh
    finally:
        gmsh.finalize()


def _mesh_and_read(gmsh, size: float, order: int, source: str) -> Mesh:
    gmsh.option.setNumber("Mesh.MeshSizeMax", size)
    gmsh.option.setNumber("Mesh.MeshSizeMin", 0.0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)  # ``size`` alone sets the mesh density
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 1)
    gmsh.option.setNumber("Mesh.ElementOrder", order)
    gmsh.option.setNumber("Mesh.SecondOrderLinear", 0)  # mid-edge nodes on the curved geometry
    gmsh.option.setNumber("Mesh.Algorithm3D", 1)
    with signals_deferred():
        gmsh.model.mesh.generate(3)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "mesh.msh")
        gmsh.write(path)
        mesh = read_mesh(path)
    return type(mesh)(**{**mesh.__dict__, "source": source})


def cylinder(length: float = 2.0, diameter: float = 0.2, size: float = 0.04, order: int = 2) -> Mesh:
    """Solid circular cylinder along z, from z = 0 to z = ``length`` (m).

    Groups: volume ``cylinder``; surfaces ``end_bottom`` (z = 0), ``end_top`` (z = length),
    ``mantle``.
    """
    with gmsh_session("cylinder") as gmsh:
        occ = gmsh.model.occ
        vol = occ.addCylinder(0, 0, 0, 0, 0, length, diameter / 2.0)
        occ.synchronize()
        gmsh.model.addPhysicalGroup(3, [vol], name="cylinder")
        faces = {"end_bottom": [], "end_top": [], "mantle": []}
        for dim, tag in gmsh.model.getBoundary([(3, vol)], oriented=False):
            z = gmsh.model.occ.getCenterOfMass(dim, tag)[2]
            key = "end_bottom" if abs(z) < 1e-9 else "end_top" if abs(z - length) < 1e-9 else "mantle"
            faces[key].append(tag)
        for name, tags in faces.items():
            gmsh.model.addPhysicalGroup(2, tags, name=name)
        return _mesh_and_read(gmsh, size, order, f"built-in cylinder L={length:g} m D={diameter:g} m h={size:g} m")


def tube(
    inner_radius: float, outer_radius: float, length: float, size: float, order: int = 2
) -> Mesh:
    """Thick-walled tube (a ring when short) along z from z = 0 to z = ``length`` (m).

    Groups: volume ``tube``; surfaces ``inner``, ``outer``, ``ends``.
    """
    with gmsh_session("tube") as gmsh:
        occ = gmsh.model.occ
        outer = occ.addCylinder(0, 0, 0, 0, 0, length, outer_radius)
        inner = occ.addCylinder(0, 0, 0, 0, 0, length, inner_radius)
        (vol_dimtag,), _ = occ.cut([(3, outer)], [(3, inner)])
        occ.synchronize()
        vol = vol_dimtag[1]
        gmsh.model.addPhysicalGroup(3, [vol], name="tube")
        faces = {"inner": [], "outer": [], "ends": []}
        for dim, tag in gmsh.model.getBoundary([(3, vol)], oriented=False):
            cx, cy, cz = occ.getCenterOfMass(dim, tag)
            if abs(cz) < 1e-9 or abs(cz - length) < 1e-9:
                faces["ends"].append(tag)
            else:
                mass = occ.getMass(dim, tag)
                r = mass / (2 * 3.141592653589793 * length)
                faces["inner" if abs(r - inner_radius) < abs(r - outer_radius) else "outer"].append(tag)
        for name, tags in faces.items():
            gmsh.model.addPhysicalGroup(2, tags, name=name)
        return _mesh_and_read(gmsh, size, order, f"built-in tube r={inner_radius:g}..{outer_radius:g} m")
