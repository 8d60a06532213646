"""Stress modes: the stress field of every basis vector at chosen nodes.

With u = Phi q the stress at a node is sigma = S q, S = (six components x basis vectors). Each
column is computed like :func:`fe.stress.nodal_stresses` (Tet10 Gauss-point stresses, extrapolated
to the corners through the linear field they define, mid-edge values the mean of their corners,
averaged over the elements around the node), but only over the elements that touch the chosen
nodes and for all vectors at once.
"""

from __future__ import annotations

import numpy as np

from fe.assembly import Materials, element_materials
from fe.geometry import element_geometry
from fe.kernels import add_nodal_stresses
from fe.mesh import Mesh
from wheelflex.errors import InputError

#: the corner triangles of a tetrahedron
_TET_FACES = np.array([[0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 2, 3]])


def _single_faces(faces: np.ndarray, n_nodes: int) -> np.ndarray:
    """Which corner triangles (f, 3) occur once (mask (f,)): each sorted triangle as one integer
    key, a, b, c < N giving (a N + b) N + c (below 2^63 for N up to 2 million nodes), counted
    by sorting the keys (numpy's unique over rows took 1.1 s for a 1.1 M-DOF wheelset)."""
    ordered = np.sort(faces, axis=1).astype(np.int64)
    if n_nodes ** 3 >= 2 ** 63:
        _, inverse, counts = np.unique(ordered, axis=0, return_inverse=True, return_counts=True)
        return counts[inverse.ravel()] == 1
    keys = (ordered[:, 0] * n_nodes + ordered[:, 1]) * n_nodes + ordered[:, 2]
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    differs = sorted_keys[1:] != sorted_keys[:-1]
    alone = np.concatenate([[True], differs]) & np.concatenate([differs, [True]])
    out = np.empty(keys.size, dtype=bool)
    out[order] = alone
    return out


def boundary_triangles(mesh: Mesh, cells: np.ndarray | None = None) -> np.ndarray:
    """Corner triangles (f, 3) of the faces that belong to one element only (the outer surface of
    ``cells``, default the whole mesh), as node indices."""
    cells = mesh.cells if cells is None else cells
    faces = cells[:, :4][:, _TET_FACES].reshape(-1, 3)
    return faces[_single_faces(faces, mesh.n_nodes)]


def block_surface_nodes(mesh: Mesh, block: str) -> np.ndarray:
    """Nodes on the boundary of one volume block (its outer surface and its fits with other blocks)."""
    if block not in mesh.block_names:
        raise InputError(f"no volume block {block!r} (blocks: {', '.join(mesh.block_names)})", mesh.source, block)
    cells = mesh.cells[mesh.cell_blocks == mesh.block_names.index(block)]
    on_boundary = _single_faces(cells[:, :4][:, _TET_FACES].reshape(-1, 3), mesh.n_nodes).reshape(-1, 4)
    cell_idx, face_idx = np.nonzero(on_boundary)
    corners = _TET_FACES[face_idx]  # (f, 3) local corner indices
    nodes = [np.take_along_axis(cells[cell_idx], corners, axis=1).ravel()]
    for k, (a, b) in enumerate(mesh.element.edges):
        on_face = np.isin(corners, a).any(axis=1) & np.isin(corners, b).any(axis=1)
        nodes.append(cells[cell_idx[on_face], 4 + k])
    return np.unique(np.concatenate(nodes))


def stress_modes(
    mesh: Mesh,
    materials: Materials,
    vectors: np.ndarray,
    nodes: np.ndarray,
    blocks: tuple[str, ...] | None = None,
    chunk: int = 1024,
    vector_nodes: np.ndarray | None = None,
) -> np.ndarray:
    """Nodal stresses of every basis vector, shape (len(nodes), 6, m), Pa per unit coordinate.

    Parameters
    ----------
    vectors : ndarray (3N, m), or (3 len(vector_nodes), m)
        Basis vectors (m per unit modal coordinate) at every node, or only at ``vector_nodes``
        (which must include every node of the elements around ``nodes``).
    nodes : ndarray of int
        Where to recover stresses.
    blocks
        Average only over elements of these volume blocks (stress jumps across materials);
        default every element around a node.
    """
    nodes = np.asarray(nodes, dtype=np.int64)
    E, nu, _ = element_materials(mesh, materials)
    wanted = np.zeros(mesh.n_nodes, dtype=bool)
    wanted[nodes] = True
    near = wanted[mesh.cells].any(axis=1)
    if blocks is not None:
        ids = [mesh.block_names.index(b) for b in blocks]
        near &= np.isin(mesh.cell_blocks, ids)
    elements = np.flatnonzero(near)
    rule = mesh.element.stiffness_rule
    L = np.column_stack([1.0 - rule.points.sum(axis=1), rule.points])
    # Gauss values -> corner values (one Gauss point: its value at every corner), and the corners
    # of each mid-edge node (none for Tet4)
    extrapolate = np.ones((4, 1)) if L.shape[0] == 1 else np.linalg.inv(L)
    edges = np.array(mesh.element.edges if mesh.element.n_nodes == 10 else np.zeros((0, 2)), dtype=np.int64)
    m = vectors.shape[1]
    position = np.full(mesh.n_nodes, -1)
    position[nodes] = np.arange(nodes.size)
    total = np.zeros((nodes.size, 6, m))
    count = np.zeros(nodes.size)
    lam_all = E * nu / ((1 + nu) * (1 - 2 * nu))
    mu_all = E / (2 * (1 + nu))
    if vector_nodes is None:
        row_of = np.arange(mesh.n_nodes)
    else:
        row_of = np.full(mesh.n_nodes, -1)
        row_of[np.asarray(vector_nodes)] = np.arange(len(vector_nodes))
        if np.any(row_of[mesh.cells[elements]] < 0):
            raise ValueError("vector_nodes misses nodes of the elements around the stress nodes")
    U = np.ascontiguousarray(np.asarray(vectors, dtype=float).reshape(-1, 3, m))
    # (compiled: the per-chunk numpy form, its (e, q, 3, 3, m) temporaries and a dense sum into
    # every stress node per chunk, took 4.7-7.0 s at 1.1 M DOF, 133 fields on 29 620 nodes)
    for start in range(0, elements.size, chunk):
        el = elements[start:start + chunk]
        _, grad = element_geometry(mesh, el, rule.points)  # (e, q, n, 3)
        add_nodal_stresses(mesh.cells[el], grad, U, row_of, lam_all[el], mu_all[el], extrapolate, edges,
                           position, total, count)
    if np.any(count == 0):
        raise InputError("a stress node has no element of the chosen blocks around it", mesh.source, "stress nodes")
    return total / count[:, None, None]
