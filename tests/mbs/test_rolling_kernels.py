"""The compiled pieces of the linear rolling model against the full model's own code: the creep
law, the table interpolation, and the Newton solve of the point forces."""

import numpy as np
import pytest

from mbs.creep import CreepLaw
from mbs.defects import HaversineFlat
from mbs.rolling_kernels import (JOURNAL_COMPONENTS, ROWS_PER_JOURNAL, _newton_system, _solve_columns, _solve_small,
                                 contact_laws, creep_forces, hermite, point_laws)


def _creep_parameters(law: CreepLaw) -> np.ndarray:
    shear = law.young / (2.0 * (1.0 + law.poisson))
    unit = law.ellipse(1.0)
    return np.array([shear * unit.a * unit.b, *law.coefficients, law.friction, shear])


@pytest.mark.parametrize("xi", [(1e-5, -2e-5, 0.01), (2e-3, 1e-3, 0.05), (0.02, -0.01, 0.2), (0.0, 0.0, 0.0)])
def test_creep_forces_are_the_creep_law(xi):
    """Values and creepage derivatives as CreepLaw.forces (linear, saturating and saturated), and
    dT/dN against a central difference of CreepLaw.forces."""
    law = CreepLaw(0.5 / 0.46, 0.5 / 0.3, friction=0.3)
    xi = np.array(xi)
    load = 7.0e4
    T, dT, dTdN = creep_forces(load, xi, _creep_parameters(law))
    T_ref, dT_ref = law.forces(load, xi)
    scale = max(np.abs(T_ref).max(), 1.0)
    assert np.abs(T - T_ref).max() <= 1e-12 * scale
    assert np.abs(dT - dT_ref).max() <= 1e-10 * max(np.abs(dT_ref).max(), 1.0)
    step = 1.0
    dN_ref = (law.forces(load + step, xi)[0] - law.forces(load - step, xi)[0]) / (2 * step)
    assert np.abs(dTdN - dN_ref).max() <= 1e-5 * max(np.abs(dN_ref).max(), 1e-9)


def test_no_load_no_creep_force():
    law = CreepLaw(1.0, 1.6)
    T, dT, dN = creep_forces(0.0, np.array([1e-3, 0.0, 0.0]), _creep_parameters(law))
    assert not T.any() and not dT.any() and not dN.any()


def test_hermite_table_of_a_flat():
    """A haversine flat sampled as the linear model does (2^15 angles) is interpolated to 1e-9 of
    its depth, slope included, also between the samples and across the wrap at -pi."""
    flat = HaversineFlat(0.05, 0.46, centre=np.pi - 0.02)
    n = 2 ** 15
    angles = -np.pi + 2 * np.pi * np.arange(n) / n
    table = np.array([flat.radius_deviation(a) for a in angles])
    rng = np.random.default_rng(3)
    for theta in np.concatenate([rng.uniform(-np.pi, np.pi, 400), np.pi - 0.02 + rng.uniform(-0.06, 0.06, 400)]):
        value, slope = hermite(table[:, 0], table[:, 1], -np.pi, 2 * np.pi / n, theta, True)
        ref, ref_slope = flat.radius_deviation(theta)
        assert abs(value - ref) <= 1e-9 * flat.depth
        assert abs(slope - ref_slope) <= 1e-5 * flat.depth * 2 * np.pi / flat.length * flat.radius


def test_hermite_is_clamped_outside_an_open_table():
    x = np.linspace(0.0, 1.0, 11)
    value, _ = hermite(x ** 2, 2 * x, 0.0, 0.1, 2.0, False)
    assert value == pytest.approx(1.0)


def test_small_solve_is_lapack():
    """On matrices like the Newton matrices (the identity plus small terms); a zero pivot is refused."""
    rng = np.random.default_rng(1)
    J = np.eye(15) + 0.1 * rng.standard_normal((15, 15))
    b = rng.standard_normal(15)
    x, ok = _solve_small(J.copy(), b.copy())
    assert ok and np.allclose(x, np.linalg.solve(J, b), rtol=1e-12, atol=1e-12)
    _, ok = _solve_small(np.zeros((3, 3)), np.ones(3))
    assert not ok


def test_solve_by_columns_is_lapack():
    """Several right-hand sides at once (the condensation of the linear rows), on a matrix like theirs."""
    rng = np.random.default_rng(2)
    J = np.eye(10) + 0.05 * rng.standard_normal((10, 10))
    B = rng.standard_normal((10, 11))
    X, ok = _solve_columns(J.copy(), B.copy())
    assert ok and np.allclose(X, np.linalg.solve(J, B), rtol=1e-12, atol=1e-12)


