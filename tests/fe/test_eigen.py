"""Eigen solvers: block Lanczos against ARPACK and dense LAPACK, deflation, failure messages."""

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from fe.mass_properties import rigid_body_modes
from fe.solvers import free_modes
from fe.solvers.block_lanczos import block_lanczos
from wheelflex.errors import SolverError


def _dense_pencil():
    """A 300-DOF pencil (K SPD, M diagonal), a shift below it and a dense factor of K - sigma M."""
    rng = np.random.default_rng(3)
    n = 300
    A = rng.standard_normal((n, n))
    K = sp.csr_matrix(A @ A.T + n * np.eye(n))
    M = sp.diags(rng.uniform(1.0, 2.0, n)).tocsr()
    sigma = -1.0
    factor = sla.cho_factor((K - sigma * M).toarray())
    return K, M, sigma, factor


def test_block_lanczos_matches_dense_lapack():
    K, M, sigma, factor = _dense_pencil()
    vals, vecs, n_solves = block_lanczos(lambda B: sla.cho_solve(factor, B), M, 8, sigma, block_size=4, max_dim=300)
    exact = sla.eigh(K.toarray(), M.toarray(), eigvals_only=True)[:8]
    assert np.allclose(vals, exact, rtol=1e-12)
    assert np.abs(vecs.T @ (M @ vecs) - np.eye(8)).max() < 1e-10
    residual = K @ vecs - (M @ vecs) * vals
    assert np.abs(residual).max() < 1e-8 * np.abs(K @ vecs).max()


def test_single_precision_search_finds_the_pairs_to_single_precision():
    """dtype float32: the basis, M's product and the solves are single precision (the solve is
    given float32 blocks), the vectors come back float32, and the pairs are as good as single
    rounding allows."""
    K, M, sigma, factor = _dense_pencil()
    given = set()

    def solve(B):
        given.add(B.dtype)
        return sla.cho_solve(factor, B.astype(float)).astype(np.float32)

    vals, vecs, _ = block_lanczos(solve, M, 8, sigma, block_size=4, max_dim=300, tol=1e-4, dtype=np.float32)
    assert given == {np.dtype(np.float32)} and vecs.dtype == np.float32
    vecs = vecs.astype(float)
    exact = sla.eigh(K.toarray(), M.toarray(), eigvals_only=True)[:8]
    assert np.allclose(vals, exact, rtol=2e-6)
    assert not np.allclose(vals, exact, rtol=1e-12)  # single precision, really
    assert np.abs(vecs.T @ (M @ vecs) - np.eye(8)).max() < 1e-5
    residual = K @ vecs - (M @ vecs) * vals
    assert np.abs(residual).max() < 1e-4 * np.abs(K @ vecs).max()


@pytest.mark.parametrize("deflate", [False, True])
def test_block_lanczos_agrees_with_arpack(cylinder_model, deflate):
    rigid = rigid_body_modes(cylinder_model.mesh.nodes) if deflate else None
    block = free_modes(cylinder_model.K, cylinder_model.M, 20, rigid_modes=rigid)
    arpack = free_modes(cylinder_model.K, cylinder_model.M, 20, method="arpack")
    assert block.n_rigid == arpack.n_rigid == 6
    # Without deflation the rigid modes' shift-inverted eigenvalues (1/|sigma|, 1.5e7 times the
    # elastic ones here) set a rounding floor eps * 1.5e7 ~ 3e-9 on the elastic Ritz values, which
    # is what the solver's convergence test allows for; with deflation that floor is gone.
    rtol = 1e-9 if deflate else 1e-8
    assert np.allclose(block.frequencies_hz, arpack.frequencies_hz, rtol=rtol)
    # shapes agree up to rotation within the degenerate bending pairs: compare projectors per mode
    M = cylinder_model.M
    overlap = block.shapes.T @ (M @ arpack.shapes)
    assert np.allclose(np.sort(np.abs(np.linalg.svd(overlap, compute_uv=False))), 1.0, atol=1e-6)


