"""Tetrahedral elements as small declarative classes.

Node ordering is meshio's (the VTK and Abaqus C3D10 order), which is what :func:`fe.mesh.read_mesh`
returns for every file type: corners 0-3, then mid-edge nodes on the edges

    4: (0,1)  5: (1,2)  6: (2,0)  7: (0,3)  8: (1,3)  9: (2,3)

gmsh's own .msh order swaps nodes 8 and 9; meshio undoes that when it reads the file.
Both elements are isoparametric, so a Tet10 with its mid-edge nodes on a curved surface has a
curved geometry, and its Jacobian varies over the element.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from .quadrature import QuadratureRule, tet_rule


class TetElement:
    """Common interface of the tetrahedra.

    Subclasses declare ``n_nodes``, ``edges``, ``meshio_type``, the two quadrature rules and the
    shape functions; everything else (geometry, stiffness, mass) is written once in terms of them.
    """

    n_nodes: ClassVar[int]
    meshio_type: ClassVar[str]
    #: corner pairs of the mid-edge nodes, in node order (empty for Tet4)
    edges: ClassVar[tuple[tuple[int, int], ...]] = ((0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3))
    stiffness_rule: ClassVar[QuadratureRule]
    mass_rule: ClassVar[QuadratureRule]
    #: reference coordinates of the nodes, shape (n_nodes, 3)
    reference_nodes: ClassVar[np.ndarray]

    @staticmethod
    def shape(xi: np.ndarray) -> np.ndarray:
        """Shape functions at reference points ``xi`` (Q, 3); returns (Q, n_nodes)."""
        raise NotImplementedError

    @staticmethod
    def shape_grad(xi: np.ndarray) -> np.ndarray:
        """Reference gradients dN/dxi at ``xi`` (Q, 3); returns (Q, n_nodes, 3)."""
        raise NotImplementedError


def _barycentric(xi: np.ndarray) -> np.ndarray:
    xi = np.atleast_2d(np.asarray(xi, dtype=float))
    return np.column_stack([1.0 - xi.sum(axis=1), xi])


# d L_k / d xi_j for the four barycentric coordinates, shape (4, 3)
_DL = np.array([[-1.0, -1.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
_CORNERS = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


class Tet4(TetElement):
    """Linear tetrahedron (constant strain)."""

    n_nodes = 4
    meshio_type = "tetra"
    edges = ()
    stiffness_rule = tet_rule(1)
    mass_rule = tet_rule(2)
    reference_nodes = _CORNERS

    @staticmethod
    def shape(xi: np.ndarray) -> np.ndarray:
        return _barycentric(xi)

    @staticmethod
    def shape_grad(xi: np.ndarray) -> np.ndarray:
        q = np.atleast_2d(xi).shape[0]
        return np.broadcast_to(_DL, (q, 4, 3)).copy()


class Tet10(TetElement):
    """Quadratic tetrahedron: corner functions L(2L-1), mid-edge functions 4 L_i L_j.

    The 4-point rule integrates the stiffness of a straight-sided element exactly (gradients are
    linear); the 14-point degree-5 rule integrates its consistent mass exactly (degree 4).
    """

    n_nodes = 10
    meshio_type = "tetra10"
    stiffness_rule = tet_rule(2)
    mass_rule = tet_rule(4)
    reference_nodes = np.vstack(
        [_CORNERS, [(_CORNERS[i] + _CORNERS[j]) / 2.0 for i, j in TetElement.edges]]
    )

    @staticmethod
    def shape(xi: np.ndarray) -> np.ndarray:
        L = _barycentric(xi)
        corner = L * (2.0 * L - 1.0)
        edge = np.column_stack([4.0 * L[:, i] * L[:, j] for i, j in Tet10.edges])
        return np.hstack([corner, edge])

    @staticmethod
    def shape_grad(xi: np.ndarray) -> np.ndarray:
        L = _barycentric(xi)
        q = L.shape[0]
        grad = np.empty((q, 10, 3))
        grad[:, :4, :] = (4.0 * L - 1.0)[:, :, None] * _DL[None, :, :]
        for k, (i, j) in enumerate(Tet10.edges):
            grad[:, 4 + k, :] = 4.0 * (L[:, i, None] * _DL[j] + L[:, j, None] * _DL[i])
        return grad


ELEMENTS: dict[str, type[TetElement]] = {"tetra": Tet4, "tetra10": Tet10}


def element_for(cell_type: str) -> type[TetElement]:
    """The element class for a meshio cell type name ('tetra' or 'tetra10')."""
    try:
        return ELEMENTS[cell_type]
    except KeyError:
        raise ValueError(f"unsupported cell type {cell_type!r}") from None
