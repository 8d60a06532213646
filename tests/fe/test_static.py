"""Static solves with fixed DOFs and multipoint constraints; the two direct solvers agree."""

import numpy as np
import pytest

from conftest import relative
from fe.mass_properties import mass_properties
from fe.materials import STEEL
from fe.solvers import Constraints, free_modes, solve_static
from fe.solvers.constraints import dofs_of
from fe.solvers.linear import available_solvers, factorize
from wheelflex.errors import InputError, SolverError


def bar_in_tension(model, solver=None):
    """Bottom face slides on z = 0, the top face is tied in z to one master node that carries F."""
    mesh = model.mesh
    bottom, top = mesh.group_nodes("end_bottom"), mesh.group_nodes("end_top")
    x = mesh.nodes
    centre = bottom[np.argmin(np.linalg.norm(x[bottom, :2], axis=1))]
    side = bottom[np.argmax(x[bottom, 0])]
    master = top[np.argmin(np.linalg.norm(x[top, :2], axis=1))]
    slaves = np.setdiff1d(top, [master])
    c = (Constraints(mesh.n_dofs)
         .fix(dofs_of(bottom, "z"))
         .fix(dofs_of([centre], "xy"))
         .fix(dofs_of([side], "y"))
         .tie(dofs_of(slaves, "z"), dofs_of([master], "z")[np.zeros(len(slaves), int)], np.ones(len(slaves))))
    F = 1.0e6
    f = np.zeros(mesh.n_dofs)
    f[3 * master + 2] = F
    return solve_static(model.K, f, c, solver=solver), master, top, F


def test_bar_in_tension_with_tied_end(cylinder_model):
    sol, master, top, F = bar_in_tension(cylinder_model)
    u = sol.u.reshape(-1, 3)
    area = mass_properties(cylinder_model.mesh, STEEL).volume / 2.0
    expected = F * 2.0 / (STEEL.E * area)
    assert relative(u[master, 2], expected) < 1e-9  # uniform stress: exact for any mesh
    assert np.allclose(u[top, 2], u[master, 2], rtol=0, atol=1e-15)
    bottom = cylinder_model.mesh.group_nodes("end_bottom")
    assert relative(-sol.reactions.reshape(-1, 3)[bottom, 2].sum(), F) < 1e-9  # the support carries F


@pytest.mark.parametrize("solver", available_solvers())
def test_solvers_agree(cylinder_model, solver):
    reference, *_ = bar_in_tension(cylinder_model, "superlu")
    other, *_ = bar_in_tension(cylinder_model, solver)
    assert np.abs(other.u - reference.u).max() < 1e-10 * np.abs(reference.u).max()
    a = free_modes(cylinder_model.K, cylinder_model.M, 6, solver=solver)
    b = free_modes(cylinder_model.K, cylinder_model.M, 6, solver="superlu")
    # an undeflated solve has a rounding floor eps / |sigma| near 1e-9 relative here, whatever the solver
    assert np.allclose(a.frequencies_hz, b.frequencies_hz, rtol=5e-9)


def test_several_load_cases_at_once(cylinder_model):
    sol, master, _, F = bar_in_tension(cylinder_model)
    mesh = cylinder_model.mesh
    bottom = mesh.group_nodes("end_bottom")
    c = Constraints(mesh.n_dofs).fix(dofs_of(bottom))
    f = np.zeros((mesh.n_dofs, 3))
    f[3 * master + 2, 0] = F
    f[3 * master + 0, 1] = F
    f[3 * master + 2, 2] = 2 * F
    block = solve_static(cylinder_model.K, f, c)
    single = solve_static(cylinder_model.K, f[:, 0], c)
    assert np.allclose(block.u[:, 0], single.u, rtol=1e-12, atol=1e-18)
    assert np.allclose(block.u[:, 2], 2 * block.u[:, 0], rtol=1e-10, atol=1e-18)


def test_unsupported_body_is_a_solver_error(cylinder_model):
    with pytest.raises(SolverError, match="singular|positive definite"):
        solve_static(cylinder_model.K, np.zeros(cylinder_model.K.shape[0]))


def test_a_singular_matrix_is_refused_whatever_its_pivots(cylinder_model):
    """A free body's K is singular, but rounding makes its zero pivots small numbers of either
    sign: SuperLU (an LU) takes them all, and PARDISO's Cholesky those copies whose pivots all
    came out positive (53 of 60 exactly symmetric congruent copies D K D here, the first of
    this seed among them). The definiteness probe refuses each (their known solutions came back
    0.92 to 78 off, SuperLU's 7.2), and lets K + 1e-11 diag K through."""
    import scipy.sparse as sp

    K = cylinder_model.K.tocsr()
    with pytest.raises(SolverError, match="singular or not positive definite to working precision"):
        factorize(K, spd=True, solver="superlu")
    if "pardiso" in available_solvers():
        rng = np.random.default_rng(3)
        rows = np.repeat(np.arange(K.shape[0]), np.diff(K.indptr))
        for _ in range(10):  # until one passes PARDISO's own pivot test
            d = 1.0 + 1e-9 * rng.standard_normal(K.shape[0])
            # d_i d_j K_ij, the scale formed first so that the copy stays exactly symmetric
            copy = sp.csr_matrix((K.data * (d[rows] * d[K.indices]), K.indices, K.indptr), shape=K.shape)
            with pytest.raises(SolverError, match="singular or not positive definite") as refused:
                factorize(copy, spd=True, solver="pardiso")
            if "working precision" in str(refused.value):
                break
    for solver in available_solvers():
        factor = factorize((K + 1e-11 * sp.diags(K.diagonal())).tocsr(), spd=True, solver=solver)
        assert factor.probe_error < 1e-5