def test_deflated_rigid_modes_must_be_free(cylinder_model):
    # a held body: its rigid-body fields carry strain energy, which is reported, not ignored
    K = cylinder_model.K + sp.diags(np.full(cylinder_model.K.shape[0], 1e9))
    with pytest.raises(SolverError, match="held somewhere"):
        free_modes(K, cylinder_model.M, 4, rigid_modes=rigid_body_modes(cylinder_model.mesh.nodes))


def test_mechanism_is_found_even_with_deflation(cylinder_model):
    K2 = sp.block_diag([cylinder_model.K, cylinder_model.K], format="csr")
    M2 = sp.block_diag([cylinder_model.M, cylinder_model.M], format="csr")
    nodes = cylinder_model.mesh.nodes
    rigid = rigid_body_modes(np.vstack([nodes, nodes + 5.0]))
    with pytest.raises(SolverError, match="12 rigid-body modes instead of 6"):
        free_modes(K2, M2, 8, rigid_modes=rigid)


def test_non_convergence_is_a_clear_error():
    n = 200  # K = diag(1..2), M = I: a dense cluster of eigenvalues, slow to resolve
    M = sp.identity(n, format="csr")
    solve = lambda B: B / (np.linspace(1.0, 2.0, n) + 1.0)[:, None]
    with pytest.raises(SolverError, match="did not converge"):
        block_lanczos(solve, M, 30, -1.0, block_size=2, max_dim=20)


def test_mixed_precision_modes_that_fail_the_residual_check_are_solved_again_in_double(cylinder_model, monkeypatch):
    """Refinement stops when the eigenvalues stop moving, which a poor single-precision factor
    can fake: refined pairs with a relative residual above MIXED_RESIDUAL_LIMIT are not returned
    ('auto' solves again in double precision, 'mixed' is an error)."""
    pytest.importorskip("pypardiso")
    import fe.solvers.eigen as eigen

    rigid = rigid_body_modes(cylinder_model.mesh.nodes)
    sound = free_modes(cylinder_model.K, cylinder_model.M, 8, rigid_modes=rigid, precision="mixed")
    assert 0 < sound.timings["largest_relative_residual"] < eigen.MIXED_RESIDUAL_LIMIT
    refine = eigen.rayleigh_ritz_refinement

    def spoilt(K, M, *args, **kwargs):  # pairs 1e-2 off, as a search on a poor operator leaves them
        vals, vecs, n, residuals = refine(K, M, *args, **kwargs)
        reported = np.linalg.norm(K @ vecs - (M @ vecs) * vals, axis=0) / np.linalg.norm(K @ vecs, axis=0)
        np.testing.assert_allclose(residuals, reported, rtol=1e-6)  # what the refinement reports is true
        vecs = vecs + 1e-2 * np.roll(vecs, 1, axis=1)
        KX = K @ vecs
        return vals, vecs, n, np.linalg.norm(KX - (M @ vecs) * vals, axis=0) / np.linalg.norm(KX, axis=0)

    monkeypatch.setattr(eigen, "rayleigh_ritz_refinement", spoilt)
    with pytest.raises(SolverError, match="relative residual of .* solve in double precision"):
        free_modes(cylinder_model.K, cylinder_model.M, 8, rigid_modes=rigid, precision="mixed")
    again = free_modes(cylinder_model.K, cylinder_model.M, 8, rigid_modes=rigid)
    assert "single" not in again.solver
    assert np.allclose(again.frequencies_hz, sound.frequencies_hz, rtol=1e-9)


