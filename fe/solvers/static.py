"""Linear static solves with fixed DOFs and multipoint constraints."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .constraints import Constraints
from .linear import factorize


@dataclass(frozen=True, eq=False)
class StaticSolution:
    """Displacements and reactions of one or more load cases.

    Attributes
    ----------
    u : ndarray, shape (n,) or (n, k)
        Displacements, m.
    reactions : ndarray, same shape
        K u - f: the forces (N) the constraints exert; zero on unconstrained DOFs.
    """

    u: np.ndarray
    reactions: np.ndarray


def reduce_system(K: sp.spmatrix, constraints: Constraints) -> tuple[sp.csr_matrix, sp.csr_matrix, np.ndarray]:
    """T^T K T with T, g of the constraints (index slicing when only DOFs are fixed)."""
    T, g = constraints.transformation()
    if constraints.only_fixed:
        free = constraints.independent()
        Kr = sp.csr_matrix(K)[free][:, free]
    else:
        Kr = (T.T @ sp.csr_matrix(K) @ T).tocsr()
    return Kr, T, g


def solve_static(
    K: sp.spmatrix,
    f: np.ndarray,
    constraints: Constraints | None = None,
    solver: str | None = None,
) -> StaticSolution:
    """Solve K u = f subject to the constraints (u = T v + g).

    Parameters
    ----------
    K : sparse matrix, shape (n, n)
        Stiffness, N/m.
    f : ndarray, shape (n,) or (n, k)
        Loads, N; several columns are solved as one block.
    constraints
        Fixed DOFs and MPCs; ``None`` means none (K must then be non-singular).
    solver
        Direct solver name (see :func:`fe.solvers.factorize`).
    """
    f = np.asarray(f, dtype=float)
    n = K.shape[0]
    constraints = constraints or Constraints(n)
    Kr, T, g = reduce_system(K, constraints)
    rhs = T.T @ (f - (K @ g if f.ndim == 1 else (K @ g)[:, None]))
    factor = factorize(Kr, spd=True, solver=solver)
    v = factor.solve(rhs)
    u = T @ v + (g if f.ndim == 1 else g[:, None])
    return StaticSolution(u=u, reactions=K @ u - f)
