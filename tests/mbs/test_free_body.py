"""A free flexible body in time: what the integrator must conserve, rigid nutation, and the ±nΩ
rule between the body and the fixed frame seen in a simulation (not only in the eigenvalues)."""

import numpy as np
import pytest

from mbs.body import load_body
from mbs.campbell import campbell, eigenmodes, spin_matrices
from mbs.floating_frame import FloatingFrame, State
from mbs.integrator import GeneralizedAlpha, integrate
from mbs.model import BodyModel
from mbs.rotation import quaternion_to_matrix
from spinning_bodies import cylinder_along_y_file

UNDAMPED = GeneralizedAlpha(rho_inf=1.0, rtol=1e-12)


def spinning_state(m, omega, transverse=(0.01, 0.02), qd=None):
    return State(np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(m), np.array([0.1, 0.0, 0.05]),
                 np.array([transverse[0], omega, transverse[1]]), np.zeros(m) if qd is None else qd)


@pytest.mark.slow
def test_free_spinning_vibrating_body_conserves_energy_and_angular_momentum():
    """Spin 100 rad/s with a tumble of 0.01-0.02 rad/s, the first bending pairs and torsion
    vibrating: over one second, energy and the angular momentum vector stay within 1e-6."""
    body = load_body(cylinder_along_y_file(), modes="0-4")
    frame = FloatingFrame(body)
    model = BodyModel(frame)
    qd = np.array([0.05, -0.03, 0.02, 0.01, 0.04])
    s0 = spinning_state(body.n_modes, 100.0, qd=qd)
    E0, H0, P0 = model.energy(s0), frame.angular_momentum(s0), frame.linear_momentum(s0)
    energy, momentum = [], []

    def record(t, s, vdot):
        if round(t / 2e-5) % 20 == 0:
            energy.append(model.energy(s))
            momentum.append(frame.angular_momentum(s))

    final = integrate(model, s0, 1.0, 2e-5, UNDAMPED, record=record)
    energy_error = np.abs(np.array(energy) - E0).max() / E0
    momentum_error = np.linalg.norm(np.array(momentum) - H0, axis=1).max() / np.linalg.norm(H0)
    print(f"over 1 s at h = 20 us: energy {energy_error:.2e}, angular momentum {momentum_error:.2e} relative")
    assert energy_error < 1e-6 and momentum_error < 1e-6
    assert np.allclose(frame.linear_momentum(final), P0, rtol=1e-9)
    # the elastic energy is a real share of what is checked, not lost in the spin's
    assert 0.5 * qd @ qd > 1e-7 * E0


@pytest.mark.slow
def test_rigid_body_nutation_at_ip_over_id_times_spin():
    """No elastic modes: the symmetry axis of a torque-free body cones about the angular momentum
    at |H|/I_d (≈ (I_p/I_d) Ω for a small cone) and its body-frame ω turns at (I_p − I_d)/I_d Ω.
    The cylinder's own I_p/I_d = 0.015 would need minutes of steps per nutation period, so its
    rigid part is given a thick disc's inertia (I_p = 1.6 I_d) about y."""
    import dataclasses

    body = load_body(cylinder_along_y_file(), modes=[])
    Id = body.inertia_origin[0, 0]
    Ip = 1.6 * Id
    body = dataclasses.replace(body, inertia_origin=np.diag([Id, Ip, Id]))
    frame = FloatingFrame(body)
    omega = 20.0
    s0 = State(np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(0), np.zeros(3), np.array([0.4, omega, 0.0]), np.zeros(0))
    H = frame.angular_momentum(s0)
    axis, transverse, times = [], [], []

    def record(t, s, vdot):
        axis.append(quaternion_to_matrix(s.p)[:, 1])
        transverse.append(s.omega[0] + 1j * s.omega[2])
        times.append(t)

    integrate(BodyModel(frame), s0, 10 * 2 * np.pi * Id / np.linalg.norm(H), 1e-4, UNDAMPED, record=record)
    t = np.array(times)
    a = np.array(axis)
    # the axis' component normal to H turns about H: unwrap its angle
    e_h = H / np.linalg.norm(H)
    u = np.cross(e_h, [1.0, 0, 0])
    u /= np.linalg.norm(u)
    w = np.cross(e_h, u)
    nutation = abs(np.polyfit(t, np.unwrap(np.arctan2(a @ w, a @ u)), 1)[0])
    body_rate = abs(np.polyfit(t, np.unwrap(np.angle(np.array(transverse))), 1)[0])
    print(f"nutation {nutation:.6g} rad/s vs |H|/Id {np.linalg.norm(H) / Id:.6g}, (Ip/Id) Omega {Ip / Id * omega:.6g}; "
          f"body frame {body_rate:.6g} vs {(Ip - Id) / Id * omega:.6g}")
    assert nutation == pytest.approx(np.linalg.norm(H) / Id, rel=1e-4)
    assert nutation == pytest.approx(Ip / Id * omega, rel=1e-3)
    assert body_rate == pytest.approx((Ip - Id) / Id * omega, rel=1e-4)