def test_mixed_precision_search_gives_the_double_precision_modes(cylinder_model):
    """Single-precision PARDISO factor for the Lanczos search, then Rayleigh-Ritz refinement with
    exact K and M: the frequencies are those of the all-double solve to 1e-9, the vectors
    M-orthonormal and with relative residuals below 5e-5 (measured 7.9e-6 on an AMD EPYC Zen 3
    and 1.2-2.2e-5 on a Zen 4 with Lanczos blocks of 16, 4.4e-6 with blocks of 12; 4.5e-6 on the
    Zen 3 with the float32 blocks orthonormalised by Cholesky QR; double 1.6e-8).
    The residuals are what a single-precision search leaves after one refinement step; what the
    solve promises beyond them is the runtime check against MIXED_RESIDUAL_LIMIT."""
    pytest.importorskip("pypardiso")
    rigid = rigid_body_modes(cylinder_model.mesh.nodes)
    mixed = free_modes(cylinder_model.K, cylinder_model.M, 20, rigid_modes=rigid, precision="mixed")
    double = free_modes(cylinder_model.K, cylinder_model.M, 20, rigid_modes=rigid, precision="double")
    assert "single" in mixed.solver and "single" not in double.solver
    assert np.allclose(mixed.frequencies_hz, double.frequencies_hz, rtol=1e-9, atol=0)
    M = cylinder_model.M
    assert np.abs(mixed.shapes.T @ (M @ mixed.shapes) - np.eye(20)).max() < 1e-9
    overlap = mixed.shapes.T @ (M @ double.shapes)
    assert np.allclose(np.abs(np.linalg.svd(overlap, compute_uv=False)), 1.0, atol=1e-6)
    residual = cylinder_model.K @ mixed.shapes - (M @ mixed.shapes) * (2 * np.pi * mixed.frequencies_hz) ** 2
    assert np.abs(residual).max() < 5e-5 * np.abs(cylinder_model.K @ mixed.shapes).max()


def test_mixed_precision_where_it_does_not_apply_is_refused(cylinder_model):
    with pytest.raises(ValueError, match="mixed precision needs"):
        free_modes(cylinder_model.K, cylinder_model.M, 4, precision="mixed")  # no rigid modes to deflate
    with pytest.raises(ValueError, match="unknown precision"):
        free_modes(cylinder_model.K, cylinder_model.M, 4, precision="half")


def test_m_orthonormalise_keeps_the_small_directions_of_an_ill_conditioned_block():
    """Row chunks (TSQR) with a rank-revealing SVD: Q is M-orthonormal, spans X, X = Q R, and a
    column that depends on the others is dropped, with the block's singular values spread over
    five orders of magnitude. (M Q comes from the given M X, whose rounding grows by the block's
    condition number: 1e-6 of orthogonality is lost at 1e10, here about 1e-11.)"""
    from fe.solvers.block_lanczos import m_orthonormalise

    rng = np.random.default_rng(7)
    n, b = 5000, 6
    M = sp.diags(rng.uniform(0.5, 2.0, n)).tocsr()
    U, _ = np.linalg.qr(rng.standard_normal((n, b)))
    X = U @ np.diag(10.0 ** -np.arange(0, 6)) @ np.linalg.qr(rng.standard_normal((b, b)))[0]
    X = np.hstack([X, X[:, :2] @ np.array([[1.0], [-2.0]])])  # a dependent seventh column
    Q, MQ, R = m_orthonormalise(X, M @ X, np.linalg.norm(X), chunk=700)
    assert Q.shape == (n, b) and R.shape == (b, b + 1)
    assert np.abs(Q.T @ (M @ Q) - np.eye(b)).max() < 1e-10
    assert np.abs(MQ - M @ Q).max() < 1e-9 * np.abs(MQ).max()
    assert np.abs(Q @ R - X).max() < 1e-13 * np.abs(X).max()
    # every direction of X is kept, the smallest (1e-5) as accurately as the largest
    coefficients = np.linalg.lstsq(X[:, :b], Q, rcond=None)[0]
    assert np.abs(X[:, :b] @ coefficients - Q).max() < 1e-9


