"""Element geometry at quadrature points: Jacobians, their determinants, physical shape gradients.

Every element routine goes through :func:`element_geometry`, so an inverted or degenerate element
is caught in one place, with the element and its nodes named.
"""

from __future__ import annotations

import numpy as np

from wheelflex.errors import InputError

from .kernels import jacobian_geometry
from .mesh import Mesh
from .solvers.dense import over_chunks

#: an element whose |J| / (longest edge)^3 falls below this is degenerate (a regular tet gives 0.71)
DEGENERATE_RATIO = 1e-8


def element_geometry(
    mesh: Mesh, elements: np.ndarray, points: np.ndarray, gradients: bool = True
) -> tuple[np.ndarray, np.ndarray | None]:
    """|J| and physical shape gradients of some elements at reference points.

    Parameters
    ----------
    mesh
        The mesh.
    elements : ndarray, shape (e,)
        Element indices.
    points : ndarray, shape (q, 3)
        Reference coordinates.
    gradients
        False where only |J| is wanted (mass, volumes): ``grad`` is then None.

    Returns
    -------
    detJ : ndarray, shape (e, q)
        Jacobian determinants (6 x volume for a straight element), m^3.
    grad : ndarray, shape (e, q, n, 3), or None
        dN_a / dx_i, 1/m.

    Raises
    ------
    InputError
        If an element is inverted (|J| <= 0) or degenerate at any of ``points`` or at its corners.
    """
    cells = np.ascontiguousarray(mesh.cells[elements])
    nodes = np.ascontiguousarray(mesh.nodes, dtype=float)
    # |J| also at the corners: an element can be inverted there and nowhere at the points
    dN = np.ascontiguousarray(mesh.element.shape_grad(np.vstack([points, mesh.element.reference_nodes[:4]])))
    q = len(points)
    n_grad = q if gradients else 0
    det = np.empty((cells.shape[0], dN.shape[0]))
    grad = np.empty((cells.shape[0], n_grad, dN.shape[1], 3))
    # row chunks of elements on the dense module's thread pool (the kernel releases the GIL)
    over_chunks(cells.shape[0], lambda a, b: jacobian_geometry(nodes, cells[a:b], dN, n_grad, det[a:b], grad[a:b]),
                rows=8192)
    _check_orientation(mesh, elements, nodes[cells[:, :4]], det)
    return det[:, :q], grad if gradients else None


def _check_orientation(mesh: Mesh, elements: np.ndarray, corners: np.ndarray, det: np.ndarray) -> None:
    edges = corners[:, [1, 2, 3, 2, 3, 3]] - corners[:, [0, 0, 0, 1, 1, 2]]
    longest = np.sqrt((edges**2).sum(axis=2).max(axis=1))
    ratio = det.min(axis=1) / np.maximum(longest, np.finfo(float).tiny) ** 3
    bad = np.flatnonzero(~(ratio > DEGENERATE_RATIO))
    if bad.size == 0:
        return
    k = bad[np.argmin(ratio[bad])] if np.isfinite(ratio[bad]).all() else bad[0]
    element = int(elements[k])
    ids = mesh.node_ids if mesh.node_ids is not None else np.arange(mesh.n_nodes)
    nodes = ", ".join(str(int(ids[n]) + 1) for n in mesh.cells[element])
    kind = "degenerate (zero volume)" if abs(ratio[k]) <= DEGENERATE_RATIO else "inverted"
    raise InputError(
        f"{kind} element {element + 1} (nodes {nodes}); {bad.size} bad element(s) in all",
        mesh.source,
        "cells",
    )


def check_elements(mesh: Mesh, chunk: int = 65536) -> None:
    """Raise :class:`InputError` if any element is inverted or degenerate."""
    rule = mesh.element.stiffness_rule
    for start in range(0, mesh.n_elements, chunk):
        element_geometry(mesh, np.arange(start, min(start + chunk, mesh.n_elements)), rule.points, gradients=False)