def test_journal_rows_are_their_laws():
    """The journal springs' x and z rows: g = -k (X + u - anchor(t)) - c (w - v_anchor) + preload,
    with derivatives -k and -c; and the contacts' rows off the rail zero."""
    rng = np.random.default_rng(4)
    nc, nj = 2, 2
    k = 4 * nc + 1 + ROWS_PER_JOURNAL * nj
    u, w = 1e-4 * rng.standard_normal(k), 1e-2 * rng.standard_normal(k)
    u[[0, 4]] = 1e-3  # both wheels lifted off their rails: no contact force
    journal = rng.uniform(1e5, 1e6, (nj, 4, 3))
    levers = rng.standard_normal((nj, 3))
    anchor_velocity = np.array([83.0, 0.0, 0.0])
    g, Gu, Gw, readings = np.zeros(k), np.zeros((k, k)), np.zeros((k, k)), np.zeros((nc, 10))
    contact = np.array([[1e11, 0.0, 0.0, np.cbrt(1e11)]] * nc)
    creep = np.zeros((nc, 7))
    t = 0.37
    point_laws(u, w, t, 0.0, contact, np.zeros((nc, 4)), np.zeros((nc, 4)), np.zeros((nc, 4)), np.zeros((nc, 4)),
               np.zeros((nc, 2)), creep, False, 83.0, journal, levers, anchor_velocity, g, Gu, Gw, readings)
    assert not g[:4 * nc + 1].any() and not readings[:, 0].any()
    components = list(JOURNAL_COMPONENTS)
    for ji in range(nj):
        rows = slice(4 * nc + 1 + ROWS_PER_JOURNAL * ji, 4 * nc + 1 + ROWS_PER_JOURNAL * (ji + 1))
        stiffness, damping, anchor, preload = journal[ji][:, components]
        expected = (-stiffness * (levers[ji, components] + u[rows] - anchor - anchor_velocity[components] * t)
                    - damping * (w[rows] - anchor_velocity[components]) + preload)
        assert np.allclose(g[rows], expected, rtol=1e-12)
        assert np.allclose(np.diag(Gu[rows, rows]), -stiffness) and np.allclose(np.diag(Gw[rows, rows]), -damping)


def test_free_response_is_the_two_products():
    """The free response S⁻¹C V₀ + S⁻¹K X₀ with the stiffness part split into band, dense rows,
    dense columns and the rest, and the damping part's rows padded to cache lines: the products
    of the matrices as they were (float64 damping to 1e-13; float32 to its rounding)."""
    from mbs.linear_rolling import _padded_rows, _stiffness_parts
    from mbs.rolling_kernels import _free_response

    rng = np.random.default_rng(7)
    n = 37
    W = np.zeros((n, n))
    W[np.arange(n), np.arange(n)] = rng.standard_normal(n)
    W[np.arange(1, n), np.arange(n - 1)] = rng.standard_normal(n - 1)  # blocks of two, and more
    W[np.arange(n - 1), np.arange(1, n)] = rng.standard_normal(n - 1)
    W[[2, 5]] = rng.standard_normal((2, n))  # dense rows
    W[:, [9]] = rng.standard_normal((n, 1))  # a dense column
    W[20, 3], W[30, 11] = 1.5, -0.7  # the rest
    parts = _stiffness_parts(W)
    band, dense_rows, _, dense_columns, _, rest_rows, _, _ = parts
    assert list(dense_rows) == [2, 5] and list(dense_columns) == [9] and rest_rows[-1] == 2
    D = rng.standard_normal((n, n))
    predicted = rng.standard_normal(2 * n)
    expected = D @ predicted[:n] + W @ predicted[n:]
    for dtype, tol in ((np.float64, 1e-13), (np.float32, 1e-6)):
        damping = _padded_rows(D.astype(dtype))
        assert damping.ctypes.data % 64 == 0 and damping.shape[1] * damping.itemsize % 64 == 0
        assert np.array_equal(damping[:, :n], D.astype(dtype)) and not damping[:, n:].any()
        out = np.zeros(n)
        _free_response(damping, parts, predicted, np.zeros(damping.shape[1], dtype), out)
        assert np.abs(out - expected).max() <= tol * np.abs(D).sum(axis=1).max() * np.abs(predicted).max() * 10


def test_step_coordinates_make_the_stiffness_part_block_diagonal():
    """The elastic block of T⁻¹S⁻¹K T is made of blocks of one or two (the eigenvectors of a
    gyroscopic-like S⁻¹K), T⁻¹S⁻¹C T is the similar matrix; a defective S⁻¹K (a Jordan block)
    keeps T = I."""
    from mbs.linear_rolling import _step_coordinates

    rng = np.random.default_rng(3)
    n, e = 12, slice(2, 10)
    K = np.diag(rng.uniform(1.0, 5.0, n))
    skew = rng.standard_normal((n, n))
    C = 0.3 * (skew - skew.T)
    S = np.eye(n) + 0.1 * C + 0.01 * K
    S_inv = np.linalg.inv(S)
    T, damping, stiffness = _step_coordinates(S_inv, C, K, e)
    full = np.eye(n)
    full[e, e] = T
    assert np.allclose(stiffness, np.linalg.solve(full, S_inv @ K @ full), atol=1e-12)
    assert np.allclose(damping, np.linalg.solve(full, S_inv @ C @ full), atol=1e-12)
    block = stiffness[e, e]
    assert not np.triu(block, 2).any() and not np.tril(block, -2).any()
    jordan = np.eye(n)
    jordan[3, 4] = 1.0  # S⁻¹K = a Jordan block on the elastic coordinates
    T, _, stiffness = _step_coordinates(np.eye(n), np.zeros((n, n)), jordan, e)
    assert np.array_equal(T, np.eye(8)) and np.array_equal(stiffness, jordan)


