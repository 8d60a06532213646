"""Sparse times block products (MKL where it loads) against scipy's own, in double and single."""

import numpy as np
import pytest
import scipy.sparse as sp

from fe.solvers.products import MklProduct, _mkl_sparse, block_product

needs_mkl = pytest.mark.skipif(_mkl_sparse() is None, reason="MKL sparse BLAS not available")


def _matrix(n: int = 2000, seed: int = 5) -> sp.csr_matrix:
    rng = np.random.default_rng(seed)
    A = sp.random(n, n, density=0.004, random_state=rng, format="csr")
    return (A + A.T + sp.identity(n)).tocsr()


@needs_mkl
@pytest.mark.parametrize("columns", [None, 0, 1, 7, 40])
def test_double_product_is_scipys_to_rounding(columns):
    A = _matrix()
    rng = np.random.default_rng(1)
    X = rng.standard_normal(A.shape[0] if columns is None else (A.shape[0], columns))
    Y = MklProduct(A) @ X
    assert Y.dtype == np.float64 and Y.shape == X.shape
    assert np.abs(Y - A @ X).max(initial=0.0) <= 1e-13 * np.abs(A @ X).max(initial=0.0)


@needs_mkl
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("columns", [slice(6, None), slice(3, 4), slice(0, 9, 2), slice(None, None, -1)])
def test_a_block_of_columns_is_multiplied_where_it_lies(dtype, columns):
    """Whole columns of a wider row-major array (the elastic part of a basis) are read in place,
    with its row stride; other views (every second column, reversed) are copied first: every
    one gives the product of the block, in the CSR matrix and in block form."""
    A = _matrix(2001)
    wide = np.random.default_rng(7).standard_normal((A.shape[0], 12)).astype(dtype)
    X = wide[:, columns]
    exact = A @ np.ascontiguousarray(X, dtype=np.float64)
    tol = 1e-13 if dtype == np.float64 else 1e-5
    for product in (MklProduct(A, dtype), MklProduct(A, dtype, sp.bsr_matrix(A, blocksize=(3, 3)))):
        Y = product @ X
        assert Y.shape == X.shape and Y.flags.c_contiguous
        assert np.abs(Y - exact).max() <= tol * np.abs(exact).max()


@pytest.mark.parametrize("use_mkl", [True, False])
def test_single_precision_product_is_float32_and_close(use_mkl, monkeypatch):
    if use_mkl and _mkl_sparse() is None:
        pytest.skip("MKL sparse BLAS not available")
    if not use_mkl:  # the fallback without MKL: a float32 CSR copy
        monkeypatch.setattr("fe.solvers.products._mkl_sparse", lambda: None)
    A = _matrix()
    X = np.random.default_rng(2).standard_normal((A.shape[0], 12)).astype(np.float32)
    product = block_product(A, np.float32)
    Y = product @ X
    assert Y.dtype == np.float32
    exact = A @ X.astype(np.float64)
    # single-precision rounding of ~10 terms per row, not more
    assert np.abs(Y - exact).max() < 1e-5 * np.abs(exact).max()
    assert np.abs(Y - exact).max() > 0  # it really is a single-precision product
    assert A.dtype == np.float64  # the caller's matrix is left as it was


@needs_mkl
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_a_matrix_of_node_blocks_is_multiplied_in_block_form(dtype):
    """A matrix of whole 3 x 3 blocks (a stiffness) goes to MKL in BSR form where asked, with
    scipy's product to rounding; a matrix whose blocks would be mostly zeros (a mass M_s (x) I3)
    stays in CSR; a kept product (a coupled stiffness's, here with no couplings) is made once, in
    block form, and is its CSR sum's too."""
    from fe.solvers.products import CoupledMatrix

    rng = np.random.default_rng(7)
    pattern = _matrix(400, 8)
    blocks = sp.kron(pattern, np.ones((3, 3))).tocsr()
    A = sp.csr_matrix((rng.standard_normal(blocks.nnz), blocks.indices, blocks.indptr), shape=blocks.shape)
    A = (A + A.T).tocsr()
    X = rng.standard_normal((A.shape[0], 9))
    product = block_product(A, dtype, node_blocks=True)
    assert product._matrix.format == "bsr" and block_product(A, dtype)._matrix.format == "csr"
    exact = A @ X
    tolerance = 1e-13 if dtype == np.float64 else 1e-5
    assert np.abs(product @ X.astype(dtype) - exact).max() <= tolerance * np.abs(exact).max()
    assert np.abs(product @ X[:, 0].astype(dtype) - exact[:, 0]).max() <= tolerance * np.abs(exact).max()
    mass = sp.kron(pattern, sp.identity(3)).tocsr()
    assert block_product(mass, dtype, node_blocks=True)._matrix.format == "csr"
    none = sp.csr_matrix((0, A.shape[0]))
    kept = CoupledMatrix(A, none, none, np.zeros((0, 0)), node_blocks=True)
    assert block_product(kept, dtype) is block_product(kept, dtype) is block_product(kept.tocsr(), dtype)
    assert block_product(kept, dtype)._matrix.format == "bsr"
    assert np.abs(block_product(kept, dtype) @ X.astype(dtype) - exact).max() <= tolerance * np.abs(exact).max()