def test_bad_constraints_are_input_errors(cylinder_model):
    n = cylinder_model.K.shape[0]
    with pytest.raises(InputError, match="fixed twice"):
        solve_static(cylinder_model.K, np.zeros(n), Constraints(n).fix([0, 0]))
    with pytest.raises(InputError, match="out of range"):
        solve_static(cylinder_model.K, np.zeros(n), Constraints(n).fix([n]))
    chained = Constraints(n).tie([0], [[1]], [[1.0]]).tie([1], [[2]], [[1.0]])
    with pytest.raises(InputError, match="chained"):
        solve_static(cylinder_model.K, np.zeros(n), chained)


def test_two_disconnected_parts_are_reported(cylinder_model):
    import scipy.sparse as sp

    K2 = sp.block_diag([cylinder_model.K, cylinder_model.K], format="csr")
    M2 = sp.block_diag([cylinder_model.M, cylinder_model.M], format="csr")
    with pytest.raises(SolverError, match="at least 10 rigid-body modes instead of 6"):
        free_modes(K2, M2, 4)


def test_node_block_form_solves_like_csr_and_is_kept_to_whole_blocks(cylinder_model):
    """A matrix made of whole 3 x 3 node blocks goes to PARDISO in BSR form (the ordering then
    works on the node graph), and solves as the CSR factor does; a partly filled block, a shifted
    numbering or an RBE3 coupling keeps CSR; a singular matrix is reported as such in both forms."""
    pytest.importorskip("pypardiso")
    import scipy.sparse as sp

    import fe.solvers.linear as linear

    A = (cylinder_model.K + 1e6 * cylinder_model.M).tocsr()
    b = np.random.default_rng(5).standard_normal((A.shape[0], 3))
    blocked = linear.PardisoFactorization(A)
    assert blocked.block == 3
    csr_upper = linear.upper_triangle(A)
    U = linear.upper_block_triangle(A)
    assert abs(sp.triu(U.tocsr()) - csr_upper).max() == 0  # the same upper triangle, block by block
    x = blocked.solve(b)
    assert np.linalg.norm(A @ x - b) < 1e-10 * np.linalg.norm(b)
    shifted = A[1:, 1:][:-2, :-2].tocsr()  # node blocks no longer aligned with the 3 x 3 grid
    assert linear.upper_block_triangle(shifted) is None and linear.PardisoFactorization(shifted).block == 1
    loose = A.tolil()
    loose[0, A.shape[0] - 1] = loose[A.shape[0] - 1, 0] = 1.0  # one entry that fills a new block
    assert linear.upper_block_triangle(loose.tocsr()) is not None  # (one block: within the limit)
    sparse_blocks = sp.csr_matrix(A)
    sparse_blocks.data[::7] = 0.0
    sparse_blocks.eliminate_zeros()
    assert linear.upper_block_triangle(sparse_blocks) is None  # a seventh of each block missing
    with pytest.raises(SolverError, match="singular|positive definite"):
        linear.PardisoFactorization(cylinder_model.K.tocsr())


def test_a_definite_factor_keeps_no_copy_of_the_matrix_and_its_solves_read_none(cylinder_model):
    """A positive definite PARDISO factor drops its copy of the upper triangle once factored: its
    solves (no iterative refinement without perturbed pivots) do not read the values, which a
    factor that keeps them shows by solving to the same bits with every value made NaN."""
    pytest.importorskip("pypardiso")
    import fe.solvers.linear as linear

    A = (cylinder_model.K + 1e6 * cylinder_model.M).tocsr()
    b = np.random.default_rng(6).standard_normal((A.shape[0], 5))
    for precision in ("double", "single"):
        factor = linear.PardisoFactorization(A, precision=precision)
        assert factor._data.size == 1  # released
        x = factor.solve(b)
        if precision == "double":
            assert np.linalg.norm(A @ x - b) < 1e-10 * np.linalg.norm(b)
        factor.free()
    kept = linear.PardisoFactorization(A)
    kept._data = np.full(linear.upper_triangle(A).nnz if kept.block == 1 else linear.upper_block_triangle(A).data.size,
                         np.nan)
    x = kept.solve(b)
    assert np.all(np.isfinite(x)) and np.linalg.norm(A @ x - b) < 1e-10 * np.linalg.norm(b)
    assert kept._iparm[6] == 0  # no refinement step was taken
    kept.free()


def test_pardiso_blocks_are_copied_whole_and_padded_with_zeros():
    """The column-major copies into PARDISO (by row chunks on the pool) hold every entry, in order,
    with zero columns up to the padded width; the copies back are C-ordered and equal."""
    from fe.solvers import linear

    rng = np.random.default_rng(5)
    n = 3 * linear.COPY_CHUNK_ROWS + 17  # several chunks and a short last one
    b = rng.standard_normal((n, 5))
    F = linear._fortran_copy(b, np.float32, 8)
    assert F.flags.f_contiguous and F.shape == (n, 8) and F.dtype == np.float32
    assert np.array_equal(F[:, :5], b.astype(np.float32)) and not F[:, 5:].any()
    C = linear._c_copy(F[:, :5], np.float64)
    assert C.flags.c_contiguous and np.array_equal(C, b.astype(np.float32).astype(np.float64))
    assert np.array_equal(linear._fortran_copy(b[:, 0], np.float64), b[:, 0])
