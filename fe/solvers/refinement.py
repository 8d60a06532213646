"""Exact eigenpairs from approximate ones: Rayleigh-Ritz with the true K and M, then Davidson steps.

Why: a shift-invert search run on a single-precision factor of K - sigma M (half the time and
memory of a double one) finds a subspace that holds the wanted modes almost as well as an exact
one, but its own Ritz values are off by about a per cent. Projecting the true K and M onto that
subspace (Rayleigh-Ritz) gives eigenvalues good to about 1e-7 at once; each Davidson step then
adds the corrections t_i = P (K x_i - theta_i M x_i), P the approximate inverse, and projects
again. The residuals are formed with the true matrices, so the fixed point is the exact
eigenproblem whatever the accuracy of P (which only sets the speed). Measured on a 0.33 M-DOF
wheelset, 60 modes: 1.7e-7 after the first projection, 1e-10 after one step.

Converged means that no wanted eigenvalue moved by more than ``tol`` (relative) in the last
step: with the steps' quadratic convergence, the error left is far below the last change.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from wheelflex.errors import SolverError

from .block_lanczos import m_orthonormalise_gram
from .dense import tall_gram, tall_matmul, tall_rmul_inplace, tall_subtract
from .products import block_product


#: a start basis B with |B^T M B - I| up to this is used as it is (the Ritz pairs from the pencil
#: (B^T K B, B^T M B)) instead of being M-orthonormalised first: the projections of the
#: corrections against it, two passes of T -= B (M B)^T T, then leave a part of about this squared
#: along B (1e-12). A single-precision search's Ritz vectors depart by about 1e-7; their
#: orthonormalisation took 0.8 s at 1.1 M DOF, 70 vectors
NEARLY_ORTHONORMAL = 1e-6


def _project_out(T: np.ndarray, bases: list[tuple[np.ndarray, np.ndarray]]) -> None:
    """T -= B (MB)^T T for each pair (B, MB), twice (classical Gram-Schmidt, repeated): B M-orthonormal,
    or within NEARLY_ORTHONORMAL of it, whose first pass's leftover the second removes."""
    for _ in range(2):
        for B, MB in bases:
            if B.shape[1]:
                tall_subtract(T, B, tall_gram(MB, T))


def _combine(A: np.ndarray, B: np.ndarray, YA: np.ndarray, YB: np.ndarray) -> np.ndarray:
    """A YA + B YB for tall A, B."""
    out = tall_matmul(A, YA)
    tall_subtract(out, B, -YB)
    return out


