"""DOF orderings: for locality in the products of an eigen solve (reverse Cuthill-McKee), and for
the fill of a sparse factor (METIS's nested dissection).

Why the locality order: a mesh generator numbers its nodes by entity, the Tet10 mid-edge nodes
after the vertices, so neighbours in the mesh are far apart in the DOF order: on the 1.1 M-DOF
benchmark wheelset
the mean distance |i - j| of K's non-zeros was 23 % of the matrix size. A sparse product K X then
fetches each row of X from anywhere in an (n, b) block far larger than the caches. Renumbered by
reverse Cuthill-McKee (mean distance 0.6 %), MKL's K X took 0.86-0.99 s against 2.4 s for 70
float64 columns, and 0.10-0.12 against 0.20-0.26 s for 16 float32 ones. A whole 60-mode solve
at 1.1 M DOF, alternated in one process: 96.6 and 101.8 s against 117.9 and 125.1 s (the
products, the dense work on the same blocks and even PARDISO's solves gained; its factor, which
orders the matrix itself, did not change).

A sparse direct solver orders its factor by itself, so this ordering only serves locality. The
solvers that use it renumber on entry and give their results back in the caller's numbering.

The factor's own fill-reducing order is here too: METIS's nested dissection of the node graph's
undominated nodes, the mesh's vertices (:func:`node_nested_dissection`), given to PARDISO's block
form in place of PARDISO's own ordering (a tenth fewer factor entries and a quarter less
factorisation time at 1.1 M DOF, for 1.3 s of ordering).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import njit
from scipy.sparse.csgraph import reverse_cuthill_mckee

from .dense import over_chunks
from .sparse_kernels import ROWS

#: matrices smaller than this are not renumbered (their blocks fit in cache whatever the order)
MIN_ORDERED_SIZE = 20_000
#: renumber where the mean |i - j| over the non-zeros exceeds this fraction of n (a banded order
#: such as RCM's gives well under 1 %)
SCATTERED_FRACTION = 0.02


@njit(cache=True, nogil=True)
def _mean_distance(indptr, indices, stride):
    """Mean |i - j| over every ``stride``-th row's entries (a sample is enough for the test)."""
    total = 0.0
    count = 0
    for row in range(0, indptr.size - 1, stride):
        for k in range(indptr[row], indptr[row + 1]):
            total += abs(row - indices[k])
            count += 1
    return total / max(count, 1)


