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
from .sparse_kernels import all_blocks, linear_combination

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
        block_creates = [lib.mkl_sparse_d_create_bsr, lib.mkl_sparse_s_create_bsr]
        destroy = lib.mkl_sparse_destroy
    except (ImportError, OSError, AttributeError):
        return None
    vp, i32 = ctypes.c_void_p, ctypes.c_int
    for create, mm, real in calls:
        create.argtypes = [ctypes.POINTER(vp), i32, i32, i32, vp, vp, vp, vp]
        mm.argtypes = [i32, real, vp, _MatrixDescr, i32, vp, i32, i32, real, vp, i32]
    for create in block_creates:
        create.argtypes = [ctypes.POINTER(vp), i32, i32, i32, i32, i32, vp, vp, vp, vp]
    destroy.argtypes = [vp]
    return lib


class MklProduct:
    """A CSR matrix held by MKL; ``A @ X`` for X of shape (n,) or (n, b).

    ``dtype`` float64 (the default) or float32: the precision of the stored values, of the
    product and of its result (a float32 copy of a float64 matrix's values is made; single
    precision serves searches that are refined afterwards, at half the memory traffic).
    ``blocks``: a BSR matrix of square blocks (:func:`fe.solvers.sparse_kernels.all_blocks`) to
    hold in MKL's block form instead of A's CSR (the same matrix).
    """

    def __init__(self, A: sp.spmatrix, dtype: type = np.float64, blocks: sp.bsr_matrix | None = None) -> None:
        self._lib = _mkl_sparse()
        if self._lib is None:
            raise RuntimeError("MKL sparse BLAS is not available")
        self.dtype = np.dtype(dtype)
        if self.dtype not in (np.float64, np.float32):
            raise ValueError(f"MklProduct is float64 or float32, not {self.dtype}")
        single = self.dtype == np.float32
        self._create = self._lib.mkl_sparse_s_create_csr if single else self._lib.mkl_sparse_d_create_csr
        self._mm = self._lib.mkl_sparse_s_mm if single else self._lib.mkl_sparse_d_mm
        self._handle = ctypes.c_void_p()
        if blocks is not None:
            self.shape = blocks.shape
            size = blocks.blocksize[0]
            self._indptr = blocks.indptr.astype(np.int32, copy=False)
            self._indices = blocks.indices.astype(np.int32, copy=False)
            self._data = np.ascontiguousarray(blocks.data, dtype=self.dtype)
            self._matrix = blocks
            create = self._lib.mkl_sparse_s_create_bsr if single else self._lib.mkl_sparse_d_create_bsr
            status = create(
                ctypes.byref(self._handle), 0, _SPARSE_LAYOUT_ROW_MAJOR, self.shape[0] // size, self.shape[1] // size,
                size, self._indptr.ctypes.data, self._indptr.ctypes.data + self._indptr.itemsize,
                self._indices.ctypes.data, self._data.ctypes.data,
            )
            if status != 0:
                raise RuntimeError(f"mkl_sparse_?_create_bsr failed with status {status}")
            self._descr = _MatrixDescr(_SPARSE_MATRIX_TYPE_GENERAL, 0, 0)
            return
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
        X = X.reshape(X.shape[0], -1)
        b = X.shape[1]
        # a block of whole columns of a wider row-major array (basis.vectors[:, 6:]) is read in
        # place with its row stride as the leading dimension: no (n, b) copy
        size = X.itemsize
        strided = (b == 1 or X.strides[1] == size) and X.strides[0] % size == 0 and X.strides[0] >= b * size
        if not strided:
            X = np.ascontiguousarray(X)
        leading = X.strides[0] // size if X.shape[0] > 1 else b
        Y = np.empty((self.shape[0], b), dtype=self.dtype)
        if b == 0:  # (MKL refuses an empty block)
            return Y
        status = self._mm(
            _SPARSE_OPERATION_NON_TRANSPOSE, 1.0, self._handle, self._descr, _SPARSE_LAYOUT_ROW_MAJOR,
            X.ctypes.data, b, leading, 0.0, Y.ctypes.data, b,
        )
        if status != 0:
            raise RuntimeError(f"mkl_sparse_?_mm failed with status {status}")
        return Y[:, 0] if vector else Y

    def __del__(self) -> None:
        handle = getattr(self, "_handle", None)
        if handle is not None and handle.value:
            self._lib.mkl_sparse_destroy(handle)
            self._handle = None


