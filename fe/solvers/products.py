"""Sparse matrix times a block of vectors, multithreaded where MKL is at hand.

An eigen solve spends much of its time outside the factorisation in K X and M X for tall blocks
X (n, b). scipy's CSR product is single-threaded; MKL's inspector-executor ``mkl_sparse_d_mm``
(MKL comes with the ``pypardiso`` wheel) was measured here at 1.1 M DOF, 60 vectors: K X 1.6 s
against 2.9 s, M X 0.8 s against 2.5 s. :func:`block_product` gives an object with ``@`` that
uses MKL when it loads and scipy otherwise; the results are the same to rounding.
:func:`projected` forms Q^T A Q on it by column blocks (reduced bases, eigen refinement).
"""

from __future__ import annotations

import ctypes
import functools
from typing import Callable

import numpy as np
import scipy.sparse as sp

from .dense import tall_gram

_SPARSE_OPERATION_NON_TRANSPOSE = 10
_SPARSE_MATRIX_TYPE_GENERAL = 20
_SPARSE_LAYOUT_ROW_MAJOR = 101


class _MatrixDescr(ctypes.Structure):
    _fields_ = [("type", ctypes.c_int), ("mode", ctypes.c_int), ("diag", ctypes.c_int)]


@functools.cache
def _mkl_sparse():
    """mkl_rt with the signatures of the two sparse calls used here, or None."""
    from .linear import mkl_runtime_path  # (the library PARDISO loaded: no second search for it)

    path = mkl_runtime_path()
    if path is None:
        return None
    try:
        lib = ctypes.CDLL(path)
        calls = [(lib.mkl_sparse_d_create_csr, lib.mkl_sparse_d_mm, ctypes.c_double),
                 (lib.mkl_sparse_s_create_csr, lib.mkl_sparse_s_mm, ctypes.c_float)]
        destroy = lib.mkl_sparse_destroy
    except (ImportError, OSError, AttributeError):
        return None
    vp, i32 = ctypes.c_void_p, ctypes.c_int
    for create, mm, real in calls:
        create.argtypes = [ctypes.POINTER(vp), i32, i32, i32, vp, vp, vp, vp]
        mm.argtypes = [i32, real, vp, _MatrixDescr, i32, vp, i32, i32, real, vp, i32]
    destroy.argtypes = [vp]
    return lib


class MklProduct:
    """A CSR matrix held by MKL; ``A @ X`` for X of shape (n,) or (n, b).

    ``dtype`` float64 (the default) or float32: the precision of the stored values, of the
    product and of its result (a float32 copy of a float64 matrix's values is made; single
    precision serves searches that are refined afterwards, at half the memory traffic).
    """

    def __init__(self, A: sp.spmatrix, dtype: type = np.float64) -> None:
        self._lib = _mkl_sparse()
        if self._lib is None:
            raise RuntimeError("MKL sparse BLAS is not available")
        self.dtype = np.dtype(dtype)
        if self.dtype not in (np.float64, np.float32):
            raise ValueError(f"MklProduct is float64 or float32, not {self.dtype}")
        single = self.dtype == np.float32
        self._create = self._lib.mkl_sparse_s_create_csr if single else self._lib.mkl_sparse_d_create_csr
        self._mm = self._lib.mkl_sparse_s_mm if single else self._lib.mkl_sparse_d_mm
        A = sp.csr_matrix(A)
        if A.dtype != np.float64:
            A = A.astype(np.float64)
        A.sort_indices()
        self.shape = A.shape
        # scipy's own arrays where they already are int32 and float64 (no second copy of a large
        # matrix), so A must not be changed in place while this object lives
        self._indptr = A.indptr.astype(np.int32, copy=False)
        self._indices = A.indices.astype(np.int32, copy=False)
        self._data = np.ascontiguousarray(A.data, dtype=self.dtype)
        self._matrix = A  # keeps the arrays MKL points to alive
        self._handle = ctypes.c_void_p()
        status = self._create(
            ctypes.byref(self._handle), 0, A.shape[0], A.shape[1], self._indptr.ctypes.data,
            self._indptr.ctypes.data + self._indptr.itemsize, self._indices.ctypes.data, self._data.ctypes.data,
        )
        if status != 0:
            raise RuntimeError(f"mkl_sparse_?_create_csr failed with status {status}")
        self._descr = _MatrixDescr(_SPARSE_MATRIX_TYPE_GENERAL, 0, 0)

    def __matmul__(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=self.dtype)
        vector = X.ndim == 1
        X = np.ascontiguousarray(X.reshape(X.shape[0], -1))
        b = X.shape[1]
        Y = np.empty((self.shape[0], b), dtype=self.dtype)
        if b == 0:  # (MKL refuses an empty block)
            return Y
        status = self._mm(
            _SPARSE_OPERATION_NON_TRANSPOSE, 1.0, self._handle, self._descr, _SPARSE_LAYOUT_ROW_MAJOR,
            X.ctypes.data, b, b, 0.0, Y.ctypes.data, b,
        )
        if status != 0:
            raise RuntimeError(f"mkl_sparse_?_mm failed with status {status}")
        return Y[:, 0] if vector else Y

    def __del__(self) -> None:
        handle = getattr(self, "_handle", None)
        if handle is not None and handle.value:
            self._lib.mkl_sparse_destroy(handle)
            self._handle = None


