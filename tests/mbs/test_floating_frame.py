"""The floating-frame equations: compiled terms equal the numpy formulas, the Newton derivatives
equal finite differences, and with the spin prescribed they are the reduction's spin equation
(seed 002 eq. 3), whose G, C and L the reduction computed from the full mass matrix."""

import shutil

import h5py
import numpy as np
import pytest

from formats.body_file import read_body
from mbs.body import load_body
from mbs.floating_frame import FloatingFrame, State
from mbs.rotation import quaternion_exp, quaternion_to_matrix
from spinning_bodies import cylinder_along_y_file
from wheelflex.errors import InputError


@pytest.fixture(scope="module")
def body():
    return load_body(cylinder_along_y_file())


def random_state(rng, m, scale_q=1e-3):
    return State(rng.normal(size=3), quaternion_exp(rng.normal(size=3)), scale_q * rng.normal(size=m),
                 rng.normal(size=3), 30 * rng.normal(size=3), rng.normal(size=m))


def test_compiled_terms_equal_the_numpy_formulas(body, rng):
    frame = FloatingFrame(body)
    for _ in range(3):
        s = random_state(rng, body.n_modes)
        a, b = frame.terms(s), frame.terms_reference(s)
        for name in ("mass", "forces", "d_velocity", "d_elastic"):
            x, y = getattr(a, name), getattr(b, name)
            assert np.abs(x - y).max() <= 1e-12 * np.abs(y).max(), name


def test_newton_derivatives_equal_finite_differences(body, rng):
    frame = FloatingFrame(body)
    s = random_state(rng, body.n_modes)
    t = frame.terms(s)
    m, n = body.n_modes, frame.n
    v = s.velocity
    eps = 1e-6
    for k in range(n):
        dv = np.zeros(n)
        dv[k] = eps
        plus = State(s.r, s.p, s.q, *np.split(v + dv, [3, 6]))
        minus = State(s.r, s.p, s.q, *np.split(v - dv, [3, 6]))
        fd = (frame.terms(plus).forces - frame.terms(minus).forces) / (2 * eps)
        assert np.allclose(t.d_velocity[:, k], fd, rtol=1e-6, atol=1e-6 * np.abs(t.d_velocity).max())
    # the elastic row's stiffness (elastic + centrifugal softening) by q
    for k in range(m):
        dq = np.zeros(m)
        dq[k] = 1e-7
        plus = State(s.r, s.p, s.q + dq, s.v, s.omega, s.qd)
        minus = State(s.r, s.p, s.q - dq, s.v, s.omega, s.qd)
        fd = (frame.terms(plus).forces - frame.terms(minus).forces)[6:] / 2e-7
        assert np.allclose(t.d_elastic[6:, k], fd, rtol=1e-6, atol=1e-9 * np.abs(t.d_elastic).max())


def test_mass_matrix_is_the_full_bodys_kinetic_energy(body, rng):
    """At q = 0 the rigid block holds m, m c and J0 of the file; ½ vᵀMv of a rigid motion equals
    ½ m |v_c|² + ½ ωᵀ J_c ω about the centre of mass."""
    flex = read_body(cylinder_along_y_file())
    frame = FloatingFrame(body)
    s = State(np.zeros(3), quaternion_exp(rng.normal(size=3)), np.zeros(body.n_modes), rng.normal(size=3),
              rng.normal(size=3), np.zeros(body.n_modes))
    A = quaternion_to_matrix(s.p)
    M = frame.terms(s).mass
    assert np.allclose(M, M.T, atol=1e-12 * np.abs(M).max())
    assert np.allclose(M[:3, :3], flex.mass * np.eye(3))
    v_c = s.v + A @ np.cross(s.omega, flex.centre_of_mass)
    expected = 0.5 * flex.mass * v_c @ v_c + 0.5 * s.omega @ flex.inertia @ s.omega
    assert frame.kinetic_energy(s) == pytest.approx(expected, rel=1e-12)
    np.linalg.cholesky(M)  # positive definite


@pytest.mark.parametrize("omega", [50.0, 250.0])
def test_prescribed_spin_gives_seed_002_eq_3(body, rng, omega):
    """r and A held, ω = Ω e_y constant: the elastic row of M a + h = 0 is
    q̈ + 2ΩG q̇ + (K − Ω²C) q − Ω²L with the reduction's own G, C, L (computed from the full mass
    matrix, not from the invariants); in seed 002's signs (G' = −G, C' = −C):
    q̈ − 2ΩG'q̇ + (K + Ω²C')q = Q + Ω²L."""
    flex = read_body(cylinder_along_y_file())
    rot = flex.rotating
    G, C, L = rot["gyroscopic"], rot["softening"], rot["centrifugal_load"]
    K = flex.modal_stiffness
    frame = FloatingFrame(body)
    m = body.n_modes
    for _ in range(3):
        q, qd, qdd = 1e-3 * rng.normal(size=m), rng.normal(size=m), 1e3 * rng.normal(size=m)
        s = State(np.zeros(3), np.array([1.0, 0, 0, 0]), q, np.zeros(3), np.array([0.0, omega, 0.0]), qd)
        t = frame.terms(s)
        a = np.concatenate([np.zeros(6), qdd])
        elastic_row = (t.mass @ a + t.forces)[6:]
        seed = qdd - 2 * omega * (-G) @ qd + (K + omega ** 2 * (-C)) @ q - omega ** 2 * L
        assert np.allclose(elastic_row, seed, rtol=0, atol=1e-9 * np.abs(seed).max())


def test_mode_selection_and_old_files(body, tmp_path):
    sub = load_body(cylinder_along_y_file(), modes="0-3,6")
    assert sub.n_modes == 5 and np.allclose(sub.stiffness, body.stiffness[np.ix_([0, 1, 2, 3, 6], [0, 1, 2, 3, 6])])
    assert load_body(cylinder_along_y_file(), modes="fmax=700").n_modes == 4
    assert load_body(cylinder_along_y_file(), modes=[]).n_modes == 0
    with pytest.raises(InputError, match="modes: mode index outside"):
        load_body(cylinder_along_y_file(), modes="0-99")
    with pytest.raises(InputError, match="modes: mode selection 'a' is not N or N-M"):
        load_body(cylinder_along_y_file(), modes="a")
    # a format 1.0 file has no second-order invariant: the solver says so instead of guessing
    old = tmp_path / "old.h5"
    shutil.copy(cylinder_along_y_file(), old)
    with h5py.File(old, "a") as f:
        del f["invariants/shape_shape"]
        f.attrs["version"] = "1.0.0"
    with pytest.raises(InputError, match=r"old.h5: invariants: no second-order mass invariant"):
        load_body(old)