class CoupledProduct:
    """``A @ X`` for a coupled matrix A = S + E^T B + B^T E + E^T D E, held as its parts.

    S (n, n) is the part on the independent DOFs (of the full model's pattern); E, B (e, n) and
    D (e, e) are the couplings that eliminating e dependent DOFs adds
    (:func:`reduction.interfaces.couple`: E the eliminated rows of T, B = A_df, D = A_dd). Why:
    as one CSR matrix the couplings are stored densely, each RBE3 coupling all its slave DOFs
    with each other: 23.5 M of the 47.5 M entries of a wheelset's coupled M with two RBE3
    journals at 958 k DOF, 23.5 M of its K's 96 M; here they cost a few products with e
    columns. ``S`` is any operator with ``@`` (an :class:`MklProduct`, in block form for a
    stiffness). The result is the CSR matrix's product to rounding.
    """

    def __init__(self, S, E: sp.csr_matrix, B: sp.csr_matrix, D, dtype: type = np.float64) -> None:
        self.dtype = np.dtype(dtype)
        self.shape = S.shape
        self._S = S
        # (D sparse or dense: an RBE2's A_dd couples thousands of slave DOFs, mostly not each other)
        self._D = sp.csr_matrix(D, dtype=dtype) if sp.issparse(D) else np.asarray(D, dtype=dtype)
        self._Et_rows, self._Et = _nonzero_rows(sp.csr_matrix(E).T, dtype)
        self._Bt_rows, self._Bt = _nonzero_rows(sp.csr_matrix(B).T, dtype)
        # E X and B X from the few rows of X they read (no pass over X, which S's product reads
        # in place where it is a strided block of whole columns)
        self._E_read, self._B_read = self._Et.T.tocsr(), self._Bt.T.tocsr()

    def __matmul__(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=self.dtype)
        vector = X.ndim == 1
        X = X.reshape(X.shape[0], -1)
        Y = self._S @ X
        if self._Et_rows.size:  # (an E without entries moves nothing; only the rows it reaches are touched)
            EX = self._E_read @ X[self._Et_rows]  # (e, b): the eliminated DOFs' motions
            BX = self._B_read @ X[self._Bt_rows] if self._Bt_rows.size else 0.0
            Y[self._Et_rows] += self._Et @ (BX + self._D @ EX)
            if self._Bt_rows.size:
                Y[self._Bt_rows] += self._Bt @ EX
        return Y[:, 0] if vector else Y


class CoupledMatrix:
    """A symmetric coupled matrix A = S + E^T B + B^T E + E^T D E kept as its parts, without the sum.

    The parts are those of :class:`CoupledProduct` (S sparse (n, n), E and B sparse (e, n), D
    (e, e) sparse or dense). Why not the sum: an RBE3 couples all its slave DOFs with each other,
    and the sum stores that densely (28.1 M of the 111.2 M entries of a wheelset's coupled K at
    1.1 M DOF, 27 M of its M's 54.5 M), which took 8-9 s to form (measured there, K and M) where
    products, the diagonal and the shape, all that an eigen solve on a factor of another matrix and
    a projection need, come from the parts. ``tocsr`` forms the sum for those that need a matrix
    (a factorisation, submatrices).

    ``node_blocks``: S is made of 3 x 3 node blocks (a stiffness), held by MKL in block form for
    products (:func:`block_product`).
    """

    ndim = 2

    def __init__(self, S: sp.spmatrix, E: sp.spmatrix, B: sp.spmatrix, D, node_blocks: bool = False) -> None:
        self.S = sp.csr_matrix(S)
        n = self.S.shape[0]
        if self.S.shape != (n, n) or E.shape[1] != n or B.shape != E.shape or D.shape != (E.shape[0],) * 2:
            raise ValueError(f"parts of shapes S {S.shape}, E {E.shape}, B {B.shape}, D {D.shape} do not fit")
        self.E = sp.csr_matrix(E)
        self.B = sp.csr_matrix(B)
        self.D = sp.csr_matrix(D) if sp.issparse(D) else np.asarray(D, dtype=float)
        self.shape = self.S.shape
        self.dtype = np.dtype(np.float64)
        self.node_blocks = node_blocks
        self._products = functools.cache(self._product)

    def fast_product(self, dtype: type = np.float64) -> object:
        """The product for :func:`block_product`, made once per precision (``np.float64`` and
        ``np.dtype('float64')`` are the same one)."""
        return self._products(np.dtype(dtype))

    def _product(self, dtype: np.dtype) -> object:
        S = block_product(self.S, dtype, node_blocks=self.node_blocks)
        if not self.E.shape[0]:
            return S
        return CoupledProduct(S, self.E, self.B, self.D, dtype)

    def __matmul__(self, X: np.ndarray) -> np.ndarray:
        if sp.issparse(X):
            raise TypeError("a CoupledMatrix multiplies dense blocks; use tocsr() for a sparse product")
        return self.fast_product(np.float64) @ X

    def matvec(self, x: np.ndarray) -> np.ndarray:
        """A x, for scipy's ``aslinearoperator`` (ARPACK's products with M)."""
        return self @ np.asarray(x).reshape(-1)

    rmatvec = matvec  # (A is symmetric)

    def diagonal(self) -> np.ndarray:
        """diag A, (n,): diag S + 2 diag(E^T B) + diag(E^T D E)."""
        d = self.S.diagonal().astype(float)
        if self.E.shape[0]:
            d += 2.0 * np.asarray(self.E.multiply(self.B).sum(axis=0)).ravel()
            d += np.asarray((sp.csr_matrix(self.D) @ self.E).multiply(self.E).sum(axis=0)).ravel()
        return d

    def tocsr(self) -> sp.csr_matrix:
        """The sum as a CSR matrix (sorted indices; S itself where nothing is coupled), whose
        :func:`block_product` is this one's."""
        if not self.E.shape[0]:
            return with_fast_product(self.S, self.fast_product)
        lower = self.E.T @ self.B  # (n, n): E^T B; B^T E is its transpose
        couplings = (lower + lower.T + self.E.T @ sp.csr_matrix(self.D) @ self.E).tocsr()
        return with_fast_product(linear_combination(self.S, couplings, 1.0), self.fast_product)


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
    made = functools.cache(product)  # (keyed by np.dtype: np.float64 and 'float64' are one product)
    out.fast_product = lambda dtype: made(np.dtype(dtype))
    return out