class NodeBlockMass:
    """``A @ X`` for a mass matrix A = embed(M_s (x) I3) + R + E^T B + B^T E + E^T D E.

    M_s (k, k) is a scalar (node) mass acting alike on x, y, z of the first k node blocks (3 k
    DOFs, node-interleaved); R holds the few entries beyond that block (DOFs of nodes that kept
    only some of their three); E, B (e, n) and D (e, e) are the low-rank couplings that
    eliminating e dependent DOFs adds (:func:`reduction.interfaces.couple`). Why: a coupled
    wheelset mass held as one CSR matrix stores those couplings densely, 23.5 M of its 47.5 M
    entries for two RBE3 journals at 958 k DOF, and its M_s (x) I3 part nine entries per node
    pair where M_s has one; this form multiplies by a ninth of the entries and a few tall-skinny
    products, with the result of the CSR matrix's product to rounding.
    """

    def __init__(self, scalar: sp.csr_matrix, rest: sp.csr_matrix, E: sp.csr_matrix, B: sp.csr_matrix,
                 D: np.ndarray, dtype: type = np.float64) -> None:
        self.dtype = np.dtype(dtype)
        self.n_blocks = scalar.shape[0]
        self.shape = rest.shape
        self._scalar = block_product(scalar, dtype)
        self._rest_rows, self._rest = _nonzero_rows(rest, dtype)
        self._E = sp.csr_matrix(E, dtype=dtype)
        self._B = sp.csr_matrix(B, dtype=dtype)
        self._D = np.asarray(D, dtype=dtype)
        self._Et_rows, self._Et = _nonzero_rows(self._E.T, dtype)
        self._Bt_rows, self._Bt = _nonzero_rows(self._B.T, dtype)

    def __matmul__(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=self.dtype)
        vector = X.ndim == 1
        X = np.ascontiguousarray(X.reshape(X.shape[0], -1))
        b, k = X.shape[1], 3 * self.n_blocks
        Y = np.empty((self.shape[0], b), dtype=self.dtype)
        # the node blocks: row a of X[:k] reshaped holds x, y, z of node a, each b wide
        Y[:k] = (self._scalar @ X[:k].reshape(self.n_blocks, 3 * b)).reshape(k, b)
        Y[k:] = 0.0
        if self._rest_rows.size:
            Y[self._rest_rows] += self._rest @ X
        EX = self._E @ X
        if self._Et_rows.size:
            Y[self._Et_rows] += self._Et @ (self._B @ X + self._D @ EX)
        if self._Bt_rows.size:
            Y[self._Bt_rows] += self._Bt @ EX
        return Y[:, 0] if vector else Y


def _nonzero_rows(A: sp.spmatrix, dtype: type) -> tuple[np.ndarray, sp.csr_matrix]:
    """The rows of A that hold entries, and A's CSR matrix of only those rows."""
    A = sp.csr_matrix(A, dtype=dtype)
    rows = np.flatnonzero(np.diff(A.indptr))
    return rows, A[rows]


def with_fast_product(A: sp.spmatrix, product: Callable[[type], object]) -> sp.csr_matrix:
    """A as a CSR matrix (sharing A's arrays) that :func:`block_product` wraps as ``product(dtype)``
    (made once per dtype) instead of as its own entries: the same matrix for everything else
    (factorisations, sums, selections), a faster ``@`` for the solvers' tall blocks."""
    A = sp.csr_matrix(A)
    out = _WithFastProduct((A.data, A.indices, A.indptr), shape=A.shape)
    out.has_sorted_indices = A.has_sorted_indices
    out.fast_product = functools.cache(lambda dtype: product(np.dtype(dtype)))
    return out


class _WithFastProduct(sp.csr_matrix):
    # (scipy makes the results of operations on it with its class, without the product: they
    # are plain matrices to block_product again)
    fast_product = None


def block_product(A, dtype: type = np.float64):
    """A sparse ``A`` wrapped for fast ``A @ X``: MKL when it loads, else the scipy CSR matrix
    itself; a matrix made by :func:`with_fast_product` as its own product; anything else (an
    :class:`MklProduct`, an operator with ``@``) as it is.

    ``dtype`` float32 gives a single-precision product (values, product and result), float32 X
    assumed; without MKL a float32 CSR copy does the same."""
    if getattr(A, "fast_product", None) is not None:
        return A.fast_product(dtype)
    if not sp.issparse(A):
        return A  # already wrapped, or an operator of its own
    if _mkl_sparse() is not None:
        try:
            return MklProduct(A, dtype)
        except RuntimeError:
            pass
    A = sp.csr_matrix(A)
    return A if A.dtype == np.dtype(dtype) else A.astype(dtype)


def projected(A, Q: np.ndarray, chunk: int = 32, skew: bool = False) -> np.ndarray:
    """Q^T A Q for a symmetric (or, with ``skew``, skew-symmetric) A: a sparse matrix or anything
    with ``A @ X``. Column block by column block, so only (n, chunk) temporaries are made; each block
    is multiplied by the columns up to its own only, the other half following by symmetry.

    (32 columns: MKL's product costs no more per column than with 70, 0.020 against 0.024 s at
    1.1 M DOF, while the block's contiguous copy and product, two (n, chunk) arrays, were 2 GB of
    a reduction's peak with 128 columns at 958 k DOF.)"""
    A = block_product(A)
    sign = -1.0 if skew else 1.0
    m = Q.shape[1]
    out = np.empty((m, m))
    for start in range(0, m, chunk):
        stop = min(start + chunk, m)
        AQ = A @ Q[:, start:stop]
        out[:stop, start:stop] = tall_gram(Q[:, :stop], AQ)
        out[start:stop, :start] = sign * out[:start, start:stop].T
    return 0.5 * (out + sign * out.T)
