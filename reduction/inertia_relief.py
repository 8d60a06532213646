"""Modal + residual flexibility: free-free modes plus inertia-relief attachment modes.

A unit load f at an interface DOF cannot be applied statically to a free body. Inertia relief
balances it by the rigid-body inertia forces it causes, f_bal = (I - M R R^T) f with R the
M-orthonormal rigid modes; the balanced load is solved on any statically determinate (3-2-1)
support, and the rigid part is projected out, u = (I - R R^T M) K_support^-1 f_bal. The result
does not depend on which support was chosen (a test checks it).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from fe.solvers import factorize, free_modes
from fe.solvers.dense import tall_gram, tall_subtract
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


def rigid_support(rigid_modes: np.ndarray) -> np.ndarray:
    """Six DOFs that hold a free body's rigid motions best, for any model (coupled ones too, whose
    DOFs are not all node translations): the rows of R that a column-pivoted QR of R^T picks, so
    that R restricted to them is as far from singular as a greedy choice gets. Sorted.

    Raises :class:`SolverError` if no six DOFs hold the six motions (R not of rank 6)."""
    R = np.asarray(rigid_modes, dtype=float)
    if R.ndim != 2 or R.shape[1] != 6:
        raise ValueError(f"six rigid-body modes are needed, got shape {R.shape}")
    upper, pivots = scipy.linalg.qr(R.T, mode="r", pivoting=True)
    diagonal = np.abs(np.diag(upper[:, :6]))
    if diagonal.min() <= 1e-8 * diagonal.max():
        raise SolverError("the rigid-body modes are linearly dependent: no 3-2-1 support holds them")
    return np.sort(pivots[:6])


def held_on(K: sp.spmatrix, dofs: np.ndarray) -> sp.csr_matrix:
    """K with the rows and columns of ``dofs`` replaced by those of the identity: a system of
    the full size whose solution is zero at ``dofs`` and K's restricted one elsewhere (for a
    right-hand side that is zero at ``dofs``). Solves then need no gather or scatter of the
    free rows, each an (n, k) copy.

    K's pattern is kept (the cleared entries stay as explicit zeros, so the held matrix is made
    of the same whole 3 x 3 node blocks for PARDISO's block form), and the unit diagonal goes
    into K's own diagonal entries: one copy of K and one pass over its column indices, where
    ``np.isin`` over them and scipy's sum with the identity took 3-4 s at 958 k DOF."""
    A = sp.csr_matrix(K, dtype=float, copy=True)
    if not A.has_sorted_indices:
        A.sort_indices()
    dofs = np.asarray(dofs, dtype=np.int64)
    held = np.zeros(A.shape[0], dtype=bool)
    held[dofs] = True
    A.data[held[A.indices]] = 0.0  # the columns
    missing = []
    for d in dofs:
        a, b = A.indptr[d], A.indptr[d + 1]
        A.data[a:b] = 0.0  # the row
        k = a + int(np.searchsorted(A.indices[a:b], d))
        if k < b and A.indices[k] == d:
            A.data[k] = 1.0
        else:
            missing.append(d)
    if missing:  # (no stored diagonal entry: add one)
        missing = np.array(missing, dtype=np.int64)
        A = (A + sp.csr_matrix((np.ones(missing.size), (missing, missing)), shape=A.shape)).tocsr()
    return A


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
    removes the rigid part, u = (I - R R^T M) K_support^-1 (I - M R R^T) F: one solve per load,
    exact. The same operator, the flexibility G = (I - R R^T M) K_support^-1 (I - M R R^T) of the
    elastic motions, is the free body's eigen operator at shift 0 (G M phi = phi / omega^2 for
    the elastic modes, 0 for the rigid ones), so an eigen solve can share the factor
    (:func:`fe.solvers.free_modes` with ``flexibility=``).

    Parameters
    ----------
    rigid_modes : ndarray (n, 6)
        M-orthonormal rigid-body modes.
    support
        Six DOFs of a statically determinate support (:func:`statically_determinate_support`,
        :func:`rigid_support`).
    block
        Columns solved at a time.
    fill_order : ndarray, optional
        A fill-reducing order of K's node blocks for the factor
        (:func:`fe.solvers.ordering.node_nested_dissection`); by default the factor makes its own.
    T_inverse : sparse (n, n), optional
        Given, K is the stiffness in other variables u = T q, T invertible with this inverse
        (:attr:`reduction.interfaces.CoupledModel.T_inverse`: K the full model's, q the coupled
        DOFs): M, rigid_modes, the loads and the responses are in q, ``support`` is six DOFs of u
        (:func:`rigid_support` of T R), and each solve is T^-1 K_support^-1 T^-T. Why: the
        coupled stiffness T^T K T of a wheelset's RBE3 journals holds a dense block coupling all
        slave DOFs of each (28 M of its 111 M entries at 1.1 M DOF), whose factor took 42 s and
        6.30 GB against 36 s and 5.75 GB for K's; the solves cost the same.
    """

    def __init__(self, K: sp.spmatrix, M: sp.spmatrix, rigid_modes: np.ndarray, support: np.ndarray,
                 solver: str | None = None, block: int = 128, fill_order: np.ndarray | None = None,
                 T_inverse: sp.spmatrix | None = None) -> None:
        self.block = block
        self.M = M
        self.R = np.asarray(rigid_modes)
        self._MR = np.asarray(block_product(M) @ self.R)
        self.support = np.asarray(support, dtype=np.int64)
        self._from_solved = self._to_solved = None  # q <- u and u <- q (loads: T^-T), with T_inverse
        if T_inverse is not None:
            if T_inverse.shape != (self.R.shape[0], K.shape[0]) or K.shape[0] != self.R.shape[0]:
                raise ValueError(f"a change of variables of shape {T_inverse.shape} for a stiffness of "
                                 f"{K.shape} and {self.R.shape[0]} coupled DOFs")
            # (MKL's threaded products: scipy's took 0.07-0.09 s a 16-column block at 1.1 M DOF, 0.03)
            self._from_solved = block_product(sp.csr_matrix(T_inverse))
            self._to_solved = block_product(sp.csr_matrix(T_inverse.T))
        try:
            self.factor = factorize(held_on(K, self.support), spd=True, solver=solver, fill_order=fill_order)
        except SolverError:
            # six supports hold the six rigid motions: a singular rest is a motion they do not hold
            raise SolverError("the body on a 3-2-1 support is singular: a mechanism or parts that are not "
                              "connected (more than six zero-energy motions)") from None

    @property
    def name(self) -> str:
        """The direct solver of the supported factor."""
        return f"{self.factor.name} (3-2-1 support)"

    def balance(self, F: np.ndarray) -> np.ndarray:
        """The load minus the rigid-body inertia forces it causes (a new array). By row chunks on
        both threads: as two plain products and a difference it took 2.1 s of a 958 k-DOF
        reduction's free-free search (240 columns)."""
        F = np.asarray(F, dtype=float)
        out = F.copy() if F.ndim == 2 else F.reshape(-1, 1).copy()
        self._balance_in_place(out)
        return out if F.ndim == 2 else out[:, 0]

    def _balance_in_place(self, F: np.ndarray) -> None:
        tall_subtract(F, self._MR, tall_gram(self.R, F))

    def solve(self, F, chunk: int | None = None, out: np.ndarray | None = None) -> np.ndarray:
        """Elastic static response (n, k) or (n,) to loads F (N), rigid part removed (m).

        Columns are solved ``chunk`` (default ``block``) at a time, as one block right-hand side
        each, so the temporaries stay a few (n, chunk) blocks; ``out`` (n, k) receives the result."""
        chunk = chunk or self.block
        if F.ndim == 1:
            return self.solve(F.reshape(-1, 1) if not sp.issparse(F) else F, chunk)[:, 0]
        if out is None and F.shape[1] <= chunk:
            return self._solve_block(F)  # (an eigen solve's block: no second (n, k) array)
        U = np.empty(F.shape) if out is None else out
        self.solve_into(F, [U], chunk)
        return U

    def solve_into(self, F, outs: list[np.ndarray], chunk: int | None = None) -> None:
        """Elastic static responses to loads F (n, k), written column by column into ``outs``,
        arrays (n, k_i) with sum k_i = k, in order; ``chunk`` (default ``block``) columns are
        solved at a time whatever array they go to. Why: a supported factor's block solve costs
        about as much for 8 columns as for 2 (0.6 s for one, 1.6-1.7 s for 2 to 8, 4.4-4.7 s for
        32 at 958 k DOF), so the load cases of several steps are best solved together."""
        widths = [o.shape[1] for o in outs]
        if sum(widths) != F.shape[1] or any(o.shape[0] != F.shape[0] for o in outs):
            raise ValueError(f"outputs of {[o.shape for o in outs]} for loads of shape {F.shape}")
        chunk = chunk or self.block
        edges = np.cumsum([0] + widths)
        for start in range(0, F.shape[1], chunk):
            stop = min(start + chunk, F.shape[1])
            U = self._solve_block(F[:, start:stop])
            for out, first, last in zip(outs, edges[:-1], edges[1:]):
                lo, hi = max(first, start), min(last, stop)
                if lo < hi:
                    out[:, lo - first:hi - first] = U[:, lo - start:hi - start]

    def _solve_block(self, F) -> np.ndarray:
        # (one new array for the balanced load: a sparse block's dense form, or a copy of a dense one)
        F_bal = F.toarray() if sp.issparse(F) else np.array(F, dtype=float)
        self._balance_in_place(F_bal)
        if self._to_solved is not None:
            # T^-T of a balanced load is balanced in u (its rigid modes are T R), so the support
            # still carries nothing, and T^-1 of u's response solves K_q x = F_bal
            F_bal = self._to_solved @ F_bal
        F_bal[self.support] = 0.0  # the support rows of the held matrix are the identity: u = 0 there
        u = self.factor.solve(F_bal)
        del F_bal
        if self._from_solved is not None:
            u = self._from_solved @ u
        return self._project(u)

    def _project(self, u: np.ndarray) -> np.ndarray:
        """u - R R^T M u, in place on u; R^T M u = (M R)^T u needs no product with M."""
        tall_subtract(u, self.R, tall_gram(self._MR, u))
        return u

    def close(self) -> None:
        """Free the factor."""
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
