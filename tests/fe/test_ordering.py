"""The locality ordering of the eigen solves: an exact renumbering, banded, invisible in the results."""

import numpy as np
import pytest
import scipy.sparse as sp

import fe.solvers.ordering as ordering
from fe.mass_properties import rigid_body_modes
from fe.solvers import free_modes
from fe.solvers.ordering import inverse_order, locality_order, mean_distance, permute_symmetric


def _symmetric(n: int, density: float, seed: int) -> sp.csr_matrix:
    rng = np.random.default_rng(seed)
    A = sp.random(n, n, density=density, random_state=rng, format="csr")
    return (A + A.T + sp.identity(n)).tocsr()


@pytest.mark.parametrize("n, node_order, unsorted", [(300, True, False), (300, False, True), (301, False, False)])
def test_permute_symmetric_is_scipys_selection(n, node_order, unsorted):
    A = _symmetric(n, 0.05, n)
    rng = np.random.default_rng(1)
    if node_order:  # whole node groups moved, as locality_order makes them: runs of three
        nodes = rng.permutation(n // 3)
        order = (3 * nodes[:, None] + np.arange(3)).ravel()
    else:
        order = rng.permutation(n)
    if unsorted:
        for row in range(n):  # reverse each row's entries
            a, b = A.indptr[row], A.indptr[row + 1]
            A.indices[a:b], A.data[a:b] = A.indices[a:b][::-1].copy(), A.data[a:b][::-1].copy()
        A.has_sorted_indices = False
    P = permute_symmetric(A, order)
    expected = A[order][:, order].sorted_indices()
    assert P.has_sorted_indices
    for row in range(n):  # every row strictly increasing
        cols = P.indices[P.indptr[row]:P.indptr[row + 1]]
        assert np.all(np.diff(cols) > 0)
    assert np.array_equal(P.indptr, expected.indptr) and np.array_equal(P.indices, expected.indices)
    assert np.array_equal(P.data, expected.data)  # the same values, moved, not recomputed
    assert np.array_equal(inverse_order(order)[order], np.arange(n))


def test_permute_symmetric_selects_a_subset_in_its_order():
    A = _symmetric(301, 0.05, 7)
    keep = np.random.default_rng(2).permutation(301)[:200]  # a subset, in a new order
    P = permute_symmetric(A, keep)
    expected = A[keep][:, keep].sorted_indices()
    assert P.shape == (200, 200) and P.has_sorted_indices
    assert np.array_equal(P.indptr, expected.indptr) and np.array_equal(P.indices, expected.indices)
    assert np.array_equal(P.data, expected.data)


def test_permute_symmetric_refuses_more_indices_than_the_matrix_has():
    with pytest.raises(ValueError, match="at most as many indices"):
        permute_symmetric(_symmetric(30, 0.1, 0), np.arange(31))


def test_locality_order_bands_a_scattered_mesh_and_keeps_node_groups(cylinder_model):
    K = cylinder_model.K.tocsr()
    n = K.shape[0]
    assert mean_distance(K) > 0.2 * n  # as gmsh numbers the nodes
    order = locality_order(K)
    assert order is not None and np.array_equal(np.sort(order), np.arange(n))
    groups = order.reshape(-1, 3)
    assert np.all(groups % 3 == np.arange(3)) and np.all(groups // 3 == groups[:, :1] // 3)
    banded = permute_symmetric(K, order)
    assert mean_distance(banded) < 0.02 * n
    assert locality_order(banded) is None  # already banded: left as it is
    assert locality_order(K[:3000, :3000]) is None  # too small to matter


def test_free_modes_are_the_same_in_the_callers_order(cylinder_model, monkeypatch):
    """The ordered solve gives the frequencies and shapes of the solve in the caller's order."""
    K, M = cylinder_model.K, cylinder_model.M
    rigid = rigid_body_modes(cylinder_model.mesh.nodes)
    ordered = free_modes(K, M, 12, rigid_modes=rigid)
    assert "ordering" in ordered.timings
    monkeypatch.setattr(ordering, "MIN_ORDERED_SIZE", 10 ** 9)
    plain = free_modes(K, M, 12, rigid_modes=rigid)
    assert "ordering" not in plain.timings
    assert np.allclose(ordered.frequencies_hz, plain.frequencies_hz, rtol=1e-9)
    # the same signed, M-normalised shapes at the same DOFs (single-precision search, refined)
    scale = np.abs(plain.shapes).max(axis=0)
    assert np.abs(ordered.shapes - plain.shapes).max(axis=0).max() < 5e-5 * scale.max()
    residual = K @ ordered.shapes - (M @ ordered.shapes) * ordered.eigenvalues
    assert np.abs(residual).max() < 1e-4 * np.abs(K @ ordered.shapes).max()
    assert ordered.rigid_shapes.shape == plain.rigid_shapes.shape
    assert np.abs(ordered.rigid_shapes.T @ (M @ ordered.rigid_shapes) - np.eye(6)).max() < 1e-9


def test_nested_dissection_orders_the_node_blocks_for_pardiso(cylinder_model, monkeypatch):
    """METIS's order of the node graph: a permutation of the node blocks, the same from the upper
    block triangle PARDISO reads as from the whole matrix and from run to run, and a factor in that
    order solves as PARDISO's own does."""
    pytest.importorskip("pymetis")
    from fe.solvers import linear

    if "pardiso" not in linear.available_solvers():
        pytest.skip("needs MKL PARDISO")
    monkeypatch.setattr(ordering, "MIN_DISSECTED_BLOCKS", 1000)
    K = permute_symmetric(cylinder_model.K, locality_order(cylinder_model.K))
    A = (K + 1e-3 * sp.diags(K.diagonal())).tocsr()
    blocks = A.shape[0] // 3
    order = ordering.node_nested_dissection(A)
    assert order is not None and np.array_equal(np.sort(order), np.arange(blocks))
    assert np.array_equal(ordering.node_nested_dissection(A), order)
    assert not np.array_equal(order, np.arange(blocks))  # an order of its own, not the banded one
    # a factor given no order is made in METIS's (the same elimination, entry for entry)
    default, given = linear.factorize(A), linear.factorize(A, fill_order=order)
    assert default.factor_nonzeros == given.factor_nonzeros
    default.free()
    given.free()
    x = np.random.default_rng(3).standard_normal(A.shape[0])
    errors = {}
    for name, given in (("metis", order), ("given", order[::-1].copy()), ("pardiso", None)):
        if name == "pardiso":
            monkeypatch.setattr(linear, "node_nested_dissection", lambda A: None)
        factor = linear.factorize(A, fill_order=given if name == "given" else None)
        errors[name] = np.abs(factor.solve(A @ x) - x).max() / np.abs(x).max()
        factor.free()
    assert max(errors.values()) < 1e-8, errors
    with pytest.raises(ValueError, match="fill order"):
        linear.factorize(A, fill_order=order[:-1])
    assert ordering.node_nested_dissection(A[:-1, :-1]) is None  # not whole node blocks


def test_the_dissection_orders_the_vertices_and_places_the_mid_edge_nodes(cylinder_model, monkeypatch):
    """The undominated nodes of a Tet10 matrix's node graph are the mesh's vertices; every
    mid-edge node comes right after a vertex of its elements, where eliminating it adds no fill;
    and the factor has about as few entries as with METIS's order of the whole node graph."""
    from fe.solvers import linear

    mesh = cylinder_model.mesh
    K = cylinder_model.K.tocsr()
    K.sort_indices()
    ptr, idx = ordering._with_diagonal(*ordering._node_graph(K.indptr, K.indices, mesh.n_nodes))
    assert np.all(idx[ptr[:-1]] <= np.arange(mesh.n_nodes))  # (every node in its own row)
    dominated = ordering._dominated(ptr, idx)
    vertices = np.zeros(mesh.n_nodes, dtype=bool)
    vertices[np.unique(mesh.cells[:, :4])] = True
    assert np.array_equal(~dominated, vertices)
    pytest.importorskip("pymetis")
    order = ordering.dominated_dissection(ptr, idx)
    assert np.array_equal(np.sort(order), np.arange(mesh.n_nodes))
    # the vertex that comes last before each mid-edge node is one of its element's: a mid-edge
    # node follows its earliest dominator, a vertex of every element around the edge
    ranks = np.cumsum(vertices[order]) - 1
    last_vertex = np.empty(mesh.n_nodes, dtype=np.int64)
    last_vertex[order] = order[vertices[order]][ranks]
    for k in range(4, 10):
        before = last_vertex[mesh.cells[:, k]]
        assert np.all((mesh.cells[:, :4] == before[:, None]).any(axis=1))
    if "pardiso" not in linear.available_solvers():
        return
    A = (K + 1e-3 * sp.diags(K.diagonal())).tocsr()
    placed = linear.factorize(A, fill_order=order)
    # about as few factor entries as METIS's order of the whole node graph (7 times the nodes;
    # 10 % more here, 2.4 % more at 1.1 M DOF, with fewer operations and faster solves)
    no_loops = sp.csr_matrix((np.ones(idx.size), idx, ptr)).tolil()
    no_loops.setdiag(0)
    no_loops = no_loops.tocsr()
    no_loops.eliminate_zeros()
    whole = linear.factorize(A, fill_order=ordering._metis_order(no_loops.indptr.astype(np.int64),
                                                                 no_loops.indices.astype(np.int64)))
    assert placed.factor_nonzeros < 1.15 * whole.factor_nonzeros
    whole.free()
    x = np.random.default_rng(4).standard_normal(A.shape[0])
    assert np.abs(placed.solve(A @ x) - x).max() < 1e-8 * np.abs(x).max()
    placed.free()
