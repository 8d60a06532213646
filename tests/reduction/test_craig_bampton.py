"""Craig-Bampton against the full FE model of the reference cylinder."""

import numpy as np
import pytest

from fe.mass_properties import rigid_body_modes
from fe.solvers import free_modes
from fe.solvers.constraints import dofs_of
from reduction import craig_bampton, orthogonalise
from wheelflex.errors import InputError, SolverError


@pytest.fixture(scope="module")
def full(cylinder_model):
    return free_modes(cylinder_model.K, cylinder_model.M, 12, rigid_modes=rigid_body_modes(cylinder_model.mesh.nodes))


@pytest.fixture(scope="module")
def ends(cylinder_model):
    mesh = cylinder_model.mesh
    return dofs_of(np.union1d(mesh.node_groups["end_bottom"], mesh.node_groups["end_top"]))


def test_reduced_frequencies_bound_and_match_the_full_model(cylinder_model, full, ends):
    basis = craig_bampton(cylinder_model.K, cylinder_model.M, ends, 30)
    f_red = basis.frequencies_hz[:12]
    # Rayleigh-Ritz: never below the full model, and here within 0.5 % for the first 12
    assert np.all(f_red >= full.frequencies_hz * (1 - 1e-9))
    assert np.all(f_red / full.frequencies_hz - 1 < 5e-3), f_red / full.frequencies_hz - 1


def test_rigid_modes_are_exact_and_the_basis_m_orthonormal(cylinder_model, ends):
    K, M = cylinder_model.K, cylinder_model.M
    basis = craig_bampton(K, M, ends, 10)
    assert basis.n_rigid == 6
    V = basis.vectors
    assert np.abs(V.T @ (M @ V) - np.eye(basis.n_vectors)).max() < 1e-9
    KV = V.T @ (K @ V)
    assert np.abs(KV - np.diag(basis.eigenvalues)).max() < 1e-6 * basis.eigenvalues.max()
    # the rigid vectors span exactly the six rigid-body motions: no strain energy at all
    rigid = V[:, :6]
    assert np.abs(rigid.T @ (K @ rigid)).max() < 1e-12 * basis.eigenvalues.max()
    R = rigid_body_modes(cylinder_model.mesh.nodes)
    residual = R - rigid @ (rigid.T @ (M @ R))
    assert np.linalg.norm(residual) < 1e-8 * np.linalg.norm(R)


def test_more_fixed_interface_modes_converge_from_above(cylinder_model, ends):
    coarse = craig_bampton(cylinder_model.K, cylinder_model.M, ends, 4).frequencies_hz[:8]
    fine = craig_bampton(cylinder_model.K, cylinder_model.M, ends, 20).frequencies_hz[:8]
    assert np.all(fine <= coarse * (1 + 1e-12))
    assert np.any(fine < coarse * (1 - 1e-4))  # the extra modes do improve something


def test_dependent_vectors_are_dropped_and_counted(cylinder_model):
    K, M = cylinder_model.K, cylinder_model.M
    R = rigid_body_modes(cylinder_model.mesh.nodes)
    basis = orthogonalise(np.hstack([R, R[:, :2] * 3.0]), K, M, "test", expected_rigid=6)
    assert basis.dropped == 2 and basis.n_vectors == 6


def test_interface_errors(cylinder_model):
    K, M = cylinder_model.K, cylinder_model.M
    with pytest.raises(InputError, match="no interface DOFs"):
        craig_bampton(K, M, np.array([], dtype=int), 4)
    with pytest.raises(InputError, match="outside"):
        craig_bampton(K, M, np.array([K.shape[0]]), 4)


def test_a_single_interface_node_does_not_hold_the_body(cylinder_model):
    # one node cannot hold the interior against rotation about it: a clear error, not a crash
    K, M = cylinder_model.K, cylinder_model.M
    with pytest.raises(InputError, match="interface does not hold the body"):
        craig_bampton(K, M, dofs_of(np.array([0])), 6)


def test_a_basis_without_the_rigid_motions_is_reported(cylinder_model):
    K, M = cylinder_model.K, cylinder_model.M
    R = rigid_body_modes(cylinder_model.mesh.nodes)
    with pytest.raises(SolverError, match="3 rigid-body modes instead of 6"):
        orthogonalise(R[:, :3], K, M, "test", expected_rigid=6)


def test_fixed_interface_modes_to_a_frequency_are_counted_and_checked(cylinder_model, ends, monkeypatch):
    """With fmax the Sturm count of K_ii says how many fixed-interface modes to ask for; a solve that
    finds fewer below fmax than the count (a missed mode) is an error."""
    import importlib

    cb = importlib.import_module("reduction.craig_bampton")  # the module, not the function of that name
    from fe.solvers import Constraints, constrained_modes

    K, M = cylinder_model.K, cylinder_model.M
    fmax = 2500.0
    basis = craig_bampton(K, M, ends, 2, fmax_hz=fmax)
    every = constrained_modes(K, M, 16, Constraints(K.shape[0]).fix(ends), shift=0.0).frequencies_hz
    assert every[-1] > fmax and basis.retained_hz.size == int(np.sum(every <= fmax)) > 2  # all, from the count
    assert np.allclose(basis.retained_hz, every[:basis.retained_hz.size], rtol=1e-9)
    true_count = cb.eigenvalues_below
    monkeypatch.setattr(cb, "eigenvalues_below", lambda *a: true_count(*a) + 1)
    with pytest.raises(SolverError, match="Sturm count has .*: a mode was missed"):
        craig_bampton(K, M, ends, 2, fmax_hz=fmax)
