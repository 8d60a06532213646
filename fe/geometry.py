"""Element geometry at quadrature points: Jacobians, their determinants, physical shape gradients.

Every element routine goes through :func:`element_geometry`, so an inverted or degenerate element
is caught in one place, with the element and its nodes named.
"""

from __future__ import annotations

import numpy as np

from wheelflex.errors import InputError

from .mesh import Mesh

#: an element whose |J| / (longest edge)^3 falls below this is degenerate (a regular tet gives 0.71)
DEGENERATE_RATIO = 1e-8


def jacobians(X: np.ndarray, dN: np.ndarray) -> np.ndarray:
    """Jacobians J[e, q, i, j] = d x_i / d xi_j for element coordinates X (e, n, 3), dN (q, n, 3)."""
    return np.einsum("eni,qnj->eqij", X, dN)  # no BLAS: the same bits with any thread count


def det_and_inverse(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Determinant and inverse of a stack of 3x3 matrices (..., 3, 3), by cofactors (fast, exact)."""
    a, b, c = J[..., 0, 0], J[..., 0, 1], J[..., 0, 2]
    d, e, f = J[..., 1, 0], J[..., 1, 1], J[..., 1, 2]
    g, h, i = J[..., 2, 0], J[..., 2, 1], J[..., 2, 2]
    co = np.empty_like(J)
    co[..., 0, 0] = e * i - f * h
    co[..., 0, 1] = c * h - b * i
    co[..., 0, 2] = b * f - c * e
    co[..., 1, 0] = f * g - d * i
    co[..., 1, 1] = a * i - c * g
    co[..., 1, 2] = c * d - a * f
    co[..., 2, 0] = d * h - e * g
    co[..., 2, 1] = b * g - a * h
    co[..., 2, 2] = a * e - b * d
    det = a * co[..., 0, 0] + b * co[..., 1, 0] + c * co[..., 2, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = co / det[..., None, None]
    return det, inv


def element_geometry(
    mesh: Mesh, elements: np.ndarray, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """|J| and physical shape gradients of some elements at reference points.

    Parameters
    ----------
    mesh
        The mesh.
    elements : ndarray, shape (e,)
        Element indices.
    points : ndarray, shape (q, 3)
        Reference coordinates.

    Returns
    -------
    detJ : ndarray, shape (e, q)
        Jacobian determinants (6 x volume for a straight element), m^3.
    grad : ndarray, shape (e, q, n, 3)
        dN_a / dx_i, 1/m.

    Raises
    ------
    InputError
        If an element is inverted (|J| <= 0) or degenerate at any of ``points`` or at its corners.
    """
    X = mesh.nodes[mesh.cells[elements]]
    check_points = np.vstack([points, mesh.element.reference_nodes[:4]])
    J = jacobians(X, mesh.element.shape_grad(check_points))
    det, inv = det_and_inverse(J)
    _check_orientation(mesh, elements, X, det)
    q = len(points)
    dN = mesh.element.shape_grad(points)
    grad = np.einsum("qnj,eqji->eqni", dN, inv[:, :q])  # no BLAS, as above
    return det[:, :q], grad


def _check_orientation(mesh: Mesh, elements: np.ndarray, X: np.ndarray, det: np.ndarray) -> None:
    corners = X[:, :4]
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
        element_geometry(mesh, np.arange(start, min(start + chunk, mesh.n_elements)), rule.points)
