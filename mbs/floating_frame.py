r"""Floating frame of reference: the equations of motion of one free flexible body.

Coordinates: the frame origin r (3, inertial), its orientation A (body → inertial, a unit
quaternion), and the elastic coordinates q (m_e). Velocities: ṙ (inertial), the angular velocity
ω in the body frame, and q̇. A material point with reference position x and elastic shape Φ(x)
sits at p = r + A u, u = x + Φ q, and moves with ṗ = ṙ + A (ω × u + Φ q̇).

From d'Alembert's principle, ∫ρ δpᵀ p̈ dV = δW, the equations are M(q) a + h(q, v) = f with
a = (r̈, ω̇, q̈):

    M = [[ m I,     −A c̃,   A Ct ],
         [ c̃ Aᵀ,    J(q),   Γ(q) ],
         [ Ctᵀ Aᵀ,  Γᵀ,     Me   ]]

    h = [ A (ω × (ω × c) + 2 ω × Ct q̇),
          ω × J ω + 2 (ω Σⱼ q̇ⱼ tr Wⱼ − Σⱼ q̇ⱼ Wⱼ ω),
          ωᵀ Wⱼ ω − |ω|² tr Wⱼ + Σᵢ q̇ᵢ 2 ω · (Xᵢⱼ) ]  +  [0, 0, K q + D q̇]

with c = mdCM + Ct q, Γⱼ = Crⱼ + Σᵢ qᵢ Xᵢⱼ, Xᵢⱼ = ∫ρ φᵢ × φⱼ, Wⱼ = ∫ρ φⱼ uᵀ = Sⱼᵀ + Σᵢ qᵢ Pⱼᵢ
and J(q) = J0 + Σ J1ⱼ qⱼ + tr(Q) I − Q, Q = Σᵢⱼ qᵢ qⱼ Pᵢⱼ. Every integral comes from the
invariants of the body file (S, P = shape_shape, Ct, Cr), and because the displacement field is
linear in q these expressions are exact, not truncated: kinetic energy, momentum and angular
momentum are those of the full FE body moving with the reduced field.

With ω = Ω e fixed and r, A held, the elastic row is q̈ + 2Ω G q̇ + (K − Ω² C) q = Ω² L, the spin
equation of the file's ``/rotating`` group (seed 002 eq. 3 with the opposite sign convention).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .body import Body
from .kernels import floating_frame_terms
from .rotation import cross, quaternion_to_matrix, skew

#: the three (k, p, r) with ε_kpr = +1: (φᵢ × φⱼ)_k = Σ ε_kpr φᵢ,p φⱼ,r
_CYCLIC = ((0, 1, 2), (1, 2, 0), (2, 0, 1))


@dataclass(frozen=True, eq=False)
class State:
    """Positions and velocities of one body: r (3,) m, p (4,) unit quaternion, q (m_e,),
    v (3,) m/s inertial, omega (3,) rad/s body frame, qd (m_e,); and the coordinates z and
    velocities zd of anything else the model moves (track masses), in SI units."""

    r: np.ndarray
    p: np.ndarray
    q: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    qd: np.ndarray
    z: np.ndarray = field(default_factory=lambda: np.zeros(0))
    zd: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def velocity(self) -> np.ndarray:
        """(6 + m_e + n_z,) the velocity vector (ṙ, ω, q̇, ż)."""
        return np.concatenate([self.v, self.omega, self.qd, self.zd])

    @property
    def body_velocity(self) -> np.ndarray:
        """(6 + m_e,) the body's velocities (ṙ, ω, q̇)."""
        return np.concatenate([self.v, self.omega, self.qd])

    @cached_property
    def rotation(self) -> np.ndarray:
        """(3, 3) body → inertial, computed once per state."""
        return quaternion_to_matrix(self.p)


@dataclass(frozen=True, eq=False)
class Terms:
    """M (n, n), the velocity and elastic forces h (n,) on the left-hand side, and their
    derivatives by the velocities (n, n) and by the elastic coordinates (n, m_e), for Newton."""

    mass: np.ndarray
    forces: np.ndarray
    d_velocity: np.ndarray
    d_elastic: np.ndarray


