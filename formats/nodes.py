"""The nodes an export hands to another tool (Exudyn, MBDyn), read from a flexible-body file."""

from __future__ import annotations

import numpy as np

from .body_file import FlexibleBody


def export_nodes(body: FlexibleBody) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """FE ids (N,), positions (N, 3), elastic basis (3N, m), display triangles (f, 3, indices into
    these nodes) and stress modes (N, 6m: xx, yy, zz, yz, xz, xy of mode 0, then mode 1, ...) or
    None, of the nodes an export gives another tool: every FE node of a body reduced with
    --full-field, else the display surface nodes (rolling-circle nodes with their double-precision
    shapes instead of the surface's float32 ones)."""
    nr = body.n_rigid
    if body.full_field is not None:
        ff = body.full_field
        ids, x = np.asarray(ff["nodes"]), np.asarray(ff["coordinates"], dtype=float)
        basis = np.asarray(ff["shapes"], dtype=float)[:, nr:]
        # the display triangles index the surface nodes: map them onto the full node list
        order = np.argsort(ids, kind="stable")
        surface_index = order[np.searchsorted(ids[order], np.asarray(body.surface_nodes))]
        tri = surface_index[np.asarray(body.surface_triangles)]
        stress = np.asarray(ff["stress_modes"], dtype=float)[:, :, nr:]  # (N, 6, m)
        # Exudyn: rows are nodes, columns (xx, yy, zz, yz, xz, xy) of mode 0, then of mode 1, ...
        post = stress.transpose(0, 2, 1).reshape(ids.size, -1)
        return ids, x, basis, np.asarray(tri, dtype=np.int64).reshape(-1, 3), post
    ids = np.asarray(body.surface_nodes)
    x = np.asarray(body.surface_coordinates, dtype=float)
    basis = np.asarray(body.surface_shapes, dtype=float)[:, nr:].copy()
    where = {int(n): k for k, n in enumerate(ids)}
    for ring in body.rings:  # the rings' shapes are stored in double precision
        for a, node in enumerate(ring.nodes):
            k = where.get(int(node))
            if k is not None:
                basis[3 * k:3 * k + 3] = np.asarray(ring.shapes)[3 * a:3 * a + 3, nr:]
    return ids, x, basis, np.asarray(body.surface_triangles, dtype=np.int64), None
