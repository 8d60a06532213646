"""Steady curving: the wheelset running round a circular curve at constant speed, the state a curve
run starts from.

In steady curving the wheelset keeps its place in the track frame, which turns about the vertical
at Ψ̇ = κV (κ the curvature, V the speed along the centreline), and spins about its axle at Ω. For
a pose (r, A, q) that fixes the velocities and the accelerations the equations of motion must meet:

    ṙ = Ψ̇ e_z × (r − C),     ω = Aᵀ Ψ̇ e_z + Ω e_y,        (C the curve's centre; ω body frame)
    r̈ = Ψ̇ e_z × ṙ,           ω̇ = −Ψ̇ ω × (Aᵀ e_z),          (from Ȧᵀ = −ω̃ Aᵀ)

with q̈ = 0 and the track at rest; the rotating bending's q̇ = Ω ∂q/∂θ is taken from the
equilibria turned by ± a small angle about the axle, as on straight track (its q̈ = Ω² ∂²q/∂θ² is
left out there too). The unknowns are the position r, the roll and yaw of the axle (body-frame
increments about x and z), the spin Ω, q and the track coordinates; the equations are all of
M a + F = 0, the spin's own row balancing the axle torque (a traction torque included), so the
wheels take the rolling radii and the creep forces the curve asks for: the lateral shift that
sets the rolling-radius difference, the attack angle that the suspension's yaw stiffness lets the
creep forces keep, and the flange force where the play runs out.

Newton's Jacobian: the model's stiffness for q and z, central differences of the whole residual
for the six rigid unknowns (the creep forces depend on the orientation through the velocities,
which the model's stiffness does not carry).
"""

from __future__ import annotations

import numpy as np

from wheelflex.errors import SolverError

from .floating_frame import State
from .rotation import quaternion_about, quaternion_multiply, rotate_body_increment
from .simulate import WheelsetModel, settle_suspension, static_wheel_load

E_Y = np.array([0.0, 1.0, 0.0])
E_Z = np.array([0.0, 0.0, 1.0])


def curving_velocities(wm: WheelsetModel, state: State, speed: float, spin: float) -> State:
    """``state`` with the velocities of steady curving at ``speed`` (m/s along the centreline)
    and ``spin`` (rad/s about the axle); q̇ kept, the track at rest."""
    align = wm.alignment
    yaw_rate = align.yaw_rate(speed)
    v = yaw_rate * np.cross(E_Z, state.r - align.centre)
    omega = yaw_rate * (state.rotation.T @ E_Z) + spin * E_Y
    return State(state.r, state.p, state.q, v, omega, state.qd, state.z, np.zeros_like(state.z))


def curving_accelerations(wm: WheelsetModel, state: State, speed: float) -> np.ndarray:
    """(n,) the accelerations (r̈, ω̇, q̈ = 0, z̈ = 0) of steady curving at ``state``."""
    yaw_rate = wm.alignment.yaw_rate(speed)
    out = np.zeros(wm.model.n)
    out[:3] = yaw_rate * np.cross(E_Z, state.v)
    out[3:6] = -yaw_rate * np.cross(state.omega, state.rotation.T @ E_Z)
    return out