def _relative_residuals(KX: np.ndarray, MB: np.ndarray, MT: np.ndarray, old_part: np.ndarray,
                        new_part: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """||K x_i - theta_i M x_i|| / ||K x_i|| for X = B old_part + T new_part, from K X and the kept
    M B, M T (K X is overwritten by the residuals)."""
    # (column norms by einsum: numpy's norm along an axis makes a temporary of the block's size)
    scale = np.maximum(np.sqrt(np.einsum("ij,ij->j", KX, KX)), np.finfo(float).tiny)
    tall_subtract(KX, MB, old_part * theta)
    tall_subtract(KX, MT, new_part * theta)
    return np.sqrt(np.einsum("ij,ij->j", KX, KX)) / scale


def rayleigh_ritz_refinement(
    K: sp.spmatrix,
    M: sp.spmatrix,
    X: np.ndarray,
    solve: Callable[[np.ndarray], np.ndarray],
    n_wanted: int,
    deflate: np.ndarray | None = None,
    tol: float = 1e-6,
    max_steps: int = 8,
    zero_level: float = 0.0,
    on_block: Callable[[int], None] | None = None,
    timings: dict | None = None,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Lowest ``n_wanted`` eigenpairs of K x = lambda M x from approximate eigenvectors X.

    Parameters
    ----------
    K, M : sparse matrices, shape (n, n)
        Stiffness (N/m) and mass (kg).
    X : ndarray, shape (n, m)
        Approximate eigenvectors, m >= n_wanted; the m - n_wanted beyond the wanted ones are
        guard vectors that speed up the highest wanted pairs.
    solve
        Applies an approximation of (K - sigma M)^-1 to a block (n, b), sigma below the wanted
        eigenvalues.
    deflate : ndarray (n, r), optional
        M-orthonormal vectors kept out of the search (the rigid-body modes of a free body).
    tol
        Largest relative change of a wanted eigenvalue in the last step.
    max_steps
        Davidson steps before giving up with a :class:`SolverError`.
    zero_level
        Eigenvalues below this (rad^2/s^2) count as zero, their change as absolute against it (the
        extra rigid modes of a mechanism have no relative accuracy).
    on_block
        Called with the number of right-hand sides of each solve (progress display).
    timings
        Filled with 'refinement_steps' and 'refinement' (seconds).

    Returns
    -------
    eigenvalues : ndarray (n_wanted,)
        lambda, rad^2/s^2, ascending.
    vectors : ndarray (n, n_wanted)
        M-orthonormal eigenvectors.
    n_solves : int
        Right-hand sides solved.
    residuals : ndarray (n_wanted,)
        ||K x_i - lambda_i M x_i|| / ||K x_i|| of the returned pairs (from the products the last
        step formed anyway: no further pass over K and M).
    """
    t0 = time.perf_counter()
    K, M = block_product(K), block_product(M)
    m = X.shape[1]
    if m < n_wanted:
        raise ValueError(f"{m} start vectors for {n_wanted} wanted eigenpairs")
    D = np.zeros((X.shape[0], 0)) if deflate is None else np.asarray(deflate, dtype=float)
    MD = M @ D if D.shape[1] else D
    B = np.array(X, dtype=float)
    _project_out(B, [(D, MD)])
    # The search basis B stays as it is, with K B and M B; the Ritz vectors X = B Y are kept
    # through their small coefficients Y and formed only at the end (or when a further step
    # needs a new basis): rotating three tall blocks after every projection cost as much as
    # the products themselves and held three more blocks in memory.
    MB = M @ B
    BMB = tall_gram(B, MB)
    departure = np.abs(BMB - np.eye(m)).max()
    if departure > NEARLY_ORTHONORMAL:
        B, MB = m_orthonormalise_gram(B, MB, overwrite=True)
        BMB = np.eye(m)
    KB = K @ B
    BKB = tall_gram(B, KB)
    # the Ritz pairs of the pencil (B^T K B, B^T M B): Y^T (B^T M B) Y = I makes X = B Y
    # M-orthonormal however far B is (within NEARLY_ORTHONORMAL) from it
    theta, Y = sla.eigh(0.5 * (BKB + BKB.T), 0.5 * (BMB + BMB.T))
    n_solves = 0
    change = np.inf
    for step in range(1, max_steps + 1):
        residual = tall_matmul(KB, Y)  # K X - M X theta
        tall_subtract(residual, MB, Y * theta)
        T = solve(residual)
        del residual
        n_solves += T.shape[1]
        if on_block is not None:
            on_block(T.shape[1])
        _project_out(T, [(D, MD), (B, MB)])  # span B = span X
        T, MT = m_orthonormalise_gram(T, M @ T, overwrite=True)
        # the pencil on the M-orthonormal basis [X, T]: X^T K X = diag(theta), X^T K T = Y^T (K B)^T T.
        # K T and M T are kept for the residuals of the result (six tall blocks at the peak: 3.7 GB
        # at 1.1 M DOF, 70 vectors); a further step (rare) forms K and M times its new basis instead.
        KT = K @ T
        XKT = Y.T @ tall_gram(KB, T)
        TKT = tall_gram(T, KT)
        H = np.block([[np.diag(theta), XKT], [XKT.T, 0.5 * (TKT + TKT.T)]])
        new_theta, Z = np.linalg.eigh(H)
        new_theta, Z = new_theta[:m], Z[:, :m]
        m_old = B.shape[1]
        scale = np.maximum(np.abs(new_theta[:n_wanted]), max(zero_level, 1e-12 * np.abs(new_theta).max()))
        change = np.abs(new_theta[:n_wanted] - theta[:n_wanted]) / scale
        theta = new_theta
        if timings is not None:
            timings.setdefault("refinement_changes", []).append(float(change.max()))
        if change.max() <= tol:
            # only the wanted vectors are formed: X_new = B (Y Z_1) + T Z_2
            wanted = Z[:, :n_wanted]
            old_part, new_part = Y @ wanted[:m_old], wanted[m_old:]
            # K X = K B (Y Z_1) + K T Z_2 made in K T's memory, then the residuals in place of it
            # (at most six tall blocks live at once, where forming X first made eight)
            KX = tall_rmul_inplace(KT, new_part)
            tall_subtract(KX, KB, -old_part)
            residuals = _relative_residuals(KX, MB, MT, old_part, new_part, theta[:n_wanted])
            del KX, KT, MT, KB, MB
            X = _combine(B, T, old_part, new_part)
            break
        # a further step works in the basis of the new Ritz vectors
        del KB, MB, KT, MT
        B = _combine(B, T, Y @ Z[:m_old], Z[m_old:])
        del T
        KB, MB = K @ B, M @ B
        Y = np.eye(B.shape[1])
    else:
        raise SolverError(
            f"eigen refinement did not converge in {max_steps} steps: largest relative eigenvalue change "
            f"{change.max():.1e}, tolerance {tol:.0e}"
        )
    if timings is not None:
        timings.update(refinement_steps=step, refinement=time.perf_counter() - t0)
    return theta[:n_wanted], X, n_solves, residuals
