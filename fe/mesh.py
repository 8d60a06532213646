"""The volume mesh the FE core works on, read from any meshio format and checked on the way in.

A :class:`Mesh` holds one element type (Tet4 or Tet10) in meshio node order, the volume blocks
(one per gmsh physical volume, Abaqus element set or cell-entity id) that materials are assigned
to, and named node groups (every physical group, node set or element set of the file) that
boundary conditions and interfaces refer to. Points of the file that no volume element uses
(gmsh geometry points, say) are dropped; ``node_ids`` maps back to the file's point numbers.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np

from wheelflex.errors import InputError

from .elements import Tet10, TetElement, element_for

#: meshio cell types that are volume elements; only the tetrahedra are supported
_VOLUME_TYPES = {
    "tetra", "tetra10", "hexahedron", "hexahedron20", "hexahedron24", "hexahedron27", "wedge",
    "wedge12", "wedge15", "pyramid", "pyramid13", "pyramid14", "polyhedron",
}
_FACET_TYPES = {"triangle": 3, "triangle6": 6}
#: cell-data keys that number the blocks in the formats meshio reads
_TAG_KEYS = ("gmsh:physical", "CellEntityIds", "medit:ref", "cell_tags")


@dataclass(frozen=True, eq=False)
class Mesh:
    """A tetrahedral volume mesh with named blocks and node groups.

    Attributes
    ----------
    nodes : ndarray, shape (N, 3)
        Node coordinates, m.
    cells : ndarray, shape (E, n)
        Node indices of each element, meshio order, n = 4 (Tet4) or 10 (Tet10).
    element : type[TetElement]
        The element class (:class:`fe.elements.Tet4` or :class:`fe.elements.Tet10`).
    cell_blocks : ndarray, shape (E,)
        Index into ``block_names`` of each element's volume block.
    block_names : tuple of str
        Names of the volume blocks (materials are assigned per block).
    node_groups : mapping str -> ndarray
        Sorted node indices of each named group (surfaces, volumes, node sets).
    facet_groups : mapping str -> ndarray
        Triangles (F, 3) or (F, 6) of each named surface group, for surface loads and interfaces.
    node_ids : ndarray, shape (N,)
        Point number in the source file of each node (0-based).
    source : str
        Where the mesh came from, used in error messages.
    """

    nodes: np.ndarray
    cells: np.ndarray
    element: type[TetElement]
    cell_blocks: np.ndarray
    block_names: tuple[str, ...]
    node_groups: Mapping[str, np.ndarray] = field(default_factory=dict)
    facet_groups: Mapping[str, np.ndarray] = field(default_factory=dict)
    node_ids: np.ndarray | None = None
    source: str = "<mesh>"

    @property
    def n_nodes(self) -> int:
        return int(self.nodes.shape[0])

    @property
    def n_elements(self) -> int:
        return int(self.cells.shape[0])

    @property
    def n_dofs(self) -> int:
        return 3 * self.n_nodes

    def group_nodes(self, name: str) -> np.ndarray:
        """Node indices of a named group; :class:`InputError` naming the mesh if it is unknown or empty."""
        if name not in self.node_groups:
            known = ", ".join(sorted(self.node_groups)) or "none"
            raise InputError(f"no group named {name!r} (groups: {known})", self.source, name)
        nodes = self.node_groups[name]
        if nodes.size == 0:
            raise InputError("group has no nodes", self.source, name)
        return nodes


def from_arrays(
    nodes: np.ndarray,
    cells: np.ndarray,
    cell_type: str | None = None,
    cell_blocks: np.ndarray | None = None,
    block_names: tuple[str, ...] = ("volume",),
    node_groups: Mapping[str, np.ndarray] | None = None,
    facet_groups: Mapping[str, np.ndarray] | None = None,
    source: str = "<arrays>",
) -> Mesh:
    """Build a checked :class:`Mesh` from plain arrays (cell type guessed from the node count)."""
    nodes = np.ascontiguousarray(nodes, dtype=float)
    cells = np.ascontiguousarray(cells, dtype=np.int64)
    if cell_type is None:
        cell_type = {4: "tetra", 10: "tetra10"}.get(cells.shape[1], f"{cells.shape[1]}-node cell")
    try:
        element = element_for(cell_type)
    except ValueError as err:
        raise InputError(str(err), source, "cells") from None
    if cell_blocks is None:
        cell_blocks = np.zeros(len(cells), dtype=np.int32)
    _check_arrays(nodes, cells, source)
    return Mesh(
        nodes=nodes,
        cells=cells,
        element=element,
        cell_blocks=np.asarray(cell_blocks, dtype=np.int32),
        block_names=tuple(block_names),
        node_groups=dict(node_groups or {}),
        facet_groups=dict(facet_groups or {}),
        node_ids=np.arange(len(nodes)),
        source=source,
    )


def _check_arrays(nodes: np.ndarray, cells: np.ndarray, source: str) -> None:
    if nodes.ndim != 2 or nodes.shape[1] != 3:
        raise InputError(f"node coordinates must be 3-D, got shape {nodes.shape}", source, "points")
    bad = np.flatnonzero(~np.isfinite(nodes).all(axis=1))
    if bad.size:
        raise InputError(
            f"non-finite coordinates at {bad.size} point(s), first point {bad[0]}", source, "points"
        )
    if cells.size == 0:
        raise InputError("no volume elements (tetra or tetra10) in the mesh", source, "cells")
    if cells.min() < 0 or cells.max() >= len(nodes):
        raise InputError("an element refers to a point that does not exist", source, "cells")


#: the largest side of a mesh's bounding box must lie in this range, m: a wheelset is 1.5-2.5 m
#: long; a mesh 1000 times larger (or smaller) is in millimetres (or kilometres), not metres
PLAUSIBLE_EXTENT = (1e-3, 50.0)


def check_extent(nodes: np.ndarray, source: str, field: str = "points") -> None:
    """Raise :class:`InputError` when the bounding box says the mesh is not in metres."""
    used = nodes if nodes.size else np.zeros((1, 3))
    extent = float(np.max(used.max(axis=0) - used.min(axis=0)))
    low, high = PLAUSIBLE_EXTENT
    if extent > high:
        raise InputError(f"the model is {extent:.4g} m across; wheelflex works in metres: is it in "
                         f"millimetres? (scale it by 0.001)", source, field)
    if extent < low:
        raise InputError(f"the model is {extent:.4g} m across; wheelflex works in metres (the largest side "
                         f"must be at least {low:g} m)", source, field)


def read_mesh(path: str | os.PathLike[str]) -> Mesh:
    """Read and check a volume mesh from any format meshio reads (.msh, .vtu, .vtk, .inp, ...).

    Parameters
    ----------
    path
        Mesh file. gmsh physical groups, Abaqus element and node sets, and VTK cell-entity ids
        become blocks and node groups.

    Returns
    -------
    Mesh

    Raises
    ------
    InputError
        A missing or unreadable file, no volume elements, mixed or unsupported cell types,
        non-finite coordinates. The message names the file.
    """
    source = os.fspath(path)
    if not os.path.isfile(source):
        raise InputError("file not found", source)
    try:
        raw = _meshio_read(source)
    except InputError:
        raise
    except Exception as err:  # meshio's readers raise many types; the user needs the reason
        reason = (str(err).strip().splitlines()[0] if str(err).strip()
                  else f"not a valid {os.path.splitext(source)[1] or 'mesh'} file ({type(err).__name__})")
        raise InputError(f"cannot read mesh: {reason}", source) from None
    mesh = _from_meshio(raw, source)
    check_extent(mesh.nodes[np.unique(mesh.cells)], source)
    return mesh


def _meshio_read(source: str):
    """meshio's reader for the file's extension, called directly: ``meshio.read`` prints and
    exits the process when its readers fail, where we want an exception."""
    import meshio

    ext = os.path.splitext(source)[1].lower()
    formats = ["gmsh"] if ext == ".msh" else meshio.extension_to_filetypes.get(ext, [])
    readers = [getattr(meshio, f).read for f in formats if hasattr(getattr(meshio, f, None), "read")]
    if not readers:
        raise InputError(f"unknown mesh file type {ext or '(no extension)'!r}", source)
    for reader in readers[:-1]:
        try:
            return reader(source)
        except Exception:
            continue
    return readers[-1](source)


def _from_meshio(raw, source: str) -> Mesh:  # raw: meshio.Mesh
    points = np.asarray(raw.points, dtype=float)
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise InputError(f"unexpected point array of shape {points.shape}", source, "points")
    if points.shape[1] == 2:
        raise InputError("the mesh is 2-D; a volume mesh is needed", source, "points")

    volume_types = sorted({b.type for b in raw.cells if b.type in _VOLUME_TYPES})
    unsupported = [t for t in volume_types if t not in ("tetra", "tetra10")]
    if unsupported:
        raise InputError(
            f"unsupported volume cell type {unsupported[0]!r} (only tetra and tetra10)", source, "cells"
        )
    if not volume_types:
        raise InputError("no volume elements (tetra or tetra10) in the mesh", source, "cells")
    if len(volume_types) > 1:
        raise InputError(
            "mixed cell types tetra and tetra10; use one element order throughout", source, "cells"
        )
    cell_type = volume_types[0]

    tag_key = next((k for k in _TAG_KEYS if k in raw.cell_data), None)
    names_by_dim_tag = {  # meshio adds its own "gmsh:..." bookkeeping entries; skip them
        (int(v[1]), int(v[0])): name
        for name, v in (raw.field_data or {}).items()
        if len(v) >= 2 and not name.startswith("gmsh:")
    }

    volume_cells, volume_tags = [], []
    node_groups: dict[str, set] = {}
    facet_groups: dict[str, list] = {}
    for i, block in enumerate(raw.cells):
        data = np.asarray(block.data, dtype=np.int64)
        tags = np.asarray(raw.cell_data[tag_key][i]).astype(np.int64) if tag_key else None
        if block.type == cell_type:
            volume_cells.append(data)
            volume_tags.append(tags if tags is not None else np.zeros(len(data), dtype=np.int64))
        if tags is None:
            continue
        dim = 3 if block.type == cell_type else {"vertex": 0, "line": 1, "line3": 1}.get(
            block.type, 2 if block.type in _FACET_TYPES else -1
        )
        for tag in np.unique(tags):
            name = names_by_dim_tag.get((dim, int(tag)))
            if name is None:
                continue
            sel = data[tags == tag]
            node_groups.setdefault(name, set()).update(np.unique(sel).tolist())
            if block.type in _FACET_TYPES:
                facet_groups.setdefault(name, []).append(sel)

    # Abaqus element sets and node sets (meshio: cell_sets per block, point_sets)
    for name, per_block in (raw.cell_sets or {}).items():
        if name.startswith("gmsh:"):  # meshio's own bookkeeping, not a user group
            continue
        for block, idx in zip(raw.cells, per_block):
            if idx is None or len(idx) == 0:
                continue
            sel = np.asarray(block.data, dtype=np.int64)[np.asarray(idx, dtype=np.int64)]
            node_groups.setdefault(name, set()).update(np.unique(sel).tolist())
    for name, idx in (raw.point_sets or {}).items():
        node_groups.setdefault(name, set()).update(np.asarray(idx, dtype=np.int64).tolist())

    cells = np.concatenate(volume_cells)
    tags = np.concatenate(volume_tags)
    _check_arrays(points, cells, source)

    # keep only the points the volume uses, in file order
    used = np.unique(cells)
    renumber = np.full(len(points), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    unique_tags = np.unique(tags)
    block_names = tuple(
        names_by_dim_tag.get((3, int(t)), "volume" if len(unique_tags) == 1 else f"volume_{t}")
        for t in unique_tags
    )
    groups = {}
    for name, members in node_groups.items():
        idx = renumber[np.fromiter(members, dtype=np.int64)]
        groups[name] = np.sort(idx[idx >= 0])
    facets = {}
    for name, parts in facet_groups.items():
        f = renumber[np.concatenate(parts)]
        facets[name] = f[(f >= 0).all(axis=1)]
    return Mesh(
        nodes=np.ascontiguousarray(points[used]),
        cells=renumber[cells],
        element=element_for(cell_type),
        cell_blocks=np.searchsorted(unique_tags, tags).astype(np.int32),
        block_names=block_names,
        node_groups=groups,
        facet_groups=facets,
        node_ids=used,
        source=source,
    )


def elevate_order(mesh: Mesh) -> Mesh:
    """Turn a Tet4 mesh into a Tet10 mesh by adding a node at the midpoint of every edge.

    A node group gains the mid-edge node of every group facet edge; a group with no facets
    (a node set) gains the mid-edge nodes of the element edges whose both ends are in it.
    A Tet10 mesh is returned unchanged.
    """
    if mesh.element is Tet10:
        return mesh
    edges_local = np.array(Tet10.edges)
    edges = np.sort(mesh.cells[:, edges_local], axis=2).reshape(-1, 2)  # (6E, 2)
    unique_edges, inverse = np.unique(edges, axis=0, return_inverse=True)
    mid_ids = mesh.n_nodes + inverse.reshape(-1, 6)
    nodes = np.vstack([mesh.nodes, 0.5 * (mesh.nodes[unique_edges[:, 0]] + mesh.nodes[unique_edges[:, 1]])])
    cells = np.hstack([mesh.cells, mid_ids])
    edge_key = unique_edges[:, 0] * mesh.n_nodes + unique_edges[:, 1]

    def mid_node(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        pos = np.searchsorted(edge_key, lo * mesh.n_nodes + hi)
        found = (pos < len(edge_key)) & (edge_key[np.minimum(pos, len(edge_key) - 1)] == lo * mesh.n_nodes + hi)
        return np.where(found, mesh.n_nodes + pos, -1)

    tri_edges = ((0, 1), (1, 2), (2, 0))  # triangle6 order: mid-nodes of edges 01, 12, 20
    facet_groups = {}
    node_groups = dict(mesh.node_groups)
    for name, tri in mesh.facet_groups.items():
        mids = np.column_stack([mid_node(tri[:, i], tri[:, j]) for i, j in tri_edges])
        facet_groups[name] = np.hstack([tri[:, :3], mids])
        node_groups[name] = np.union1d(mesh.node_groups.get(name, []), mids[mids >= 0]).astype(np.int64)
    for name, members in mesh.node_groups.items():
        if name in mesh.facet_groups:
            continue
        inside = np.isin(unique_edges, members).all(axis=1)
        node_groups[name] = np.union1d(members, mesh.n_nodes + np.flatnonzero(inside)).astype(np.int64)
    node_ids = np.concatenate([mesh.node_ids if mesh.node_ids is not None else np.arange(mesh.n_nodes),
                               np.full(len(unique_edges), -1)])
    return replace(mesh, nodes=nodes, cells=cells, element=Tet10, node_groups=node_groups,
                   facet_groups=facet_groups, node_ids=node_ids)
