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


def block_product(A, dtype: type = np.float64):
    """A sparse ``A`` wrapped for fast ``A @ X``: MKL when it loads, else the scipy CSR matrix
    itself; anything else (an :class:`MklProduct`, an operator with ``@``) as it is.

    ``dtype`` float32 gives a single-precision product (values, product and result), float32 X
    assumed; without MKL a float32 CSR copy does the same."""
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
