"""The compiled CSR sum and upper-block extraction agree with scipy's own operations."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from fe.solvers.sparse_kernels import linear_combination, upper_blocks


def _random_csr(rng: np.random.Generator, n: int, density: float, unsorted: bool = False) -> sp.csr_matrix:
    A = sp.random(n, n, density=density, random_state=rng, format="csr")
    if unsorted and A.nnz > 1:  # the same matrix with each row's entries in reverse order
        rows = np.repeat(np.arange(n), np.diff(A.indptr))
        order = np.lexsort((-A.indices, rows))
        A = sp.csr_matrix((A.data[order], A.indices[order], A.indptr), shape=A.shape)
        A.has_sorted_indices = False
    return A


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 40), st.floats(0.0, 0.6), st.floats(-1e3, 1e3), st.integers(0, 2**32 - 1), st.booleans())
def test_linear_combination_is_scipys_sum(n, density, beta, seed, unsorted):
    rng = np.random.default_rng(seed)
    A, B = _random_csr(rng, n, density, unsorted), _random_csr(rng, n, density / 2)
    if A.nnz and B.nnz and rng.uniform() < 0.5:  # an entry that cancels exactly
        i, j = B.nonzero()[0][0], B.nonzero()[1][0]
        A = sp.csr_matrix(A + sp.csr_matrix(([-beta * B[i, j] - A[i, j]], ([i], [j])), shape=A.shape))
    C = linear_combination(A, B, beta)
    expected = (A + beta * B).tocsr()
    expected.sort_indices()
    # the same pattern as scipy's sum (exact zeros dropped), sorted, and the same values
    np.testing.assert_array_equal(C.indptr, expected.indptr)
    np.testing.assert_array_equal(C.indices, expected.indices)
    np.testing.assert_allclose(C.data, expected.data, rtol=1e-15, atol=0)
    assert C.has_sorted_indices and np.all(C.data != 0)


def test_linear_combination_refuses_different_shapes():
    with pytest.raises(ValueError, match="differ"):
        linear_combination(sp.eye(3, format="csr"), sp.eye(4, format="csr"), 1.0)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 12), st.sampled_from([1, 2, 3]), st.floats(0.05, 1.0), st.integers(0, 2**32 - 1))
def test_upper_blocks_are_the_upper_block_triangle(n_blocks, size, density, seed):
    rng = np.random.default_rng(seed)
    n = n_blocks * size
    # a matrix made of whole blocks (a random block pattern, every block full)
    pattern = sp.random(n_blocks, n_blocks, density=density, random_state=rng, format="csr")
    pattern = pattern + pattern.T + sp.eye(n_blocks)
    A = sp.csr_matrix(sp.kron(pattern != 0, np.ones((size, size))).multiply(rng.standard_normal((n, n))))
    U = upper_blocks(A, size, 1.0)
    assert U is not None and U.blocksize == (size, size)
    expected = sp.bsr_matrix(A, blocksize=(size, size))
    rows = np.repeat(np.arange(n_blocks), np.diff(expected.indptr))
    keep = expected.indices >= rows
    np.testing.assert_array_equal(U.indices, expected.indices[keep])
    np.testing.assert_array_equal(U.data, expected.data[keep])
    dense = A.toarray()
    upper = np.zeros_like(dense)
    for i in range(n_blocks):
        upper[i * size:(i + 1) * size, i * size:] = dense[i * size:(i + 1) * size, i * size:]
    np.testing.assert_array_equal(U.toarray(), upper)


def test_upper_blocks_refuse_matrices_not_made_of_whole_blocks():
    assert upper_blocks(sp.eye(7, format="csr"), 3, 1.005) is None  # order not a multiple of 3
    # the identity in 3 x 3 blocks stores 9 entries for each 3 of its own
    assert upper_blocks(sp.eye(9, format="csr"), 3, 1.005) is None
    assert upper_blocks(sp.eye(9, format="csr"), 3, 3.0) is not None
    assert upper_blocks(sp.csr_matrix((9, 9)), 3, 1.005) is None  # no entries at all
