"""Writing meshes: VTU (ParaView) through meshio, and Abaqus/CalculiX input with element and node sets.

gmsh .msh files are written by gmsh itself while the model is open (it keeps the physical
groups exactly); this module covers the other formats from a :class:`fe.mesh.Mesh`. Every writer
goes through a temporary file that is renamed only when complete.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from fe.materials import Material
from fe.mesh import Mesh
from wheelflex.errors import InputError
from wheelflex.io import atomic_path

WRITABLE = (".msh", ".vtu", ".inp")


def check_output_path(path: str | os.PathLike[str], option: str = "-o") -> str:
    """The output format of ``path`` (its suffix), or an error naming the option."""
    suffix = Path(path).suffix.lower()
    if suffix not in WRITABLE:
        raise InputError(f"cannot write {suffix or 'a file without suffix'!r} (use {', '.join(WRITABLE)})", option, str(path))
    return suffix


def write_vtu(mesh: Mesh, path: str | os.PathLike[str]) -> None:
    """VTU with the element block as cell data and one 0/1 point field per node group."""
    import meshio

    cell_type = "tetra10" if mesh.cells.shape[1] == 10 else "tetra"
    point_data = {}
    for name, idx in mesh.node_groups.items():
        mask = np.zeros(mesh.n_nodes, dtype=np.int8)
        mask[idx] = 1
        point_data[f"group_{name}"] = mask
    out = meshio.Mesh(
        mesh.nodes, [(cell_type, mesh.cells)], point_data=point_data,
        cell_data={"block": [mesh.cell_blocks.astype(np.int32)]},
    )
    with atomic_path(path) as tmp:
        meshio.write(tmp, out, file_format="vtu")


def write_abaqus(mesh: Mesh, path: str | os.PathLike[str], materials: dict[str, Material] | None = None) -> None:
    """Abaqus/CalculiX input: nodes, C3D4/C3D10 elements in one ELSET per block, an NSET per node
    group, and (given materials) a *MATERIAL and *SOLID SECTION per block.

    Written here rather than by meshio, whose writer names quadratic tetrahedra C3D10MH, which
    CalculiX does not know. Node order is meshio's, which is Abaqus's for C3D10.
    """
    element = "C3D10" if mesh.cells.shape[1] == 10 else "C3D4"
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write(f"** wheelflex mesh from {mesh.source}\n*NODE, NSET=NALL\n")
        for i, (x, y, z) in enumerate(mesh.nodes, start=1):
            f.write(f"{i}, {x:.13g}, {y:.13g}, {z:.13g}\n")
        for b, name in enumerate(mesh.block_names):
            idx = np.flatnonzero(mesh.cell_blocks == b)
            f.write(f"*ELEMENT, TYPE={element}, ELSET={name}\n")
            for e in idx:
                nodes = mesh.cells[e] + 1
                # at most 16 entries per line in Abaqus input: element number and 10 nodes fit
                f.write(f"{e + 1}, " + ", ".join(str(n) for n in nodes) + "\n")
        for name, idx in mesh.node_groups.items():
            f.write(f"*NSET, NSET=N_{name}\n")
            ids = np.asarray(idx) + 1
            for start in range(0, len(ids), 16):
                f.write(", ".join(str(n) for n in ids[start:start + 16]) + "\n")
        for name in mesh.block_names if materials else ():
            m = materials[name]
            f.write(f"*MATERIAL, NAME=M_{name}\n*ELASTIC\n{m.E:.13g}, {m.nu:.13g}\n*DENSITY\n{m.rho:.13g}\n")
            f.write(f"*SOLID SECTION, ELSET={name}, MATERIAL=M_{name}\n")


def write_mesh(
    mesh: Mesh, path: str | os.PathLike[str], materials: dict[str, Material] | None = None, suffix: str | None = None
) -> None:
    """Write ``mesh`` as .vtu or .inp (by ``suffix``, else by the path's)."""
    suffix = suffix or check_output_path(path)
    if suffix == ".vtu":
        write_vtu(mesh, path)
    elif suffix == ".inp":
        write_abaqus(mesh, path, materials)
    else:
        raise InputError(".msh is written by the mesher itself (meshes.wheelset / meshes.cad)", "-o", str(path))
