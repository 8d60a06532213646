"""Sparse direct factorisations of symmetric matrices.

The default is MKL PARDISO (from the ``pypardiso`` wheel, which brings MKL): measured on this
machine it factors a 0.33 M-DOF Tet10 K - sigma M in 9 s against 95 s for the best SuperLU setting,
and solves a block of right-hand sides 4-5x cheaper per vector than one at a time. It is called
directly with the SPD matrix type (mtype 2, upper triangle, zero-based) and the factor is reused
for every solve; pypardiso's own ``spsolve`` would do an unsymmetric LU and re-analyse each call.
MKL's variable-block (VBSR) input form (iparm[36] < 0) halves the analysis time at 1.1 M DOF
(11 s to 5 s) but failed here with error -2 in block solves of an RBE3-coupled matrix, so it is
not used. A matrix made of whole 3 x 3 node blocks (elasticity with the DOFs numbered node by
node, as :mod:`fe.assembly` does), definite or not, is given in the fixed block form instead (BSR,
iparm[36] = 3): the ordering then works on the node graph, a ninth of the entries. Measured at 1.1 M DOF on
an AMD EPYC, single precision: analysis 4.0 s against 10.5 s, numerical factorisation 24.6 s
against 25.7 s, the same residual; the whole factorisation, conversion included, 30.5 s against
38-42 s. An indefinite LDL' factor (Sturm counts) at 196 k DOF: 4.4-5.2 s against 6.2-7.5 s, the
same inertia. The block form's fill-reducing order is METIS's nested dissection of the node graph
(pymetis, :func:`fe.solvers.ordering.node_nested_dissection`), given as PARDISO's user permutation
(iparm[4] = 1): at 1.1 M DOF, single precision, 846 M factor entries against 934 M with PARDISO's
own ordering, numerical factorisation 24.5 s against 34.0 s. Matrices that are not made of whole
node blocks (RBE3 couplings, Lagrange multipliers; see BLOCK_FILL_LIMIT) stay in CSR, ordered by
PARDISO itself.

A PARDISO factor can also be made in single precision (``precision='single'``): at 1.1 M DOF it
took 32 s and 3.5 GB against 53 s and 7.3 GB in double, but its solves are only good to a few
per cent (relative residual 0.03 for K + (2 pi 20 Hz)^2 M), so it serves as a preconditioner or
as the operator of a search whose results are then made exact with the true matrices
(:func:`fe.solvers.refinement.rayleigh_ritz_refinement`), never as a plain solver. Given float32
right-hand sides it answers in float32, so such a search need not hold double blocks.
A double-precision positive definite factor is checked at once by solving for known random
solutions (:func:`check_definite`): a singular matrix whose zero pivots rounding made positive
would otherwise go through, and answer every solve with noise.
Without MKL (not x86_64), scipy's SuperLU with a symmetric ordering is used.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import os
import sys
from typing import Protocol

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from wheelflex.errors import SolverError

from .dense import over_chunks
from .ordering import node_nested_dissection
from .products import block_product
from .sparse_kernels import upper_blocks


class Factorization(Protocol):
    """A factorised square matrix A; ``solve(B)`` returns A^-1 B for B of shape (n,) or (n, k)."""

    name: str
    n: int
    precision: str

    def solve(self, b: np.ndarray) -> np.ndarray: ...


@functools.cache
def _mkl_runtime():
    """pypardiso's solver object (its PARDISO function with the ctypes signature set, and the
    mkl_rt it loaded), or None without MKL."""
    # pypardiso finds mkl_rt by find_library, then a recursive glob of the whole environment,
    # 0.6-1.4 s for every solver object, its own module-level one made at import included. Where
    # the mkl wheel put the library in this environment's lib, it is named before the import,
    # and this one object serves PARDISO and the sparse products (fe.solvers.products)
    named = "PYPARDISO_MKL_RT" in os.environ
    if not named:
        found = sorted(glob.glob(os.path.join(sys.prefix, "lib", "libmkl_rt.so*")), key=len)
        if found:
            os.environ["PYPARDISO_MKL_RT"] = found[0]
    try:
        from pypardiso.pardiso_wrapper import PyPardisoSolver

        return PyPardisoSolver()
    except (ImportError, OSError):
        return None
    finally:
        if not named:
            os.environ.pop("PYPARDISO_MKL_RT", None)


def _mkl_pardiso():
    """MKL's PARDISO function, or None."""
    runtime = _mkl_runtime()
    return None if runtime is None else runtime._mkl_pardiso