def _residual(wm: WheelsetModel, state: State, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """(M a + F (n,), the model's pose stiffness K (n, n)) in steady curving at ``state``."""
    M, F, _, K = wm.model.evaluate(0.0, state)
    return F + M @ curving_accelerations(wm, state, speed), K


def _moved(wm: WheelsetModel, state: State, delta: np.ndarray, speed: float, spin: float) -> State:
    """The state moved by ``delta`` = (δr, δθx, δΩ, δθz, δq, δz) (column 4 is the spin)."""
    nb = wm.model.frame.n
    p = rotate_body_increment(state.p, np.array([delta[3], 0.0, delta[5]]))
    moved = State(state.r + delta[:3], p, state.q + delta[6:nb], state.v, state.omega, state.qd,
                  state.z + delta[nb:], state.zd)
    return curving_velocities(wm, moved, speed, spin + delta[4])


def curving_equilibrium(wm: WheelsetModel, guess: State, speed: float, spin: float, tol: float = 1e-9,
                        max_iter: int = 80) -> tuple[State, float]:
    """Newton on steady curving from ``guess`` (its orientation's turn about the axle is held).
    Returns (the state with its curving velocities, the spin Ω in rad/s). SolverError when it does
    not converge."""
    n = wm.model.n
    load = static_wheel_load(wm) * len(wm.contacts)
    state = curving_velocities(wm, guess, speed, spin)
    steps = (1e-7, 1e-7, 1e-7, 1e-7, 1e-6 * max(abs(spin), 1.0), 1e-7)
    residual = np.full(n, np.inf)
    for iteration in range(max_iter):
        residual, K = _residual(wm, state, speed)
        if np.abs(residual).max() <= tol * load:
            return state, spin
        J = K.copy()
        for column, h in enumerate(steps):
            e = np.zeros(n)
            e[column] = h
            up = _residual(wm, _moved(wm, state, e, speed, spin), speed)[0]
            down = _residual(wm, _moved(wm, state, -e, speed, spin), speed)[0]
            J[:, column] = (up - down) / (2 * h)
        delta = np.linalg.solve(J, -residual)
        # Hertz contact is stiffening: limit the step across the track plane so the contact is not jumped over
        normal = wm.alignment.locate(state.r).normal
        scale = min(1.0, 2e-4 / max(abs(float(normal @ delta[:3])), 1e-300), 0.02 / max(abs(delta[3]), abs(delta[5]), 1e-300))
        delta *= scale
        new = _moved(wm, state, delta, speed, spin)
        spin += delta[4]
        state = new
    raise SolverError(f"no steady curving on the rails after {max_iter} Newton steps "
                      f"(largest residual {np.abs(residual).max():.3g} N)")


def steady_curving(wm: WheelsetModel, speed: float, step_angle: float = 1e-3) -> tuple[WheelsetModel, State]:
    """The wheelset curving steadily at ``speed`` (m/s): the equilibrium of steady curving, the
    suspension settled there in height (two passes), and the rotating bending's q̇ from the
    equilibria turned by ±``step_angle`` about the axle, the equilibrium then found again with it.
    Returns the settled model and the state."""
    model = wm.model
    align = wm.alignment
    if not align.uniform or align.straight:
        raise ValueError("steady curving needs a curve from the start (no entry straight or transition)")
    frame = align.frame_at(0.0)
    # a first guess: the axle along the canted track's lateral axis, sunk onto the rails by the
    # Hertz deflection under the static wheel load
    sink = (static_wheel_load(wm) / wm.contacts[0].c_h) ** (2.0 / 3.0)
    roll = float(np.arctan2(frame.lateral[2], frame.lateral[1]))
    p0 = quaternion_about(np.array([1.0, 0.0, 0.0]), roll)
    nz = model.other_masses.size
    m = model.frame.m
    state = State(frame.origin - sink * frame.normal, p0, np.zeros(m), np.zeros(3), np.zeros(3), np.zeros(m), np.zeros(nz), np.zeros(nz))
    spin = speed / wm.rolling_radius
    state, spin = curving_equilibrium(wm, state, speed, spin)
    for _ in range(2):
        wm = settle_suspension(wm, state)
        state, spin = curving_equilibrium(wm, state, speed, spin)
    if m:
        turned = []
        for angle in (step_angle, -step_angle):
            p = quaternion_multiply(state.p, quaternion_about(E_Y, angle))
            start = State(state.r, p, state.q, state.v, state.omega, state.qd, state.z, state.zd)
            turned.append(curving_equilibrium(wm, start, speed, spin)[0].q)
        qd = spin * (turned[0] - turned[1]) / (2 * step_angle)
        state = State(state.r, state.p, state.q, state.v, state.omega, qd, state.z, state.zd)
        state, spin = curving_equilibrium(wm, state, speed, spin)
    return wm, state