def mean_distance(A: sp.spmatrix) -> float:
    """Mean |i - j| of the non-zeros of a CSR matrix, over a sample of at most about 20 k rows."""
    A = sp.csr_matrix(A)
    return float(_mean_distance(A.indptr, A.indices, max(1, A.shape[0] // 20_000)))


@njit(cache=True, nogil=True)
def _node_graph(indptr, indices, n_nodes):
    """The node adjacency (ptr, idx) of a matrix over node-interleaved DOFs (3 per node): node p
    touches node q where any of its three rows holds a column of q. Two passes over the rows,
    merging the three sorted lists of column // 3."""
    ptr = np.zeros(n_nodes + 1, dtype=np.int64)
    for fill in range(2):
        if fill:
            for p in range(n_nodes):
                ptr[p + 1] += ptr[p]
            idx = np.empty(ptr[n_nodes], dtype=np.int32)
        else:
            idx = np.empty(0, dtype=np.int32)
        for p in range(n_nodes):
            k0, k1, k2 = indptr[3 * p], indptr[3 * p + 1], indptr[3 * p + 2]
            e0, e1, e2 = indptr[3 * p + 1], indptr[3 * p + 2], indptr[3 * p + 3]
            last = -1
            count = 0
            while k0 < e0 or k1 < e1 or k2 < e2:
                q = n_nodes
                if k0 < e0:
                    q = min(q, indices[k0] // 3)
                if k1 < e1:
                    q = min(q, indices[k1] // 3)
                if k2 < e2:
                    q = min(q, indices[k2] // 3)
                while k0 < e0 and indices[k0] // 3 == q:
                    k0 += 1
                while k1 < e1 and indices[k1] // 3 == q:
                    k1 += 1
                while k2 < e2 and indices[k2] // 3 == q:
                    k2 += 1
                if q != last:
                    if fill:
                        idx[ptr[p] + count] = q
                    count += 1
                    last = q
            if not fill:
                ptr[p + 1] = count
    return ptr, idx


def locality_order(A: sp.spmatrix) -> np.ndarray | None:
    """A renumbering ``order`` (new index i holds old index order[i]) that makes a square,
    structurally symmetric A banded, or None where A is small or already banded.

    Where the size is a multiple of three the DOFs are taken as node-interleaved (x, y, z per
    node) and the nodes are renumbered, each node's three DOFs kept together in their order:
    the node graph is a ninth of the DOF graph, and :func:`permute_symmetric` then moves whole
    node groups.

    Parameters
    ----------
    A : sparse matrix, shape (n, n)

    Returns
    -------
    ndarray (n,) of int64, or None
    """
    A = sp.csr_matrix(A)
    n = A.shape[0]
    if n < MIN_ORDERED_SIZE or mean_distance(A) <= SCATTERED_FRACTION * n:
        return None
    if not A.has_sorted_indices:
        A = A.sorted_indices()
    if n % 3 == 0:
        ptr, idx = _node_graph(A.indptr, A.indices, n // 3)
        graph = sp.csr_matrix((np.ones(idx.size, dtype=np.int8), idx, ptr), shape=(n // 3, n // 3))
        nodes = reverse_cuthill_mckee(graph, symmetric_mode=True).astype(np.int64)
        return (3 * nodes[:, None] + np.arange(3)).ravel()
    # the pattern only, one byte a value: RCM reads no values, and a float copy of K is 0.7 GB
    pattern = sp.csr_matrix((np.ones(A.indices.size, dtype=np.int8), A.indices, A.indptr), shape=A.shape)
    return reverse_cuthill_mckee(pattern, symmetric_mode=True).astype(np.int64)


def inverse_order(order: np.ndarray, size: int | None = None) -> np.ndarray:
    """position (size,) with position[order[i]] = i, and -1 at indices not in ``order``
    (size: default order.size, where order is a permutation)."""
    position = np.full(order.size if size is None else size, -1, dtype=np.int64)
    position[order] = np.arange(order.size, dtype=np.int64)
    return position


@njit(cache=True, nogil=True)
def _kept_counts(start, stop, indptr, indices, order, position, counts):
    """Entries of rows order[start..stop] whose columns are kept (position >= 0)."""
    for i in range(start, stop):
        c = 0
        for k in range(indptr[order[i]], indptr[order[i] + 1]):
            if position[indices[k]] >= 0:
                c += 1
        counts[i] = c


@njit(cache=True, nogil=True)
def _permuted_rows(start, stop, indptr, indices, data, order, position, new_ptr, new_idx, new_val):
    """Rows start..stop of A[order][:, order]: row i is A's row order[i], its kept columns
    renumbered and sorted.

    The sort moves runs, not entries: a run is a stretch of a row's entries whose new columns
    follow one another, as a node's three DOFs do under a node renumbering (else a run of one
    entry); the runs are put in order by insertion as they are found, which for a Tet10 K under
    a node order sorts 26 runs a row instead of 77 entries. (An argsort of each row's entries
    took 1.7 s at 1.1 M DOF, its allocations serialising the threads; this takes 0.7 s on two.)"""
    longest = 0
    for i in range(start, stop):
        longest = max(longest, indptr[order[i] + 1] - indptr[order[i]])
    run_first = np.empty(longest, dtype=np.int64)
    run_key = np.empty(longest, dtype=np.int64)
    run_length = np.empty(longest, dtype=np.int64)
    for i in range(start, stop):
        src = order[i]
        runs = 0
        last = 0
        previous = -2
        for k in range(indptr[src], indptr[src + 1]):
            new = position[indices[k]]
            if new < 0:
                previous = -2
                continue
            if new == previous + 1:
                run_length[last] += 1
            else:
                j = runs
                while j > 0 and run_key[j - 1] > new:
                    run_key[j], run_first[j], run_length[j] = run_key[j - 1], run_first[j - 1], run_length[j - 1]
                    j -= 1
                run_key[j], run_first[j], run_length[j] = new, k, 1
                runs += 1
                last = j
            previous = new
        out = new_ptr[i]
        for r in range(runs):
            for k in range(run_first[r], run_first[r] + run_length[r]):
                new_idx[out] = position[indices[k]]
                new_val[out] = data[k]
                out += 1


def permute_symmetric(A: sp.spmatrix, order: np.ndarray) -> sp.csr_matrix:
    """A[order][:, order] as a CSR matrix with sorted indices: entry (i, j) is A[order[i], order[j]].

    ``order`` holds distinct indices of A: all of them (P A P^T, a renumbering) or some (the
    submatrix of those DOFs, in that order). Rows are shared among threads in fixed spans; the
    result does not depend on their number (nothing is summed)."""
    A = sp.csr_matrix(A)
    n = A.shape[0]
    order = np.asarray(order, dtype=np.int64)
    m = order.size
    if A.shape != (n, n) or order.ndim != 1 or m > n:
        raise ValueError(f"permute_symmetric needs a square matrix and at most as many indices as its order, "
                         f"not {A.shape} and {order.shape}")
    position = inverse_order(order, n)
    new_ptr = np.zeros(m + 1, dtype=np.int64)
    if m == n:
        np.cumsum(np.diff(A.indptr)[order], out=new_ptr[1:])
    else:
        counts = np.empty(m, dtype=np.int64)
        over_chunks(m, lambda a, b: _kept_counts(a, b, A.indptr, A.indices, order, position, counts), ROWS)
        np.cumsum(counts, out=new_ptr[1:])
    nnz = int(new_ptr[-1])
    index_type = np.int32 if nnz < np.iinfo(np.int32).max else np.int64
    new_idx = np.empty(nnz, dtype=index_type)
    new_val = np.empty(nnz, dtype=A.dtype)
    over_chunks(m, lambda a, b: _permuted_rows(a, b, A.indptr, A.indices, A.data, order, position, new_ptr,
                                               new_idx, new_val), ROWS)
    result = sp.csr_matrix((new_val, new_idx, new_ptr.astype(index_type)), shape=(m, m))
    result.has_sorted_indices = True
    return result


#: matrices with fewer node blocks than this keep PARDISO's own ordering: at 196 k DOF (65 k
#: blocks) METIS's order gave 2.6 % fewer factor entries and the same time, at 1.1 M DOF a tenth
#: fewer and a quarter less time (see node_nested_dissection)
MIN_DISSECTED_BLOCKS = 20_000


@njit(cache=True, nogil=True)
def _with_diagonal(ptr, idx):
    """A symmetric adjacency (ptr, idx), sorted rows, with every self-loop present: the closed
    neighbourhoods N[p] that the dominance test compares."""
    n = ptr.size - 1
    out_ptr = np.zeros(n + 1, dtype=np.int64)
    out_idx = np.empty(idx.size + n, dtype=np.int64)
    count = 0
    for p in range(n):
        placed = False
        for k in range(ptr[p], ptr[p + 1]):
            q = idx[k]
            if not placed and q >= p:
                if q != p:
                    out_idx[count] = p
                    count += 1
                placed = True
            out_idx[count] = q
            count += 1
        if not placed:
            out_idx[count] = p
            count += 1
        out_ptr[p + 1] = count
    return out_ptr, out_idx[:count]


@njit(cache=True, nogil=True)
def _inside(ptr, idx, m, u):
    """N[m] is a subset of N[u] (closed neighbourhoods, sorted rows)."""
    i, j = ptr[m], ptr[u]
    end_i, end_j = ptr[m + 1], ptr[u + 1]
    while i < end_i:
        if end_i - i > end_j - j:
            return False
        a = idx[i]
        while j < end_j and idx[j] < a:
            j += 1
        if j == end_j or idx[j] != a:
            return False
        i += 1
        j += 1
    return True


@njit(cache=True, nogil=True)
def _dominated_rows(ptr, idx, start, stop, dominated):
    """dominated[m] for the nodes start <= m < stop (:func:`_dominated`)."""
    for m in range(start, stop):
        size = ptr[m + 1] - ptr[m]
        count = 0
        for k in range(ptr[m], ptr[m + 1]):
            u = idx[k]
            other = ptr[u + 1] - ptr[u]
            if u == m or other < size or (other == size and u > m):
                continue
            if _inside(ptr, idx, m, u):
                count += 1 if other > size else 2
                if count >= 2:
                    dominated[m] = True
                    break


#: nodes per task of the dominance test: small, so that the two threads share the slow rows
#: (an RBE3's slave nodes, each a neighbour of all the others) wherever they sit in the order
DOMINANCE_ROWS = 4096


def _dominated(ptr: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Which nodes are dominated: N[m] lies inside the closed neighbourhoods of two neighbours
    larger than it, or equals that of a neighbour of lower index (twins count once).

    A Tet10 mid-edge node is dominated by the two vertices of its edge (every element around
    the edge holds both); a vertex by no node. The undominated nodes, with the graph's edges
    among them, are the vertex graph of the mesh (on the benchmark wheelset exactly its 52 908
    corner nodes of 364 912), built from the matrix alone. Requiring two dominators keeps the
    few surface vertices whose every element holds one edge (one dominator, and a mid-edge twin)
    among the undominated: placed like mid-edge nodes, those 1 265 vertices cost 2.5 % more
    factor entries. Each node's test reads only the graph, so the nodes are shared among the
    dense module's threads (0.9-1.0 s on one thread for the RBE3-coupled graph of a 958 k-DOF
    reduction, its slave cliques most of it)."""
    n = ptr.size - 1
    dominated = np.zeros(n, dtype=np.bool_)
    over_chunks(n, lambda a, b: _dominated_rows(ptr, idx, a, b, dominated), DOMINANCE_ROWS)
    return dominated


@njit(cache=True, nogil=True)
def _induced(ptr, idx, keep, number):
    """The subgraph (ptr, idx) on the nodes ``keep``, renumbered by ``number``, self-loops dropped."""
    n = ptr.size - 1
    kept = 0
    for p in range(n):
        kept += keep[p]
    out_ptr = np.zeros(kept + 1, dtype=np.int64)
    out_idx = np.empty(idx.size, dtype=np.int64)
    count = 0
    for p in range(n):
        if not keep[p]:
            continue
        for k in range(ptr[p], ptr[p + 1]):
            q = idx[k]
            if q != p and keep[q]:
                out_idx[count] = number[q]
                count += 1
        out_ptr[number[p] + 1] = count
    return out_ptr, out_idx[:count]


@njit(cache=True, nogil=True)
def _placement_keys(ptr, idx, dominated, position):
    """Sort keys of every node: 2 p for an undominated node at position p of its order, and
    2 p + 1 for a dominated one whose earliest undominated dominator is at p."""
    n = ptr.size - 1
    keys = np.empty(n, dtype=np.int64)
    for m in range(n):
        if not dominated[m]:
            keys[m] = 2 * position[m]
            continue
        best = n
        for k in range(ptr[m], ptr[m + 1]):
            u = idx[k]
            if u != m and not dominated[u] and position[u] < best and _inside(ptr, idx, m, u):
                best = position[u]
        keys[m] = 2 * best + 1
    return keys


def _metis_order(ptr: np.ndarray, idx: np.ndarray) -> np.ndarray | None:
    """METIS's nested-dissection order of the graph (ptr, idx) (symmetric, no self-loops), or
    None without pymetis."""
    try:
        import pymetis
    except ImportError:
        return None
    order, _ = pymetis.nested_dissection(adjacency=pymetis.CSRAdjacency(ptr, idx))
    return np.asarray(order, dtype=np.int64)


def dominated_dissection(ptr: np.ndarray, idx: np.ndarray) -> np.ndarray | None:
    """A nested-dissection order of the symmetric graph (ptr, idx) (sorted rows): METIS's order
    of its undominated nodes (:func:`_dominated`), each dominated node placed right after its
    earliest undominated dominator d; None without pymetis.

    Why it is sound: N[m] lies inside N[d], so when d is eliminated every later neighbour of m
    is already joined to m; eliminating m right after d adds no fill, and m's column continues
    d's (one supernode: PARDISO's solves run faster on them). Nothing crosses a separator of the
    smaller graph: a neighbour of m is a neighbour of d, or dominated by a neighbour of d."""
    ptr, idx = _with_diagonal(ptr, idx)
    dominated = _dominated(ptr, idx)
    keep = ~dominated
    number = np.cumsum(keep) - 1
    order = _metis_order(*_induced(ptr, idx, keep, number))
    if order is None:
        return None
    position = np.empty(ptr.size - 1, dtype=np.int64)
    position[np.flatnonzero(keep)[order]] = np.arange(order.size)
    return np.argsort(_placement_keys(ptr, idx, dominated, position), kind="stable")


def node_nested_dissection(A: sp.spmatrix) -> np.ndarray | None:
    """A nested-dissection fill-reducing order (:func:`dominated_dissection`, METIS through
    pymetis) of the node graph of a structurally symmetric CSR matrix over node-interleaved DOFs
    (3 per node), or None where its size is not a multiple of three, it has fewer than
    MIN_DISSECTED_BLOCKS nodes, or pymetis is not installed. ``order[i]`` is the node block that
    comes i-th (PARDISO's ``perm`` with iparm[4] = 1, block form). It serves any matrix of the
    same node pattern (K - sigma M of a K, whatever entries the sum cancels).

    Why not PARDISO's own METIS: on the node graph of the 1.1 M-DOF benchmark wheelset (365 k
    blocks of 3 x 3) METIS 5 with its default options gave a single-precision factor of 846 M
    entries against PARDISO's 934 M, and PARDISO factorised it in 24.5 s against 34.0 s. Why
    METIS on the undominated nodes only (the 52.9 k vertices of the Tet10 mesh): the ordering
    takes 1.3 s (node graph 0.5, dominance 0.2, METIS 0.4, placement 0.2) where METIS on the
    whole node graph took 5.8 s, for 866 M factor entries and 66.3 GFLOP against 846 M and
    74.7 GFLOP; measured alternated in one process, factorisation 26.2-27.3 s against
    26.4-28.8 s and 16-column solves 1.54-1.64 against 1.78-2.01 s (bigger supernodes). The
    order is deterministic (METIS's fixed seed): factors and solves keep their bits from run to
    run."""
    A = sp.csr_matrix(A)
    if A.shape[0] % 3 or A.shape[0] // 3 < MIN_DISSECTED_BLOCKS:
        return None
    if not A.has_sorted_indices:
        A = A.sorted_indices()
    return dominated_dissection(*_node_graph(A.indptr, A.indices, A.shape[0] // 3))
