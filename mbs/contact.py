"""Wheel–rail normal contact (non-linear Hertz) and the co-running track.

The contact point of a wheel is fixed in space under the axle: in the body it is the point of the
tread ring now at the bottom, at body angle θ_c where d = Aᵀ(0, 0, −1) points, θ_c = atan2(d_x, d_z).
It moves round the tread as the wheelset turns, so its elastic shape is interpolated along the
ring at θ_c (linearly in angle between the stored ring nodes, as the body file says a contact force
is shared; the tread-harmonic attachment modes of the reduction carry the local flexibility).

Wheel surface height at the contact: z_w = [r + A (x_c + Φ_c q)]_z − Δr(θ_c), with x_c the
rolling circle's point at θ_c and Δr the defect's radius deviation. Rail top:
z_r = −R + η(x) (+ the rail mass' displacement on a track model), R the ring radius (the undeformed
wheelset centred at the origin just touches it). Penetration δ = z_r − z_w, and the normal force
N = C_H δ^{3/2} for δ > 0, else 0 (contact lost). The contact is the potential V = (2/5) C_H δ^{5/2},
so its generalised force is −N ∂δ/∂pose, and its Newton stiffness N' (∂δ)(∂δ)ᵀ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .body import Ring
from .defects import Defect, TrackIrregularity
from .floating_frame import State
from .model import BodyModel, point_jacobian
from .rotation import skew


def hertz_constant_seed004(radius: float) -> float:
    """C_H (N/m^1.5) of seed 004 for a worn tread of rolling radius R (m):
    G = 3.86 R^-0.115 × 1e-8 m/N^(2/3), C_H = G^(-3/2)."""
    G = 3.86 * radius ** -0.115 * 1e-8
    return G ** -1.5


def linearised_hertz_stiffness(c_h: float, load: float) -> float:
    """dN/dδ at the load N (N): 1.5 C_H^(2/3) N^(1/3), N/m."""
    return 1.5 * c_h ** (2.0 / 3.0) * load ** (1.0 / 3.0)


def _ring_interpolation(ring: Ring, theta: float) -> tuple[np.ndarray, np.ndarray]:
    """(indices (2,), weights (2,)) of the two ring nodes around θ, linear in angle, periodic."""
    t = ring.theta
    last = t.size - 1
    k = int(np.searchsorted(t, theta, side="right")) - 1
    if k < 0:  # before the first node: between the last one (one turn back) and the first
        lo, hi, a, b = t[last] - 2 * np.pi, t[0], last, 0
    elif k == last:
        lo, hi, a, b = t[last], t[0] + 2 * np.pi, last, 0
    else:
        lo, hi, a, b = t[k], t[k + 1], k, k + 1
    s = (theta - lo) / (hi - lo)
    return np.array([a, b]), np.array([1.0 - s, s])


@dataclass(frozen=True, eq=False)
class ContactReading:
    """What one contact did at one instant: normal force N (N), penetration δ (m), body angle θ_c
    (rad) and longitudinal position x (m) of the contact point."""

    force: float
    penetration: float
    theta: float
    x: float


class WheelRailContact:
    """Hertz normal contact of one wheel (a tread ring) on its rail.

    Parameters
    ----------
    ring
        The wheel's tread ring from the body.
    c_h
        Hertz constant, N/m^1.5 (:func:`hertz_constant_seed004` by default).
    defect
        Radius deviation of the wheel, or None.
    irregularity
        Vertical rail irregularity η(x), or None for a smooth rail.
    rail_index
        Index among the model's other coordinates z of this rail's vertical displacement (a track
        model), or None for a rigid rail.
    """

    def __init__(self, ring: Ring, c_h: float | None = None, defect: Defect | None = None,
                 irregularity: TrackIrregularity | None = None, rail_index: int | None = None) -> None:
        self.ring = ring
        self.c_h = hertz_constant_seed004(ring.radius) if c_h is None else float(c_h)
        self.defect = defect
        self.irregularity = irregularity
        self.rail_index = rail_index
        self.last: ContactReading | None = None

    def geometry(self, model: BodyModel, state: State):
        """(δ (m), ∂δ/∂pose (n,), θ_c, x_c) at the state."""
        A = state.rotation
        d = A.T @ np.array([0.0, 0.0, -1.0])
        theta = float(np.arctan2(d[0], d[2]))
        idx, w = _ring_interpolation(self.ring, theta)
        shape = w[0] * self.ring.shapes[idx[0]] + w[1] * self.ring.shapes[idx[1]]  # (3, m)
        R = self.ring.radius
        x_c = np.array([R * np.sin(theta), self.ring.y, R * np.cos(theta)])
        p = state.r + A @ (x_c + shape @ state.q)
        L = point_jacobian(model, state, x_c, shape)
        dr, dr_dtheta = self.defect.radius_deviation(theta) if self.defect is not None else (0.0, 0.0)
        eta, deta_dx = self.irregularity.profile(float(p[0])) if self.irregularity is not None else (0.0, 0.0)
        z_rail = -R + eta
        nb = model.frame.n
        grad = -L[2] + deta_dx * L[0]
        if self.rail_index is not None:
            z_rail += state.z[self.rail_index]
            grad[nb + self.rail_index] += 1.0
        penetration = z_rail - (p[2] - dr)
        # θ_c moves when the body turns: δd = d × δθ, so dθ_c = (d_z δd_x − d_x δd_z)/(d_x² + d_z²)
        dd = skew(d).T  # row i: d × e_i
        dtheta = (d[2] * dd[:, 0] - d[0] * dd[:, 2]) / max(d[0] ** 2 + d[2] ** 2, 1e-300)
        grad[3:6] += dr_dtheta * dtheta
        return penetration, grad, theta, float(p[0])

    def evaluate(self, model: BodyModel, t: float, state: State):
        delta, grad, theta, x = self.geometry(model, state)
        if delta <= 0.0:
            self.last = ContactReading(0.0, delta, theta, x)
            return np.zeros(model.n), None, None
        root = np.sqrt(delta)
        N = self.c_h * delta * root
        stiffness = 1.5 * self.c_h * root
        self.last = ContactReading(N, delta, theta, x)
        return -N * grad, None, -stiffness * np.outer(grad, grad)


@dataclass(frozen=True)
class TrackParameters:
    """The co-running track under one wheel: rail mass on a pad over a sleeper on ballast.

    Masses in kg, stiffnesses in N/m, damping in N s/m. The defaults are typical values chosen
    here, not taken from a paper: about 100 kg of rail taking part, a stiff pad (650 MN/m,
    75 kN s/m), 150 kg of sleeper, ballast 120 MN/m and 50 kN s/m. Seed 004 (Table 1) has a
    co-running sleeper alone on ballast of 1.5e8 N/m and 1.9e5 N s/m; give those in the scenario's
    [track] table to follow it."""

    rail_mass: float = 100.0
    pad_stiffness: float = 6.5e8
    pad_damping: float = 7.5e4
    sleeper_mass: float = 150.0
    ballast_stiffness: float = 1.2e8
    ballast_damping: float = 5.0e4


class CoRunningTrack:
    """Forces between the rail (z[rail]) and sleeper (z[sleeper]) coordinates, both vertical
    displacements (m, up) from the unloaded track, which moves with the wheel."""

    def __init__(self, parameters: TrackParameters, rail_index: int, sleeper_index: int) -> None:
        self.p = parameters
        self.rail = rail_index
        self.sleeper = sleeper_index

    def evaluate(self, model: BodyModel, t: float, state: State):
        nb = model.frame.n
        r, s = nb + self.rail, nb + self.sleeper
        p = self.p
        B = np.zeros((2, model.n))
        B[0, r] = 1.0
        B[1, s] = 1.0
        Kt = np.array([[p.pad_stiffness, -p.pad_stiffness], [-p.pad_stiffness, p.pad_stiffness + p.ballast_stiffness]])
        Ct = np.array([[p.pad_damping, -p.pad_damping], [-p.pad_damping, p.pad_damping + p.ballast_damping]])
        z = state.z[[self.rail, self.sleeper]]
        zd = state.zd[[self.rail, self.sleeper]]
        f = -B.T @ (Kt @ z + Ct @ zd)
        return f, -B.T @ Ct @ B, -B.T @ Kt @ B