def test_cholesky_qr_serves_well_conditioned_float32_blocks_only():
    """The fast path of m_orthonormalise: a float32 block of M-condition 1e3 comes out
    M-orthonormal to float32 rounding with X = Q R, R triangular, spanning what the Householder
    path spans (to float32 rounding times the condition); a float64 block of condition 30 comes
    out M-orthonormal to float64 rounding; a float32 block of condition 1e5, a float64 block of
    condition 1e3 (its Gram matrix's, 1e6, beyond the float64 limit), and a block with a
    direction near the rank threshold are left to the Householder path (None)."""
    from fe.solvers.block_lanczos import cholesky_qr2, m_orthonormalise

    rng = np.random.default_rng(12)
    n, b = 40000, 8  # more rows than one chunk of fe.solvers.dense, so the float64 sums add chunks
    M = sp.diags(rng.uniform(0.5, 2.0, n)).tocsr()
    U, _ = np.linalg.qr(rng.standard_normal((n, b)))

    def block(condition: float, dtype: type = np.float32) -> np.ndarray:
        spread = np.diag(condition ** -np.linspace(0.0, 1.0, b))
        return (U @ spread @ np.linalg.qr(rng.standard_normal((b, b)))[0]).astype(dtype)

    X = block(1e3)
    MX = (M @ X).astype(np.float32)
    Q, MQ, R = cholesky_qr2(X, MX, 1e-6 * np.linalg.norm(X))
    assert Q.dtype == MQ.dtype == np.float32 and Q.shape == (n, b)
    # (measured 5.5e-8; a single Cholesky pass leaves 5.6e-6: float32 rounding times the condition)
    assert np.abs(Q.astype(float).T @ (M @ Q.astype(float)) - np.eye(b)).max() < 1e-6
    assert np.abs(Q.astype(float) @ R - X).max() < 1e-5 * np.abs(X).max()
    assert np.allclose(R, np.triu(R))
    Qh, _, _ = m_orthonormalise(X.astype(float), M @ X.astype(float), np.linalg.norm(X))
    projector = Qh @ (Qh.T @ (M @ Q.astype(float)))  # the same span: Q lies in span Qh
    # (to float32 rounding times the condition number, 6e-5, as for any stable QR: measured 1.6e-5)
    assert np.abs(projector - Q).max() < 1e-4 * np.abs(Q).max()
    poor = block(1e5)
    assert cholesky_qr2(poor, (M @ poor).astype(np.float32), 0.0) is None
    assert cholesky_qr2(X.astype(float), M @ X.astype(float), 0.0) is None
    good = block(30.0, np.float64)
    Q, MQ, R = cholesky_qr2(good, M @ good, 1e-12 * np.linalg.norm(good))
    assert Q.dtype == np.float64 and np.abs(Q.T @ (M @ Q) - np.eye(b)).max() < 1e-14
    assert np.abs(Q @ R - good).max() < 1e-13 * np.abs(good).max() and np.allclose(MQ, M @ Q, rtol=0, atol=1e-14)
    smallest = np.linalg.svd(X.astype(float), compute_uv=False)[-1]
    assert cholesky_qr2(X, MX, smallest / 5) is None  # within 10x of the rank threshold
    # a float64 block of M-condition up to 100 takes one pass (measured 2e-15), here in its own memory
    fine = block(5.0, np.float64)
    X_given, MX_given = fine.copy(), M @ fine
    Q, MQ, R = cholesky_qr2(X_given, MX_given, 1e-12 * np.linalg.norm(fine), overwrite=True)
    assert np.shares_memory(Q, X_given) and np.shares_memory(MQ, MX_given)
    assert np.abs(Q.T @ (M @ Q) - np.eye(b)).max() < 1e-14
    assert np.abs(Q @ R - fine).max() < 1e-13 * np.abs(fine).max() and np.allclose(MQ, M @ Q, rtol=0, atol=1e-14)


