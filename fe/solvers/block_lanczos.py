"""Block shift-invert Lanczos for the lowest eigenpairs of K x = lambda M x.

Why not ARPACK alone: ARPACK asks for one solve at a time, and with a sparse direct factor a block
of right-hand sides costs 4-5x less per vector (measured here with PARDISO: 100 right-hand sides
in 13 s as a block against 70 s one by one at 1.1 M DOF). This solver builds the Krylov space of
S = (K - sigma M)^-1 M block by block (16 vectors by default: PARDISO's solve pads a block to a
multiple of 8 columns anyway, see fe.solvers.linear.REPRODUCIBLE_RHS_MULTIPLE, so 12 costs as
much per block as 16. Measured at 1.1 M DOF, 60 modes, 12 and 16 alternated in one process: on
the double-precision inertia-relief flexibility, 320 solves in 20 blocks against 276 in 23,
solves 73-79 s against 84-97 s, orthogonalisation 40-43 against 34-37 s, in all 120-128 against
125-141 s; the mixed solve's single-precision search, see fe.solvers.eigen.MIXED_REFINEMENT_TOL.
Much larger blocks need many more vectors here, since the wanted eigenvalues of S span three
orders of magnitude: 24 took 288 solves where 12 took 216), keeps every
block M-orthogonal to all earlier ones (a local pass against the last two blocks, then one full
BLAS-3 pass, repeated only where the DGKS test asks), and takes Ritz pairs of the small
block-tridiagonal matrix.
A Ritz pair counts as converged when its Lanczos residual ||S x - theta x||_M = ||R_j y_j|| is
below ``tol * theta``; the space grows until the wanted pairs have converged.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from wheelflex.errors import SolverError

from .dense import (over_chunks, tall_gram, tall_grams_double, tall_matmul, tall_rmul_inplace,
                    tall_subtract)
from .products import block_product


def m_orthonormalise_gram(X: np.ndarray, MX: np.ndarray, overwrite: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Q with Q^T M Q = I spanning X, from Gram matrices only (Cholesky QR, twice where needed).

    For blocks whose columns are far from dependent (corrections already orthogonalised against
    the basis): the columns are scaled to unit M-norm, directions of the scaled Gram matrix below
    1e-13 of its largest eigenvalue are dropped, and a second pass restores orthogonality to
    rounding unless the first Gram matrix's eigenvalues lie within a factor 100. A 1.1 M x 70
    block takes well under a second this way against 4 s for a Householder QR, and no temporary
    larger than Q.

    ``overwrite``: X and M X may be overwritten; where no direction is dropped Q and M Q are then
    made in their memory (two fewer tall blocks at the peak of an eigen refinement: 1.2 GB at
    1.1 M DOF, 70 vectors).

    Returns Q (n, k) and M Q.
    """
    d = np.sqrt(np.maximum(np.einsum("ij,ij->j", X, MX), 0.0))
    live = d > 1e-14 * max(d.max(initial=0.0), np.finfo(float).tiny)
    if not live.all():  # (a copy of the block only where a column is dropped)
        X, MX, d = X[:, live], MX[:, live], d[live]
    G = tall_gram(X, MX) / np.outer(d, d)
    w, V = np.linalg.eigh(0.5 * (G + G.T))
    keep = w > 1e-13 * w.max(initial=0.0)
    W = (V[:, keep] / np.sqrt(w[keep])) / d[:, None]
    if overwrite and live.all() and keep.all():
        Q, MQ = tall_rmul_inplace(X, W), tall_rmul_inplace(MX, W)
    else:
        Q, MQ = tall_matmul(X, W), tall_matmul(MX, W)
    if keep.all() and w.min() > 1e-2 * w.max():
        # a block as well conditioned as nearly orthonormal vectors (a single-precision search's
        # Ritz vectors): one pass leaves Q^T M Q - I near eps * w.max / w.min, ~1e-14, and a second
        # would cost two more passes over both blocks (2.4 s at 1.1 M DOF, 70 vectors)
        return Q, MQ
    G = tall_gram(Q, MQ)
    L = np.linalg.cholesky(0.5 * (G + G.T))
    L_inv_T = sla.solve_triangular(L, np.eye(L.shape[0]), lower=True).T
    return tall_rmul_inplace(Q, L_inv_T), tall_rmul_inplace(MQ, L_inv_T)


