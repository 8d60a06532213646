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
from fe.solvers.dense import tall_subtract
from fe.solvers.products import block_product
from wheelflex.errors import SolverError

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
    return unit_loads_sparse(n, dofs).toarray()


def unit_loads_sparse(n: int, dofs: np.ndarray) -> sp.csc_matrix:
    """:func:`unit_loads` as a sparse (n, len(dofs)) matrix."""
    dofs = np.asarray(dofs, dtype=np.int64)
    return sp.csc_matrix((np.ones(dofs.size), (dofs, np.arange(dofs.size))), shape=(n, dofs.size))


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

    def __init__(self, K: sp.spmatrix, M: sp.spmatrix, rigid_modes: np.ndarray, support: np.ndarray | None,
                 solver: str | None = None, block: int = 128, shifted=None, shift: float = 0.0,
                 tolerance: float = 1e-12) -> None:
        n = K.shape[0]
        self.block = block
        self.M = M
        self._M_mkl = None
        self.R = np.asarray(rigid_modes)
        self._MR = np.asarray(M @ self.R)
        self.shift = shift
        self.tolerance = tolerance
        if shifted is not None:
            # K - shift M (shift < 0) is positive definite for a free body: no support needed
            self.free = np.arange(n)
            self.factor = shifted
            self.owned = False
        else:
            self.free = np.setdiff1d(np.arange(n), np.asarray(support))
            K = sp.csr_matrix(K)
            self.factor = factorize(K[self.free][:, self.free], spd=True, solver=solver)
            self.owned = True

    @classmethod
    def on_shifted_factor(cls, K: sp.spmatrix, M: sp.spmatrix, rigid_modes: np.ndarray, factor, shift: float,
                          block: int = 128) -> "InertiaRelief":
        """The same operator from a factorisation of K - shift M (shift < 0) that an eigen solve
        shares: u <- K_s^-1 (f_bal - shift M u) restricted to the elastic motions, which contracts
        by |shift| / (omega_1^2 + |shift|) per step (about 1e-4 for a wheelset and a 1 Hz shift)."""
        if not shift < 0:
            raise ValueError("the shift must be negative")
        return cls(K, M, rigid_modes, None, block=block, shifted=factor, shift=shift)

    def balance(self, F: np.ndarray) -> np.ndarray:
        """The load minus the rigid-body inertia forces it causes."""
        return F - self._MR @ (self.R.T @ F)

    def solve(self, F, chunk: int | None = None, out: np.ndarray | None = None) -> np.ndarray:
        """Elastic static response (n, k) or (n,) to loads F (N), rigid part removed (m).

        Columns are solved ``chunk`` (default ``block``) at a time, as one block right-hand side
        each, so the temporaries stay a few (n, chunk) blocks; ``out`` (n, k) receives the result."""
        chunk = chunk or self.block
        if F.ndim == 1:
            return self.solve(F.reshape(-1, 1) if not sp.issparse(F) else F, chunk)[:, 0]
        U = np.empty(F.shape) if out is None else out
        for start in range(0, F.shape[1], chunk):
            block = F[:, start:start + chunk]
            block = block.toarray() if sp.issparse(block) else np.asarray(block, dtype=float)
            F_bal = self.balance(block)
            U[:, start:start + chunk] = self._elastic_solve(F_bal)
        return U

    def use_modes(self, shapes: np.ndarray, eigenvalues: np.ndarray) -> None:
        """Known elastic modes (M-normalised, omega^2 in rad^2/s^2): on a shifted factor their part
        of each response is corrected exactly, which leaves an error of |shift| / omega^2 of the
        first mode not given, so the fixed point needs one or two steps instead of three or four."""
        self.modes = (np.asarray(shapes), np.asarray(eigenvalues, dtype=float))

    @property
    def _M_product(self):
        """M for tall blocks (MKL's threaded product: M X costs half a shifted-factor solve),
        made at the first solve, so that an eigen solve run before it does not hold it as well."""
        if self._M_mkl is None:
            self._M_mkl = block_product(self.M)
        return self._M_mkl

    def _project(self, u: np.ndarray) -> np.ndarray:
        return u - self.R @ (self.R.T @ (self._M_product @ u))

    def _projected_with_mass(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u, M u) for u = (I - R R^T M) s, in place on s, from one product M s:
        M u = M s - (M R)(R^T M s)."""
        Ms = self._M_product @ s
        coefficients = self.R.T @ Ms
        tall_subtract(s, self.R, coefficients)
        tall_subtract(Ms, self._MR, coefficients)
        return s, Ms

    def _elastic_solve(self, F_bal: np.ndarray) -> np.ndarray:
        if not self.owned:
            u = self.factor.solve(F_bal)
            if getattr(self, "modes", None) is not None:
                # the correction lies in the elastic modes' span, which the projection leaves alone
                Phi, lam = self.modes
                tall_subtract(u, Phi, -(Phi.T @ F_bal) * (1.0 / lam - 1.0 / (lam - self.shift))[:, None])
            u, Mu = self._projected_with_mass(u)
            size = max(np.linalg.norm(u), 1e-300)
            previous = None
            for _ in range(50):
                # the next load F - shift M u is built in M u's memory, and the change in u's: with
                # the factor alive, every (n, k) block held here counts towards the peak
                Mu *= -self.shift
                Mu += F_bal
                solved = self.factor.solve(Mu)
                del Mu
                u_new, Mu = self._projected_with_mass(solved)
                u -= u_new
                change = np.linalg.norm(u) / size
                u = u_new
                # the fixed point is linear: its changes shrink by a constant rate rho, so the error
                # left is about rho / (1 - rho) times the last change (rho from the last two changes)
                rate = change / previous if previous else 1.0
                left = change * rate / (1.0 - rate) if rate < 0.5 else change
                if change < self.tolerance or left < self.tolerance:
                    return u
                previous = change
            raise SolverError("static solve on the shifted factor did not converge (a mechanism?)")
        u = np.zeros_like(F_bal)
        u[self.free] = self.factor.solve(F_bal[self.free])
        return self._project(u)

    def close(self) -> None:
        """Drop MKL's handle of M for the products, and free the factor if this object made it."""
        self._M_mkl = None
        if self.owned:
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


def frequency_response_modes(
    relief: InertiaRelief, loads: np.ndarray, shift: float, tolerance: float = 1e-10, max_iterations: int = 300
) -> np.ndarray:
    """Frequency-response attachment modes (S. Dietz): the elastic response to loads at omega^2 = shift.

    Solves (K - shift M) X = (I - M R R^T) F on the elastic subspace by the fixed point
    X <- K^+ (F + shift M X) with the inertia-relief factor already at hand (no second
    factorisation); it contracts by shift / omega_1^2 per step, so the shift must lie below the
    first elastic eigenvalue (half of it, the usual choice, halves the error per step).

    Parameters
    ----------
    loads : ndarray (n, k)
        Load patterns, N.
    shift : float
        omega^2 of the response, rad^2/s^2 (> 0).
    """
    F = loads.toarray() if sp.issparse(loads) else np.asarray(loads, dtype=float)
    X = relief.solve(F)
    for _ in range(max_iterations):
        X_new = relief.solve(F + shift * (relief.M @ X))
        change = np.linalg.norm(X_new - X) / max(np.linalg.norm(X_new), 1e-300)
        X = X_new
        if change < tolerance:
            return X
    raise SolverError(f"frequency-response modes did not converge in {max_iterations} steps: the shift "
                      f"{shift:.4g} rad^2/s^2 must lie below the first elastic eigenvalue")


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
