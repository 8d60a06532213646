"""Operators of a body spinning about a fixed axis (body-fixed floating frame).

With M = M_s (x) I3 and e the unit spin axis, the terms of the rotating-body equations
(``../shared/design/theory-notes.md`` section 1) are built from

- the gyroscopic operator  M_s (x) e~  (skew-symmetric; e~ is the cross-product matrix of e),
- the spin-softening operator  M_s (x) (I - e e^T)  (symmetric),
- the centrifugal load  Omega^2 (M_s (x) (I - e e^T)) (X - x0)  of a rigid spin, and
- the geometric stiffness K_sigma of a given stress field, for centrifugal stiffening.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .assembly import NodePattern, element_chunks, expand_to_dofs, node_pattern
from .geometry import element_geometry
from .kernels import scatter_scalar
from .mesh import Mesh
from .solvers.products import block_product
from .stress import voigt_to_tensor


def skew(e: np.ndarray) -> np.ndarray:
    """Cross-product matrix e~ with e~ v = e x v."""
    x, y, z = np.asarray(e, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _unit(axis: np.ndarray) -> np.ndarray:
    a = np.asarray(axis, dtype=float)
    return a / np.linalg.norm(a)


def gyroscopic_operator(scalar_mass: sp.spmatrix, axis: np.ndarray = (0, 1, 0)) -> sp.csr_matrix:
    """M_s (x) e~, shape (3N, 3N), kg: skew-symmetric; 2 Omega Phi^T (.) Phi is the Coriolis matrix."""
    return sp.kron(scalar_mass, skew(_unit(axis)), format="csr")


def spin_softening_operator(scalar_mass: sp.spmatrix, axis: np.ndarray = (0, 1, 0)) -> sp.csr_matrix:
    """M_s (x) (I - e e^T), shape (3N, 3N), kg: symmetric; Omega^2 times it softens the stiffness."""
    e = _unit(axis)
    return sp.kron(scalar_mass, np.eye(3) - np.outer(e, e), format="csr")


def centrifugal_load(
    scalar_mass: sp.spmatrix,
    nodes: np.ndarray,
    omega: float,
    axis: np.ndarray = (0, 1, 0),
    origin: np.ndarray = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """Consistent nodal centrifugal forces of a rigid spin at ``omega`` (rad/s), shape (3N,), N."""
    e = _unit(axis)
    r = nodes - np.asarray(origin, dtype=float)
    r_perp = r - np.outer(r @ e, e)
    return omega**2 * (scalar_mass @ r_perp).ravel()


def geometric_stiffness(
    mesh: Mesh, gauss_stress: np.ndarray, pattern: NodePattern | None = None, progress: bool = False
) -> sp.csr_matrix:
    """Geometric (initial-stress) stiffness K_sigma of a stress field, shape (3N, 3N), N/m.

    K_sigma_ab = int grad(N_a)^T sigma grad(N_b) dV (x) I3, with sigma given at the stiffness-rule
    points of every element: :func:`geometric_stiffness_scalar` expanded to the DOFs.

    Parameters
    ----------
    gauss_stress : ndarray, shape (E, q, 6)
        Prestress in Pa, Voigt order (xx, yy, zz, yz, xz, xy), as from
        :func:`fe.stress.gauss_point_stresses`.
    """
    return expand_to_dofs(geometric_stiffness_scalar(mesh, gauss_stress, pattern, progress))


def geometric_stiffness_scalar(
    mesh: Mesh, gauss_stress: np.ndarray, pattern: NodePattern | None = None, progress: bool = False
) -> sp.csr_matrix:
    """The node-pair matrix S (N, N), N/m, of K_sigma = S (x) I3 (:func:`geometric_stiffness`):
    a third of its non-zeros, and what a product with node-interleaved vectors needs
    (:class:`NodeScalarProduct`)."""
    pattern = pattern or node_pattern(mesh)
    rule = mesh.element.stiffness_rule
    data = np.zeros(pattern.nnz)
    for el in element_chunks(mesh, "geometric stiffness", progress):
        det, grad = element_geometry(mesh, el, rule.points)
        S = voigt_to_tensor(gauss_stress[el])  # (e, q, 3, 3)
        w = det * rule.weights
        Ke = np.einsum("eq,eqai,eqij,eqbj->eab", w, grad, S, grad, optimize=True)
        scatter_scalar(mesh.cells[el], Ke, pattern.indptr, pattern.indices, data)
    return sp.csr_matrix((data, pattern.indices, pattern.indptr), shape=(mesh.n_nodes,) * 2)


class NodeScalarProduct:
    """X -> (S (x) I3) X for a node-pair matrix S (N, N) and node-interleaved X (3N,) or (3N, b):
    one sparse product of S with X seen as (N, 3b), without forming the (3N, 3N) matrix."""

    def __init__(self, scalar: sp.spmatrix) -> None:
        self.n_nodes = scalar.shape[0]
        self.shape = (3 * self.n_nodes, 3 * self.n_nodes)
        self._S = block_product(sp.csr_matrix(scalar))

    def __matmul__(self, X: np.ndarray) -> np.ndarray:
        X = np.ascontiguousarray(X, dtype=float)
        columns = X.reshape(self.n_nodes, -1)  # row a: (x, y, z) of node a for every vector
        return np.asarray(self._S @ columns).reshape(X.shape)
