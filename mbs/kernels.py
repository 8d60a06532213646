"""The floating-frame terms compiled with numba: a step at 10 µs needs them in microseconds, and in
numpy the fifty small array operations per evaluation cost about a millisecond of overhead.

Same formulas, names and order as :meth:`mbs.floating_frame.FloatingFrame.terms`, whose module
docstring derives them; ``tests/mbs/test_floating_frame.py`` checks the two against each other
and against finite differences.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _skew(v):
    out = np.zeros((3, 3))
    out[0, 1] = -v[2]
    out[0, 2] = v[1]
    out[1, 0] = v[2]
    out[1, 2] = -v[0]
    out[2, 0] = -v[1]
    out[2, 1] = v[0]
    return out


@njit(cache=True)
def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@njit(cache=True)
def floating_frame_terms(mass, first_moment, inertia_origin, ct, cr, s_transposed, P_by_i, P_ij, X, X_by_i,
                         J1_flat, trace_P, modal_mass, K_eff, damping, A, q, w, qd, derivatives=True):
    """(M (n, n), h (n,), ∂h/∂v (n, n), ∂h/∂q (n, m)) with n = 6 + m; K_eff includes any stiffening.
    Without ``derivatives`` the last two are empty (0, 0): their products over the m² and m²·9
    tables are about half the work."""
    m = q.size
    n = 6 + m
    eye = np.eye(3)
    c = first_moment + ct @ q if m else first_moment.copy()
    W = s_transposed + (q @ P_by_i).reshape(m, 3, 3) if m else np.zeros((0, 3, 3))
    W9 = W.reshape(m, 9)
    Q = (q @ (W9 - s_transposed.reshape(m, 9))).reshape(3, 3) if m else np.zeros((3, 3))
    J = inertia_origin + (q @ J1_flat).reshape(3, 3) + np.trace(Q) * eye - Q if m else inertia_origin.copy()
    Gam = cr + (q @ X_by_i).reshape(m, 3).T if m else np.zeros((3, 0))
    trW = np.zeros(m)
    for j in range(m):
        trW[j] = W[j, 0, 0] + W[j, 1, 1] + W[j, 2, 2]
    ct_qd = ct @ qd if m else np.zeros(3)

    M = np.empty((n, n))
    M[:3, :3] = mass * eye
    Ac = -A @ _skew(c)
    M[:3, 3:6] = Ac
    M[3:6, :3] = Ac.T
    M[3:6, 3:6] = J
    if m:
        Act = A @ ct
        M[:3, 6:] = Act
        M[6:, :3] = Act.T
        M[3:6, 6:] = Gam
        M[6:, 3:6] = Gam.T
        M[6:, 6:] = modal_mass

    Ww = np.zeros((m, 3))
    for j in range(m):
        Ww[j] = W[j] @ w
    Xw = np.zeros((m, m))
    for i in range(m):
        for j in range(m):
            Xw[i, j] = X[i, j, 0] * w[0] + X[i, j, 1] * w[1] + X[i, j, 2] * w[2]
    Wqd = (qd @ W9).reshape(3, 3) if m else np.zeros((3, 3))
    s_qd = trW @ qd if m else 0.0
    Jw = J @ w
    ww = w @ w
    h = np.empty(n)
    h[:3] = A @ (_cross(w, _cross(w, c)) + 2 * _cross(w, ct_qd))
    h[3:6] = _cross(w, Jw) + 2 * (w * s_qd - Wqd @ w)
    if m:
        h[6:] = Ww @ w - ww * trW + 2 * (Xw.T @ qd) + K_eff @ q + damping @ qd
    if not derivatives:
        return M, h, np.zeros((0, 0)), np.zeros((0, 0))

    C = np.zeros((n, n))
    wc = _skew(w)
    C[:3, 3:6] = A @ (-_skew(_cross(w, c)) - wc @ _skew(c) - 2 * _skew(ct_qd))
    C[3:6, 3:6] = wc @ J - _skew(Jw) + 2 * (s_qd * eye - Wqd)
    Kq = np.zeros((n, m))
    if m:
        C[:3, 6:] = 2 * (A @ wc) @ ct
        C[3:6, 6:] = 2 * (np.outer(w, trW) - Ww.T)
        Xqd = (qd @ X_by_i).reshape(m, 3)
        for j in range(m):
            C[6 + j, 3:6] = (W[j] + W[j].T) @ w - 2 * trW[j] * w + 2 * Xqd[j]
        C[6:, 6:] = 2 * Xw.T + damping
        ww9 = np.outer(w, w).reshape(9)
        Kq[6:] = K_eff + (P_ij.reshape(m * m, 9) @ ww9).reshape(m, m) - ww * trace_P
    return M, h, C, Kq