def peak_hz(signal, dt, near_hz, window_hz=20.0):
    """Frequency of the largest spectral peak within ±window_hz of near_hz: Hann window, zero padding
    and a parabola through the log-magnitudes of the three top bins."""
    n = signal.size
    spectrum = np.abs(np.fft.rfft((signal - signal.mean()) * np.hanning(n), 16 * n))
    f = np.fft.rfftfreq(16 * n, dt)
    band = np.flatnonzero(np.abs(f - near_hz) < window_hz)
    k = band[np.argmax(spectrum[band])]
    a, b, c = np.log(spectrum[k - 1:k + 2])
    return f[k] + 0.5 * (a - c) / (a - 2 * b + c) * (f[1] - f[0])


@pytest.mark.slow
def test_plus_minus_n_omega_rule_in_a_simulation():
    """Spin 240 rad/s: the forward wave of the first bending pair, the backward wave of the second
    and the torsion mode are set vibrating. The end face's mean displacement, seen in the body and in
    the fixed frame, and its twist, carry them at the body frequencies f and at f + Ω/2π (forward,
    n = 1), f − Ω/2π (backward) and f (n = 0): measured in the simulation within 0.5 %, and equal
    to the Campbell diagram's inertial frequencies within 0.5 %."""
    body = load_body(cylinder_along_y_file(), modes="0-4")
    frame = FloatingFrame(body)
    omega = 240.0
    diagram = campbell(body, np.array([0.0, omega / 2, omega]))
    lam, x = eigenmodes(spin_matrices(body, omega))
    # the curves are tracked by MAC: pick them by whirl and frequency, not by position
    fwd = min(range(body.n_modes), key=lambda k: abs(diagram.body_hz[-1, k] - (body.frequencies_hz[0] - omega / 2 / np.pi))
              if diagram.whirl[k] == "forward" else np.inf)
    bwd = min(range(body.n_modes), key=lambda k: abs(diagram.body_hz[-1, k] - (body.frequencies_hz[2] + omega / 2 / np.pi))
              if diagram.whirl[k] == "backward" else np.inf)
    tor = [k for k in range(body.n_modes) if diagram.nodal_diameters[k] == 0][0]
    # initial conditions: each chosen curve's complex mode at Ω, q = Re(x), q̇ = Re(λ x)
    q0 = np.zeros(body.n_modes)
    qd0 = np.zeros(body.n_modes)
    for k in (fwd, bwd, tor):
        j = int(np.argmin(np.abs(lam.imag / (2 * np.pi) - diagram.body_hz[-1, k])))
        q0 += 1e-3 * x[:, j].real
        qd0 += 1e-3 * (lam[j] * x[:, j]).real  # λ = iω
    s0 = State(np.zeros(3), np.array([1.0, 0, 0, 0]), q0, np.zeros(3), np.array([0.0, omega, 0.0]), qd0)
    # the end face y = +1: mean translation and mean twist of its surface nodes
    X = body.surface_coordinates
    face = np.flatnonzero(X[:, 1] > 1.0 - 1e-6)
    mean_shape = body.surface_shapes[face].mean(axis=0)  # (3, m)
    r = X[face] - X[face].mean(axis=0)
    twist_shape = np.einsum("si,sim->m", np.cross([0.0, 1.0, 0.0], r) / np.sum(r ** 2), body.surface_shapes[face])
    body_x, inertial_x, twist = [], [], []
    dt = 2.5e-5

    def record(t, s, vdot):
        u = mean_shape @ s.q
        body_x.append(u[0])
        inertial_x.append((quaternion_to_matrix(s.p) @ u)[0])
        twist.append(twist_shape @ s.q)

    integrate(BodyModel(frame), s0, 0.5, dt, UNDAMPED, record=record)
    spin_hz = omega / (2 * np.pi)
    rows = []
    for k, n_sign, signal_body, signal_fixed in ((fwd, +1, body_x, inertial_x), (bwd, -1, body_x, inertial_x),
                                                  (tor, 0, twist, twist)):
        f_body = peak_hz(np.array(signal_body), dt, diagram.body_hz[-1, k])
        f_fixed = peak_hz(np.array(signal_fixed), dt, diagram.inertial_hz[-1, k])
        rows.append((diagram.labels[k], diagram.whirl[k], f_body, f_fixed, diagram.inertial_hz[-1, k]))
        print(f"{diagram.labels[k]:<28} {diagram.whirl[k]:<9} body {f_body:9.3f} Hz  fixed {f_fixed:9.3f} Hz  "
              f"body {n_sign:+d} x {spin_hz:.3f} = {f_body + n_sign * spin_hz:9.3f}  Campbell {diagram.inertial_hz[-1, k]:9.3f}")
        assert f_fixed == pytest.approx(f_body + n_sign * spin_hz, rel=5e-3)
        assert f_fixed == pytest.approx(diagram.inertial_hz[-1, k], rel=5e-3)
        assert f_body == pytest.approx(diagram.body_hz[-1, k], rel=5e-3)
    # the rule is visible: the bending frequencies move by Ω/2π ≈ 38 Hz between the frames
    assert abs(rows[0][3] - rows[0][2]) > 30 and abs(rows[1][3] - rows[1][2]) > 30
