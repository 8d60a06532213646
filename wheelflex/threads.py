"""Dense linear algebra that gives the same bits with any number of threads.

OpenBLAS splits the sums of a dot product, a norm, a Gram product ``X.T @ Y`` of tall blocks and
the panels of QR and ``eigh`` among its threads, so their last digits depend on the thread count
(measured with OpenBLAS 0.3.31 on a 375 k x 78 block: 1e-12 relative in ``X.T @ Y``, 1e-14 in
``eigh`` of 300 x 300). An eigen solve amplifies such digits into different Ritz values (2e-8
relative) and, in the degenerate pairs of a body of revolution, into a different rotation of each
pair: a wheelset's body file then differed in 29 of its 56 datasets between one and two threads.

Inside :func:`reproducible_dense_algebra` OpenBLAS runs on one thread. The threads that matter
for speed stay: MKL PARDISO (reproducible in its CNR mode, see ``fe.solvers.linear``), MKL's
sparse products, the numba kernels, whose parallel loops give each thread whole rows, and the
tall-block products of ``fe.solvers.dense``, whose fixed row chunks are shared among threads (a
Gram product adds the chunks' parts in chunk order). What
the hold costs, measured on this 2-core machine: the 375 k-DOF `standard` wheelset reduction took
2 min 46 s with OpenBLAS on one thread against 2 min 47 s on two; 60 free-free modes at 1.1 M DOF
(``bench/bench_eigen.py``, contender ``block-threaded-blas``, two runs of the pair) 284.7 s
against 288.7 s, then 307.3 s against 277.2 s (orthogonalisation 81.0 s against 72.3 s,
Rayleigh-Ritz refinement 64.4 s against 45.3 s): between nothing and 11 %. The dense products
there are chunked to stay in cache and mostly bound by memory traffic.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Iterator


@functools.cache
def _openblas():
    """threadpoolctl's handle on every OpenBLAS loaded (numpy's and scipy's are separate copies)."""
    import numpy  # noqa: F401  (load numpy's and scipy's BLAS before threadpoolctl looks)
    import scipy.linalg  # noqa: F401
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController().select(internal_api="openblas")


@contextlib.contextmanager
def reproducible_dense_algebra() -> Iterator[None]:
    """OpenBLAS on one thread inside the block, restored after; nests."""
    with _openblas().limit(limits=1):
        yield