#: Cholesky QR serves a float32 block whose M-Gram matrix has eigenvalues within this ratio of
#: each other (M-condition number up to 1e4): done twice with float64 sums, it is then as
#: accurate as float32 can store Q (the first pass leaves Q^T M Q - I near eps64 * cond^2 = 2e-8,
#: the second rounding level), and twice as fast as the row-chunked Householder QR: 0.18 s
#: against 0.36 s for a 1.1 M x 16 block here, most of it the Householder panels. Worse-
#: conditioned blocks (the near-dependent directions of a Lanczos space that is running out)
#: take the Householder path.
CHOLESKY_QR_MIN_RATIO = 1e-8
#: the same for a float64 block, stricter: the first pass then leaves Q^T M Q - I near
#: eps64 * 1e4 = 2e-12 before the second removes it. With the float32 limit, Cholesky QR moved
#: an undeflated solve's frequencies at its rounding floor (SuperLU, 26 k DOF: 4.3e-9 to 6.2e-9
#: from a deflated solve). On the double-precision free-free search of a 958 k-DOF reduction
#: (240 solves in 16-column blocks) every block took it: orthogonalisation 12.6 s against
#: 14.5-15.2 s, frequencies within 3e-13
CHOLESKY_QR_MIN_RATIO_DOUBLE = 1e-4
#: a float64 block whose M-Gram matrix has eigenvalues within this ratio (M-condition up to 100,
#: as most Lanczos blocks after the first few: 5-22 on the benchmark wheelset) takes one Cholesky
#: pass, which leaves Q^T M Q - I near eps64 * 100 = 2e-14, the second pass's own rounding level
#: (a float32 block keeps both: one pass of float32 products leaves some 1e-6, at the 1e-6
#: departure up to which the mixed solve's refinement takes its Ritz vectors as they are,
#: fe.solvers.refinement.NEARLY_ORTHONORMAL; with two passes they depart by about 1e-7)
CHOLESKY_QR_ONE_PASS_RATIO_DOUBLE = 1e-2


