"""Compiled inner loops of assembly: per-element contraction and scatter into a node-pair pattern.

The element geometry (Jacobians, shape gradients) stays vectorised numpy in :mod:`fe.geometry`;
only the loop that contracts gradients into element matrices and adds them into the global data
is compiled with numba. In numpy that step needs large temporaries and ``np.add.at``, whose
random access grows slow on big meshes (8 k elements/s at 0.8 M DOF, against about 100 k
elements/s here). Each kernel finds the entry of node pair (a, b) by binary search in row a of
the CSR pattern, so no global key array is kept.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, inline="always")
def _entry(indptr: np.ndarray, indices: np.ndarray, row: int, col: int) -> int:
    lo, hi = indptr[row], indptr[row + 1]
    while lo < hi:
        mid = (lo + hi) // 2
        if indices[mid] < col:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, nogil=True)
def scatter_isotropic_stiffness(
    cells: np.ndarray, grad: np.ndarray, w: np.ndarray, lam: np.ndarray, mu: np.ndarray,
    indptr: np.ndarray, indices: np.ndarray, blocks: np.ndarray,
) -> None:
    """blocks[entry(a, b)] += K_ab (3x3, row-major) for each element.

    K_ab,ij = sum_q w_q (lam g_a,i g_b,j + mu g_a,j g_b,i + mu delta_ij g_a . g_b)

    cells (e, n) node indices; grad (e, q, n, 3) physical gradients; w (e, q) |J| times weights;
    lam, mu (e,) Lame constants; blocks (nnz, 9) the pattern's block data.
    """
    n_el, n_q, n_nodes = grad.shape[0], grad.shape[1], grad.shape[2]
    k = np.empty(9)
    for e in range(n_el):
        for a in range(n_nodes):
            row = cells[e, a]
            for b in range(a, n_nodes):  # K_ba = K_ab^T: compute each pair once
                k[:] = 0.0
                for q in range(n_q):
                    wl = w[e, q] * lam[e]
                    wm = w[e, q] * mu[e]
                    ga0, ga1, ga2 = grad[e, q, a, 0], grad[e, q, a, 1], grad[e, q, a, 2]
                    gb0, gb1, gb2 = grad[e, q, b, 0], grad[e, q, b, 1], grad[e, q, b, 2]
                    d = wm * (ga0 * gb0 + ga1 * gb1 + ga2 * gb2)
                    k[0] += wl * ga0 * gb0 + wm * ga0 * gb0 + d
                    k[1] += wl * ga0 * gb1 + wm * ga1 * gb0
                    k[2] += wl * ga0 * gb2 + wm * ga2 * gb0
                    k[3] += wl * ga1 * gb0 + wm * ga0 * gb1
                    k[4] += wl * ga1 * gb1 + wm * ga1 * gb1 + d
                    k[5] += wl * ga1 * gb2 + wm * ga2 * gb1
                    k[6] += wl * ga2 * gb0 + wm * ga0 * gb2
                    k[7] += wl * ga2 * gb1 + wm * ga1 * gb2
                    k[8] += wl * ga2 * gb2 + wm * ga2 * gb2 + d
                p = _entry(indptr, indices, row, cells[e, b])
                for t in range(9):
                    blocks[p, t] += k[t]
                if b != a:
                    p = _entry(indptr, indices, cells[e, b], row)
                    for i in range(3):
                        for j in range(3):
                            blocks[p, 3 * i + j] += k[3 * j + i]


@njit(cache=True, nogil=True)
def scatter_scalar(
    cells: np.ndarray, element_matrices: np.ndarray, indptr: np.ndarray, indices: np.ndarray, data: np.ndarray
) -> None:
    """data[entry(a, b)] += element_matrices[e, a, b] (a scalar node-pair matrix per element)."""
    n_el, n_nodes = cells.shape
    for e in range(n_el):
        for a in range(n_nodes):
            row = cells[e, a]
            for b in range(n_nodes):
                data[_entry(indptr, indices, row, cells[e, b])] += element_matrices[e, a, b]
