"""Is the mesh the body it claims to be? Mass properties three ways.

1. The meshed volume, integrated over the elements (:func:`fe.mass_properties.mass_properties`).
2. The exact solids of revolution, integrated from the part outlines (parametric path only).
3. trimesh's mass properties of each part's closed boundary surface (an independent code working
   on surface triangles only).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fe.mass_properties import MassProperties, mass_properties
from fe.materials import Material
from fe.mesh import Mesh

#: the corner triangles of a tetrahedron, each ordered to face outwards for a positive tet
_TET_FACES = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
#: Tet10 mid-edge node of each corner pair (meshio order: edges 01, 12, 20, 03, 13, 23)
_MID = {frozenset(e): 4 + k for k, e in enumerate([(0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)])}
#: each Tet10 face as four flat triangles through its mid-edge nodes (same orientation), which
#: follows the curved face far closer than the corner triangle alone
_TET10_SUBFACES = np.array([
    sub
    for i, j, k in _TET_FACES
    for sub in (
        [i, _MID[frozenset((i, j))], _MID[frozenset((k, i))]],
        [_MID[frozenset((i, j))], j, _MID[frozenset((j, k))]],
        [_MID[frozenset((k, i))], _MID[frozenset((j, k))], k],
        [_MID[frozenset((i, j))], _MID[frozenset((j, k))], _MID[frozenset((k, i))]],
    )
]).reshape(4, 4, 3)


def part_surfaces(mesh: Mesh) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Closed, outward-oriented boundary triangles of each volume block (for Tet10, four flat
    triangles per curved face, through its mid-edge nodes).

    Returns block name -> (vertices (k, 3), faces (f, 3)).
    """
    out = {}
    quadratic = mesh.cells.shape[1] == 10
    for b, name in enumerate(mesh.block_names):
        cells = mesh.cells[mesh.cell_blocks == b]
        faces = cells[:, :4][:, _TET_FACES].reshape(-1, 3)
        key = np.sort(faces, axis=1)
        _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        on_boundary = (counts[inverse.ravel()] == 1).reshape(-1, 4)  # (cell, face)
        if quadratic:
            cell_idx, face_idx = np.nonzero(on_boundary)
            boundary = np.take_along_axis(
                cells[cell_idx][:, None, :], _TET10_SUBFACES[face_idx].reshape(len(face_idx), -1)[:, None, :], axis=2
            ).reshape(-1, 3)
        else:
            boundary = faces[on_boundary.ravel()]
        used, local = np.unique(boundary, return_inverse=True)
        out[name] = (mesh.nodes[used], local.reshape(-1, 3))
    return out


def trimesh_properties(mesh: Mesh, materials: dict[str, Material]) -> MassProperties:
    """Mass properties of the body from trimesh, part by part (each part's own density)."""
    import trimesh

    mass, first, second_about_origin, volume = 0.0, np.zeros(3), np.zeros((3, 3)), 0.0
    for name, (vertices, faces) in part_surfaces(mesh).items():
        surface = trimesh.Trimesh(vertices, faces, process=False)
        rho = materials[name].rho
        surface.density = rho
        m = surface.mass
        com = np.asarray(surface.center_mass)
        inertia_com = np.asarray(surface.moment_inertia)  # about the centre of mass, kg m^2
        d = com
        second_about_origin += inertia_com + m * (d @ d * np.eye(3) - np.outer(d, d))
        mass += m
        first += m * com
        volume += surface.volume
    com = first / mass
    inertia = second_about_origin - mass * (com @ com * np.eye(3) - np.outer(com, com))
    return MassProperties(float(mass), com, inertia, float(volume))


@dataclass(frozen=True)
class MassCheck:
    """Mass properties by each method and their largest relative differences against the mesh."""

    meshed: MassProperties
    references: dict[str, MassProperties]
    deviations: dict[str, dict[str, float]]

    def worst(self) -> float:
        return max(max(d.values()) for d in self.deviations.values())

    def to_json(self) -> dict:
        def props(p: MassProperties) -> dict:
            return {"mass_kg": p.mass, "volume_m3": p.volume, "centre_of_mass_m": p.centre_of_mass.tolist(),
                    "inertia_kgm2": p.inertia.tolist()}

        return {"mesh": props(self.meshed), **{k: props(v) for k, v in self.references.items()},
                "relative_deviation": self.deviations}


def compare(meshed: MassProperties, reference: MassProperties, length: float) -> dict[str, float]:
    """Relative differences: mass, volume, centre of mass (against ``length``, m) and inertia
    (largest entry difference against the largest principal moment)."""
    scale = float(np.abs(reference.inertia).max())
    return {
        "mass": abs(meshed.mass - reference.mass) / reference.mass,
        "volume": abs(meshed.volume - reference.volume) / reference.volume,
        "centre_of_mass": float(np.linalg.norm(meshed.centre_of_mass - reference.centre_of_mass)) / length,
        "inertia": float(np.abs(meshed.inertia - reference.inertia).max()) / scale,
    }


def check_mass(mesh: Mesh, materials: dict[str, Material], exact: MassProperties | None = None) -> MassCheck:
    """Mesh mass properties against trimesh's and (when given) the exact ones."""
    meshed = mass_properties(mesh, materials)
    refs = {"trimesh": trimesh_properties(mesh, materials)}
    if exact is not None:
        refs["exact"] = exact
    length = float(np.ptp(mesh.nodes, axis=0).max())
    return MassCheck(meshed, refs, {k: compare(meshed, v, length) for k, v in refs.items()})