class FloatingFrame:
    """The floating-frame equations of one :class:`~mbs.body.Body`.

    Parameters
    ----------
    body
        The reduced body.
    stiffening
        Add ω_y² Kσ q (geometric stiffening by the centrifugal prestress of spin about y, from the
        file) to the elastic forces.
    """

    def __init__(self, body: Body, stiffening: bool = False) -> None:
        self.body = body
        self.m = body.n_modes
        P = body.shape_shape
        # X[i, j, k] = ∫ρ (φᵢ × φⱼ)_k  (= Ge[i, j, k] / 2)
        X = np.empty(P.shape[:2] + (3,))
        for k, p, r in _CYCLIC:
            X[:, :, k] = P[:, :, p, r] - P[:, :, r, p]
        self.cross = np.ascontiguousarray(X)
        m = self.m
        # flat views so that each contraction with q is one matrix-vector product
        self._P_by_i = np.ascontiguousarray(P.transpose(1, 0, 2, 3).reshape(m, m * 9))  # row i: P[j, i, p, r] over (j, p, r)
        self._P_ij = P.reshape(m, m, 9)
        self._X_by_i = X.reshape(m, m * 3)  # row i: X[i, j, k] over (j, k)
        self.trace_P = np.trace(P, axis1=2, axis2=3)  # (m, m): ∫ρ φᵢ·φⱼ
        self.s_transposed = body.s.transpose(0, 2, 1).copy()  # ∫ρ φⱼ xᵀ
        self.J1 = body.inertia_first_order
        self._J1_flat = np.ascontiguousarray(self.J1.reshape(m, 9))
        if stiffening and body.geometric_stiffness is None:
            raise ValueError(f"{body.path}: no /rotating/geometric_stiffness for stiffening")
        self.stiffening = stiffening

    @property
    def n(self) -> int:
        """Number of velocity coordinates, 6 + m_e."""
        return 6 + self.m

    # -- integrals that depend on q ---------------------------------------------------------
    def _W(self, q: np.ndarray) -> np.ndarray:
        """(m, 3, 3) Wⱼ = ∫ρ φⱼ uᵀ."""
        return self.s_transposed + (q @ self._P_by_i).reshape(self.m, 3, 3)

    def inertia(self, q: np.ndarray) -> np.ndarray:
        """(3, 3) kg m² J(q) about the frame origin, exact for the linear field."""
        return self._inertia(q, self._W(q))

    def _inertia(self, q: np.ndarray, W: np.ndarray) -> np.ndarray:
        m = self.m
        Q = (q @ (W - self.s_transposed).reshape(m, 9)).reshape(3, 3)  # Σᵢⱼ qᵢ qⱼ Pᵢⱼ
        J1q = (q @ self.J1.reshape(m, 9)).reshape(3, 3)
        return self.body.inertia_origin + J1q + np.trace(Q) * np.eye(3) - Q

    def first_moment(self, q: np.ndarray) -> np.ndarray:
        """(3,) kg m ∫ρ u."""
        return self.body.first_moment + self.body.ct @ q

    def coupling(self, q: np.ndarray) -> np.ndarray:
        """(3, m) kg m Γ(q) = ∫ρ ũ Φ."""
        return self.body.cr + (q @ self._X_by_i).reshape(self.m, 3).T

    # -- the equations ------------------------------------------------------------------------
    def terms(self, state: State, derivatives: bool = True) -> Terms:
        """Mass matrix, left-hand forces h(q, v) + K q + D q̇, and their derivatives (compiled;
        empty (0, 0) without ``derivatives``)."""
        b = self.body
        w = np.ascontiguousarray(state.omega, dtype=float)
        K_eff = b.stiffness + w[1] ** 2 * b.geometric_stiffness if self.stiffening else b.stiffness
        M, h, C, Kq = floating_frame_terms(
            float(b.mass), b.first_moment, b.inertia_origin, b.ct, b.cr, self.s_transposed, self._P_by_i, self._P_ij,
            self.cross, self._X_by_i, self._J1_flat, self.trace_P, b.modal_mass, np.ascontiguousarray(K_eff), b.damping,
            state.rotation, np.ascontiguousarray(state.q, dtype=float), w, np.ascontiguousarray(state.qd, dtype=float),
            derivatives)
        return Terms(M, h, C, Kq)

    def terms_reference(self, state: State) -> Terms:
        """:meth:`terms` in numpy, term by term as in the module docstring (for the tests)."""
        b, m = self.body, self.m
        A = state.rotation
        q, w, qd = state.q, state.omega, state.qd
        c = self.first_moment(q)
        W = self._W(q)
        J = self._inertia(q, W)
        Gam = self.coupling(q)
        trW = np.trace(W, axis1=1, axis2=2)
        ct_qd = b.ct @ qd
        n = 6 + m
        M = np.empty((n, n))
        M[:3, :3] = b.mass * np.eye(3)
        M[:3, 3:6] = -A @ skew(c)
        M[:3, 6:] = A @ b.ct
        M[3:6, :3] = M[:3, 3:6].T
        M[3:6, 3:6] = J
        M[3:6, 6:] = Gam
        M[6:, :3] = M[:3, 6:].T
        M[6:, 3:6] = Gam.T
        M[6:, 6:] = b.modal_mass

        Ww = W @ w  # (m, 3): Wⱼ ω
        Xw = self.cross @ w  # (m, m): ω·Xᵢⱼ
        Wqd = (qd @ W.reshape(m, 9)).reshape(3, 3)
        s_qd = trW @ qd
        Jw = J @ w
        h = np.empty(n)
        h[:3] = A @ (cross(w, cross(w, c)) + 2 * cross(w, ct_qd))
        h[3:6] = cross(w, Jw) + 2 * (w * s_qd - Wqd @ w)
        h[6:] = Ww @ w - (w @ w) * trW + 2 * Xw.T @ qd + b.stiffness @ q + b.damping @ qd
        K_eff = b.stiffness.copy()
        if self.stiffening:
            K_eff += w[1] ** 2 * b.geometric_stiffness
            h[6:] += w[1] ** 2 * (b.geometric_stiffness @ q)

        # derivatives by the velocities (ṙ, ω, q̇): the inertial forces do not depend on ṙ
        C = np.zeros((n, n))
        wc = skew(w)
        C[:3, 3:6] = A @ (-skew(cross(w, c)) - wc @ skew(c) - 2 * skew(ct_qd))
        C[:3, 6:] = 2 * A @ wc @ b.ct
        C[3:6, 3:6] = wc @ J - skew(Jw) + 2 * (s_qd * np.eye(3) - Wqd)
        C[3:6, 6:] = 2 * (np.outer(w, trW) - Ww.T)
        C[6:, 3:6] = (W + W.transpose(0, 2, 1)) @ w - 2 * np.outer(trW, w) + 2 * (qd @ self._X_by_i).reshape(m, 3)
        C[6:, 6:] = 2 * Xw.T + b.damping
        # derivatives by q: the elastic and centrifugal (spin-softening) stiffness of the elastic row;
        # the q-dependence of the mass terms in the rigid rows is left to the Newton iterations
        Kq = np.zeros((n, m))
        Kq[6:] = K_eff + self._P_ij @ np.outer(w, w).ravel() - (w @ w) * self.trace_P
        return Terms(M, h, C, Kq)

    # -- what is conserved ----------------------------------------------------------------------
    def kinetic_energy(self, state: State) -> float:
        """J: ½ vᵀ M v, the kinetic energy of the full body moving with the reduced field."""
        v = state.body_velocity
        return 0.5 * float(v @ self.terms(state).mass @ v)

    def strain_energy(self, state: State) -> float:
        """J: ½ qᵀ K q."""
        return 0.5 * float(state.q @ self.body.stiffness @ state.q)

    def linear_momentum(self, state: State) -> np.ndarray:
        """(3,) kg m/s, inertial: ∫ρ ṗ = m ṙ + A (ω × c + Ct q̇)."""
        A = state.rotation
        c = self.first_moment(state.q)
        return self.body.mass * state.v + A @ (cross(state.omega, c) + self.body.ct @ state.qd)

    def angular_momentum(self, state: State) -> np.ndarray:
        """(3,) kg m²/s about the inertial origin: ∫ρ p × ṗ."""
        A = state.rotation
        c = self.first_moment(state.q)
        body_part = A @ (cross(c, A.T @ state.v) + self.inertia(state.q) @ state.omega
                         + self.coupling(state.q) @ state.qd)
        return cross(state.r, self.linear_momentum(state)) + body_part

    # -- loads --------------------------------------------------------------------------------
    def point_moment(self, state: State, rotation_shape: np.ndarray, moment: np.ndarray) -> np.ndarray:
        """(n,) generalised force of an inertial moment (3,) N m at a master node whose elastic
        rotation shape is (3, m_e): [0; AᵀT; Ψᵀ AᵀT]."""
        tb = state.rotation.T @ moment
        return np.concatenate([np.zeros(3), tb, rotation_shape.T @ tb])

    def point_position(self, state: State, x: np.ndarray, shape: np.ndarray) -> np.ndarray:
        """(3,) m inertial position r + A (x + Φ q) of a material point."""
        return state.r + state.rotation @ (x + shape @ state.q)
