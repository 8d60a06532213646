"""The projection every basis goes through: Q^T A Q by column blocks, half of it by symmetry."""

import numpy as np
import pytest
import scipy.sparse as sp

from reduction.basis import projected


def _matrices(n: int = 900):
    rng = np.random.default_rng(3)
    A = sp.random(n, n, density=0.01, random_state=rng, format="csr")
    return (A + A.T + sp.identity(n)).tocsr(), (A - A.T).tocsr(), rng.standard_normal((n, 141))


class _Operator:
    """Only ``@``, as the spin-term projections use (T^T A T X)."""

    def __init__(self, A):
        self.A = A

    def __matmul__(self, X):
        return self.A @ X


@pytest.mark.parametrize("chunk", [32, 141, 256])
def test_symmetric_and_skew_projections_equal_the_dense_products(chunk):
    S, W, Q = _matrices()
    for A, skew in ((S, False), (W, True)):
        dense = Q.T @ (A.toarray() @ Q)
        for operator in (A, _Operator(A)):
            got = projected(operator, Q, chunk=chunk, skew=skew)
            assert np.abs(got - dense).max() < 1e-12 * np.abs(dense).max()
            assert np.array_equal(got, -got.T if skew else got.T)  # exactly (skew-)symmetric


def test_a_column_slice_of_a_larger_basis_is_projected_as_a_copy_would_be():
    S, _, Q = _matrices()
    wide = np.hstack([Q, Q[:, :7]])[:, 3:120]  # not contiguous
    assert np.abs(projected(S, wide, chunk=50) - projected(S, wide.copy(), chunk=50)).max() < 1e-12 * np.abs(
        projected(S, wide.copy())).max()
