"""Floating-frame mass invariants of a reduced body (the SID set, Wallrapp 1994), from the full
consistent mass M = M_s (x) I3 and the elastic basis Phi (``theory-notes.md`` section 4).

With x the reference position and phi_j the elastic vectors, all integrals over the body:

- Ct (3, m) = int rho phi_j dV;  Cr (3, m) = int rho x x phi_j dV   (both 0 for an orthogonalised
  basis: elastic vectors are M-orthogonal to the rigid motions);
- S (m, 3, 3): S_j[p, r] = int rho x_p phi_j,r dV, the raw first moment each mode carries;
- inertia_first_order (m, 3, 3): J1_j = int rho [2 (x . phi_j) I - x phi_j^T - phi_j x^T] dV, so that
  J(q) = J0 + sum_j J1_j q_j + O(q^2) about the frame origin;
- Gr (m, 3, 3): Gr_j = -2 int rho x~ phi~_j dV = -2 (S_j^T - tr(S_j) I);
- Ge (m, m, 3): Ge[i, j, k] = 2 int rho e_k . (phi_i x phi_j) dV (so Ge[:, :, k] is skew; for spin
  about y, Ge[:, :, 1] / 2 = G^T with G of :mod:`reduction.rotating`);
- shape_shape (m, m, 3, 3): P[i, j, p, r] = int rho phi_i,p phi_j,r dV, the second-order term (MBSim's
  "shape function shape function integral"); Me = tr P (identity for a mass-normalised basis),
  Ge[:, :, k] = 2 eps_kpr P[:, :, p, r], and the inertia tensor to second order is
  J(q) = J0 + sum_j J1_j q_j + sum_ij q_i q_j (tr(P_ij) I - P_ij)  (``inertia_second_order``);
- Oe (m, 6): the centrifugal generalised force on q_j is -Oe[j] . w with
  w = (wx^2, wy^2, wz^2, wx wy, wy wz, wx wz) (the SID order); Oe[j] holds the quadratic form
  int rho [sym(x phi_j^T) - (x . phi_j) I] dV as (xx, yy, zz, 2 xy, 2 yz, 2 xz).

Everything is computed from coupled-DOF vectors a block at a time (u = T q), never from a full copy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from fe.solvers.dense import tall_gram
from fe.solvers.products import block_product



@dataclass(frozen=True, eq=False)
class MassInvariants:
    """Mass invariants of the elastic vectors (shapes as in the module docstring), SI units."""

    ct: np.ndarray
    cr: np.ndarray
    s: np.ndarray
    inertia_first_order: np.ndarray
    gr: np.ndarray
    ge: np.ndarray
    oe: np.ndarray
    shape_shape: np.ndarray

    def inertia_second_order(self) -> np.ndarray:
        """J2 (m, m, 3, 3), kg m^2: J(q) = J0 + sum_j J1_j q_j + sum_ij J2[i, j] q_i q_j + O(q^3)."""
        P = self.shape_shape
        trace = np.einsum("ijpp->ij", P)
        return trace[:, :, None, None] * np.eye(3) - P


def mass_invariants(
    scalar_mass: sp.spmatrix, coordinates: np.ndarray, T: sp.spmatrix, elastic: np.ndarray, chunk: int = 128,
    node_shapes: np.ndarray | None = None,
) -> MassInvariants:
    """Invariants of ``elastic`` (nq, m) coupled-DOF vectors; positions ``coordinates`` (N, 3), m.

    The vectors are taken ``chunk`` columns at a time: the first-order terms and the diagonal
    block of P from each block as it is formed, each block below the diagonal from one more
    product with T (at 374 vectors: 6 products with T by 128 columns, against 27 by 64 with the
    first-order terms in a pass of their own: 5.0 against 7.6–8.1 s at 196 k DOF).
    ``node_shapes``: T elastic (3N, m), where the caller has it (no product with T is then taken)."""
    X = np.asarray(coordinates, dtype=float)
    n_nodes = X.shape[0]
    Ms = sp.csr_matrix(scalar_mass)
    MX = np.asarray(Ms @ X)  # (N, 3): int rho N_a x dV
    ones = np.asarray(Ms.sum(axis=1)).ravel()  # (N,): int rho N_a dV
    T = block_product(sp.csr_matrix(T)) if node_shapes is None else None  # (only to form the shapes)
    Ms_product = block_product(Ms)
    m = elastic.shape[1]
    if node_shapes is not None and node_shapes.shape != (3 * n_nodes, m):
        raise ValueError(f"node_shapes {node_shapes.shape} are not T elastic, ({3 * n_nodes}, {m})")

    def shapes(start: int) -> np.ndarray:
        """T elastic[:, start:start + chunk] as (N, 3, c)."""
        block = T @ elastic[:, start:start + chunk] if node_shapes is None else node_shapes[:, start:start + chunk]
        return np.ascontiguousarray(block).reshape(n_nodes, 3, -1)

    S = np.empty((m, 3, 3))
    ct = np.empty((3, m))
    P = np.empty((m, m, 3, 3))
    starts = range(0, m, chunk)
    for a in starts:
        UA = shapes(a)
        U = UA.reshape(n_nodes, -1)  # (N, 3c), columns (r, j)
        c = UA.shape[2]
        S[a:a + chunk] = (MX.T @ U).reshape(3, 3, c).transpose(2, 0, 1)  # sum_a MX[a, p] U[a, r, c]
        ct[:, a:a + chunk] = (ones @ U).reshape(3, c)
        # (N, 3, c): int rho N_a phi_j,r, the scalar mass acting on every (r, j) column at once
        WA = (Ms_product @ U).reshape(UA.shape)
        for b in starts:
            if b > a:
                break
            UB = UA if b == a else shapes(b)
            cb, ca = UB.shape[2], WA.shape[2]
            # rows (p, i), columns (r, j); by row chunks on both threads (90 GFLOP at 958 k DOF, 126
            # vectors: the step took 4.3 s with one BLAS call on one thread, 3.2-3.5 s so)
            gram = tall_gram(UB.reshape(n_nodes, 3 * cb), WA.reshape(n_nodes, 3 * ca))
            block = gram.reshape(3, cb, 3, ca).transpose(1, 3, 0, 2)  # P[b-block, a-block] as (i, j, p, r)
            P[b:b + chunk, a:a + chunk] = block
            # P[j, i, r, p] = P[i, j, p, r]: the lower blocks by symmetry, without a second product
            P[a:a + chunk, b:b + chunk] = np.transpose(block, (1, 0, 3, 2))
    cr = np.stack([S[:, 1, 2] - S[:, 2, 1], S[:, 2, 0] - S[:, 0, 2], S[:, 0, 1] - S[:, 1, 0]])  # int x x phi
    trace = np.einsum("jpp->j", S)
    eye = np.eye(3)
    sym = S + np.transpose(S, (0, 2, 1))
    J1 = 2 * trace[:, None, None] * eye - sym
    gr = -2 * (np.transpose(S, (0, 2, 1)) - trace[:, None, None] * eye)
    quad = 0.5 * sym - trace[:, None, None] * eye
    oe = np.column_stack([quad[:, 0, 0], quad[:, 1, 1], quad[:, 2, 2],
                          2 * quad[:, 0, 1], 2 * quad[:, 1, 2], 2 * quad[:, 0, 2]])
    ge = 2 * np.stack([P[:, :, 1, 2] - P[:, :, 2, 1], P[:, :, 2, 0] - P[:, :, 0, 2],
                       P[:, :, 0, 1] - P[:, :, 1, 0]], axis=2)
    return MassInvariants(ct, cr, S, J1, gr, ge, oe, P)
