"""Modal + residual flexibility: free-free modes plus inertia-relief attachment modes.

A unit load f at an interface DOF cannot be applied statically to a free body. Inertia relief
balances it by the rigid-body inertia forces it causes, f_bal = (I - M R R^T) f with R the
M-orthonormal rigid modes; the balanced load is solved on any statically determinate (3-2-1)
support, and the rigid part is projected out, u = (I - R R^T M) K_support^-1 f_bal. The result
does not depend on which support was chosen (a test checks it).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from fe.solvers import factorize, free_modes

from .basis import ReducedBasis, orthogonalise


def statically_determinate_support(coordinates: np.ndarray) -> np.ndarray:
    """Six DOFs (3-2-1) that hold a free body without constraining it: node a in x, y, z; node b
    in the two directions least aligned with a -> b; node c normal to the plane a, b, c."""
    x = np.asarray(coordinates, dtype=float)
    a = int(np.argmax(np.linalg.norm(x - x.mean(axis=0), axis=1)))
    b = int(np.argmax(np.linalg.norm(x - x[a], axis=1)))
    ab = (x[b] - x[a]) / np.linalg.norm(x[b] - x[a])
    off_line = (x - x[a]) - np.outer((x - x[a]) @ ab, ab)
    c = int(np.argmax(np.linalg.norm(off_line, axis=1)))
    normal = np.cross(ab, x[c] - x[a])
    b_dirs = np.argsort(np.abs(ab))[:2]
    c_dir = int(np.argmax(np.abs(normal)))
    return np.array([3 * a, 3 * a + 1, 3 * a + 2, 3 * b + b_dirs[0], 3 * b + b_dirs[1], 3 * c + c_dir])


def unit_loads(n: int, dofs: np.ndarray) -> np.ndarray:
    """Unit loads, shape (n, len(dofs)): column k is a unit force on DOF dofs[k]."""
    dofs = np.asarray(dofs, dtype=np.int64)
    F = np.zeros((n, dofs.size))
    F[dofs, np.arange(dofs.size)] = 1.0
    return F


class InertiaRelief:
    """Static responses of a free body: one factorisation of K on a 3-2-1 support, many solves.

    ``solve(F)`` balances each load by the rigid-body inertia it causes, solves on the support and
    removes the rigid part, u = (I - R R^T M) K_support^-1 (I - M R R^T) F.

    Parameters
    ----------
    rigid_modes : ndarray (n, 6)
        M-orthonormal rigid-body modes.
    support
        Six DOFs of a statically determinate support (:func:`statically_determinate_support`).
    """

    def __init__(self, K: sp.spmatrix, M: sp.spmatrix, rigid_modes: np.ndarray, support: np.ndarray,
                 solver: str | None = None) -> None:
        n = K.shape[0]
        self.M = M
        self.R = np.asarray(rigid_modes)
        self.free = np.setdiff1d(np.arange(n), np.asarray(support))
        K = sp.csr_matrix(K)
        self.factor = factorize(K[self.free][:, self.free], spd=True, solver=solver)

    def balance(self, F: np.ndarray) -> np.ndarray:
        """The load minus the rigid-body inertia forces it causes."""
        return F - self.M @ (self.R @ (self.R.T @ F))

    def solve(self, F, chunk: int = 128) -> np.ndarray:
        """Elastic static response (n, k) or (n,) to loads F (N), rigid part removed (m).

        Columns are solved ``chunk`` at a time, so the temporaries stay a few (n, chunk) blocks."""
        if F.ndim == 1:
            return self.solve(F.reshape(-1, 1) if not sp.issparse(F) else F, chunk)[:, 0]
        U = np.empty(F.shape)
        for start in range(0, F.shape[1], chunk):
            block = F[:, start:start + chunk]
            block = block.toarray() if sp.issparse(block) else np.asarray(block, dtype=float)
            F_bal = self.balance(block)
            u = np.zeros_like(F_bal)
            u[self.free] = self.factor.solve(F_bal[self.free])
            U[:, start:start + chunk] = u - self.R @ (self.R.T @ (self.M @ u))
        return U

    def close(self) -> None:
        self.factor.free()


def inertia_relief_modes(
    K: sp.spmatrix,
    M: sp.spmatrix,
    loads: np.ndarray,
    rigid_modes: np.ndarray,
    support: np.ndarray,
    solver: str | None = None,
) -> np.ndarray:
    """Inertia-relief attachment modes, shape (n, k), M-orthogonal to ``rigid_modes``.

    Parameters
    ----------
    loads : ndarray (n, k)
        Load patterns, N (:func:`unit_loads` for unit loads on DOFs).
    rigid_modes : ndarray (n, 6)
        M-orthonormal rigid-body modes.
    support
        Six DOFs of a statically determinate support (:func:`statically_determinate_support`).
    """
    relief = InertiaRelief(K, M, rigid_modes, support, solver)
    try:
        return relief.solve(loads)
    finally:
        relief.close()


def modal_residual_flexibility(
    K: sp.spmatrix,
    M: sp.spmatrix,
    interface_dofs: np.ndarray,
    n_modes: int,
    rigid_modes: np.ndarray,
    support: np.ndarray,
    solver: str | None = None,
    extra_loads: np.ndarray | None = None,
    progress: bool = False,
) -> ReducedBasis:
    """Free-free modes plus inertia-relief attachment modes of the interface DOFs, orthogonalised.

    Parameters
    ----------
    rigid_modes : ndarray (n, 6)
        The body's rigid-body motions (any scaling; M-orthonormalised here), kept exact.
    support
        Six DOFs of a statically determinate support (:func:`statically_determinate_support`).
    extra_loads : ndarray (n, k), optional
        Further load patterns (tread harmonics, say) whose attachment modes join the basis.
    """
    modes = free_modes(K, M, n_modes, solver=solver, rigid_modes=rigid_modes, progress=progress)
    R = modes.rigid_shapes
    F = unit_loads(K.shape[0], interface_dofs)
    if extra_loads is not None:
        F = np.hstack([F, extra_loads])
    attach = inertia_relief_modes(K, M, F, R, support, solver)
    return orthogonalise(np.hstack([R, modes.shapes, attach]), K, M, "modal-residual-flexibility", expected_rigid=6)
