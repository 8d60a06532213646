"""The chunked tall-block products: equal to numpy's to rounding, and the same bits whatever the
number of threads that share the chunks."""

import numpy as np
import pytest

from fe.solvers import dense

ROWS = 3 * dense.CHUNK_ROWS + 1234  # four chunks, the last a short one


def _run_all(monkeypatch, threads: int, X: np.ndarray, Y: np.ndarray, B: np.ndarray) -> list[np.ndarray]:
    monkeypatch.setenv("NUMBA_NUM_THREADS", str(threads))
    assert dense.worker_threads() == threads
    gram = dense.tall_gram(X, Y)
    product = dense.tall_matmul(X, B)
    subtracted = Y.copy()
    dense.tall_subtract(subtracted, X, B)
    rotated = dense.tall_rmul_inplace(X.copy(), B[:, :5])
    return [gram, product, subtracted, rotated]


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_chunked_products_are_numpys_and_independent_of_the_thread_count(monkeypatch, dtype):
    rng = np.random.default_rng(7)
    X = rng.standard_normal((ROWS, 9)).astype(dtype)
    Y = rng.standard_normal((ROWS, 7)).astype(dtype)
    B = rng.standard_normal((9, 7)).astype(dtype)
    one = _run_all(monkeypatch, 1, X, Y, B)
    two = _run_all(monkeypatch, 2, X, Y, B)
    three = _run_all(monkeypatch, 3, X, Y, B)
    for a, b, c in zip(one, two, three):
        assert a.dtype == dtype and a.tobytes() == b.tobytes() == c.tobytes()
    expected = [X.T.astype(float) @ Y, X.astype(float) @ B, Y - X.astype(float) @ B, X.astype(float) @ B[:, :5]]
    tol = 1e-5 if dtype == np.float32 else 1e-12
    for got, want in zip(one, expected):
        assert np.abs(got - want).max() <= tol * np.abs(want).max()


def test_gram_of_a_fortran_view_and_of_no_rows():
    rng = np.random.default_rng(8)
    V = np.asfortranarray(rng.standard_normal((ROWS, 12)))
    W = rng.standard_normal((ROWS, 3))
    assert np.allclose(dense.tall_gram(V[:, :10], W), V[:, :10].T @ W, rtol=1e-12, atol=1e-9)
    assert dense.tall_gram(np.zeros((0, 4)), np.zeros((0, 2))).shape == (4, 2)
    with pytest.raises(ValueError, match="rows"):
        dense.tall_gram(V, W[:-1])


def test_a_forked_child_makes_its_own_threads(monkeypatch):
    """A child forked after the pool exists inherits the pool object but not its threads: with the
    parent's pool its chunks would wait forever (they did, before the pool was made per process)."""
    import os
    import signal
    import time

    monkeypatch.setenv("NUMBA_NUM_THREADS", "2")
    X = np.random.default_rng(9).standard_normal((ROWS, 4))
    expected = dense.tall_gram(X, X)  # the parent's pool now exists, with its threads
    pid = os.fork()
    if pid == 0:  # the child: exit 0 only if its own product arrives and agrees
        try:
            os._exit(0 if dense.tall_gram(X, X).tobytes() == expected.tobytes() else 1)
        finally:
            os._exit(2)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0
            return
        time.sleep(0.05)
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    pytest.fail("the forked child's product never finished")
