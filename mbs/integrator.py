"""Generalized-α time integration on the Lie group R³ × SO(3) × Rᵐ, with Newton iterations.

The scheme is Chung and Hulbert's generalized-α in the Lie-group form of Arnold and Brüls (2007):
with v the velocities (ṙ, ω, q̇), v̇ their time derivatives and a the algorithmic accelerations,

    (1 − α_m) a₊ + α_m a = (1 − α_f) v̇₊ + α_f v̇
    Δ = v + h (½ − β) a + h β a₊,   pose₊ = pose ∘ exp(h Δ)
    v₊ = v + h (1 − γ) a + h γ v̇₊

and the equations of motion M(pose₊) v̇₊ + F(t₊, pose₊, v₊) = 0 solved for v̇₊ by Newton, with
iteration matrix M + h γ ∂F/∂v + h² β' ∂F/∂pose, β' = β (1 − α_f)/(1 − α_m), factored at the step's
first iteration and kept for its next ones (chord iterations; re-formed when they contract
slowly). The equations are met at the step's end (no interpolated force), so contact forces stay
consistent with the pose.
ρ∞ (the spectral radius at infinite frequency) sets the damping of unresolved high modes:
1 keeps every mode undamped (second order, used for the conservation checks), 0.8-0.9 removes
what a 10 µs step cannot resolve.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np
import scipy.linalg

from wheelflex.errors import SolverError

from .floating_frame import State
from .rotation import rotate_body_increment


class Model(Protocol):
    """What the integrator needs: ``n`` velocity coordinates and, at a time and state, the mass
    matrix and the left-hand forces F (inertial, elastic, minus applied) with their derivatives
    by the velocities and by the pose increments (δr, δθ body, δq)."""

    n: int

    def evaluate(self, t: float, state: State, derivatives: bool = True
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
        ...  # (M, F, ∂F/∂v, ∂F/∂pose); the two derivatives may be None without ``derivatives``


@dataclass(frozen=True)
class GeneralizedAlpha:
    """Parameters of the scheme.

    rho_inf : spectral radius at infinite frequency, 0..1.
    rtol : Newton stops when every increment of v̇ is below rtol (|v̇| + |v|/h), taken component
        by component with a floor at rtol times the largest such value of its block (translation,
        rotation, elastic, other), so coordinates at rest do not ask for zero increments.
    atol : and in any case below atol (acceleration units: m/s², rad/s², modal units /s²).
    max_iter : Newton iterations per step before the step is refused.
    """

    rho_inf: float = 0.9
    rtol: float = 1e-10
    atol: float = 1e-9
    max_iter: int = 25

    def __post_init__(self) -> None:
        if not 0.0 <= self.rho_inf <= 1.0:
            raise ValueError(f"rho_inf must be in [0, 1], got {self.rho_inf}")

    @property
    def coefficients(self) -> tuple[float, float, float, float]:
        """(α_m, α_f, β, γ) of Chung and Hulbert for ``rho_inf``."""
        r = self.rho_inf
        am = (2 * r - 1) / (r + 1)
        af = r / (r + 1)
        gamma = 0.5 + af - am
        beta = 0.25 * (gamma + 0.5) ** 2
        return am, af, beta, gamma


@dataclass(frozen=True, eq=False)
class StepResult:
    state: State
    vdot: np.ndarray
    accel: np.ndarray
    iterations: int


def advance_pose(state: State, delta: np.ndarray, h: float, v_new: np.ndarray, m: int) -> State:
    """The state moved by h Δ on the group (r + h Δ_r, p ∘ exp(h Δ_θ) with Δ_θ in the body frame,
    q + h Δ_q, z + h Δ_z) with the velocities ``v_new`` (6 + m + n_z,); m elastic coordinates."""
    e = 6 + m
    return State(
        r=state.r + h * delta[:3],
        p=rotate_body_increment(state.p, h * delta[3:6]),
        q=state.q + h * delta[6:e],
        v=v_new[:3], omega=v_new[3:6], qd=v_new[6:e],
        z=state.z + h * delta[e:], zd=v_new[e:],
    )


#: Newton's iteration matrix is factored at a step's first iteration and kept for its next ones
#: (chord iterations) while they contract by at least this factor each; a slower contraction
#: re-forms it from the latest derivatives. On the rail beam (416 coordinates) the step took 17-19
#: against 25 ms with the matrix formed and factored at every iteration, at the same peak force
REFRESH_RATE = 0.1
#: a correction below this fraction of the tolerance ends the iteration whatever its rate (at
#: the level of rounding the observed rate says nothing)
ROUNDING_LEVEL = 1e-2


def step(model: Model, t: float, h: float, state: State, vdot: np.ndarray, accel: np.ndarray,
         scheme: GeneralizedAlpha) -> StepResult:
    """One step from t to t + h. Raises SolverError when Newton does not converge.

    The iteration ends when the error left, estimated from the last correction δ and the
    observed contraction rate ρ as ρ/(1 − ρ) |δ| (DASSL's test), is within the tolerance, or, at
    the first iteration after the matrix was formed, when δ itself is."""
    am, af, beta, gamma = scheme.coefficients
    v = state.velocity
    m = state.q.size
    ratio = (1 - af) / (1 - am)
    vdot_new = vdot.copy()
    scale = np.abs(v) / h + np.abs(vdot)
    for lo, hi in ((0, 3), (3, 6), (6, 6 + m), (6 + m, v.size)):
        if hi > lo:
            scale[lo:hi] = np.maximum(scale[lo:hi], 1e-3 * scale[lo:hi].max())
    base_a = (af * vdot - am * accel) / (1 - am)
    base_delta = v + h * (0.5 - beta) * accel
    base_v = v + h * (1 - gamma) * accel
    factor = None
    previous = None  # the last correction's size (in tolerances) since the matrix was formed
    for iteration in range(1, scheme.max_iter + 1):
        a_new = base_a + ratio * vdot_new
        trial = advance_pose(state, base_delta + h * beta * a_new, h, base_v + h * gamma * vdot_new, m)
        M, F, C, K = model.evaluate(t + h, trial, derivatives=factor is None)
        residual = M @ vdot_new + F
        if factor is None:
            S = M + (h * gamma) * C + (h * h * beta * ratio) * K
            factor = scipy.linalg.lu_factor(S, check_finite=False)
            if not np.all(np.isfinite(factor[0])) or np.any(np.diag(factor[0]) == 0.0):
                raise SolverError(f"t = {t + h:.6g} s: singular iteration matrix")
            previous = None
        correction = scipy.linalg.lu_solve(factor, -residual, check_finite=False)
        if not np.all(np.isfinite(correction)):
            raise SolverError(f"t = {t + h:.6g} s: the Newton iteration diverged (non-finite values)")
        vdot_new = vdot_new + correction
        size = float(np.max(np.abs(correction) / (scheme.rtol * (scale + np.abs(vdot_new)) + scheme.atol)))
        if previous is None:
            converged = size <= 1.0
        else:
            rate = size / max(previous, 1e-300)
            converged = size <= ROUNDING_LEVEL or (rate < 0.9 and size * rate / (1.0 - rate) <= 1.0)
            if not converged and rate > REFRESH_RATE:
                factor = None  # re-formed from the next iteration's derivatives
        previous = size
        if converged:
            a_new = base_a + ratio * vdot_new
            final = advance_pose(state, base_delta + h * beta * a_new, h, base_v + h * gamma * vdot_new, m)
            return StepResult(final, vdot_new, a_new, iteration)
    raise SolverError(f"t = {t + h:.6g} s: Newton did not converge in {scheme.max_iter} iterations "
                      f"at step {h:.3g} s (last correction {np.abs(correction).max():.3g})")


def initial_acceleration(model: Model, t: float, state: State) -> np.ndarray:
    """v̇ at the start, from the equations of motion: M v̇ = −F."""
    M, F, _, _ = model.evaluate(t, state)
    return np.linalg.solve(M, -F)


def integrate(model: Model, state: State, t_end: float, h: float, scheme: GeneralizedAlpha | None = None,
              t_start: float = 0.0, record: Callable[[float, State, np.ndarray], None] | None = None,
              progress: Callable[[float], None] | None = None) -> State:
    """Integrate from ``t_start`` to ``t_end`` (s) with the fixed step ``h`` (s).

    ``record(t, state, vdot)`` is called at the start and after every step; ``progress(t)`` after
    every step. Returns the final state.
    """
    if not h > 0:
        raise ValueError(f"the step must be positive, got {h}")
    scheme = scheme or GeneralizedAlpha()
    vdot = initial_acceleration(model, t_start, state)
    accel = vdot.copy()
    n_steps = int(round((t_end - t_start) / h))
    if record:
        record(t_start, state, vdot)
    t = t_start
    for k in range(n_steps):
        result = step(model, t, h, state, vdot, accel, scheme)
        state, vdot, accel = result.state, result.vdot, result.accel
        t = t_start + (k + 1) * h
        if record:
            record(t, state, vdot)
        if progress:
            progress(t)
    return state


@dataclass(frozen=True)
class StepControl:
    """Step-size control by the local error estimate of Newmark-type schemes (Zienkiewicz and
    Xie): the pose error of a step is about h² |β − 1/6| |a₊ − a|. A step is accepted when that
    estimate, weighted to metres (rotations × 1 m, modal coordinates / √mass, others as they are),
    is below ``tolerance`` (m); the next step is h (tolerance/error)^(1/3) × 0.9, between
    ``h_min`` and ``h_max`` and at most doubled. A Newton failure halves the step."""

    tolerance: float
    h_min: float
    h_max: float
    modal_weight: float = 1.0


@dataclass(frozen=True, eq=False)
class AdaptiveResult:
    result: StepResult
    h: float
    h_next: float
    rejected: int


def adaptive_step(model: Model, t: float, h: float, state: State, vdot: np.ndarray, accel: np.ndarray,
                  scheme: GeneralizedAlpha, control: StepControl) -> AdaptiveResult:
    """One accepted step from t with a trial size h, shrinking it until the error estimate passes."""
    _, _, beta, _ = scheme.coefficients
    m = state.q.size
    weight = np.ones(vdot.size)
    weight[6:6 + m] = control.modal_weight
    rejected = 0
    while True:
        try:
            result = step(model, t, h, state, vdot, accel, scheme)
        except SolverError:
            if h <= control.h_min:
                raise
            h = max(0.5 * h, control.h_min)
            rejected += 1
            continue
        error = h * h * abs(beta - 1 / 6) * np.abs(result.accel - accel) * weight
        ratio = float(error.max()) / control.tolerance
        grow = 2.0 if ratio == 0 else min(2.0, 0.9 * ratio ** (-1 / 3))
        if ratio <= 1.0 or h <= control.h_min:
            return AdaptiveResult(result, h, float(np.clip(h * grow, control.h_min, control.h_max)), rejected)
        h = max(h * max(grow, 0.2), control.h_min)
        rejected += 1