def cholesky_qr2(
    X: np.ndarray, MX: np.ndarray, floor: float, overwrite: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """X = Q R with Q^T M Q = I by Cholesky QR twice, or None where that is not safe.

    None means: X is neither float32 nor float64; or it has a column direction of Euclidean
    length within 10x of ``floor``, the caller's rank threshold (such a direction may have to be
    dropped, which needs the rank-revealing path); or its M-Gram matrix is worse conditioned
    than 1 / CHOLESKY_QR_MIN_RATIO (1 / CHOLESKY_QR_MIN_RATIO_DOUBLE for float64). The Gram
    matrices are summed in float64 (a float32 X's entries are exact there), so X is
    orthonormalised as accurately as its precision can store Q. Q and M Q (from the given M X:
    no sparse product) are new arrays of X's precision, or X's and M X's own memory with
    ``overwrite``; R (b, b) is upper triangular, float64. A float64 block within
    CHOLESKY_QR_ONE_PASS_RATIO_DOUBLE takes one pass.
    """
    b = X.shape[1]
    if b == 0 or X.dtype not in (np.float32, np.float64):
        return None
    min_ratio = CHOLESKY_QR_MIN_RATIO if X.dtype == np.float32 else CHOLESKY_QR_MIN_RATIO_DOUBLE
    E, G = tall_grams_double(X, X, MX)
    if not np.linalg.eigvalsh(E)[0] > (10.0 * floor) ** 2:
        return None
    G = 0.5 * (G + G.T)
    w = np.linalg.eigvalsh(G)
    if not w[0] >= min_ratio * w[-1] > 0.0:
        return None
    L = np.linalg.cholesky(G)
    to_first = sla.solve_triangular(L, np.eye(b), lower=True).T.astype(X.dtype)  # L^-T
    if overwrite:  # (fresh blocks of this size page-fault in: 0.03 s each at 1.1 M x 16)
        Q, MQ = tall_rmul_inplace(X, to_first), tall_rmul_inplace(MX, to_first)
    else:
        Q, MQ = tall_matmul(X, to_first), tall_matmul(MX, to_first)
    if X.dtype == np.float64 and w[0] >= CHOLESKY_QR_ONE_PASS_RATIO_DOUBLE * w[-1]:
        return Q, MQ, L.T
    (G,) = tall_grams_double(Q, MQ)
    L2 = np.linalg.cholesky(0.5 * (G + G.T))
    to_second = sla.solve_triangular(L2, np.eye(b), lower=True).T.astype(X.dtype)
    tall_rmul_inplace(Q, to_second)
    tall_rmul_inplace(MQ, to_second)
    return Q, MQ, L2.T @ L.T


def m_orthonormalise(
    X: np.ndarray, MX: np.ndarray, reference: float, rank_tol: float | None = None, chunk: int = 65536,
    overwrite: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """X = Q R with Q^T M Q = I, stably, given M X.

    A well-conditioned block, the usual case, is done by :func:`cholesky_qr2`. Otherwise a
    Householder QR with an SVD of its small triangle,
    X = U S V^T, gives an orthonormal, well-conditioned factor and reveals the rank (singular
    values below ``rank_tol * reference`` are dropped: those directions are already in the
    space); only then is the Gram matrix in M formed, whose condition is that of M alone. A Gram
    matrix of X itself squares X's condition number and would lose the small directions that
    Lanczos blocks are made of (hence the fast path's condition limit).
    M U = M X V S^-1 comes from the given M X, so no sparse product is spent here.

    The QR is taken by row chunks that stay in cache (TSQR: LAPACK's QR of a 1.1 M x 60 block is
    bound by memory traffic, 10 s here, against 4 s by chunks). Neither U nor M U is formed: the
    Gram matrix U^T M U = U_r^T (Q_e^T M X) V S^-1 comes from the chunks' small products, and
    Q = Q_e (U_r L^-T), M Q = M X (V S^-1 L^-T) are each one pass over the chunks (three passes
    over the block in all, against six when U, M U and Q_e were formed first).

    A float32 X (a single-precision search) gives float32 Q and M Q; the small factorisations are
    taken in float64 either way. ``rank_tol`` defaults to 1e-12 for float64 and 1e-6 for float32
    (about 16 float32 roundings: what the reorthogonalisation leaves of a dependent direction).

    ``overwrite``: X and M X may be overwritten (the fast path then makes Q and M Q in their memory).

    Returns Q (n, k), M Q and R (k, b).
    """
    n, b = X.shape
    dtype = X.dtype
    if rank_tol is None:
        rank_tol = 1e-6 if dtype == np.float32 else 1e-12
    fast = cholesky_qr2(X, MX, rank_tol * reference, overwrite)
    if fast is not None:
        return fast
    size = max(chunk, 2 * b)

    def factor(s: int, e: int) -> tuple:
        q, r = np.linalg.qr(X[s:e])
        return q, r, q.T @ MX[s:e]

    local = over_chunks(n, factor, size)  # per chunk: its orthonormal factor, triangle and q^T (M X) piece
    if len(local) == 1:
        Q2 = np.eye(local[0][1].shape[0])
        Re = local[0][1]
    else:
        Q2, Re = np.linalg.qr(np.vstack([r for _, r, _ in local]))
    offsets = np.cumsum([0] + [r.shape[0] for _, r, _ in local])
    QtMX = sum(Q2[o:o + r.shape[0]].T @ p for (_, r, p), o in zip(local, offsets[:-1])).astype(float)
    Ur, s, Vt = np.linalg.svd(Re.astype(float))
    keep = s > rank_tol * reference
    Ur, s, Vt = Ur[:, keep], s[keep], Vt[keep]
    to_mass = Vt.T / s  # M U = M X V S^-1
    G = Ur.T @ QtMX @ to_mass
    L = np.linalg.cholesky(0.5 * (G + G.T))
    L_inv_T = sla.solve_triangular(L, np.eye(L.shape[0]), lower=True).T
    to_basis = Ur @ L_inv_T  # Q = Q_e (U_r L^-T)
    Q = np.empty((n, s.size), dtype=dtype)

    def assemble(lo: int, hi: int) -> None:
        i = lo // size  # the same chunks as the factors'
        q, r, _ = local[i]
        Q[lo:hi] = q @ (Q2[offsets[i]:offsets[i] + r.shape[0]] @ to_basis).astype(dtype)
        local[i] = None  # each chunk's factor is freed once used

    over_chunks(n, assemble, size)
    MQ = tall_matmul(MX, (to_mass @ L_inv_T).astype(dtype))
    return Q, MQ, L.T @ (s[:, None] * Vt)


def block_lanczos(
    solve: Callable[[np.ndarray], np.ndarray],
    M: sp.spmatrix,
    n_wanted: int,
    sigma: float,
    block_size: int = 16,
    tol: float = 1e-10,
    max_dim: int | None = None,
    seed: int = 20261212,
    on_block: Callable[[int], None] | None = None,
    deflate: np.ndarray | None = None,
    timings: dict | None = None,
    dtype: type = np.float64,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Lowest ``n_wanted`` eigenpairs of K x = lambda M x above ``sigma``.

    Parameters
    ----------
    solve
        Applies (K - sigma M)^-1 to a block (n, b).
    M
        Mass matrix (n, n).
    n_wanted
        Eigenpairs wanted (rigid-body modes included, if any).
    sigma
        The shift used by ``solve``, rad^2/s^2.
    block_size
        Right-hand sides per solve.
    tol
        Relative Lanczos residual at which a Ritz pair is converged; the eigenvalue error is
        then below about tol^2 relative (symmetric problem), the vector angle about tol / gap.
    max_dim
        Largest Krylov dimension before giving up (default: max(8 n_wanted, 200, 16 blocks),
        capped by n: a coarse 18-mode model needed more than 12 blocks of 16).
    seed
        Start block seed: the same inputs give the same result.
    on_block
        Called with the number of right-hand sides of each block solve (progress display).
    deflate : ndarray (n, r), optional
        M-orthonormal vectors kept out of the Krylov space (the known rigid-body modes of a free
        body). Without them, the rigid modes' huge shift-inverted eigenvalues 1/|sigma| set a
        rounding floor eps * 1/|sigma| on every residual.
    timings : dict, optional
        Filled with seconds spent in 'solves' and in 'orthogonalisation'.
    dtype
        float64, or float32 for a search whose results are refined afterwards (the operator of
        a single-precision factor, :func:`fe.solvers.refinement.rayleigh_ritz_refinement`): the
        basis, M's product and the solves are then in single precision, half the memory and
        memory traffic, and ``solve`` is given float32 blocks; the returned vectors are then
        float32 too. The small block-tridiagonal matrix and its eigenpairs are float64 either
        way; the residual test is that of the recurrence, which single-precision rounding does
        not bound from below.

    Returns
    -------
    eigenvalues : ndarray (n_wanted,)
        lambda, ascending.
    vectors : ndarray (n, n_wanted)
        M-orthonormal eigenvectors, of ``dtype``.
    n_solves : int
        Right-hand sides solved.
    """
    n = M.shape[0]
    dtype = np.dtype(dtype)
    if dtype not in (np.float64, np.float32):
        raise ValueError(f"block Lanczos runs in float64 or float32, not {dtype}")
    M = block_product(M, dtype)
    max_dim = min(max_dim or max(8 * n_wanted, 200, 16 * block_size), n)
    b = min(block_size, max(1, n // 4))
    rng = np.random.default_rng(seed)
    D = np.zeros((n, 0), dtype=dtype) if deflate is None else np.asarray(deflate, dtype=dtype)
    r = D.shape[1]
    # The basis lives in one Fortran array (column slices contiguous for BLAS, no re-stacking;
    # untouched columns cost no memory). M V is not stored: V^T M W = V^T (M W) since M = M^T,
    # which halves the memory of the largest array here.
    V = np.empty((n, r + max_dim + b), order="F", dtype=dtype)
    V[:, :r] = D
    X = rng.standard_normal((n, b)).astype(dtype)
    for _ in range(2):
        X -= D @ (D.T @ (M @ X))
    Q, MQ, _ = m_orthonormalise(X, M @ X, np.linalg.norm(X))
    MQ_previous = np.zeros((n, 0), dtype=dtype)
    k = r + Q.shape[1]  # columns of V in use
    V[:, r:k] = Q
    block = slice(0, Q.shape[1])  # the current block, in Lanczos (H) numbering
    H = np.zeros((max_dim + b, max_dim + b))
    n_solves = 0
    theta_max = 0.0
    t_solve = t_orth = 0.0
    while True:
        t0 = time.perf_counter()
        W = np.asarray(solve(MQ), dtype=dtype)  # S Q_j = (K - sigma M)^-1 M Q_j
        t1 = time.perf_counter()
        t_solve += t1 - t0
        scale = float(np.linalg.norm(W))  # Frobenius: a rank reference, no SVD of the tall block
        n_solves += W.shape[1]
        if on_block is not None:
            on_block(W.shape[1])
        # In exact arithmetic S Q_j only has components along Q_j and Q_{j-1}: take those out first
        # (cheap, and M W follows from the kept M Q blocks), so that the full pass against all of
        # V only removes rounding-level parts and one pass is enough (DGKS check: a second pass
        # where a vector still shrank by more than 1/sqrt(2)).
        MW = M @ W
        local = slice(k - MQ.shape[1] - MQ_previous.shape[1], k)
        coeff = np.zeros((k, W.shape[1]))
        coeff[local] = tall_gram(V[:, local], MW)
        tall_subtract(W, V[:, local], coeff[local])
        split = local.start + MQ_previous.shape[1]
        tall_subtract(MW, MQ_previous, coeff[local.start:split])  # (no stacked copy of the two)
        tall_subtract(MW, MQ, coeff[split:k])
        for _ in range(2):
            before = np.sqrt(np.abs(np.einsum("ij,ij->j", W, MW)))
            c = tall_gram(V[:, :k], MW)
            tall_subtract(W, V[:, :k], c)
            coeff += c
            MW = M @ W
            after = np.sqrt(np.abs(np.einsum("ij,ij->j", W, MW)))
            if np.all(after >= 0.7071 * before):
                break
        coeff = coeff[r:]  # projections on the deflated vectors are not part of H
        MQ_previous = MQ
        Qn, MQ, R = m_orthonormalise(W, MW, scale, overwrite=True)
        t_orth += time.perf_counter() - t1
        dim = k - r
        H[:dim, block] = coeff
        H[block, :dim] = coeff.T  # S is M-self-adjoint: H is symmetric
        theta, Y = np.linalg.eigh(H[:dim, :dim])
        order = np.argsort(theta)[::-1][:n_wanted]
        theta, Y = theta[order], Y[:, order]
        # residual of the Krylov relation S V y - theta V y = Q_{j+1} R y_last, against the
        # requested accuracy or, if larger, the rounding floor of the largest theta seen
        resid = np.linalg.norm(R @ Y[block, :], axis=0) if R.size else np.zeros(theta.size)
        theta_max = max(theta_max, np.abs(theta).max())
        floor = 1e3 * np.finfo(float).eps * theta_max
        ok = resid <= np.maximum(tol * np.abs(theta), floor)
        converged = theta.size >= n_wanted and bool(np.all(ok))
        if converged or Qn.shape[1] == 0 or dim + Qn.shape[1] > max_dim:
            break
        new = slice(dim, dim + Qn.shape[1])
        H[new, block] = R
        H[block, new] = R.T
        V[:, k : k + Qn.shape[1]] = Qn
        k += Qn.shape[1]
        block = new
    if timings is not None:
        timings.update(solves=t_solve, orthogonalisation=t_orth)
    if not converged:
        done = int(np.sum(ok))
        raise SolverError(
            f"block Lanczos did not converge: {done} of {n_wanted} eigenpairs within the Krylov "
            f"dimension {dim} (largest relative residual {np.max(resid / np.abs(theta)):.1e}); "
            "allow a larger subspace or ask for fewer modes"
        )
    eigenvalues = sigma + 1.0 / theta
    idx = np.argsort(eigenvalues)
    # Y's rows follow the Lanczos blocks, not the deflated vectors; its columns are put in order
    # first, so that no reordered copy of the vectors is made beside them and the basis
    vectors = tall_matmul(V[:, r:k], Y[:, idx].astype(dtype))
    return eigenvalues[idx], vectors, n_solves