def _law_pattern(nc: int) -> tuple[np.ndarray, np.ndarray]:
    """Where _newton_system takes the contact laws' derivatives to be: Φ_u of each wheel's rows at
    its normal and longitudinal rows and the defects' row (which reads u there too), Φ_w of each
    wheel's creep rows at its longitudinal, lateral and spin rows."""
    kn = 4 * nc + 1
    rp = kn - 1
    on_u, on_w = np.zeros((kn, kn), bool), np.zeros((kn, kn), bool)
    for ci in range(nc):
        rows = slice(4 * ci, 4 * ci + 4)
        on_u[rows, [4 * ci, 4 * ci + 1, rp]] = True
        on_w[4 * ci + 1:4 * ci + 4, 4 * ci + 1:4 * ci + 4] = True  # (the normal row reads no w)
        on_u[rp, [4 * ci, 4 * ci + 1]] = True
    on_u[rp, rp] = True
    return on_u, on_w


def test_contact_laws_derivatives_keep_to_the_newton_pattern():
    """The contact laws' derivatives, with defects, irregularity and creep on and the wheels in
    contact at random states, are non-zero only where _newton_system reads them (so the Newton
    matrix misses none), and everywhere there at some state."""
    nc = 2
    kn = 4 * nc + 1
    on_u, on_w = _law_pattern(nc)
    law = CreepLaw(0.5 / 0.46, 0.5 / 0.3, friction=0.3)
    creep = np.array([_creep_parameters(law)] * nc)
    n = 2 ** 12
    angles = -np.pi + 2 * np.pi * np.arange(n) / n
    flat = HaversineFlat(0.05, 0.46, centre=np.pi - 0.3)
    table = np.array([flat.radius_deviation(a) for a in angles])
    defect_v, defect_d = np.array([table[:, 0]] * nc), np.array([table[:, 1]] * nc)
    xs = np.linspace(-1.0, 1.0, 201)
    irr_v, irr_d = np.array([2e-5 * np.sin(9 * xs)] * nc), np.array([18e-5 * np.cos(9 * xs)] * nc)
    irr_grid = np.array([[-1.0, 0.01]] * nc)
    c_h = 1.0e11
    contact = np.array([[c_h, 1.0, 1.0, np.cbrt(c_h)]] * nc)
    rng = np.random.default_rng(7)

    def laws(u, w):
        g, Gu, Gw, readings = np.zeros(kn), np.zeros((kn, kn)), np.zeros((kn, kn)), np.zeros((nc, 10))
        contact_laws(u, w, 0.25, contact, defect_v, defect_d, irr_v, irr_d, irr_grid, creep, True, 83.0,
                     g, Gu, Gw, readings, np.zeros(3), np.zeros((3, 3)), np.zeros(3), True)
        return g, Gu, Gw

    seen_u, seen_w = np.zeros((kn, kn), bool), np.zeros((kn, kn), bool)
    for _ in range(20):
        u = np.zeros(kn)
        u[[0, 4]] = -rng.uniform(4e-4, 6e-4, nc)  # in contact, in the flat too (3.4e-4 deep)
        u[[1, 5]] = rng.uniform(-0.5, 0.5, nc)  # along the irregularity
        u[kn - 1] = rng.uniform(-0.4, 0.4)  # across the flat (θ = π - 0.25 - φ_y)
        w = 1e-2 * rng.standard_normal(kn)
        g, Gu, Gw = laws(u, w)
        assert g[[0, 4]].min() > 0
        assert not Gu[~on_u].any() and not Gw[~on_w].any()
        seen_u |= Gu != 0
        seen_w |= Gw != 0
    # and the pattern is what the laws use, not a loose bound: every place of it was reached
    assert (seen_u == on_u).all() and (seen_w == on_w).all()


def test_newton_matrix_is_identity_less_the_law_products():
    """J = I - Φ_u Zu - Φ_w Zw and the residual Φ - g, for derivatives on the laws' pattern."""
    nc = 2
    kn = 4 * nc + 1
    on_u, on_w = _law_pattern(nc)
    rng = np.random.default_rng(8)
    Gu, Gw = np.where(on_u, rng.standard_normal((kn, kn)), 0.0), np.where(on_w, rng.standard_normal((kn, kn)), 0.0)
    Zu, Zw = rng.standard_normal((kn, kn)), rng.standard_normal((kn, kn))
    law, g = rng.standard_normal(kn), rng.standard_normal(kn)
    J, dg = np.full((kn, kn), np.nan), np.zeros(kn)
    _newton_system(law, g, Gu, Gw, Zu, Zw, J, dg)
    assert np.allclose(J, np.eye(kn) - Gu @ Zu - Gw @ Zw, rtol=1e-13, atol=1e-13)
    assert np.allclose(dg, law - g)
