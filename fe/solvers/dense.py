"""Products of a tall block with a small matrix, by row chunks, the chunks shared among threads.

OpenBLAS multiplies a 1.1 M x 70 block by a 70 x 70 matrix in 1.1-1.3 s here, but the same
product taken over row chunks of 32 k rows (each fits in cache) in 0.28 s; eigen solves and
reductions do this dozens of times per run, so the chunked forms below are used for every
tall-times-small product (``Y = A @ B``, the in-place updates ``Y -= A @ B`` and ``A <- A @ B``)
and for the Gram products ``X^T Y`` of tall blocks.

The chunks are spread over a pool of threads (numpy releases the GIL inside BLAS), while
OpenBLAS itself is held to one thread where the bits must not depend on the thread count
(:mod:`wheelflex.threads`): so the solvers' dense work uses both cores instead of one. The bits
still do not depend on the number of threads: the chunks are fixed by their row count, each row
chunk of a product is computed whole by one thread, and a Gram product adds its chunks'
partial products in chunk order whatever thread made them.
"""

from __future__ import annotations

import functools
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Callable

import numpy as np

#: rows per chunk: 32 k rows x 70 columns x 8 bytes = 18 MB
CHUNK_ROWS = 32768


def worker_threads() -> int:
    """Threads for the chunks: NUMBA_NUM_THREADS, else OMP_NUM_THREADS, else the CPU count (the
    variables that already bound the process's other threaded loops)."""
    for name in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS"):
        value = os.environ.get(name, "")
        if value.isdigit() and int(value) > 0:
            return int(value)
    return os.cpu_count() or 1


@functools.cache
def _pool(workers: int, pid: int) -> ThreadPoolExecutor:
    """One pool per process (``pid``): a forked child has the parent's pool object but none of its
    threads, so it makes its own."""
    return ThreadPoolExecutor(max_workers=workers, thread_name_prefix="wheelflex-dense")


def over_chunks(n: int, work: Callable[[int, int], object], rows: int = CHUNK_ROWS) -> list:
    """[work(start, stop) for each chunk of ``rows`` of n rows], in chunk order, on the pool;
    ``work`` must touch only its own rows of any output, and must not call this function itself
    (a task waiting for tasks queued behind it on the same pool would wait forever)."""
    spans = [(s, min(s + rows, n)) for s in range(0, n, rows)]
    workers = worker_threads()
    if workers == 1 or len(spans) == 1:
        return [work(a, b) for a, b in spans]
    return list(_pool(workers, os.getpid()).map(lambda span: work(*span), spans))


def tall_matmul(A: np.ndarray, B: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """A @ B for A (n, k) tall and B (k, m) small; written into ``out`` (n, m) if given."""
    n = A.shape[0]
    if out is None:
        out = np.empty((n, B.shape[1]), dtype=np.result_type(A, B))
    over_chunks(n, lambda a, b: np.matmul(A[a:b], B, out=out[a:b]))
    return out


def tall_subtract(Y: np.ndarray, A: np.ndarray, B: np.ndarray) -> None:
    """Y -= A @ B in place, for A (n, k) tall and B (k, m) small, without an (n, m) temporary."""
    if A.shape[1] == 0:
        return
    B = B.astype(Y.dtype, copy=False)  # a float32 Y stays a float32 product (the small matrix is cast)

    def chunk(a: int, b: int) -> None:
        Y[a:b] -= A[a:b] @ B

    over_chunks(Y.shape[0], chunk)


def tall_rmul_inplace(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A[:, :m] <- A @ B in place for A (n, k) tall and B (k, m) small (m ≤ k), each row chunk
    depending only on itself; returns that view of A."""
    m = B.shape[1]

    def chunk(a: int, b: int) -> None:
        A[a:b, :m] = A[a:b] @ B

    over_chunks(A.shape[0], chunk)
    return A[:, :m]


def tall_gram(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """X^T Y for X (n, p) and Y (n, q) tall: the row chunks' partial products, added in chunk order."""
    if X.shape[0] != Y.shape[0]:
        raise ValueError(f"tall_gram: {X.shape[0]} rows against {Y.shape[0]}")
    parts = over_chunks(X.shape[0], lambda a, b: X[a:b].T @ Y[a:b])
    if not parts:
        return np.zeros((X.shape[1], Y.shape[1]), dtype=np.result_type(X, Y))
    return _add_in_order(parts)


def _add_in_order(parts: list[np.ndarray]) -> np.ndarray:
    """The sum of the chunks' partial products in chunk order (the bits do not depend on which
    thread made which part)."""
    total = parts[0].copy()
    for part in parts[1:]:
        total += part
    return total


def tall_grams_double(X: np.ndarray, *Ys: np.ndarray) -> list[np.ndarray]:
    """[X^T Y for Y in Ys] in float64 whatever the blocks' precision, in one pass over X.

    Each row chunk of a float32 block is widened into a reused per-thread buffer before its
    products, so the sums carry no float32 rounding: a float32 Gram matrix would square the
    block's condition number into float32's 6e-8. (Fresh float64 copies of the chunks cost as
    much again as the products, in page faults.)"""
    for Y in Ys:
        if Y.shape[0] != X.shape[0]:
            raise ValueError(f"tall_grams_double: {X.shape[0]} rows against {Y.shape[0]}")
    local = threading.local()

    def widened(name: str, block: np.ndarray) -> np.ndarray:
        if block.dtype == np.float64:
            return block
        buffer = getattr(local, name, None)
        if buffer is None or buffer.shape[0] < block.shape[0] or buffer.shape[1] != block.shape[1]:
            buffer = np.empty((max(block.shape[0], CHUNK_ROWS), block.shape[1]))
            setattr(local, name, buffer)
        out = buffer[: block.shape[0]]
        np.copyto(out, block)
        return out

    def chunk(a: int, b: int) -> list[np.ndarray]:
        x = widened("x", X[a:b])
        return [x.T @ (x if Y is X else widened(f"y{i}", Y[a:b])) for i, Y in enumerate(Ys)]

    parts = over_chunks(X.shape[0], chunk)
    if not parts:
        return [np.zeros((X.shape[1], Y.shape[1])) for Y in Ys]
    return [_add_in_order([part[i] for part in parts]) for i in range(len(Ys))]
