"""Compiled inner loops of assembly: element geometry, per-element contraction and scatter into a
node-pair pattern.

The element geometry (Jacobians, their determinants, physical shape gradients at quadrature
points) is a small fixed loop per element: numpy's einsum took 8.6 s over the passes of a
958 k-DOF reduction (assembly, stresses, geometric stiffness), its compiled form below a fraction
of that. The loop that contracts gradients into element matrices and adds them into the global
data is compiled with numba too. In numpy that step needs large temporaries and ``np.add.at``, whose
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


@njit(cache=True, nogil=True, error_model="numpy")  # (numpy's division: 1/0 is inf, not an exception)
def jacobian_geometry(
    nodes: np.ndarray, cells: np.ndarray, dN: np.ndarray, n_grad: int, det: np.ndarray, grad: np.ndarray,
) -> None:
    """det[e, q] = |J| at each of the points of dN, and grad[e, q, a, :] = dN_a/dx at the first
    ``n_grad`` of them, for the elements ``cells``.

    J_ij = sum_a x_a,i dN_a/dxi_j, and dN_a/dx_i = sum_j dN_a/dxi_j (J^-1)_ji by cofactors (a
    zero |J| gives infinities, caught by the caller's orientation check). Each element's sums
    run in a fixed order: the same bits whatever thread runs the element.

    nodes (N, 3) m; cells (e, n); dN (q, n, 3) reference gradients; det (e, q) out;
    grad (e, n_grad, n, 3) out, 1/m.
    """
    n_q, n_nodes = dN.shape[0], dN.shape[1]
    J = np.empty((3, 3))
    inv = np.empty((3, 3))
    for e in range(cells.shape[0]):
        for q in range(n_q):
            for i in range(3):
                for j in range(3):
                    J[i, j] = 0.0
            for a in range(n_nodes):
                node = cells[e, a]
                for i in range(3):
                    x = nodes[node, i]
                    for j in range(3):
                        J[i, j] += x * dN[q, a, j]
            c00 = J[1, 1] * J[2, 2] - J[1, 2] * J[2, 1]
            c10 = J[1, 2] * J[2, 0] - J[1, 0] * J[2, 2]
            c20 = J[1, 0] * J[2, 1] - J[1, 1] * J[2, 0]
            d = J[0, 0] * c00 + J[0, 1] * c10 + J[0, 2] * c20
            det[e, q] = d
            if q >= n_grad:
                continue
            inv[0, 0] = c00 / d
            inv[0, 1] = (J[0, 2] * J[2, 1] - J[0, 1] * J[2, 2]) / d
            inv[0, 2] = (J[0, 1] * J[1, 2] - J[0, 2] * J[1, 1]) / d
            inv[1, 0] = c10 / d
            inv[1, 1] = (J[0, 0] * J[2, 2] - J[0, 2] * J[2, 0]) / d
            inv[1, 2] = (J[0, 2] * J[1, 0] - J[0, 0] * J[1, 2]) / d
            inv[2, 0] = c20 / d
            inv[2, 1] = (J[0, 1] * J[2, 0] - J[0, 0] * J[2, 1]) / d
            inv[2, 2] = (J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]) / d
            for a in range(n_nodes):
                for i in range(3):
                    grad[e, q, a, i] = dN[q, a, 0] * inv[0, i] + dN[q, a, 1] * inv[1, i] + dN[q, a, 2] * inv[2, i]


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


@njit(cache=True, nogil=True)
def add_nodal_stresses(
    cells: np.ndarray, grad: np.ndarray, U: np.ndarray, row_of: np.ndarray, lam: np.ndarray, mu: np.ndarray,
    extrapolate: np.ndarray, edges: np.ndarray, position: np.ndarray, total: np.ndarray, count: np.ndarray,
) -> None:
    """Add each element's nodal stresses of m displacement fields into ``total`` at the wanted nodes.

    Per element: the displacement gradients H_ij = sum_a dN_a/dx_j u_a,i at its Gauss points,
    the isotropic stresses there (Voigt xx, yy, zz, yz, xz, xy), extrapolated to the corners
    (``extrapolate`` (4, q): corner values from Gauss values) and averaged onto the mid-edge nodes
    from the corners of ``edges`` (k, 2) (none for Tet4); each node with ``position`` >= 0 gets
    them added into total[position] (P, 6, m) and counted in count (P,).

    cells (e, n); grad (e, q, n, 3) 1/m; U (rows, 3, m) m, the nodes' displacements at rows
    ``row_of[node]``; lam, mu (e,) Pa. (Every element given is integrated: the caller passes
    those around the wanted nodes.)
    """
    n_el, n_q, n_nodes = grad.shape[0], grad.shape[1], grad.shape[2]
    m = U.shape[2]
    H = np.empty((n_q, 3, 3, m))
    gp = np.empty((n_q, 6, m))
    corner = np.empty((4, 6, m))
    for e in range(n_el):
        H[:] = 0.0
        for a in range(n_nodes):
            r = row_of[cells[e, a]]
            for q in range(n_q):
                for j in range(3):
                    g = grad[e, q, a, j]
                    for i in range(3):
                        for k in range(m):
                            H[q, i, j, k] += g * U[r, i, k]
        la, mu2, mu1 = lam[e], 2.0 * mu[e], mu[e]
        for q in range(n_q):
            for k in range(m):
                vol = H[q, 0, 0, k] + H[q, 1, 1, k] + H[q, 2, 2, k]
                gp[q, 0, k] = la * vol + mu2 * H[q, 0, 0, k]
                gp[q, 1, k] = la * vol + mu2 * H[q, 1, 1, k]
                gp[q, 2, k] = la * vol + mu2 * H[q, 2, 2, k]
                gp[q, 3, k] = mu1 * (H[q, 1, 2, k] + H[q, 2, 1, k])
                gp[q, 4, k] = mu1 * (H[q, 0, 2, k] + H[q, 2, 0, k])
                gp[q, 5, k] = mu1 * (H[q, 0, 1, k] + H[q, 1, 0, k])
        corner[:] = 0.0
        for c in range(4):
            for q in range(n_q):
                x = extrapolate[c, q]
                for s in range(6):
                    for k in range(m):
                        corner[c, s, k] += x * gp[q, s, k]
        for a in range(n_nodes):
            p = position[cells[e, a]]
            if p < 0:
                continue
            count[p] += 1.0
            if a < 4:
                for s in range(6):
                    for k in range(m):
                        total[p, s, k] += corner[a, s, k]
            else:
                c0, c1 = edges[a - 4, 0], edges[a - 4, 1]
                for s in range(6):
                    for k in range(m):
                        total[p, s, k] += 0.5 * (corner[c0, s, k] + corner[c1, s, k])
