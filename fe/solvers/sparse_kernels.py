"""Compiled pattern operations on CSR matrices that feed a factorisation.

Why: before each factorisation of a 1.1 M-DOF K - sigma M, scipy spent 3.1 s on the sum (its
generic merge allocates for both patterns, then prunes) and 3.0 s turning the result into the
upper block triangle PARDISO reads (a bound check, a BSR conversion, then a selection of the
upper blocks): 6 s of a 30-40 s factorisation. These kernels do the same in one merge each.

The sum drops entries that are exactly zero, as scipy's does: a factorisation's ordering
works on the pattern, and a single-precision factor of a barely definite K - sigma M can break
down or not with the pattern (two cancelled entries of a test bar made the difference). The
block form stores the zeros of partly filled blocks, as scipy's conversion does.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import njit

from .dense import over_chunks

#: rows per chunk of the compiled row loops, shared among threads
ROWS = 65536


@njit(cache=True, nogil=True)
def _sum_row_counts(start, stop, a_ptr, a_idx, b_ptr, b_idx, counts):
    for row in range(start, stop):
        i, i_end = a_ptr[row], a_ptr[row + 1]
        j, j_end = b_ptr[row], b_ptr[row + 1]
        c = 0
        while i < i_end and j < j_end:
            if a_idx[i] < b_idx[j]:
                i += 1
            elif a_idx[i] > b_idx[j]:
                j += 1
            else:
                i += 1
                j += 1
            c += 1
        counts[row] = c + (i_end - i) + (j_end - j)


@njit(cache=True, nogil=True)
def _sum_rows(start, stop, a_ptr, a_idx, a_val, b_ptr, b_idx, b_val, beta, ptr, idx, val):
    for row in range(start, stop):
        i, i_end = a_ptr[row], a_ptr[row + 1]
        j, j_end = b_ptr[row], b_ptr[row + 1]
        k = ptr[row]
        while i < i_end or j < j_end:
            if j >= j_end or (i < i_end and a_idx[i] < b_idx[j]):
                idx[k] = a_idx[i]
                val[k] = a_val[i]
                i += 1
            elif i >= i_end or a_idx[i] > b_idx[j]:
                idx[k] = b_idx[j]
                val[k] = beta * b_val[j]
                j += 1
            else:
                idx[k] = a_idx[i]
                val[k] = a_val[i] + beta * b_val[j]
                i += 1
                j += 1
            k += 1


def _sorted_csr(A: sp.spmatrix) -> sp.csr_matrix:
    A = sp.csr_matrix(A)
    if A.dtype != np.float64:
        A = A.astype(np.float64)
    if not A.has_sorted_indices:
        A = A.sorted_indices()
    return A


def linear_combination(A: sp.spmatrix, B: sp.spmatrix, beta: float) -> sp.csr_matrix:
    """A + beta B in CSR with sorted columns (float64), without entries that are exactly zero
    (scipy's A + beta * B, which takes about seven times as long at 1.1 M DOF)."""
    if A.shape != B.shape:
        raise ValueError(f"shapes {A.shape} and {B.shape} differ")
    A, B = _sorted_csr(A), _sorted_csr(B)
    n = A.shape[0]
    counts = np.empty(n, dtype=np.int64)
    # rows shared among threads (each row's result is its own: the same bits with any number)
    over_chunks(n, lambda a, b: _sum_row_counts(a, b, A.indptr, A.indices, B.indptr, B.indices, counts), ROWS)
    indptr = np.zeros(A.shape[0] + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    index_type = np.int32 if A.shape[1] < 2**31 else np.int64
    indices = np.empty(indptr[-1], dtype=index_type)
    data = np.empty(indptr[-1], dtype=np.float64)
    over_chunks(n, lambda a, b: _sum_rows(a, b, A.indptr, A.indices, A.data, B.indptr, B.indices, B.data, float(beta),
                                          indptr, indices, data), ROWS)
    if indptr[-1] < 2**31:
        indptr = indptr.astype(np.int32)
    out = sp.csr_matrix((data, indices, indptr), shape=A.shape)
    out.has_sorted_indices = True
    if not np.all(data):
        out.eliminate_zeros()
    return out


@njit(cache=True, nogil=True)
def _next_block(idx, size, pos, end):
    """The smallest block column at the rows' read positions (or -1 when all are done)."""
    best = -1
    for r in range(size):
        if pos[r] < end[r]:
            col = idx[pos[r]] // size
            if best < 0 or col < best:
                best = col
    return best


@njit(cache=True, nogil=True)
def _block_counts(ptr, idx, size, start, stop, counts_all, counts_upper):
    pos = np.empty(size, dtype=np.int64)
    end = np.empty(size, dtype=np.int64)
    for block_row in range(start, stop):
        row0 = block_row * size
        for r in range(size):
            pos[r] = ptr[row0 + r]
            end[r] = ptr[row0 + r + 1]
        n_all = 0
        n_upper = 0
        while True:
            col = _next_block(idx, size, pos, end)
            if col < 0:
                break
            n_all += 1
            if col >= block_row:
                n_upper += 1
            bound = (col + 1) * size
            for r in range(size):
                while pos[r] < end[r] and idx[pos[r]] < bound:
                    pos[r] += 1
        counts_all[block_row] = n_all
        counts_upper[block_row] = n_upper


@njit(cache=True, nogil=True)
def _gather_blocks(ptr, idx, val, size, upper, start, stop, block_ptr, block_idx, blocks):
    """The blocks of block rows start to stop (those on or right of the diagonal only, where ``upper``)."""
    pos = np.empty(size, dtype=np.int64)
    end = np.empty(size, dtype=np.int64)
    for block_row in range(start, stop):
        row0 = block_row * size
        for r in range(size):
            pos[r] = ptr[row0 + r]
            end[r] = ptr[row0 + r + 1]
        k = block_ptr[block_row]
        while True:
            col = _next_block(idx, size, pos, end)
            if col < 0:
                break
            kept = col >= block_row or not upper
            if kept:
                block_idx[k] = col
                blocks[k, :, :] = 0.0
            first, bound = col * size, (col + 1) * size
            for r in range(size):
                while pos[r] < end[r] and idx[pos[r]] < bound:
                    if kept:
                        blocks[k, r, idx[pos[r]] - first] = val[pos[r]]
                    pos[r] += 1
            if kept:
                k += 1


#: block rows per task of the block gathering (the rows are shared among the dense module's threads)
BLOCK_ROWS = 16384


def upper_blocks(A: sp.spmatrix, size: int, fill_limit: float) -> sp.bsr_matrix | None:
    """The upper block triangle of A (diagonal blocks whole) in ``size`` x ``size`` blocks, or None
    where the blocks of the whole matrix would store more than ``fill_limit`` times A's entries
    (or A's order is not a multiple of ``size``)."""
    return _blocks(A, size, fill_limit, upper=True)


def all_blocks(A: sp.spmatrix, size: int, fill_limit: float) -> sp.bsr_matrix | None:
    """A in ``size`` x ``size`` blocks (BSR), or None where they would store more than
    ``fill_limit`` times A's entries (or A's order is not a multiple of ``size``)."""
    return _blocks(A, size, fill_limit, upper=False)


def _blocks(A: sp.spmatrix, size: int, fill_limit: float, upper: bool) -> sp.bsr_matrix | None:
    n = A.shape[0]
    if n % size or n < size or A.shape[1] != n:
        return None
    A = _sorted_csr(A)
    if A.nnz == 0:
        return None
    n_block_rows = n // size
    counts_all = np.empty(n_block_rows, dtype=np.int64)
    counts_upper = np.empty(n_block_rows, dtype=np.int64)
    over_chunks(n_block_rows, lambda a, b: _block_counts(A.indptr, A.indices, size, a, b, counts_all, counts_upper),
                BLOCK_ROWS)
    if int(counts_all.sum()) * size * size > fill_limit * A.nnz:
        return None
    block_ptr = np.zeros(n_block_rows + 1, dtype=np.int64)
    np.cumsum(counts_upper if upper else counts_all, out=block_ptr[1:])
    block_idx = np.empty(block_ptr[-1], dtype=np.int32)
    blocks = np.empty((block_ptr[-1], size, size), dtype=np.float64)
    over_chunks(n_block_rows, lambda a, b: _gather_blocks(A.indptr, A.indices, A.data, size, upper, a, b, block_ptr,
                                                          block_idx, blocks), BLOCK_ROWS)
    if block_ptr[-1] < 2**31:
        block_ptr = block_ptr.astype(np.int32)
    out = sp.bsr_matrix((blocks, block_idx, block_ptr), shape=A.shape, blocksize=(size, size))
    out.has_sorted_indices = True
    return out
