"""A reduced basis and the one step every basis ends with: orthogonalisation on K and M.

A Ritz basis Phi (n, m) spans the motions the multibody model may use. Projected, K_r = Phi^T K Phi
and M_r = Phi^T M Phi; solving the small eigenproblem K_r q = lambda M_r q turns Phi into
M-orthonormal vectors with diagonal stiffness, rigid-body vectors (lambda ~ 0) first and apart.
Vectors the others already span are dropped, by a reported tolerance on the eigenvalues of the
M-Gram matrix.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from fe.solvers.dense import tall_rmul_inplace
from fe.solvers.eigen import RIGID_TOLERANCE, fix_signs, rigid_threshold
from fe.solvers.products import projected
from wheelflex.errors import SolverError

#: eigenvalues of the normalised M-Gram matrix below this are linearly dependent directions
DEPENDENCE_TOLERANCE = 1e-10


@dataclass(frozen=True, eq=False)
class ReducedBasis:
    """An orthogonalised reduced basis.

    Attributes
    ----------
    vectors : ndarray, shape (n, m)
        M-orthonormal basis vectors, rigid-body ones first; m = n_rigid + elastic.
    eigenvalues : ndarray, shape (m,)
        omega^2 of each vector in the reduced model, rad^2/s^2 (the diagonal of Phi^T K Phi).
    n_rigid : int
        Rigid-body vectors at the start of ``vectors``.
    method : str
        How the basis was built ('craig-bampton', ...).
    dropped : int
        Input vectors dropped as linearly dependent.
    dependence_tolerance : float
        The tolerance that decided it.
    retained_hz : ndarray or None
        Frequencies of the normal modes the basis was built from (fixed-interface modes for
        Craig-Bampton, free-free modes for modal + residual flexibility), Hz.
    """

    vectors: np.ndarray
    eigenvalues: np.ndarray
    n_rigid: int
    method: str
    dropped: int = 0
    dependence_tolerance: float = DEPENDENCE_TOLERANCE
    retained_hz: np.ndarray | None = None

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Natural frequencies of the elastic vectors, Hz."""
        return np.sqrt(np.abs(self.eigenvalues[self.n_rigid:])) / (2 * np.pi)

    @property
    def n_vectors(self) -> int:
        return int(self.vectors.shape[1])


def canonical_signs(X: np.ndarray) -> np.ndarray:
    """Flip columns of X in place so that each column's largest-magnitude entry is positive (the
    first such entry on a tie), the rule the body file documents: the eigen solver's own
    :func:`fe.solvers.eigen.fix_signs`, by row chunks on both threads (0.85 s for this by serial
    row blocks at 1.1 M DOF, 132 vectors)."""
    return fix_signs(X, overwrite=True)


def check_rigid_count(n_rigid: int, expected_rigid: int | None) -> None:
    """A :class:`SolverError` where a reduced basis has another number of rigid-body modes than
    ``expected_rigid`` (None: any number)."""
    if expected_rigid is not None and n_rigid != expected_rigid:
        raise SolverError(f"the reduced basis has {n_rigid} rigid-body modes instead of {expected_rigid}")


def orthogonalise(
    Phi: np.ndarray,
    K: sp.spmatrix,
    M: sp.spmatrix,
    method: str,
    dependence_tolerance: float = DEPENDENCE_TOLERANCE,
    expected_rigid: int | None = None,
    retained_hz: np.ndarray | None = None,
    overwrite: bool = False,
) -> ReducedBasis:
    """Orthogonalise a Ritz basis on K and M (reduced eigenproblem), dropping dependent vectors.

    Parameters
    ----------
    Phi : ndarray, shape (n, m)
        Basis vectors (any scaling).
    K, M : sparse (n, n)
        Stiffness and mass of the full model.
    expected_rigid
        If given, the number of rigid-body vectors the basis must contain (6 for a free body);
        another count is an error.
    overwrite
        Build the result in Phi's memory (Phi is destroyed); a large basis then needs one
        (n, m) array instead of several.
    """
    Phi = np.array(Phi, dtype=float, order="C", copy=not overwrite)
    gram = projected(M, Phi)
    scale = 1.0 / np.sqrt(np.diag(gram))
    gram_n = gram * scale[:, None] * scale[None, :]
    g_vals, g_vecs = np.linalg.eigh(0.5 * (gram_n + gram_n.T))
    keep = g_vals > dependence_tolerance * g_vals.max()
    # an M-orthonormal basis of the span first (well conditioned), then the reduced eigenproblem
    Q = tall_rmul_inplace(Phi, scale[:, None] * (g_vecs[:, keep] / np.sqrt(g_vals[keep])))
    # Q^T M Q is I only to eps * cond(gram_n) (1.1e-10 to 1.3e-10 on the test cylinder with RBE2
    # and RBE3 attachment modes); solving the reduced problem against the Q^T M Q it really has
    # makes the vectors M-orthonormal to rounding (1e-15 to 3e-15 there) for one more product with M
    vals, vecs = sla.eigh(projected(K, Q), projected(M, Q))
    vectors = tall_rmul_inplace(Q, vecs)  # X[:, :k] = X @ G in place, no second (n, m) array
    # the same rigid-mode threshold as the full-model eigen solves (a fraction of K/M's scale)
    rigid = np.abs(vals) < rigid_threshold(K, M, RIGID_TOLERANCE)
    n_rigid = int(rigid.sum())
    if not np.all(rigid[:n_rigid]):
        raise SolverError("negative stiffness in the reduced model: K is not positive semi-definite")
    check_rigid_count(n_rigid, expected_rigid)
    vals[:n_rigid] = 0.0
    canonical_signs(vectors)
    return ReducedBasis(vectors, vals, n_rigid, method, int((~keep).sum()), dependence_tolerance, retained_hz)