def mkl_runtime_path() -> str | None:
    """The mkl_rt library PARDISO runs from (MKL's sparse BLAS is taken from it too), or None."""
    runtime = _mkl_runtime()
    return None if runtime is None else runtime.libmkl._name


def available_solvers() -> list[str]:
    """Names of the direct solvers that work here, fastest first."""
    return (["pardiso"] if _mkl_pardiso() is not None else []) + ["superlu"]


def default_solver() -> str:
    """The solver :func:`factorize` uses by default: 'pardiso' where MKL loads, else 'superlu'."""
    return available_solvers()[0]


def upper_triangle(A: sp.csr_matrix) -> sp.csr_matrix:
    """The upper triangle (diagonal included) of a CSR matrix, without a COO detour."""
    A = A.tocsr()
    A.sort_indices()
    rows = np.repeat(np.arange(A.shape[0], dtype=A.indices.dtype), np.diff(A.indptr))
    keep = A.indices >= rows
    counts = np.bincount(rows[keep], minlength=A.shape[0])
    del rows
    indptr = np.zeros(A.shape[0] + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    out = sp.csr_matrix((A.data[keep], A.indices[keep], indptr), shape=A.shape)
    out.has_sorted_indices = True
    return out


#: PARDISO's solve in CNR mode gives the same bits with 1 and 2 threads for one right-hand side and
#: for blocks whose width is a multiple of this; other widths differed in the last digit: 2 to 7 on
#: an Intel Xeon (MKL 2026.2, 375 k DOF, 3e-15), and on an AMD EPYC (MKL 2026.2.1 and 2.2, widths
#: 1 to 64 tried) every width but 1, 3, 8 and 8m − 1, 8m in double precision, and about half of
#: the others in single, the multiples of 8 never (9e-19 at 1.7 k DOF). Such blocks are padded
#: with zero columns to the next multiple. The padding is cheap here: at 196 k DOF on the EPYC, 16
#: columns solved in 0.78-0.92 s against 1.01-1.28 s for 12 (double), 0.58-0.82 against 0.47-0.67
#: (single).
REPRODUCIBLE_RHS_MULTIPLE = 8


#: A factor that cannot give back known solutions Y of A X = A Y to better than this (the worst
#: column's relative error) is refused as singular to working precision. Cholesky meets the
#: exact zero pivots of a singular matrix (a free body's K, a mechanism) as rounding noise, and
#: PARDISO stops only where one of them comes out negative, so that a singular matrix can go
#: through (once in a fresh test run: K of a free cylinder), and SuperLU, an LU, takes pivots of
#: either sign. Measured on that cylinder (26 k DOF, Tet10), exactly symmetric congruent copies
#: D K D of its singular K (D = diag(1 + 1e-9 r)): PARDISO factorised 53 of 60, and their worst
#: errors over PROBE_COLUMNS known solutions were 0.92 to 78 (median 2.3; one column alone: 0.33
#: and up), SuperLU's for K 7.2. Sound matrices: 5e-8 for K - sigma M at a free-free eigen
#: solve's shift -(2 pi 1 Hz)^2, 4e-10 for K held on the statically determinate support of a
#: 437 k-DOF wheelset, 1.5e-7 for K - sigma M of the 1.1 M-DOF benchmark wheelset at that
#: shift, 5e-7 for K + 1e-11 diag K.
SINGULAR_ERROR = 1e-2
#: known solutions per probe. One: a singular matrix's first column alone came back 0.33 and more
#: off in the measurements above (32 to 38 in the two of 40 further copies that PARDISO's block
#: form factorised on 2026-12-24), far above SINGULAR_ERROR; and a one-column solve costs 0.6 s
#: at 958 k DOF in double precision against 1.6-1.7 s for 2 to 8 (blocks are padded to 8 columns,
#: REPRODUCIBLE_RHS_MULTIPLE)
PROBE_COLUMNS = 1
#: the probe's seed: the same matrix gives the same verdict
PROBE_SEED = 20261222


def check_definite(factor: "Factorization", A: sp.spmatrix) -> float:
    """Solve A X = A Y for PROBE_COLUMNS random columns Y with a (double-precision) factor of A
    and return the worst relative error ||x - y|| / ||y||; a SolverError where it exceeds
    SINGULAR_ERROR or is not finite (A singular to working precision). One product and one
    solve: about 0.7 s at 958 k DOF in double precision, next to the factorisation's 26-35 s."""
    Y = np.random.default_rng(PROBE_SEED).standard_normal((A.shape[0], PROBE_COLUMNS))
    X = factor.solve(block_product(A) @ Y)  # (MKL's threaded product: scipy's took 1 s at 958 k DOF)
    X -= Y  # (the solve's own array: the errors in place, no temporary formed twice)
    error = float(np.max(np.sqrt(np.einsum("ij,ij->j", X, X) / np.einsum("ij,ij->j", Y, Y))))
    if not error <= SINGULAR_ERROR:  # (NaN included)
        raise SolverError(
            "matrix is singular or not positive definite to working precision (its factor gave "
            f"known solutions back {error:.1e} off, relative): a mechanism or an unconstrained part?"
        )
    return error


#: DOFs per node block of the BSR form
NODE_BLOCK = 3
#: the BSR form is used where its blocks hold at most this many stored entries per entry of the
#: CSR matrix (blocking stores, and PARDISO computes with, the zeros of a partly filled block:
#: those a sum K - sigma M cancels exactly). Measured: Tet10 K - sigma M 1.000003 at 1.1 M DOF,
#: 1.0002-1.001 on the test cylinder and bar, the same with RBE2 interfaces coupled (1.00006);
#: RBE3-coupled 1.021 at 26 k DOF, which stays in CSR: there a single-precision BSR factor of
#: the barely definite K - sigma M of a free body went through where the CSR one stopped at a
#: lost pivot (and the mixed solve fell back to double precision), and its search then gave
#: frequencies 1e-4 too high (test_rbe3_adds_no_stiffness_and_keeps_the_mass)
BLOCK_FILL_LIMIT = 1.005


def upper_block_triangle(A: sp.csr_matrix, size: int = NODE_BLOCK) -> sp.bsr_matrix | None:
    """The upper block triangle of A in ``size`` x ``size`` blocks (diagonal blocks whole), or None
    where A is not made of such blocks: its order is not a multiple of ``size``, or the blocks
    would store more than BLOCK_FILL_LIMIT times A's entries. (One compiled merge of each block
    row's rows: 0.8 s at 1.1 M DOF against 1.0-3.0 s for scipy's BSR conversion and selection.)"""
    return upper_blocks(A, size, BLOCK_FILL_LIMIT)


#: rows per chunk of the copies into and out of PARDISO's column-major blocks: 1.1 M x 16 float32
#: is 70 MB, and a chunk's columns (8192 rows x 16 x 8 bytes at most) stay in cache
COPY_CHUNK_ROWS = 8192


def _fortran_copy(b: np.ndarray, dtype: type, width: int | None = None) -> np.ndarray:
    """b (n,) or (n, k) as a Fortran array of ``dtype``, with zero columns after b's up to
    ``width`` (≥ k) when given; a C-ordered block is transposed by row chunks that stay in cache,
    shared among threads (1.1 M x 16 float32: 0.026 s against 0.037 s on one thread and 0.17 s for
    numpy's own copy; 1.1 M x 70 float64 into 72 columns 0.19 against 0.32 s)."""
    if b.ndim == 1 or (width in (None, b.shape[1]) and b.flags.f_contiguous):
        return np.asfortranarray(b, dtype=dtype)
    width = b.shape[1] if width is None else width
    out = np.empty((width, b.shape[0]), dtype=dtype)
    out[b.shape[1]:] = 0.0

    def chunk(s: int, e: int) -> None:
        out[:b.shape[1], s:e] = b[s:e].T

    over_chunks(b.shape[0], chunk, COPY_CHUNK_ROWS)
    return out.T


def _c_copy(x: np.ndarray, dtype: type) -> np.ndarray:
    """A C-ordered copy of ``dtype`` of a solution block x (n,) or (n, k) (PARDISO's are column-major),
    by row chunks shared among threads (1.1 M x 70 float64: 0.19 s against 0.30 s for numpy's); x
    itself where it is one already (a single column), as numpy's would give."""
    if x.ndim == 1 or (x.flags.c_contiguous and x.dtype == dtype):
        return np.ascontiguousarray(x, dtype=dtype)
    out = np.empty(x.shape, dtype=dtype)

    def chunk(s: int, e: int) -> None:
        out[s:e] = x[s:e]

    over_chunks(x.shape[0], chunk, COPY_CHUNK_ROWS)
    return out


class PardisoFactorization:
    """MKL PARDISO factor of a symmetric matrix, kept in MKL's memory until :meth:`free`."""

    name = "pardiso"

    def __init__(self, A: sp.spmatrix, spd: bool = True, precision: str = "double",
                 fill_order: np.ndarray | None = None) -> None:
        self._lib = _mkl_pardiso()
        if self._lib is None:
            raise SolverError("MKL PARDISO is not available (install pypardiso)")
        if precision not in ("double", "single"):
            raise ValueError(f"unknown precision {precision!r} (double, single)")
        self.precision = precision
        self._dtype = np.float64 if precision == "double" else np.float32
        A = sp.csr_matrix(A, dtype=np.float64)
        self.n = A.shape[0]
        if np.any(np.diff(A.indptr) == 0):
            raise SolverError("matrix has an empty row: a DOF with no stiffness (unconnected node?)")
        self.mtype = 2 if spd else -2
        self._factored = False
        U = upper_block_triangle(A)
        blocked = False
        if U is not None:
            try:
                # the block form's fill-reducing order: METIS's on the node graph (a tenth fewer
                # factor entries and a quarter less factorisation time at 1.1 M DOF than
                # PARDISO's own), or the caller's of the same nodes
                self._factor(U, NODE_BLOCK, fill_order if fill_order is not None else node_nested_dissection(A))
                blocked = True
            except SolverError:
                # MKL's block form reports a singular matrix as error -13 where CSR says -4 (zero
                # pivot): the CSR factorisation says what is wrong, or goes through
                self.free()
        del U
        if not blocked:
            self._factor(upper_triangle(A), 1)
        if self.mtype == 2:
            # A positive definite factor's solves read no matrix values (PARDISO refines a solve
            # iteratively, with the matrix, only after perturbed pivots, iparm[7] = 0, which a
            # Cholesky factor never has; a test checks that NaN values leave the solves' bits
            # alone): the copy of the upper triangle goes, 0.45 GB at 1.1 M DOF. (The pointer
            # PARDISO is given from here on is a one-entry array.)
            self._data = np.zeros(1, dtype=self._dtype)
        #: the definiteness probe's error (check_definite), or None where it is not taken: an
        #: indefinite factor, or a single-precision one (whose users check their own residuals)
        self.probe_error = None
        if spd and precision == "double":
            try:
                self.probe_error = check_definite(self, A)
            except SolverError:
                self.free()
                raise

    def _factor(self, U: sp.spmatrix, block: int, fill_order: np.ndarray | None = None) -> None:
        """Analyse and factorise the upper (block) triangle U: CSR for ``block`` 1, else BSR (in
        ``fill_order`` of its node blocks where given, else in PARDISO's own)."""
        #: rows (and columns) per stored block: NODE_BLOCK in the block form, 1 in CSR
        self.block = block
        # (a BSR matrix's data are its blocks, each row-major: what PARDISO's BSR form reads)
        self._data = np.ascontiguousarray(U.data, dtype=self._dtype)
        self._indptr = U.indptr.astype(np.int32)
        self._indices = U.indices.astype(np.int32)
        del U
        self._pt = np.zeros(64, dtype=np.int64)
        self._iparm = np.zeros(64, dtype=np.int32)
        self._iparm[0] = 1  # use the values below, defaults elsewhere
        # Nested-dissection ordering, sequential METIS, and conditional numerical reproducibility
        # (iparm[33] > 0): the factor and every solve are then the same bits with 1 or 2 (or any)
        # threads, which the parallel METIS ordering (iparm[1] = 3) rules out. Measured at 196 k
        # DOF: factorisation 7.1 s against 6.7 s, 40 solves 1.43 s against 1.49 s.
        self._iparm[1] = 2
        self._iparm[33] = os.cpu_count() or 1
        self._iparm[9] = 8  # pivot perturbation 1e-8 (only used for indefinite matrices)
        self._iparm[17] = -1  # report the number of non-zeros in the factor
        self._iparm[27] = 0 if self.precision == "double" else 1
        self._iparm[34] = 1  # zero-based indices
        self._iparm[36] = 0 if self.block == 1 else self.block  # CSR, or BSR of 3 x 3 blocks
        # (PARDISO orders the CSR form, and a block form given no order, itself)
        if fill_order is not None and fill_order.shape != (self.n // self.block,):
            raise ValueError(f"a fill order of {fill_order.shape} for {self.n // self.block} node blocks")
        self._perm = None if fill_order is None else fill_order.astype(np.int32)
        self._iparm[4] = 0 if fill_order is None else 1
        self._factored = True  # (from here on MKL may hold memory for this factor: free() releases it)
        self._call(12, np.zeros((self.n, 1)))

    @property
    def factor_nonzeros(self) -> int:
        """Non-zeros in the Cholesky/LDL' factor (whole blocks of the block form counted entry by entry)."""
        return int(self._iparm[17]) * self.block ** 2

    @property
    def inertia(self) -> tuple[int, int, int]:
        """(positive, negative, perturbed) pivots of an indefinite (``spd=False``) factor: by
        Sylvester's law of inertia the counts of positive and negative eigenvalues, sure only if no
        pivot was perturbed."""
        if self.mtype != -2:
            raise ValueError("the inertia is reported for indefinite (spd=False) factors")
        return int(self._iparm[21]), int(self._iparm[22]), int(self._iparm[13])

    @property
    def factor_bytes(self) -> int:
        """Memory PARDISO holds for the numerical factor, bytes."""
        return 1024 * int(self._iparm[16])

    def _call(self, phase: int, b: np.ndarray, width: int | None = None) -> np.ndarray:
        b = _fortran_copy(b, self._dtype, width)
        x = np.empty_like(b)  # (written whole by a solve; zero-filling it cost 0.14 s at 1.1 M x 16)
        nrhs = 1 if b.ndim == 1 else b.shape[1]
        err = ctypes.c_int32(0)
        i32 = ctypes.POINTER(ctypes.c_int32)
        f64 = ctypes.POINTER(ctypes.c_double)  # a pointer only: the data are float32 if iparm[27] = 1
        self._lib(
            self._pt.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)),
            ctypes.byref(ctypes.c_int32(1)), ctypes.byref(ctypes.c_int32(1)),
            ctypes.byref(ctypes.c_int32(self.mtype)), ctypes.byref(ctypes.c_int32(phase)),
            ctypes.byref(ctypes.c_int32(self.n // self.block)),
            self._data.ctypes.data_as(f64), self._indptr.ctypes.data_as(i32),
            self._indices.ctypes.data_as(i32), None if self._perm is None else self._perm.ctypes.data_as(i32),
            ctypes.byref(ctypes.c_int32(nrhs)),
            self._iparm.ctypes.data_as(i32), ctypes.byref(ctypes.c_int32(0)),
            b.ctypes.data_as(f64), x.ctypes.data_as(f64), ctypes.byref(err),
        )
        if err.value == -4 or err.value == -3:
            raise SolverError("matrix is singular or not positive definite (a mechanism or an unconstrained part?)")
        if err.value != 0:
            raise SolverError(f"PARDISO failed with error code {err.value} in phase {phase}")
        return x

    def solve(self, b: np.ndarray) -> np.ndarray:
        if not self._factored:
            raise SolverError("factorisation was freed")
        # a single-precision factor given float32 right-hand sides answers in float32 (a search
        # that stores its basis in single precision); anything else in float64
        out = np.float32 if self.precision == "single" and b.dtype == np.float32 else np.float64
        nrhs = 1 if b.ndim == 1 else b.shape[1]
        if nrhs > 1 and nrhs % REPRODUCIBLE_RHS_MULTIPLE:
            # zero columns cost little next to the factor's memory traffic, and make the bits the same
            width = -(-nrhs // REPRODUCIBLE_RHS_MULTIPLE) * REPRODUCIBLE_RHS_MULTIPLE
            return _c_copy(self._call(33, b, width)[:, :nrhs], out)
        return _c_copy(self._call(33, b), out)

    def free(self) -> None:
        """Release MKL's memory for this factor."""
        if getattr(self, "_factored", False):
            self._factored = False
            self._call(-1, np.zeros((self.n, 1)))
            # the matrix's own arrays too (the upper triangle's values: 0.45 GB at 1.1 M DOF)
            self._data = self._indptr = self._indices = None

    def __del__(self) -> None:
        try:
            self.free()
        except Exception:
            pass


class SuperLUFactorization:
    """scipy SuperLU with the symmetric-mode ordering (the fastest SuperLU setting for K - sigma M)."""

    name = "superlu"
    precision = "double"

    def __init__(self, A: sp.spmatrix, spd: bool = True) -> None:
        self.n = A.shape[0]
        try:
            self._lu = spla.splu(
                sp.csc_matrix(A, dtype=np.float64),
                permc_spec="MMD_AT_PLUS_A",
                diag_pivot_thresh=0.0 if spd else 1.0,
                options={"SymmetricMode": bool(spd)},
            )
        except RuntimeError as err:
            raise SolverError(f"matrix is singular ({err}): a mechanism or an unconstrained part?") from None
        self.probe_error = check_definite(self, A) if spd else None

    def solve(self, b: np.ndarray) -> np.ndarray:
        return self._lu.solve(np.asarray(b, dtype=np.float64))

    def free(self) -> None:
        self._lu = None


def factorize(A: sp.spmatrix, spd: bool = True, solver: str | None = None,
              precision: str = "double", fill_order: np.ndarray | None = None) -> Factorization:
    """Factorise a symmetric sparse matrix.

    Parameters
    ----------
    A : sparse matrix, shape (n, n)
        Symmetric; positive definite if ``spd``.
    spd
        Use the Cholesky-type path (PARDISO mtype 2); else symmetric indefinite LDL' (mtype -2).
    solver
        'pardiso', 'superlu', or None for :func:`default_solver`.
    precision
        'double', or 'single' for an approximate factor (PARDISO only; see the module notes).
    fill_order : ndarray (n / 3,), optional
        A fill-reducing order of A's node blocks (:func:`fe.solvers.ordering.node_nested_dissection`)
        for PARDISO's block form, made by the caller beforehand; by default it is made here. Not
        used where A is factorised in CSR or by SuperLU.
    """
    name = solver or default_solver()
    if name == "pardiso":
        return PardisoFactorization(A, spd, precision, fill_order)
    if precision != "double":
        raise ValueError(f"{name} has no {precision}-precision factorisation")
    if name == "superlu":
        return SuperLUFactorization(A, spd)
    raise ValueError(f"unknown solver {name!r} (available: {', '.join(available_solvers())})")
