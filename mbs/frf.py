"""Linearisation of the running wheelset, and frequency-response functions of the contact
responses to a vertical rail displacement (seed 004 Figs. 4 and 6).

About a state (the steady rolling state of a scenario), the equations M v̇ + F(pose, v) = 0 are
linearised by central differences: K = ∂F/∂pose (pose increments δr, δθ in the body frame, δq,
δz) and C = ∂F/∂v, so every term, the inertial ones included, is in. A vertical rail displacement
η under wheel w raises that contact's penetration by η: the generalised force is −N'_w g_w η
(g_w = ∂δ_w/∂pose, N' = dN/dδ), and the contact force changes by N'_w (η + g_w·x). Then

    x(ω) = (−ω² M + iω C + K)⁻¹ (−N'_w g_w) η,   ΔN(ω) = N'_w (1 + g_w·x/η) η

for each excited wheel (or both together). The contact point moves through the mesh as the
wheelset turns; the linearisation holds the body at the state's angle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .floating_frame import State
from .integrator import advance_pose
from .simulate import WheelsetModel


def _moved(state: State, delta: np.ndarray) -> State:
    """The state with the pose moved by ``delta`` (n,) (h = 1 in the exponential update)."""
    return advance_pose(state, delta, 1.0, state.velocity, state.q.size)


def linearise(wm: WheelsetModel, state: State, t: float = 0.0, eps: float = 1e-7) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M, C, K) (n, n) about ``state`` by central differences of the model's left-hand forces."""
    model = wm.model
    n = model.n
    M, F0, _, _ = model.evaluate(t, state)
    K = np.zeros((n, n))
    C = np.zeros((n, n))
    v = state.velocity
    m = state.q.size
    for k in range(n):
        d = np.zeros(n)
        d[k] = eps
        K[:, k] = (model.evaluate(t, _moved(state, d))[1] - model.evaluate(t, _moved(state, -d))[1]) / (2 * eps)
        vp, vm = v + d * 1e3, v - d * 1e3  # velocities: a step of 1e-4 in their units
        plus = State(state.r, state.p, state.q, vp[:3], vp[3:6], vp[6:6 + m], state.z, vp[6 + m:])
        minus = State(state.r, state.p, state.q, vm[:3], vm[3:6], vm[6:6 + m], state.z, vm[6 + m:])
        C[:, k] = (model.evaluate(t, plus)[1] - model.evaluate(t, minus)[1]) / (2e3 * eps)
    # the pose and velocity derivatives of M v̇ vanish at v̇ = 0, the steady state
    return M, C, K


@dataclass(frozen=True, eq=False)
class ContactFRF:
    """frequencies_hz (f,); contact_force (f, wheels) N/m: contact force change per unit rail
    displacement; wheel_minus_rail (f, wheels) m/m: vertical motion of each contact's wheel point
    relative to its rail (the rail's own motion on a track model, not η) per unit rail
    displacement; excited: the wheels whose rails move (in phase)."""

    frequencies_hz: np.ndarray
    contact_force: np.ndarray
    wheel_minus_rail: np.ndarray
    excited: tuple[int, ...]


def contact_frf(wm: WheelsetModel, state: State, frequencies_hz: np.ndarray, excited: tuple[int, ...] = (0, 1),
                t: float = 0.0) -> ContactFRF:
    """FRFs of the contact forces and wheel displacements to a vertical displacement of the rails
    under the ``excited`` wheels (indices into ``wm.contacts``), moving in phase."""
    M, C, K = linearise(wm, state, t)
    grads, slopes = [], []
    for c in wm.contacts:
        g = c.geometry(wm.model, state)
        grads.append(g.gradient)
        slopes.append(1.5 * c.c_h * np.sqrt(max(g.penetration, 0.0)))
    G = np.array(grads)  # (wheels, n)
    kN = np.array(slopes)
    eta = np.zeros(len(wm.contacts))
    eta[list(excited)] = 1.0
    # generalised force per unit rail displacement (the normal force and the creep forces it scales)
    B = sum(eta[i] * c.force_by_rail_height(wm.model, t, state) for i, c in enumerate(wm.contacts))
    freqs = np.asarray(frequencies_hz, float)
    force = np.empty((freqs.size, len(wm.contacts)), complex)
    disp = np.empty_like(force)
    for i, f in enumerate(freqs):
        w = 2 * np.pi * f
        x = np.linalg.solve(-w * w * M + 1j * w * C + K, B)
        gx = G @ x
        force[i] = kN * (eta + gx)
        disp[i] = -gx  # δ = z_rail − z_wheel, so −(∂δ/∂pose) x is the wheel's motion over its rail
    return ContactFRF(freqs, force, disp, tuple(excited))