class _WithFastProduct(sp.csr_matrix):
    # (scipy makes the results of operations on it with its class, without the product: they
    # are plain matrices to block_product again)
    fast_product = None


def block_product(A, dtype: type = np.float64, node_blocks: bool = False):
    """A sparse ``A`` wrapped for fast ``A @ X``: MKL when it loads, else the scipy CSR matrix
    itself; a matrix made by :func:`with_fast_product` as its own product; anything else (an
    :class:`MklProduct`, an operator with ``@``) as it is.

    ``dtype`` float32 gives a single-precision product (values, product and result), float32 X
    assumed; without MKL a float32 CSR copy does the same.

    ``node_blocks``: MKL holds a matrix of whole 3 x 3 node blocks (an elastic stiffness; the
    factor's test, :data:`fe.solvers.linear.BLOCK_FILL_LIMIT`) in block form: a coupled wheelset
    K X of 32 columns took 0.64-0.73 s against 1.12-1.42 s in CSR (958 k DOF, 96 M entries,
    alternated in one process), for a copy of the values in block order (0.8 GB there) made in
    0.8-1.7 s. A mass M_s (x) I3 fills its blocks to a third and stays in CSR. Not the default:
    in the eigen refinement at 1.1 M DOF, two products of 70 columns, the block form saved 0.7 s
    of 21 s and raised the solve's peak from 10.9 to 11.6 GiB."""
    if getattr(A, "fast_product", None) is not None:
        return A.fast_product(dtype)
    if not sp.issparse(A):
        return A  # already wrapped, or an operator of its own
    if _mkl_sparse() is not None:
        from .linear import BLOCK_FILL_LIMIT, NODE_BLOCK  # (that module uses this one)

        try:
            return MklProduct(A, dtype, all_blocks(A, NODE_BLOCK, BLOCK_FILL_LIMIT) if node_blocks else None)
        except RuntimeError:
            pass
    A = sp.csr_matrix(A)
    return A if A.dtype == np.dtype(dtype) else A.astype(dtype)


#: the (n, chunk) product block a projection holds at once, bytes: 1.1 M DOF x 183 vectors. Whole
#: bases in one block where they fit: at 1.1 M DOF, 132 vectors, M and K took 1.38-1.45 and
#: 2.26-2.28 s so against 1.94-2.09 and 2.60-2.75 s by 32 columns (the reduction's orthogonalisation,
#: whose peak, 5.2 GiB, is far below the attachment solves' 11.2 GiB beside the factor)
PROJECTION_BLOCK_BYTES = 3 * 2**29


def projected(A, Q: np.ndarray, chunk: int | None = None, skew: bool = False) -> np.ndarray:
    """Q^T A Q for a symmetric (or, with ``skew``, skew-symmetric) A: a sparse matrix or anything
    with ``A @ X``. Column block by column block, so only (n, chunk) temporaries are made; each block
    is multiplied by the columns up to its own only, the other half following by symmetry.
    ``chunk`` defaults to as many columns as PROJECTION_BLOCK_BYTES holds, at least 32 (the blocks
    of Q are read in place: MklProduct takes a strided block of whole columns)."""
    if chunk is None:
        chunk = max(32, PROJECTION_BLOCK_BYTES // max(Q.shape[0] * np.dtype(np.float64).itemsize, 1))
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
