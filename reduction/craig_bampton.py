"""Craig-Bampton: fixed-interface normal modes plus static constraint modes of the interface DOFs.

With the DOFs split into interface (b) and interior (i), the basis is

    Phi = [[ I,          0      ],
           [ -K_ii^-1 K_ib, Phi_i ]]

where the columns of the first block are the constraint modes (a unit displacement of one interface
DOF, the others held, the interior in static equilibrium) and Phi_i are the lowest normal modes of
the interior with every interface DOF held. For a free body the constraint modes contain the six
rigid-body motions exactly whenever the interface holds the body statically (three or more
non-collinear nodes), so the orthogonalised basis keeps them exact.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from fe.solvers import Constraints, constrained_modes, factorize
from fe.solvers.eigen import STURM_GUARD, check_sturm_count, eigenvalues_below
from wheelflex.errors import InputError, SolverError
from wheelflex.threads import reproducible_dense_algebra

from .basis import ReducedBasis, check_rigid_count, orthogonalise


def constraint_modes(K: sp.spmatrix, boundary: np.ndarray, solver: str | None = None,
                     interior_factor=None) -> np.ndarray:
    """Static constraint modes, shape (n, len(boundary)): unit displacement of each interface DOF.

    ``interior_factor``: a factorisation of K_ii (the DOFs not in ``boundary``, ascending) to use
    and leave alive; without it one is made and freed here."""
    n = K.shape[0]
    interior = np.setdiff1d(np.arange(n), boundary)
    K = sp.csr_matrix(K)
    Kib = K[interior][:, boundary].toarray()
    factor = factorize(K[interior][:, interior], solver=solver) if interior_factor is None else interior_factor
    Psi = np.zeros((n, len(boundary)))
    Psi[boundary, np.arange(len(boundary))] = 1.0
    try:
        Psi[interior] = -factor.solve(Kib)
    finally:
        if interior_factor is None:
            factor.free()
    return Psi


@reproducible_dense_algebra()
def craig_bampton(
    K: sp.spmatrix,
    M: sp.spmatrix,
    interface_dofs: np.ndarray,
    n_modes: int,
    solver: str | None = None,
    expected_rigid: int | None = 6,
    progress: bool = False,
    extra_vectors: np.ndarray | None = None,
    fmax_hz: float | None = None,
) -> ReducedBasis:
    """Craig-Bampton basis of ``n_modes`` fixed-interface modes plus the interface constraint modes,
    orthogonalised (rigid-body vectors first, exact).

    Parameters
    ----------
    K, M : sparse (n, n)
        Full stiffness (N/m) and mass (kg) matrices.
    interface_dofs : ndarray of int
        DOFs kept as interface DOFs (in the full numbering).
    n_modes
        Fixed-interface normal modes to include (at least this many when ``fmax_hz`` is given).
    fmax_hz
        If given, every fixed-interface mode up to this frequency is included: the Sturm count
        of K_ii - (2 pi fmax)^2 M_ii says how many there are (and checks the solve afterwards);
        without PARDISO more are asked for, doubling, until the highest one lies above it.
    expected_rigid
        Rigid-body modes the basis must show (6 for a free body; None: no check).
    extra_vectors : ndarray (n, k), optional
        Further Ritz vectors (attachment modes of tread loads, say) orthogonalised with the rest.
    """
    boundary = np.unique(np.asarray(interface_dofs, dtype=np.int64))
    n = K.shape[0]
    if boundary.size == 0:
        raise InputError("no interface DOFs", "craig_bampton", "interface_dofs")
    if boundary[0] < 0 or boundary[-1] >= n:
        raise InputError(f"interface DOFs outside 0..{n - 1}", "craig_bampton", "interface_dofs")
    if boundary.size + n_modes >= n:
        raise InputError(f"{boundary.size} interface DOFs and {n_modes} modes exceed the model's {n} DOFs",
                         "craig_bampton", "interface_dofs")
    held = Constraints(n).fix(boundary)
    interior = held.independent()
    K_ii = sp.csr_matrix(K)[interior][:, interior]
    below = None
    if fmax_hz is not None:
        # made and freed before K_ii's own factor, so that the two are never held at once
        below = eigenvalues_below(K_ii, sp.csr_matrix(M)[interior][:, interior], (2 * np.pi * fmax_hz) ** 2, solver)
        if below is not None:
            n_modes = min(max(n_modes, below + STURM_GUARD), n - boundary.size - 1)
    # the interface holds the body, so K_ii is positive definite: one factorisation of it gives
    # the constraint modes and serves every fixed-interface eigen solve (shift-invert at 0)
    factor = None
    try:
        factor = factorize(K_ii, spd=True, solver=solver)
        del K_ii  # the factor holds what the solves need: not kept through the eigen solve
        Psi = constraint_modes(K, boundary, solver, interior_factor=factor)
    except SolverError:
        if factor is not None:
            factor.free()
        raise _not_held() from None
    try:
        fixed = constrained_modes(K, M, n_modes, held, shift=0.0, solver=solver, progress=progress, factor=factor)
        while fmax_hz is not None and fixed.frequencies_hz[-1] <= fmax_hz and 2 * n_modes + boundary.size < n // 2:
            n_modes *= 2
            fixed = constrained_modes(K, M, n_modes, held, shift=0.0, solver=solver, progress=progress,
                                      factor=factor)
    finally:
        factor.free()
    if fmax_hz is not None:
        check_sturm_count(fixed.frequencies_hz, fmax_hz, below, "fixed-interface")
    keep = slice(None) if fmax_hz is None else fixed.frequencies_hz <= fmax_hz
    parts = [Psi, fixed.shapes[:, keep]] + ([] if extra_vectors is None else [np.asarray(extra_vectors)])
    retained = fixed.frequencies_hz[keep]
    Phi = np.hstack(parts)
    del parts, Psi, fixed
    basis = orthogonalise(Phi, K, M, "craig-bampton", retained_hz=retained, overwrite=True)
    if expected_rigid is not None and basis.n_rigid < expected_rigid:
        # A singular K_ii need not stop its factorisation: rounding can leave a tiny pivot of
        # either sign (it did in one run of four with the block form), and the constraint modes
        # are then wrong in the directions the interface leaves free, so that the basis lacks
        # rigid motions. Six rigid motions are in any Craig-Bampton basis of a held free body.
        raise _not_held(f" (the basis has {basis.n_rigid} rigid-body modes instead of {expected_rigid})")
    check_rigid_count(basis.n_rigid, expected_rigid)
    return basis


def _not_held(detail: str = "") -> InputError:
    return InputError(
        f"the interface does not hold the body (the interior stiffness is singular{detail}); "
        "it needs at least three non-collinear nodes with all their DOFs", "craig_bampton", "interface_dofs",
    )
