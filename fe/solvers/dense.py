"""Products of a tall block with a small matrix, by row chunks.

OpenBLAS multiplies a 1.1 M x 70 block by a 70 x 70 matrix in 1.1-1.3 s here, but the same
product taken over row chunks of 32 k rows (each fits in cache) in 0.28 s; eigen solves and
reductions do this dozens of times per run, so the chunked forms below are used for every
tall-times-small product (``Y = A @ B`` and the in-place update ``Y -= A @ B``).
"""

from __future__ import annotations

import numpy as np

#: rows per chunk: 32 k rows x 70 columns x 8 bytes = 18 MB
CHUNK_ROWS = 32768


def tall_matmul(A: np.ndarray, B: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """A @ B for A (n, k) tall and B (k, m) small; written into ``out`` (n, m) if given."""
    n = A.shape[0]
    if out is None:
        out = np.empty((n, B.shape[1]), dtype=np.result_type(A, B))
    for s in range(0, n, CHUNK_ROWS):
        np.matmul(A[s:s + CHUNK_ROWS], B, out=out[s:s + CHUNK_ROWS])
    return out


def tall_subtract(Y: np.ndarray, A: np.ndarray, B: np.ndarray) -> None:
    """Y -= A @ B in place, for A (n, k) tall and B (k, m) small, without an (n, m) temporary."""
    if A.shape[1] == 0:
        return
    B = B.astype(Y.dtype, copy=False)  # a float32 Y stays a float32 product (the small matrix is cast)
    for s in range(0, Y.shape[0], CHUNK_ROWS):
        Y[s:s + CHUNK_ROWS] -= A[s:s + CHUNK_ROWS] @ B


def tall_rmul_inplace(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A <- A @ B in place for A (n, k) tall and B (k, k) small: each row chunk depends only on itself."""
    for s in range(0, A.shape[0], CHUNK_ROWS):
        A[s:s + CHUNK_ROWS] = A[s:s + CHUNK_ROWS] @ B
    return A