def test_refinement_reaches_the_exact_pairs_from_a_poor_operator_in_several_steps():
    """Rayleigh-Ritz/Davidson with an approximate inverse that is 20 % off: the eigenpairs come out
    those of the true pencil (dense LAPACK), over more than one step."""
    from fe.solvers.refinement import rayleigh_ritz_refinement

    rng = np.random.default_rng(11)
    n = 400
    A = rng.standard_normal((n, n))
    K = sp.csr_matrix(A @ A.T / n + np.diag(np.linspace(1.0, 50.0, n)))
    M = sp.diags(rng.uniform(1.0, 2.0, n)).tocsr()
    exact_vals, exact_vecs = sla.eigh(K.toarray(), M.toarray())
    sigma = -0.5
    Q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    perturbed = (K - sigma * M).toarray() @ (np.eye(n) + 0.2 * (Q * rng.uniform(-1, 1, n)) @ Q.T)
    start = exact_vecs[:, :24] + 0.01 * rng.standard_normal((n, 24))
    timings = {}
    vals, vecs, n_solves, residuals = rayleigh_ritz_refinement(
        K, M, start, lambda B: np.linalg.solve(perturbed, B), 10, tol=1e-11, max_steps=30, timings=timings,
    )
    assert timings["refinement_steps"] > 1 and n_solves == 24 * timings["refinement_steps"]
    assert np.allclose(vals, exact_vals[:10], rtol=1e-10, atol=0)
    assert np.abs(vecs.T @ (M @ vecs) - np.eye(10)).max() < 1e-10
    residual = K @ vecs - (M @ vecs) * vals
    assert np.abs(residual).max() < 1e-6 * np.abs(K @ vecs).max()
    # the reported residuals are those of the returned pairs, though formed from the step's products
    np.testing.assert_allclose(residuals, np.linalg.norm(residual, axis=0) / np.linalg.norm(K @ vecs, axis=0),
                               rtol=1e-3)


def test_sturm_count_gives_the_modes_below_a_frequency(cylinder_model):
    """Sylvester's inertia of K - lambda M: the six rigid modes plus every elastic one below, also
    between the two modes of a bending pair (equal up to the mesh's asymmetry)."""
    from fe.solvers.eigen import eigenvalues_below

    K, M = cylinder_model.K, cylinder_model.M
    f = free_modes(K, M, 14, rigid_modes=rigid_body_modes(cylinder_model.mesh.nodes)).frequencies_hz
    pair = int(np.argmin(np.diff(f)))  # the closest pair of modes
    for limit_hz in (0.5 * f[0], 0.5 * (f[4] + f[5]), 0.5 * (f[pair] + f[pair + 1]), 0.5 * (f[12] + f[13])):
        assert eigenvalues_below(K, M, (2 * np.pi * limit_hz) ** 2) == 6 + int(np.sum(f < limit_hz)), limit_hz
    assert eigenvalues_below(K, M, (2 * np.pi * f[3]) ** 2, solver="superlu") is None  # no inertia from SuperLU


def test_each_mode_has_its_largest_entry_positive_and_the_first_wins_a_tie():
    """The sign rule the body file documents: a column's largest-magnitude entry is made positive,
    the first of equal ones deciding; taken by row chunks on the pool, so ties across chunks and
    a column of zeros are checked too, in place and not."""
    from fe.solvers.dense import CHUNK_ROWS
    from fe.solvers.eigen import fix_signs
    from reduction.basis import canonical_signs

    rng = np.random.default_rng(11)
    X = rng.uniform(-1.0, 1.0, (3 * CHUNK_ROWS + 17, 5))
    X[3, 0], X[CHUNK_ROWS + 5, 0] = -7.0, 7.0  # a tie across chunks: the first (negative) decides
    X[2 * CHUNK_ROWS + 1, 1] = -9.0
    X[10, 2] = 9.0
    X[:, 3] = 0.0
    X[-1, 4] = -3.0  # in the last, short chunk
    want = X * np.array([-1.0, -1.0, 1.0, 1.0, -1.0])
    assert np.array_equal(fix_signs(X), want)
    Y = X.copy()
    assert fix_signs(Y, overwrite=True) is Y and np.array_equal(Y, want)
    Z = X.copy()
    assert canonical_signs(Z) is Z and np.array_equal(Z, want)
